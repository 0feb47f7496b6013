"""Per-pixel variance of one frame of the stochastic estimator, split by the material the
camera sees (glossy lobes or not), with light samples only and with MIS (one BSDF
direction per point, balance and power heuristics): where the error is, and what MIS
does there (issue 20).

N seeds of one frame (1 spp) per mode; the variance per pixel over the seeds, relative
to the squared mean of all modes' frames there (floor 1% of the image mean squared), its
mean over the glossy and the non-glossy pixels (``BSDFFlags.Glossy`` at the first
non-delta hit); and the median time of a frame. Modes alternate per seed.

    python benchmarks/bench_mis_variance.py --scene bulbs --res 160x120 --seeds 16 -o OUT.json
"""
import argparse
import os
import sys
import time

import numpy as np

import lightcuts_mi  # noqa: F401
import drjit as dr
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ST = {"type": "lightcuts", "estimator": "stochastic", "coherence": "spatial",
      "hide_emitters": True, "max_depth": 2}
MODES = {"light-only": dict(ST, mis=False), "mis-balance": dict(ST),
         "mis-power": dict(ST, mis_heuristic="power")}


def glossy_mask(scene, w: int, h: int) -> np.ndarray:
    """Pixels whose first non-delta camera hit (pixel centre) has a glossy lobe."""
    from lightcuts_mi.shading import camera_pass
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 6, False)
    out = np.zeros(w * h, bool)
    for pts in cam.points:
        g = np.asarray(mi.has_flag(pts.bsdf.flags(), mi.BSDFFlags.Glossy))
        out[np.asarray(pts.pixel)[g]] = True
    return out.reshape(h, w)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="scenes/bulbs.xml")
    ap.add_argument("--res", default="160x120")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    from lightcuts_mi.reference import emitter_pixels
    from lightcuts_mi.scene_io import load_scene
    w, h = (int(v) for v in a.res.split("x"))
    path = a.scene if os.path.isabs(a.scene) else os.path.join(ROOT, a.scene)
    scene = load_scene(path, res=(w, h))
    keep = ~emitter_pixels(scene)
    glossy = glossy_mask(scene, w, h) & keep
    integ = {m: mi.load_dict(d) for m, d in MODES.items()}
    imgs = {m: [] for m in MODES}
    times = {m: [] for m in MODES}
    for m in MODES:                       # warm-up (kernels)
        integ[m].render(scene, seed=999, spp=1)
    for s in range(a.seeds):
        for m in MODES:
            dr.sync_thread()
            t0 = time.perf_counter()
            img = np.array(integ[m].render(scene, seed=s, spp=1))
            dr.sync_thread()
            times[m].append(time.perf_counter() - t0)
            imgs[m].append(img.mean(-1))
    mean = np.mean([np.mean(v, 0) for v in imgs.values()], 0)
    den = mean ** 2 + 1e-2 * mean[keep].mean() ** 2
    rows = []
    for m in MODES:
        var = np.var(np.array(imgs[m]), 0, ddof=1) / den
        t = float(np.median(times[m]))
        rows.append({"scene": os.path.basename(a.scene), "resolution": a.res, "mode": m,
                     "seeds": a.seeds, "frame_s": t,
                     "relvar_glossy": float(var[glossy].mean()),
                     "relvar_other": float(var[keep & ~glossy].mean()),
                     "relvar_all": float(var[keep].mean()),
                     "glossy_share_of_variance": float(var[glossy].sum() / var[keep].sum()),
                     "glossy_pixels": float(glossy.sum() / keep.sum()),
                     # variance x time: lower is better at equal time
                     "relvar_x_time": float(var[keep].mean() * t)})
    for r in rows:
        print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in r.items()))
    if a.output:
        from lightcuts_mi.bench import write_rows
        write_rows(a.output, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
