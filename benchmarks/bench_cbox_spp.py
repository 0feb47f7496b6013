"""Mitsuba's Cornell box at its own sample count: the lightcuts integrators against ``path``.

    python benchmarks/bench_cbox_spp.py [--res 128x128] [--spp 256] [--ref-spp 4096]
        [--only NAME ...] [-o rows.json]

``../shared/scenes/mitsuba-data/cbox/cbox-rgb.xml``, one process: every integrator renders
2 spp untimed (kernels), then ``--spp`` timed, one after the other. Prints each one's
time, its ratio to ``path``'s, the ratio of its image mean to ``path``'s, its shadow rays
per pixel and, with ``--ref-spp``, its RMSE, relMSE and mean bias against ``path`` at that
many samples (rendered first, untimed, with another seed). The integrators: the default
``lightcuts`` (``estimator="auto"``: the stochastic estimator at several samples per
pixel), the stochastic estimator, the bounded estimator with ``none`` and with
``reconstruction``, each with fresh VPLs per pass (the default) and with one VPL set
(``fresh_vpls`` false: reconstruction's corners then searched once); ``--only``: those of
them (``path`` always).
"""
import argparse
import json
import time

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit)
import mitsuba as mi
import numpy as np

CONFIGS = {
    "path": {"type": "path"},
    "lightcuts (default)": {"type": "lightcuts"},
    "stochastic": {"type": "lightcuts", "estimator": "stochastic"},
    "bounded none": {"type": "lightcuts", "estimator": "bounded"},
    "bounded none, one VPL set": {"type": "lightcuts", "estimator": "bounded", "fresh_vpls": False},
    "bounded reconstruction": {"type": "lightcuts", "estimator": "bounded",
                               "coherence": "reconstruction"},
    "bounded reconstruction, one VPL set": {"type": "lightcuts", "estimator": "bounded",
                                            "coherence": "reconstruction", "fresh_vpls": False},
}


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", default="128x128")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--ref-spp", type=int, default=0)
    ap.add_argument("--only", nargs="+", choices=list(CONFIGS), default=list(CONFIGS))
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    configs = {k: v for k, v in CONFIGS.items() if k == "path" or k in a.only}
    from lightcuts_mi.real_scenes import real_scene_path
    from lightcuts_mi.scene_io import load_scene

    w, h = (int(v) for v in a.res.split("x"))
    scene = load_scene(real_scene_path("cbox"), res=(w, h))
    integ = {k: mi.load_dict(v) for k, v in configs.items()}
    ref_img = None
    if a.ref_spp:
        ref_img = np.array(mi.render(scene, integrator=integ["path"], spp=a.ref_spp,
                                     seed=1234567))[..., :3]
    for i in integ.values():
        mi.render(scene, integrator=i, spp=2)
    times, img = {}, {}
    for k, i in integ.items():
        t0 = time.perf_counter()
        img[k] = np.array(mi.render(scene, integrator=i, spp=a.spp))
        times[k] = time.perf_counter() - t0
    ref = img["path"][..., :3].mean()
    rows = []
    for k in configs:
        s = getattr(integ[k], "stats", None) or {}
        rows.append({"integrator": k, "res": a.res, "spp": a.spp, "time_s": times[k],
                     "vs_path_time": times[k] / times["path"],
                     "mean_vs_path": float(img[k][..., :3].mean() / ref),
                     "rays_per_px": s.get("shadow_rays", 0) / (w * h) if s else None})
        if ref_img is not None:
            from lightcuts_mi.metrics import compare
            m = compare(img[k][..., :3], ref_img, with_flip=False)
            rows[-1].update(ref_spp=a.ref_spp, rmse=m["rmse"], relmse=m["relmse"],
                            mean_bias=m["mean_bias"])
        print(json.dumps(rows[-1]), flush=True)
    if a.output:
        from lightcuts_mi.bench import write_rows
        write_rows(a.output, rows)
    return rows


if __name__ == "__main__":
    main()
