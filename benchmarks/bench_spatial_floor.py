"""How fast can a common-cut method be, at best? The floor of ``spatial`` against ``none``.

    python benchmarks/bench_spatial_floor.py [--scene scenes/courtyard.xml] [--res 640x480 320x240] [--repeats 3] [--engine loop]

A member of a cluster starts its search from the common cut and, as the issue requires,
evaluates every node of it with its own BSDF term, bound and shadow ray. The cheapest such
search possible is one whose starting cut is already the point's own final lightcut and
whose common cut cost nothing: a single evaluation of the final cut, no refinement, no
representatives. This script measures, side by side on the same shading points (batches of
the integrator's size, modes alternated, medians of ``--repeats``):

* ``none``: the lightcut search from the roots (``CutSearch.search``);
* ``floor``: ``CutSearch.search`` started from each point's final cut of ``none`` (every
  entry evaluated once, the stopping rule then holds at once);
* ``spatial``: the real method (clustering, common cuts, members' searches).

``none / floor`` is the ceiling of any common-cut speedup under that rule; ``spatial``'s
speedup is shown beside it, with the time shares of shadow rays (rays x measured per-ray
cost) in each. ``--engine``: the cut engine of all three (``loop``, the default of the
integrator, or ``wavefront``).
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit)
import drjit as dr
import mitsuba as mi
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _timed(fn):
    dr.sync_thread()
    t0 = time.perf_counter()
    out = fn()
    dr.sync_thread()
    return time.perf_counter() - t0, out


def run(args) -> list[dict]:
    from lab import ensure_scene
    from lightcuts_mi.bench import shadow_ray_cost
    from lightcuts_mi.coherence import SpatialCoherence
    from lightcuts_mi.cutsearch import CutSearch
    from lightcuts_mi.scene_io import load_scene
    from lightcuts_mi.shading import camera_pass

    ensure_scene(args.scene)
    rows = []
    for (w, h) in args.res:
        scene = load_scene(args.scene, res=(w, h))
        lc = mi.load_dict({"type": "lightcuts", "error_threshold": args.threshold,
                           "area_vpls": args.area_vpls, "env_vpls": args.env_vpls,
                           "indirect_vpls": args.indirect_vpls})
        lc.render(scene, seed=0, spp=1)   # VPLs, trees, kernels
        vpls = lc.vpls(scene)
        cam = camera_pass(scene, scene.sensors()[0], 0, 1, lc.max_delta_depth)
        step = lc.points_per_batch(vpls)
        batches = [p.slice(a, a + step) for p in cam.points for a in range(0, p.count, step)]
        search = CutSearch(scene, lc.trees, lc.materials, lc.error_threshold, lc.max_cut_size,
                           engine=args.engine)
        finals = []
        for b in batches:
            res = search.search(b, keep_cuts=True)
            finals.append({k: (e.point, e.node) for k, e in res.cuts.items()})
        n_covered = np.unique(np.concatenate([np.asarray(p.pixel) for p in cam.points])).size

        def none():
            return [search.search(b) for b in batches]

        def floor():
            return [search.search(b, start=f) for b, f in zip(batches, finals)]

        def spatial():
            sc = SpatialCoherence(search, scene, lc.spatial_options, n_covered, step, width=w)
            out = []
            for p in cam.points:
                sp = sc.order(p)
                for a in range(0, sp.count, step):
                    out.append(sc.shade(sp.slice(a, a + step)))
            return out

        modes = {"none": none, "floor": floor, "spatial": spatial}
        times = {m: [] for m in modes}
        rays = {}
        for r in range(args.repeats + 1):           # round 0 warms the kernels up
            for m, fn in modes.items():
                t, out = _timed(fn)
                rays[m] = sum(int(dr.sum(res.rays)[0]) for res in out)
                if r:
                    times[m].append(t)
        t_ray = shadow_ray_cost(scene, cam.points[0], max(vpls.lights.values(), key=lambda l: l.count))
        med = {m: statistics.median(v) for m, v in times.items()}
        for m in modes:
            rows.append({"res": f"{w}x{h}", "mode": m, "time": med[m],
                         "speedup": med["none"] / med[m],
                         "spread": (max(times[m]) - min(times[m])) / med[m],
                         "rays/px": rays[m] / (w * h),
                         "t rays": rays[m] * t_ray / med[m]})
        for r in rows[-3:]:
            print(f"{r['res']:>9} {r['mode']:>8}  time {r['time']:7.3f} s  speedup {r['speedup']:5.2f}"
                  f"  spread {r['spread']:5.2f}  rays/px {r['rays/px']:6.1f}  ray share {r['t rays']:5.2f}")
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", default=os.path.join(ROOT, "scenes", "courtyard.xml"))
    p.add_argument("--res", nargs="+", default=["640x480", "320x240", "160x120"])
    p.add_argument("--area-vpls", type=int, default=4096)
    p.add_argument("--env-vpls", type=int, default=4096)
    p.add_argument("--indirect-vpls", type=int, default=24576)
    p.add_argument("--threshold", type=float, default=0.02)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--engine", default="loop", choices=("loop", "wavefront"))
    args = p.parse_args(argv)
    args.res = [tuple(int(v) for v in r.lower().split("x")) for r in args.res]
    mi.set_variant(args.variant)
    print(f"scene {os.path.relpath(args.scene)}  variant {args.variant}  threshold {args.threshold}"
          f"  repeats {args.repeats} (medians)  engine {args.engine}")
    return run(args)


if __name__ == "__main__":
    main()
