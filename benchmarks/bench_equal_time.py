"""Equal time against Mitsuba's ``path``, budgets in ``path``'s own spp, every pixel counted.

    python benchmarks/bench_equal_time.py [--scenes cbox:128x128:-1 room:128x96:3 ...]
        [--budgets 64 256 1024] [--ref-spp 16384] [--modes stochastic path]
        [--cut-sizes 1 4 8 32]
        [-o notebooks/results/equal_time_vs_path.json]

A scene is ``name:WxH:max_depth`` as in ``bench_camera_sample.py`` (``cbox``: Mitsuba's
Cornell box; ``living-room``; else ``scenes/NAME.xml``). Emitters are hidden as Mitsuba
hides them, and every pixel counts. A budget ``b`` is the time ``path`` takes for ``b`` spp
(its cost per call and per spp fitted from renders at 1 and 4 spp or more), and every mode
renders at the spp that fits it (:func:`lightcuts_mi.bench.equal_time_rows`); relMSE is
against a cached ``path`` reference of ``--ref-spp`` spp (its own noise, 1/16 of ``path``'s
at the largest default budget, adds to every side). The modes: ``stochastic`` (the default
``lightcuts`` with ``estimator="stochastic"``), ``leaf-0.125`` and ``leaf-1`` (the same
at ``cut_size`` 32 with ``emitter_leaf_size`` 0.125, the larger area emitters' VPLs drawn
again every pass, or 1, every area emitter a leaf), ``bounded`` (the default
``lightcuts`` at one sample per pixel), ``path``; ``--cut-sizes`` adds the stochastic mode at each ``cut_size``
(a sweep). The table: relMSE and its ratio to ``path``'s, spp and time of
each mode per budget, and relMSE x time over ``path``'s (the fits miss a budget by some tens
of percent; an unbiased image's relMSE falls as 1 / time).
"""
from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_camera_sample import scene_file  # noqa: E402
from bench_engine import ROOT  # noqa: E402

_STOCHASTIC = {"type": "lightcuts", "estimator": "stochastic"}
MODES = {"stochastic": _STOCHASTIC,
         # (the two columns of docs/results.md's table, at the cut size of then)
         "leaf-0.125": dict(_STOCHASTIC, emitter_leaf_size=0.125, cut_size=32),
         "leaf-1": dict(_STOCHASTIC, emitter_leaf_size=1.0, cut_size=32),
         "bounded": {"type": "lightcuts", "estimator": "bounded"},
         "path": {"type": "path"}}


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", nargs="+", default=["cbox:128x128:-1", "room:128x96:3",
                                                   "bulbs:128x96:3", "bulbs_panels:128x96:3",
                                                   "living-room:128x72:3"])
    p.add_argument("--budgets", nargs="+", type=int, default=[64, 256, 1024])
    p.add_argument("--ref-spp", type=int, default=16384)
    p.add_argument("--modes", nargs="+", default=["stochastic", "path"],
                   choices=sorted(MODES))
    p.add_argument("--cut-sizes", nargs="+", type=int, default=[],
                   help="also the stochastic mode at each of these cut_size values "
                        "(modes 'cut_size=N')")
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
    modes = tuple((m, MODES[m]) for m in args.modes if m != "path") + \
        tuple((f"cut_size={c}", dict(MODES["stochastic"], cut_size=c)) for c in args.cut_sizes) \
        + (("path", MODES["path"]),)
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
                              "time", "relmse", "relmse_vs_path", "relmse_time_vs_path", "bias",
                              "per_spp_s",
                              "fixed_s"), widths={"mode": 10})
        if args.output:
            write_rows(args.output, rows)
    if args.output:
        print("rows:", write_rows(args.output, rows))
    return rows


if __name__ == "__main__":
    main()
