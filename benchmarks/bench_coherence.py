"""Coherence strategies side by side: ``spatial`` (and any other mode) against ``none``.

    python benchmarks/bench_coherence.py [--res 1024x768 640x480 320x240 160x120] [--repeats 3]

For each resolution, the modes render the same scene with the same VPLs and light trees
(built once), after ``--warmup`` untimed rounds, alternating mode by mode for ``--repeats``
rounds; the median render time of each mode is compared with ``none``'s (time ratio > 1:
faster than ``none``), and so are the nodes evaluated. Beside them: each image's error
against the brute-force sum (on a stratified subset of the shading points, as in
``bench_lightcuts.py``) and against the path-traced reference, and where the time went:
shadow rays (measured per-ray cost x rays), the common-cut wavefront (spatial), and the
rest (members' / points' searches: bounds, BSDF evaluations, bookkeeping). The measuring
is :func:`lightcuts_mi.bench.run_modes` (also ``lightcuts-mi bench``).
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import lightcuts_mi  # noqa: E402,F401
import mitsuba as mi  # noqa: E402
from bench_lightcuts import common_args, print_rows, vpl_params  # noqa: E402

#: this script's column -> lightcuts_mi.bench row key
COLUMNS = {"res": "resolution", "mode": "mode", "time": "time", "speedup": "speedup",
           "spread": "spread", "nodes/none": "nodes_vs_none", "nodes/px": "nodes_per_px",
           "rays/px": "rays_per_px", "err~bf": "err_bf_mean", "err~bf p95": "err_bf_p95",
           "err~ref": "err_ref_mean", "bias~ref": "bias_ref", "t rays": "share_rays",
           "t common": "share_common", "t rest": "share_rest", "over-cut": "over_cut",
           "clusters": "clusters"}


def run(args):
    from lightcuts_mi.bench import BenchConfig, Job, run_modes

    cfg = BenchConfig(repeats=args.repeats, warmup=args.warmup, threshold=args.threshold,
                      bf_points=args.bf_points, ref_spp=args.ref_spp, cache_dir=args.cache_dir)
    scene = os.path.abspath(args.scene)
    rows = []
    for (w, h) in args.res:
        job = Job("resolution", scene, (w, h), tuple(args.modes), vpl_params(args))
        new = [{c: (r[k] if r[k] is not None else 0) for c, k in COLUMNS.items()}
               for r in run_modes(job, cfg)]
        rows += new
        print_rows(new, header=len(rows) == len(new))
    return rows


def main(argv=None):
    p = common_args(argparse.ArgumentParser(description=__doc__.split("\n")[0]),
                    [(1024, 768), (640, 480), (320, 240), (160, 120)])
    p.add_argument("--modes", nargs="+", default=["none", "spatial"])
    p.add_argument("--warmup", type=int, default=1, help="untimed rounds per resolution")
    args = p.parse_args(argv)
    if args.modes[0] != "none":
        args.modes = ["none"] + [m for m in args.modes if m != "none"]
    mi.set_variant(args.variant)
    print(f"scene {os.path.relpath(args.scene)}  variant {args.variant}  threshold {args.threshold}"
          f"  repeats {args.repeats} (medians)")
    rows = run(args)
    for m in args.modes[1:]:
        r = [x for x in rows if x["mode"] == m]
        print(f"{m}: >= 1.5x fewer nodes at every resolution: "
              f"{all(x['nodes/none'] <= 1 / 1.5 for x in r)}; >= 1.5x faster: "
              f"{all(x['speedup'] >= 1.5 for x in r)}")
    return rows


if __name__ == "__main__":
    main()
