"""The ``lightcuts-mi`` command line (also ``python -m lightcuts_mi``).

Subcommands::

    lightcuts-mi render SCENE.xml -o OUT.exr [--integrator lightcuts] [--res 640x480] [--spp 4]
                        [-D name=value ...] [--coherence none] [--error-threshold 0.02]
                        [--estimator auto]
                        [--variant llvm_ad_rgb] [--stats-json STATS.json] [--heatmaps]
    lightcuts-mi reference SCENE.xml -o REF.exr [--indirect-depth 0] [--spp 256] [--res WxH]
                        [-D name=value ...] [--hide-emitters] [--variant ...] [--stats-json S.json]
    lightcuts-mi compare TEST.exr REF.exr [--heatmap ERR.png | --no-heatmap] [--stats-json M.json]
    lightcuts-mi render SCENE.xml -o OUT.exr --spp N --workers K | --scheduler ADDRESS
                        [--passes-per-task 8] [--tiles 1x1]     (lightcuts_mi.farm)
    lightcuts-mi farm-worker ADDRESS [--nworkers N]   (Dask workers for --scheduler)
    lightcuts-mi bench [--sweep resolution|lights|both|equal-time] [--scene SCENE.xml]
                       [--light-scenes A.xml B.xml ...] [--res WxH ...] [--modes ...]
                       [--repeats N] [--ref-spp N] [--quick] [-o ROWS.csv|.json]
                       (--scene for resolution, both, equal-time; --light-scenes for
                       lights, both)

``-D name=value`` sets a scene ``<default>`` parameter when the scene (or a fragment it
includes) declares ``name``, else an integrator parameter; integrator parameters are merged
over the scene's own ``<integrator>`` parameters when it is the same plugin. ``render`` and
``reference`` write ``OUT.exr`` plus a tone-mapped ``OUT.png`` preview; ``compare`` writes
an error heat map (``TEST_error.png`` beside TEST unless told otherwise). The generated
benchmark scenes (``room.xml``, ``hall.xml``) get their meshes written on first use
(:func:`lightcuts_scenes.ensure_for`).

Every output path is checked (its folder exists or can be created, and a file can be
created there) before anything is rendered; outputs are written only after the render
succeeded, each atomically (temporary file + rename), so a failed run leaves no partial
file and never clobbers an existing one. Mistakes (a missing or malformed scene, an unknown
parameter or value, an unsupported variant, an unwritable output, a libLLVM that is too
old) end with one line ``lightcuts-mi: error: ...`` on stderr and exit status 2, never a
traceback; an unexpected failure is one line too, with exit status 1
(``LIGHTCUTS_MI_DEBUG=1`` shows its traceback).
"""
from __future__ import annotations

import os
import sys

from .bench import cmd_bench
from .common import (EXIT_INTERNAL, PROG, CLIError, fail, error_line,  # noqa: F401
                     format_stats, integrator_parameters)
from .compare import cmd_compare
from .farm import cmd_farm_worker
from .parser import build_parser
from .reference import cmd_reference
from .render import cmd_render

__all__ = ["main", "build_parser", "integrator_parameters", "format_stats", "CLIError", "PROG"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lightcuts-mi``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return {"render": cmd_render, "reference": cmd_reference,
                "compare": cmd_compare, "bench": cmd_bench,
                "farm-worker": cmd_farm_worker}[args.command](args)
    except KeyboardInterrupt:
        return fail("interrupted")
    except CLIError as e:
        return fail(str(e))
    except (ValueError, OSError, RuntimeError, ImportError) as e:
        return fail(error_line(e))
    except Exception as e:  # a bug: still one line, the traceback on request
        if os.environ.get("LIGHTCUTS_MI_DEBUG"):
            raise
        fail(f"internal error, {type(e).__name__}: {error_line(e)} (rerun with "
              "LIGHTCUTS_MI_DEBUG=1 for the traceback, and please report it)")
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
