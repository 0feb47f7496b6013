"""Shadow rays and nodes of ``spatial`` over ``none``'s on every shared and project scene
(issue 21: spatial must not trace more rays than none), one render per mode with the
defaults; with ``--time``, also the median time of 3 alternated rounds of ``none`` (the
loop engine), ``none`` on the wavefront and ``spatial``.

    python benchmarks/bench_spatial_rays.py --res 128x96
    python benchmarks/bench_spatial_rays.py --scenes room --res 320x240 --room-vpls --time
    python benchmarks/bench_spatial_rays.py --res 128x96 --spatial-params '{"grid_density": 5.66}'
"""
import argparse
import json
import os
import statistics
import sys
import time

import lightcuts_mi  # noqa: F401
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROJECT = ("room", "cbox_area", "courtyard", "glossy_delta", "env_spheres", "lights_disk",
           "lights_cylinder", "lights_sphere", "point_spot", "bulbs", "sky_dome")
#: the VPLs of benchmarks/bench_engine.py (the Room's 35K)
ROOM_VPLS = dict(area_vpls=1024, env_vpls=1024, indirect_vpls=32000, indirect_depth=1,
                 indirect_clamp=0.05, vpl_seed=0)
MODES = {"none": {"coherence": "none"},
         "none-wavefront": {"coherence": "none", "cut_engine": "wavefront"},
         "spatial": {"coherence": "spatial"}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=None,
                    help="real scene names or project scene names (default: all)")
    ap.add_argument("--res", default="128x96")
    ap.add_argument("--max-depth", type=int, default=-1)
    ap.add_argument("--room-vpls", action="store_true", help="bench_engine.py's VPLs")
    ap.add_argument("--time", action="store_true")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--spatial-params", type=json.loads, default={},
                    help="integrator parameters of the spatial renders only (JSON)")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    import lightcuts_scenes
    from lightcuts_mi.real_scenes import REAL_SCENES, real_scene_path
    from lightcuts_mi.scene_io import load_scene
    names = a.scenes or sorted(REAL_SCENES) + list(PROJECT)
    w, h = (int(v) for v in a.res.split("x"))
    extra = dict(ROOM_VPLS if a.room_vpls else {}, max_depth=a.max_depth)
    print("scene | none rays | spatial rays | spatial/none rays | spatial/none nodes"
          + (" | median s: none (loop) / none (wavefront) / spatial" if a.time else ""))
    for name in names:
        path = real_scene_path(name) if name in REAL_SCENES else \
            os.path.join(ROOT, "scenes", f"{name}.xml")
        lightcuts_scenes.ensure_for(path)
        scene = load_scene(path, res=(w, h))
        modes = MODES if a.time else {m: MODES[m] for m in ("none", "spatial")}
        integ = {m: mi.load_dict({"type": "lightcuts", **p, **extra,
                                  **(a.spatial_params if m == "spatial" else {})})
                 for m, p in modes.items()}
        times = {m: [] for m in integ}
        for m, i in integ.items():   # (the first render compiles)
            i.render(scene, seed=0, spp=1)
        for _ in range(3 if a.time else 0):
            for m, i in integ.items():
                t = time.perf_counter()
                i.render(scene, seed=0, spp=1)
                times[m].append(time.perf_counter() - t)
        st = {m: i.stats for m, i in integ.items()}
        row = (f"{name} | {st['none']['shadow_rays']:,} | {st['spatial']['shadow_rays']:,} | "
               f"{st['spatial']['shadow_rays'] / st['none']['shadow_rays']:.3f} | "
               f"{st['spatial']['nodes_evaluated'] / st['none']['nodes_evaluated']:.3f}")
        if a.time:
            row += " | " + " / ".join(f"{statistics.median(times[m]):.2f}" for m in integ)
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
