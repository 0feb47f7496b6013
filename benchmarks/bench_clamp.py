"""The indirect clamp's bias: the image mean of the ``vpl`` integrator (the exact sum over
its VPLs, fresh VPLs per pass) against Mitsuba's ``path`` of the same ``max_depth``, for
several ``indirect_clamp`` distances (issue 23: the bias the bounded default may have).

A smaller clamp distance lowers the bias and raises the noise (the 1/d^2 spikes it cuts
come back); the default is 0.05 of the scene's diagonal. Emitter pixels left out.

    python benchmarks/bench_clamp.py --scene living-room --res 64x36 --depths 3,5
"""
import argparse
import os
import sys

import numpy as np

import lightcuts_mi  # noqa: F401
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="living-room",
                    help="a real scene's name (lightcuts_mi.real_scenes) or an XML path")
    ap.add_argument("--res", default="64x36")
    ap.add_argument("--depths", default="3,5")
    ap.add_argument("--clamps", default="0.05,0.01,0.0025")
    ap.add_argument("--indirect-vpls", type=int, default=4096)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    from lightcuts_mi.real_scenes import REAL_SCENES, real_scene_path
    from lightcuts_mi.reference import emitter_pixels
    from lightcuts_mi.scene_io import load_scene
    path = real_scene_path(a.scene) if a.scene in REAL_SCENES else a.scene
    w, h = (int(v) for v in a.res.split("x"))
    scene = load_scene(path, res=(w, h))
    keep = (~emitter_pixels(scene))[..., None]
    print("scene | max_depth | indirect_clamp | vpl mean / path mean - 1")
    for depth in (int(d) for d in a.depths.split(",")):
        ref = mi.render(scene, integrator=mi.load_dict(
            {"type": "path", "max_depth": depth, "hide_emitters": True}), spp=a.ref_spp, seed=7)
        ref_mean = float((np.array(ref) * keep).mean())
        for clamp in (float(c) for c in a.clamps.split(",")):
            integ = mi.load_dict({"type": "vpl", "max_depth": depth, "hide_emitters": True,
                                  "indirect_clamp": clamp, "indirect_vpls": a.indirect_vpls})
            img = np.array(integ.render(scene, seed=1, spp=a.spp))
            print(f"{a.scene} | {depth} | {clamp} | {(img * keep).mean() / ref_mean - 1:+.4f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
