"""Lightcuts against the brute-force VPL sum, measured side by side in one run.

    python benchmarks/bench_lightcuts.py [--res 320x240 640x480] [--repeats 3]

For each resolution it renders the scene with ``lightcuts`` (median of ``--repeats`` runs
after a warm-up that compiles the kernels) and evaluates the brute-force sum over the same
VPLs at the same shading points. Brute force costs ``points x VPLs`` shadow rays (10^10 at
640x480 with 30K VPLs), so it runs on a stratified subset of the shading points (every k-th
one, at least ``--bf-points``) and its time is scaled by the subset's share: a measured
rate, not a guess. Errors:

* ``lc~bf``: per shading point, lightcuts vs brute force on the subset (mean, p95, share
  within the threshold);
* ``lc~ref`` / ``bf~ref``: against Mitsuba's path tracer (max_depth = 2 + indirect_depth,
  cached) on the subset's pixels (mean relative error, and the bias of the image mean).

Times exclude the VPL generation (common to both); the lightcut time includes the tree
build. The share of time in ray tracing is the lightcut's shadow rays times the per-ray cost of
``scene.ray_test`` measured on this scene (rays from the shading points to random VPLs).
"""
from __future__ import annotations

import argparse
import os
import statistics

import lightcuts_mi  # noqa: F401  (libLLVM, registration)
import mitsuba as mi
import numpy as np
from lightcuts_mi.bench import (brute_force_subset, print_rows, reference_at,  # noqa: F401
                                rel_errors, shadow_ray_cost)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def vpl_params(args) -> dict:
    """The VPL parameters of a benchmark script's arguments (area/env/indirect, depth)."""
    return dict(area_vpls=args.area_vpls, env_vpls=args.env_vpls,
                indirect_vpls=args.indirect_vpls, indirect_depth=args.indirect_depth)


def parse_res(s):
    w, h = s.lower().split("x")
    return int(w), int(h)


def run(args):
    from lightcuts_mi.cutsearch import CutSearch
    from lightcuts_mi.scene_io import load_scene

    vpl = vpl_params(args)
    rows = []
    warm = True
    for (w, h) in args.res:
        scene = load_scene(args.scene, res=(w, h))
        lc = mi.load_dict({"type": "lightcuts", "error_threshold": args.threshold, **vpl})
        sensor = scene.sensors()[0]
        if warm:  # compile every kernel once
            lc.render(load_scene(args.scene, res=(64, 48)), seed=0, spp=1)
            warm = False
        times, stats = [], None
        lc.vpls(scene)  # VPLs and trees once: the timed renders re-use them
        t_tree = lc.light_times[1]
        for _ in range(args.repeats):
            lc.render(scene, sensor, seed=0, spp=1)
            times.append(lc.stats["time_total_s"])
            stats = dict(lc.stats)
        t_lc = statistics.median(times) + t_tree  # camera + cut search + the tree build
        vpls = lc.vpls(scene)

        sub, bf_y, t_bf_shade, cam = brute_force_subset(scene, lc, vpl, args.bf_points)
        t_bf = stats["time_camera_s"] + t_bf_shade
        search = CutSearch(scene, lc.trees, lc.materials, args.threshold, lc.max_cut_size)
        lc_y = np.array(search.search(sub).radiance).mean(0)
        e_lb = rel_errors(lc_y, bf_y, 1e-3 * bf_y.mean())
        ref_y, _ = reference_at(args.scene, (w, h), sub, indirect_depth=args.indirect_depth,
                                spp=args.ref_spp, cache_dir=args.cache_dir)
        e_lr = rel_errors(lc_y, ref_y, 1e-3 * ref_y.mean())
        e_br = rel_errors(bf_y, ref_y, 1e-3 * ref_y.mean())

        lights = max(vpls.lights.values(), key=lambda l: l.count)
        t_ray = shadow_ray_cost(scene, cam.points[0], lights)
        share = stats["shadow_rays"] * t_ray / max(stats["time_shading_s"], 1e-9)
        px = w * h
        rows.append({
            "res": f"{w}x{h}", "vpls": vpls.total, "t_tree": t_tree, "t_lc": t_lc, "t_bf": t_bf,
            "speedup": t_bf / t_lc,
            "lc~bf": e_lb.mean(), "lc~bf p95": np.percentile(e_lb, 95),
            "lc~bf <=thr": float(np.mean(e_lb <= args.threshold)),
            "lc~ref": e_lr.mean(), "bf~ref": e_br.mean(),
            "bias lc/ref": lc_y.mean() / ref_y.mean() - 1, "bias bf/ref": bf_y.mean() / ref_y.mean() - 1,
            "cut": stats["avg_cut_size"], "rays/px": stats["shadow_rays"] / px,
            "rays/px/vpls": stats["shadow_rays"] / px / vpls.total,
            "ray share": share, "bf pts": sub.count,
        })
        print_rows(rows[-1:], header=len(rows) == 1)
    return rows


def common_args(p: argparse.ArgumentParser, res) -> argparse.ArgumentParser:
    p.add_argument("--scene", default=os.path.join(ROOT, "scenes", "courtyard.xml"))
    p.add_argument("--res", nargs="+", type=parse_res, default=res)
    p.add_argument("--area-vpls", type=int, default=4096)
    p.add_argument("--env-vpls", type=int, default=4096)
    p.add_argument("--indirect-vpls", type=int, default=24576)
    p.add_argument("--indirect-depth", type=int, default=1)
    p.add_argument("--threshold", type=float, default=0.02)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--bf-points", type=int, default=2048)
    p.add_argument("--ref-spp", type=int, default=128)
    p.add_argument("--cache-dir", default=None)
    p.add_argument("--variant", default="llvm_ad_rgb")
    return p


def main(argv=None):
    p = common_args(argparse.ArgumentParser(description=__doc__.split("\n")[0]),
                    [(320, 240), (640, 480)])
    args = p.parse_args(argv)
    mi.set_variant(args.variant)
    print(f"scene {os.path.relpath(args.scene)}  variant {args.variant}  threshold {args.threshold}")
    rows = run(args)
    print("\ntargets: speedup >= 20 at >= 30K VPLs with lc~bf mean < 0.02:",
          all(r["speedup"] >= 20 and r["lc~bf"] < 0.02 for r in rows if r["vpls"] >= 30000))
    return rows


if __name__ == "__main__":
    main()
