"""Equal time against Mitsuba's ``path`` for the stochastic estimator's light sampling
(issue 20): light samples only (``mis`` off) against MIS with one BSDF direction per point
(balance and power heuristics), and indirect light as VPLs against ``indirect="paths"``.
The defaults (MIS, balance; with ``max_depth`` > 2 path-traced indirect light) are the mode
``stochastic-spatial``, whose frame is the budgets' unit.

Each cell: :func:`lightcuts_mi.bench.equal_time_rows` (the spp that fits the budget from a
fit of each mode's time, relMSE against a cached ``path`` reference of the same
``max_depth``, emitter pixels left out). One render per cell (no repeats: CPU time here is
short); the ratios are measured side by side in one run.

    python benchmarks/bench_mis.py --scene bulbs --res 160x120 --depth 2 -o OUT.json
"""
import argparse
import os
import sys

import lightcuts_mi  # noqa: F401
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = {"bulbs": "scenes/bulbs.xml", "room": "scenes/room.xml", "hall": "scenes/hall.xml",
          "lights_sphere": "scenes/lights_sphere.xml",
          "living-room": os.path.join(ROOT, "..", "shared", "scenes", "living-room",
                                      "scene_mi3.xml")}
ST = {"type": "lightcuts", "estimator": "stochastic", "coherence": "spatial"}


def modes(depth: int) -> tuple:
    if depth == 2:
        return (("light-only", dict(ST, mis=False)), ("stochastic-spatial", dict(ST)),
                ("mis-power", dict(ST, mis_heuristic="power")), ("path", {"type": "path"}))
    return (("vpls", dict(ST, indirect_vpls=32000, indirect_depth=depth - 2)),
            ("stochastic-spatial", dict(ST, indirect="paths")),
            ("paths-light-only", dict(ST, indirect="paths", mis=False)),
            ("path", {"type": "path"}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="bulbs", choices=sorted(SCENES))
    ap.add_argument("--res", default="160x120")
    ap.add_argument("--depth", type=int, default=2)
    ap.add_argument("--budgets", default="1,4,16")
    ap.add_argument("--ref-spp", type=int, default=4096)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    from lab import ensure_scene
    from lightcuts_mi import bench
    w, h = (int(v) for v in a.res.split("x"))
    path = SCENES[a.scene] if os.path.isabs(SCENES[a.scene]) else os.path.join(ROOT, SCENES[a.scene])
    ensure_scene(path)
    rows = bench.equal_time_rows(path, (w, h), tuple(int(b) for b in a.budgets.split(",")),
                                 ref_spp=a.ref_spp, modes=modes(a.depth), max_depth=a.depth,
                                 cache_dir=os.path.join(ROOT, ".lightcuts_refcache"),
                                 tick=lambda m: print(m, file=sys.stderr, flush=True))
    cols = ["scene", "resolution", "budget", "mode", "spp", "time", "relmse", "relmse_vs_path",
            "bias"]
    print(bench.format_table(rows, cols))
    if a.output:
        bench.write_rows(a.output, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
