"""Reconstruction cuts with several eye rays per pixel against ``none``, side by side.

    python benchmarks/bench_reconstruction_spp.py [--scene scenes/room.xml] [--res 1024x768] \
        [--spp 4] [--rounds 1] [--fresh-vpls] [--params JSON] [-o rows.json]

One process; both integrators render once at 1 spp untimed (VPLs, trees, kernels), then
``--rounds`` timed renders of ``--spp`` each, the modes alternated. Without
``--fresh-vpls`` every pass has the same lights (Walter et al. 2005's setting: one VPL
set, several eye rays per pixel), so reconstruction searches its corners (the pixel
centres' samples) once and reconstructs every sample of every pass from them. Prints per
mode: median time and its ratio to ``none``'s, shadow rays and nodes per pixel and their
ratios, reconstruction's counters, and its image against ``none``'s (mean and 95th
percentile of the per-pixel relative difference over lit pixels, the ratio of the means).
"""
import argparse
import json
import os
import statistics
import time

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit)
import mitsuba as mi
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the Room's VPLs (lab.SCENE_VPLS, bench_engine.VPLS)
VPLS = {"area_vpls": 1024, "env_vpls": 1024, "indirect_vpls": 32000, "indirect_depth": 1,
        "indirect_clamp": 0.05}
COUNTERS = ("corner_samples", "corner_rays", "interior_points", "interior_rays",
            "fallback_points", "fallback_rays", "interpolated_nodes", "dropped_nodes")


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "room.xml"))
    ap.add_argument("--res", default="1024x768")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--fresh-vpls", action="store_true")
    ap.add_argument("--params", default="{}", help="JSON: more parameters of "
                    "reconstruction's integrator (e.g. '{\"min_block\": 1}')")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    from lightcuts_mi.scene_io import load_scene

    w, h = (int(v) for v in a.res.split("x"))
    scene = load_scene(a.scene, res=(w, h))
    params = {**VPLS, "fresh_vpls": a.fresh_vpls, "estimator": "bounded"}
    modes = ("none", "reconstruction")
    extra = json.loads(a.params)
    integ = {m: mi.load_dict({"type": "lightcuts", "coherence": m, **params,
                              **(extra if m != "none" else {})}) for m in modes}
    for i in integ.values():
        i.render(scene, seed=0, spp=1)
    times, img, stats = {m: [] for m in modes}, {}, {}
    for r in range(a.rounds):
        for m in (modes if r % 2 == 0 else modes[::-1]):
            t0 = time.perf_counter()
            img[m] = np.array(integ[m].render(scene, seed=0, spp=a.spp))
            times[m].append(time.perf_counter() - t0)
            stats[m] = integ[m].stats
    rows = []
    for m in modes:
        s = stats[m]
        row = {"scene": os.path.basename(a.scene), "res": a.res, "spp": a.spp,
               "fresh_vpls": a.fresh_vpls, "mode": m, "params": extra if m != "none" else {},
               "time_s": statistics.median(times[m]),
               "times_s": times[m], "rays_per_px": s["shadow_rays"] / (w * h),
               "nodes_per_px": s["nodes_evaluated"] / (w * h), "cut_engine": s["cut_engine"]}
        if m != "none":
            ref, out = img["none"][..., :3].mean(2), img[m][..., :3].mean(2)
            lit = ref > 1e-3 * ref.mean()
            rel = np.abs(out - ref)[lit] / ref[lit]
            row.update({"diff_vs_none_mean": float(rel.mean()),
                        "diff_vs_none_p95": float(np.quantile(rel, 0.95)),
                        "mean_vs_none": float(out.mean() / ref.mean()),
                        **{k: s[m][k] for k in COUNTERS if k in s[m]}})
        rows.append(row)
    for row in rows:
        row["speedup"] = rows[0]["time_s"] / row["time_s"]
        row["rays_vs_none"] = row["rays_per_px"] / rows[0]["rays_per_px"]
        print(json.dumps(row))
    if a.output:
        from lightcuts_mi.bench import write_rows
        write_rows(a.output, rows)
    return rows


if __name__ == "__main__":
    main()
