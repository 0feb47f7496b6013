"""What the spatial common-cut adjustments change: over-cut events and nodes, nodes, rays
and time (wall of the median run, median CPU seconds) with each of adjust_visibility / adjust_geometry on and off (median of 3).

    python benchmarks/bench_adjustments.py [--res 320x240] [--repeats 3]
"""
from __future__ import annotations

import argparse
import statistics
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import lightcuts_mi  # noqa: E402,F401
import mitsuba as mi  # noqa: E402
from bench_lightcuts import common_args, vpl_params  # noqa: E402

CONFIGS = [("none", {}),
           ("spatial", dict(adjust_visibility=False, adjust_geometry=False)),
           ("spatial", dict(adjust_visibility=True, adjust_geometry=False)),
           ("spatial", dict(adjust_visibility=False, adjust_geometry=True)),
           ("spatial", dict(adjust_visibility=True, adjust_geometry=True))]


def main(argv=None):
    args = common_args(argparse.ArgumentParser(description=__doc__.split("\n")[0]),
                       [(320, 240)]).parse_args(argv)
    mi.set_variant(args.variant)
    from lightcuts_mi.scene_io import load_scene

    for (w, h) in args.res:
        scene = load_scene(args.scene, res=(w, h))
        runs = {i: [] for i in range(len(CONFIGS))}
        integ = [mi.load_dict({"type": "lightcuts", "coherence": m, **vpl_params(args), **kw})
                 for m, kw in CONFIGS]
        for it in integ:
            it.render(scene, seed=0, spp=1)  # VPLs, trees, kernels
        for _ in range(args.repeats):
            for i, it in enumerate(integ):
                it.render(scene, seed=0, spp=1)
                runs[i].append(dict(it.stats))
        print(f"{w}x{h}")
        for i, (m, kw) in enumerate(CONFIGS):
            s = sorted(runs[i], key=lambda x: x["time_total_s"])[len(runs[i]) // 2]
            sp = s.get("spatial", {})
            share = sp.get("over_cut_events", 0) / max(sp.get("clustered_points", 1), 1)
            print(f"  {m:8s} visibility={kw.get('adjust_visibility', '-')!s:5s} "
                  f"geometry={kw.get('adjust_geometry', '-')!s:5s} time={s['time_total_s']:.2f}s "
                  f"cpu={statistics.median(r['time_cpu_s'] for r in runs[i]):.2f}s "
                  f"nodes={s['nodes_evaluated']} rays={s['shadow_rays']} "
                  f"over_cut_events={sp.get('over_cut_events', 0)} ({share:.1%} of clustered) "
                  f"over_cut_nodes={sp.get('over_cut_nodes', 0)} common_cut_s={sp.get('time_common_cuts_s', 0):.2f}")


if __name__ == "__main__":
    main()
