"""The argument parser of ``lightcuts-mi``: every subcommand's options and help (the
checks they use are :mod:`.common`'s, the farm's options :mod:`.farm`'s)."""
from __future__ import annotations

import argparse

from .. import INTEGRATORS
from .common import DEFAULT_VARIANT, PROG, _Parser, _parse_define, _parse_res, positive_int
from .farm import add_render_options, add_worker_parser

EPILOG_MAIN = """a session (each subcommand has --help with an example):
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox.exr --res 256x256 -D area_vpls=4096
  lightcuts-mi reference scenes/cbox_area.xml -o out/ref.exr --res 256x256 --spp 256
  lightcuts-mi compare out/cbox.exr out/ref.exr        # metrics; out/cbox_error.png
  lightcuts-mi bench --quick --scene scenes/courtyard.xml -o out/bench.json   # mode speedups

Parameters of the integrators (vpl, lightcuts): docs/reference.md."""

EPILOG_RENDER = """-D NAME=VALUE goes to the scene when it declares <default name="NAME">, else to the
integrator (see docs/reference.md); repeat it for several values. Writes OUT.exr
and a tone-mapped OUT.png; --heatmaps adds OUT_cut_size.png and OUT_shadow_rays.png.

examples:
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox.exr --res 256x256 --spp 1 \\
      -D area_vpls=4096 --stats-json out/cbox.json
  lightcuts-mi render scenes/courtyard.xml -o out/court.exr --coherence spatial \\
      --error-threshold 0.01 --heatmaps
  lightcuts-mi render scenes/bulbs.xml -o out/bulbs.exr --estimator stochastic --spp 16 \\
      --coherence spatial          # unbiased: more samples per pixel converge
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox_bf.exr --integrator vpl --res 128x128
  lightcuts-mi render scenes/room.xml -o out/room.exr --spp 64 --workers 2   # a local cluster"""

EPILOG_REFERENCE = """Renders with Mitsuba's own 'path' integrator in passes of --spp-per-pass samples and
caches the result (keyed by the scene's XML, --res, --spp, -D, --seed, the variant), so a
second run with the same settings is instant. Writes REF.exr and a tone-mapped REF.png.
--indirect-depth 0 (the default) is direct light only, as a render without indirect VPLs;
for a render with -D indirect_vpls=N, give the integrator's indirect_depth (1 by default).

example:
  lightcuts-mi reference scenes/cbox_area.xml -o out/ref.exr --res 256x256 --spp 512"""

EPILOG_COMPARE = """Metrics (RMSE, relMSE, relative luminance errors over the lit pixels, mean bias, HDR-FLIP;
see lightcuts_mi.metrics) of TEST against REF, both linear images of the same size. The
heat map shows the per-pixel relative luminance error (unlit pixels grey), its colour bar
topped at the 99th percentile unless --heatmap-max is given.

example:
  lightcuts-mi compare out/cbox.exr out/ref.exr --stats-json out/metrics.json"""

