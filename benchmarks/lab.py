"""The project's benchmark lab: what ``benchmarks/bench_*.py``, the notebooks and their tests
share on top of :mod:`lightcuts_mi.bench` (which takes scene paths and knows no checkout):
this checkout's scenes and the VPL counts they are meant for, presets that name them, their
meshes (:mod:`lightcuts_scenes`), and the notebooks' rows.

Import it with ``benchmarks/`` on ``sys.path`` (a script there has it; a notebook or a test
puts it there). Nothing of the renderer is imported at module level: ``bench_engine.py``'s
children choose their checkout first.
"""
from __future__ import annotations

import glob
import os

from lightcuts_scenes.lights import LIGHT_SHAPES

__all__ = ["ROOT", "SCENES_DIR", "LIGHT_SHAPES", "SCENE_VPLS", "PRESETS", "ensure_scene",
           "default_scene", "light_scene_paths", "preset", "run", "rows_for_notebook"]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES_DIR = os.path.join(ROOT, "scenes")
#: the VPL counts the generated scenes of the sketch's scale are meant for (their XML comments)
SCENE_VPLS = {"room": {"area_vpls": 1024, "indirect_vpls": 32000, "indirect_depth": 1},
              "hall": {"area_vpls": 1024, "env_vpls": 4096, "indirect_vpls": 495000,
                       "indirect_depth": 1}}
#: the lab's sizes beyond ``lightcuts_mi.bench.PRESETS`` (``full``, ``quick``): ``tiny``, for
#: the tests and the notebooks' smoke runs (always the courtyard)
PRESETS = {"tiny": dict(scene=os.path.join(SCENES_DIR, "courtyard.xml"),
                        resolutions=((48, 36), (32, 24)), lights_resolutions=((48, 36),),
                        repeats=1, ref_spp=4, bf_points=256, ray_cost_rays=1 << 16,
                        light_vpls=64, vpls={"area_vpls": 64, "env_vpls": 64,
                                             "indirect_vpls": 256})}
#: the image columns of a sweep's rows
IMAGE_KEYS = ("image", "err_image", "cut_image", "ref_image")


def ensure_scene(path: str) -> None:
    """Generate the meshes a scene needs (:func:`lightcuts_scenes.ensure_for`)."""
    from lightcuts_scenes import ensure_for   # the scene generator: not the renderer's

    ensure_for(path)


def default_scene() -> str:
    """``scenes/room.xml`` when it exists, else ``scenes/courtyard.xml``."""
    room = os.path.join(SCENES_DIR, "room.xml")
    return room if os.path.isfile(room) else os.path.join(SCENES_DIR, "courtyard.xml")


def light_scene_paths(scenes_dir: str = SCENES_DIR) -> dict[str, str]:
    """{shape: path of ``lights_<shape>.xml``} for disk, cylinder, sphere (existing or not)."""
    return {s: os.path.join(scenes_dir, f"lights_{s}.xml") for s in LIGHT_SHAPES}


def preset(name: str = "full", scenes_dir: str = SCENES_DIR, **overrides):
    """:func:`lightcuts_mi.bench.preset` (or ``tiny``) on this checkout's scenes: the
    resolution sweep on :func:`default_scene` unless the preset or ``overrides`` name one,
    the light-complexity sweep on the ``lights_<shape>.xml`` of ``scenes_dir`` that exist,
    and the scene's :data:`SCENE_VPLS` under the preset's and the overrides' VPLs."""
    from lightcuts_mi import bench

    cfg = bench.preset(name, presets={**bench.PRESETS, **PRESETS}, **overrides)
    cfg.scene = os.path.abspath(cfg.scene or default_scene())
    if not cfg.light_scenes:
        cfg.light_scenes = tuple(p for p in light_scene_paths(scenes_dir).values()
                                 if os.path.isfile(p))
    stem = os.path.splitext(os.path.basename(cfg.scene))[0]
    cfg.vpls = {**SCENE_VPLS.get(stem, {}), **cfg.vpls}
    return cfg


def run(cfg, sweeps=("resolution",), **kw) -> list[dict]:
    """:func:`lightcuts_mi.bench.run_sweeps` after writing the meshes the sweeps' scenes need."""
    from lightcuts_mi import bench

    scenes = ([cfg.scene] if "resolution" in sweeps else []) \
        + (list(cfg.light_scenes) if "lights" in sweeps else [])
    for p in scenes:
        ensure_scene(p)
    return bench.run_sweeps(cfg, sweeps, **kw)


def _relocate_images(rows: list[dict], rows_path: str) -> None:
    """Image paths that do not exist here: look for them in ``<rows stem>_images/`` beside
    the rows file (where ``lightcuts-mi bench -o`` writes them), else blank them."""
    folder = os.path.splitext(os.path.abspath(rows_path))[0] + "_images"
    for r in rows:
        for k in IMAGE_KEYS:
            p = r.get(k) or ""
            if p and not os.path.isfile(p):
                q = os.path.join(folder, os.path.basename(p))
                r[k] = q if os.path.isfile(q) else ""


def rows_for_notebook(sweep: str, results_dir: str = "results", size: str = "quick",
                      scenes_dir: str = SCENES_DIR, **overrides) -> tuple[list[dict], str]:
    """The rows of ``sweep`` from the newest rows file in ``results_dir`` (``*.json``,
    ``*.csv``) that has any; else run the sweep at :func:`preset` ``size`` with ``overrides``
    (e.g. ``images_dir``, ``cache_dir``); no rows when the light-complexity sweep has no
    scene in ``scenes_dir``. Returns ``(rows, where they came from)``."""
    from lightcuts_mi.bench import read_rows

    files = glob.glob(os.path.join(results_dir, "*.json")) + glob.glob(os.path.join(results_dir, "*.csv"))
    for f in sorted(files, key=os.path.getmtime, reverse=True):
        try:
            rows = [r for r in read_rows(f) if isinstance(r, dict) and r.get("sweep") == sweep]
        except (OSError, ValueError):
            continue
        if rows:
            _relocate_images(rows, f)
            return rows, f"{len(rows)} rows read from {f}"
    cfg = preset(size, scenes_dir, **overrides)
    if sweep == "lights" and not cfg.light_scenes:
        return [], f"no rows file in {results_dir}, and no light scenes in {scenes_dir}"
    rows = run(cfg, (sweep,))
    return rows, f"{len(rows)} rows measured now (no rows file in {results_dir}; preset {size!r})"
