"""Equal time against Mitsuba's ``path``, budgets in ``path``'s own spp, every pixel counted.

    python benchmarks/bench_equal_time.py [--scenes cbox:128x128:-1 room:128x96:3 ...]
        [--budgets 64 256 1024] [--ref-spp 16384] [--modes stochastic leaves path]
        [-o notebooks/results/equal_time_vs_path.json]

A scene is ``name:WxH:max_depth`` as in ``bench_camera_sample.py`` (``cbox``: Mitsuba's
Cornell box; ``living-room``; else ``scenes/NAME.xml``). Emitters are hidden as Mitsuba
hides them, and every pixel counts. A budget ``b`` is the time ``path`` takes for ``b`` spp
(its cost per call and per spp fitted from renders at 1 and 4 spp or more), and every mode
renders at the spp that fits it (:func:`lightcuts_mi.bench.equal_time_rows`); relMSE is
against a cached ``path`` reference of ``--ref-spp`` spp (its own noise, 1/16 of ``path``'s
at the largest default budget, adds to every side). The modes: ``stochastic`` (the default
``lightcuts`` with ``estimator="stochastic"``), ``leaves`` (the same with every area
emitter an emitter leaf: ``emitter_leaf_size`` 1e6), ``bounded`` (the default
``lightcuts``), ``path``. The table: relMSE and its ratio to ``path``'s, spp and time of
each mode per budget.
"""
from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_camera_sample import scene_file  # noqa: E402
from bench_engine import ROOT  # noqa: E402

MODES = {"stochastic": {"type": "lightcuts", "estimator": "stochastic"},
         "leaves": {"type": "lightcuts", "estimator": "stochastic", "emitter_leaf_size": 1e6},
         "bounded": {"type": "lightcuts"},
         "path": {"type": "path"}}


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", nargs="+", default=["cbox:128x128:-1", "room:128x96:3",
                                                   "bulbs:128x96:3", "bulbs_panels:128x96:3",
                                                   "living-room:128x72:3"])
    p.add_argument("--budgets", nargs="+", type=int, default=[64, 256, 1024])
    p.add_argument("--ref-spp", type=int, default=16384)
    p.add_argument("--modes", nargs="+", default=["stochastic", "leaves", "path"],
                   choices=sorted(MODES))
    p.add_argument("-o", "--output", help="rows as JSON (or .csv)")
    args = p.parse_args(argv)
    sys.path.insert(0, ROOT)
    import mitsuba as mi
    mi.set_variant(os.environ.get("LIGHTCUTS_VARIANT", "llvm_ad_rgb"))
    import lightcuts_mi  # noqa: F401  (registers the integrators)
    import lightcuts_scenes
    from lightcuts_mi.bench import equal_time_rows, print_rows, write_rows

    if "path" not in args.modes:
        raise SystemExit("--modes: 'path' is needed (the budgets are its spp)")
    modes = tuple((m, MODES[m]) for m in args.modes)
    rows = []
    for spec in args.scenes:
        name, res, depth = spec.split(":")
        wh = tuple(int(v) for v in res.lower().split("x"))
        path = scene_file(name)
        lightcuts_scenes.ensure_for(path)
        new = equal_time_rows(path, wh, tuple(args.budgets), ref_spp=args.ref_spp,
                              modes=modes, max_depth=int(depth), budget_of="path",
                              every_pixel=True,
                              tick=lambda s: print("  ..", s, flush=True))
        for r in new:
            r["scene"] = name
        rows += new
        print_rows(new, cols=("scene", "resolution", "max_depth", "budget", "mode", "spp",
                              "time", "relmse", "relmse_vs_path", "bias", "per_spp_s",
                              "fixed_s"), widths={"mode": 10})
        if args.output:
            write_rows(args.output, rows)
    if args.output:
        print("rows:", write_rows(args.output, rows))
    return rows


if __name__ == "__main__":
    main()