EPILOG_BENCH = """Each scene and resolution is rendered in every mode with the same VPLs and light trees,
after an untimed warm-up round, the modes alternating for --repeats rounds; times are
medians, speedup = time of 'none' / time of the mode (lightcuts_mi.bench). One row per run:
time and phases, speedup, nodes and shadow rays per pixel, errors against the brute-force
VPL sum (mean, p95) and the path-traced reference (mean, bias), clusters and over-cut
(spatial). With -o the rows file is rewritten after each scene/resolution, and renders,
error and cut-size heat maps go to <output stem>_images/ (unless --no-images).

sweeps (each on the scene files it is given; a generated scene's meshes are written first):
  resolution  none, reconstruction, sharing, spatial at 1024x768 ... 128x96 on --scene PATH
              (VPLs: --area-vpls 4096 --env-vpls 4096 --indirect-vpls 24576 unless
              given)  [Figure 3]
  lights      none vs spatial on each of --light-scenes A.xml B.xml ..., 256 VPLs per
              lamp, at 640x480; a row's 'light' is the file's stem less the prefix all
              share (lights_disk.xml, lights_sphere.xml: disk, sphere)  [Figure 4]
  both        resolution on --scene, then lights on --light-scenes
  equal-time  bounded and stochastic lightcuts (none, spatial) and Mitsuba's path at equal
              time (--budgets, in frames of stochastic spatial) against a cached --ref-spp
              path reference (default 4096) on --scene PATH at --res (default 240x180):
              relMSE, mean relative error, bias, time

examples:
  lightcuts-mi bench --quick --scene scenes/courtyard.xml -o out/bench_quick.json   # minutes
  lightcuts-mi bench --scene scenes/room.xml --area-vpls 1024 --indirect-vpls 32000 \
      --res 640x480 320x240 --modes none spatial
  lightcuts-mi bench --sweep lights --light-scenes scenes/lights_disk.xml \
      scenes/lights_cylinder.xml scenes/lights_sphere.xml -o notebooks/results/lights.json
  lightcuts-mi bench --sweep equal-time --scene scenes/bulbs.xml --res 160x120"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lightcuts-mi`` (subcommands render, reference, compare, bench)."""
    p = _Parser(prog=PROG, description=(
        "Render Mitsuba 3 scenes lit by many lights with Lightcuts (lightcuts_mi)."),
        epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True,
                          metavar="{render,reference,compare,bench,farm-worker}")

    def variant_option(sp):
        sp.add_argument("--variant", default=DEFAULT_VARIANT,
                        help=f"Mitsuba variant: {DEFAULT_VARIANT} (CPU, the default) or "
                             "cuda_ad_rgb (NVIDIA GPU)")

    def common(sp, what):
        sp.add_argument("scene", metavar="SCENE.xml", help="Mitsuba 3 scene XML")
        sp.add_argument("-o", "--output", metavar="OUT.exr",
                        help=f"output EXR (default: out/<scene>{what}.exr); a PNG preview "
                             "is written beside it")
        sp.add_argument("--res", type=_parse_res, metavar="WxH",
                        help="film size, e.g. 640x480 (default: the scene's)")
        sp.add_argument("--spp", type=positive_int("--spp"),
                        help="samples per pixel (default: " + ("256)" if what else "the scene's)"))
        sp.add_argument("-D", dest="defines", action="append", type=_parse_define, default=[],
                        metavar="NAME=VALUE",
                        help="a scene <default> parameter" + (
                            "" if what else ", or else an integrator parameter"))
        variant_option(sp)
        sp.add_argument("--seed", type=int, default=0, help="sampler seed")
        sp.add_argument("--stats-json", default=None, metavar="FILE",
                        help="also write the statistics printed on stdout as JSON")

    r = sub.add_parser("render", help="render a scene with a lightcuts_mi integrator",
                       description="Render a Mitsuba 3 scene with the lightcuts (default) or the "
                                   "vpl (brute-force) integrator.",
                       epilog=EPILOG_RENDER, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(r, "")
    r.add_argument("--integrator", choices=INTEGRATORS, default=None,
                   help="integrator (default: the scene's own if it is vpl/lightcuts, else lightcuts)")
    from ..coherence import MODES, REGISTRY

    r.add_argument("--coherence", default=None, metavar="MODE",
                   help="lightcuts coherence: " + ", ".join(MODES))
    r.add_argument("--error-threshold", type=float, default=None, metavar="E",
                   help="lightcuts relative error bound per node (default 0.02)")
    r.add_argument("--estimator", default=None, metavar="KIND",
                   help="lightcuts estimator: auto (the default: bounded at --spp 1, "
                        "stochastic at more with coherence none), bounded (Walter's "
                        "error-bounded cuts) or stochastic (stochastic lightcuts: unbiased, "
                        "converges with --spp; coherence " + ", ".join(
                            n for n, m in REGISTRY.items() if "stochastic" in m.estimators)
                   + ")")
    r.add_argument("--heatmaps", action="store_true",
                   help="also write heat-map PNGs of cut size and shadow rays per pixel (lightcuts)")
    add_render_options(r)
    add_worker_parser(sub)

    f = sub.add_parser("reference", help="path-traced reference with Mitsuba's path integrator",
                       description="Render a converged reference with Mitsuba's 'path' "
                                   "integrator (cached on disk).",
                       epilog=EPILOG_REFERENCE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(f, "_ref")
    f.add_argument("--indirect-depth", type=int, default=0, metavar="N",
                   help="bounces of indirect light (0: direct only = max_depth 2; -1: unbounded)")
    f.add_argument("--hide-emitters", action="store_true",
                   help="leave out directly seen emitters (as -D hide_emitters=true for render)")
    f.add_argument("--spp-per-pass", type=positive_int("--spp-per-pass"), default=32, metavar="N",
                   help="samples per pass (bounds the memory; default 32)")
    f.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    f.add_argument("--force", action="store_true", help="ignore a cached reference")

    c = sub.add_parser("compare", help="error metrics of TEST against REF, and an error heat map",
                       description="Compare a rendered image with a reference.",
                       epilog=EPILOG_COMPARE, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("test", metavar="TEST", help="test image (EXR, or any format Mitsuba reads)")
    c.add_argument("ref", metavar="REF", help="reference image, the same size")
    c.add_argument("--heatmap", default=None, metavar="FILE.png",
                   help="error heat map PNG (default: <TEST folder>/<TEST stem>_error.png)")
    c.add_argument("--no-heatmap", action="store_true", help="write no heat map")
    c.add_argument("--heatmap-max", type=float, default=None, metavar="E",
                   help="relative error at the top of the colour bar (default: the 99th "
                        "percentile); larger errors are clipped to it")
    c.add_argument("--stats-json", "--json", dest="json", default=None, metavar="FILE",
                   help="also write the metrics as JSON")

    b = sub.add_parser("bench", help="speedups of the coherence modes over 'none', with errors "
                       "(resolution and light-complexity sweeps)", epilog=EPILOG_BENCH,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--sweep", choices=("resolution", "lights", "both", "equal-time"),
                   default="resolution", help="which sweep (default: resolution)")
    b.add_argument("--budgets", nargs="+", type=positive_int("--budgets"), default=[1, 4, 16],
                   help="equal-time: budgets in frames of stochastic spatial (default 1 4 16)")
    b.add_argument("--scene", default=None, metavar="PATH",
                   help="scene file of the resolution and equal-time sweeps (required there)")
    b.add_argument("--light-scenes", nargs="+", default=None, metavar="XML",
                   help="scene files of the light-complexity sweep (required there), e.g. "
                        "one per lamp shape")
    b.add_argument("--res", nargs="+", type=_parse_res, default=None, metavar="WxH",
                   help="resolutions (default: 1024x768 640x480 320x240 160x120 128x96; "
                        "lights sweep 640x480)")
    b.add_argument("--modes", nargs="+", default=None, metavar="MODE",
                   help="coherence modes ('none' is always run first, as the baseline)")
    b.add_argument("--repeats", type=positive_int("--repeats"), default=None,
                   help="timed rounds per resolution (default 3; --quick: 1)")
    b.add_argument("--warmup", type=int, default=None, help="untimed rounds first (default 1)")
    b.add_argument("--ref-spp", type=positive_int("--ref-spp"), default=None,
                   help="samples per pixel of the path-traced references (default 128)")
    b.add_argument("--quick", action="store_true",
                   help="laptop size: 160x120 and 80x60 (lights: 160x120), 1 repeat, 16-spp "
                        "references, 512 VPLs per area light and 2048 indirect")
    b.add_argument("--area-vpls", type=positive_int("--area-vpls"), default=None,
                   help="resolution and equal-time sweeps: VPLs per area light")
    b.add_argument("--env-vpls", type=positive_int("--env-vpls"), default=None)
    b.add_argument("--indirect-vpls", type=int, default=None)
    b.add_argument("--threshold", type=float, default=None, help="lightcuts error threshold")
    b.add_argument("--bf-points", type=positive_int("--bf-points"), default=None,
                   help="shading points of the brute-force subset (default 2048)")
    b.add_argument("-o", "--output", default=None, help="rows file: .csv or .json")
    b.add_argument("--images", default=None, metavar="DIR",
                   help="folder for the renders and heat maps (default with -o: <stem>_images)")
    b.add_argument("--no-images", action="store_true", help="write no images")
    b.add_argument("--cache-dir", default=None,
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    variant_option(b)
    return p


# ----------------------------------------------------------------------------- errors
