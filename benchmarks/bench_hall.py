"""The Hall at scale (issue 21's target: ``spatial`` at 640x480 under 60 s and 8 GB peak):
one fresh process per (mode, engine), one render each, its wall time and the process's
peak resident memory.

    python benchmarks/bench_hall.py [--res 640x480] [--modes spatial none] \
        [--engines loop wavefront]

Each child loads ``scenes/hall.xml`` (its meshes generated first if missing) with the
Hall's VPLs of :data:`lab.SCENE_VPLS` (1,024 per sphere lamp, 4,096 from
the sky, 495,000 indirect paths: 427,169 VPLs at seed 0, the paths that leave the hall
leave none) and renders once, timed: VPL generation,
tree build, camera pass, shading and the kernels' compilation or loading from Dr.Jit's
disk cache (a first render in a process), as a user's first render pays them. Peak memory
is ``ru_maxrss`` of the child (the scene's 3M triangles included). The printed table also
gives the stages' times the integrator reports, shadow rays per pixel, the mean cut and
the share of points whose cut reached ``max_cut_size``.
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENGINES = ("loop", "wavefront")


def child(mode: str, engine: str, res: tuple, variant: str) -> dict:
    import resource
    import time

    import mitsuba as mi
    mi.set_variant(variant)
    import lightcuts_mi  # noqa: F401
    from lab import SCENE_VPLS, ensure_scene
    from lightcuts_mi.scene_io import load_scene

    path = os.path.join(ROOT, "scenes", "hall.xml")
    ensure_scene(path)
    t0 = time.perf_counter()
    scene = load_scene(path, res=res)
    t_load = time.perf_counter() - t0
    integ = mi.load_dict({"type": "lightcuts", "coherence": mode, "cut_engine": engine,
                          **SCENE_VPLS["hall"]})
    t0 = time.perf_counter()
    img = mi.render(scene, integrator=integ, spp=1, seed=0)
    import drjit as dr
    dr.eval(img)
    dr.sync_thread()
    wall = time.perf_counter() - t0
    st = integ.stats
    px = res[0] * res[1]
    return {"mode": mode, "engine": st.get("cut_engine", engine), "res": f"{res[0]}x{res[1]}",
            "render_s": wall, "load_s": t_load,
            "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20,
            "vpls": st["vpls_total"],
            "rays_per_px": st["shadow_rays"] / px, "avg_cut": st["avg_cut_size"],
            "limited": st["cut_limited_points"] / max(st["shading_points"], 1),
            "stages": {k: v for k, v in st.items() if k.endswith("_s")}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", default="640x480")
    ap.add_argument("--modes", nargs="+", default=["spatial", "none"])
    ap.add_argument("--engines", nargs="+", default=["loop"], choices=ENGINES)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output", help="write the rows as JSON")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    res = tuple(int(v) for v in a.res.split("x"))
    if a.child:
        print("ROW " + json.dumps(child(*a.child, res, a.variant)))
        return 0
    rows = []
    for mode in a.modes:
        for engine in a.engines:
            out = subprocess.run([sys.executable, os.path.abspath(__file__), "--res", a.res,
                                  "--variant", a.variant, "--child", mode, engine],
                                 capture_output=True, text=True)
            line = [ln for ln in out.stdout.splitlines() if ln.startswith("ROW ")]
            if out.returncode or not line:
                print(out.stdout[-2000:], out.stderr[-4000:], file=sys.stderr)
                return 1
            r = json.loads(line[0][4:])
            rows.append(r)
            print(f"{r['mode']:8s} {r['engine']:9s} {r['res']}: render {r['render_s']:7.1f} s  "
                  f"peak {r['peak_gb']:5.1f} GB  rays/px {r['rays_per_px']:7.1f}  "
                  f"VPLs {r['vpls']:,}  cut {r['avg_cut']:6.1f}  "
                  f"at max_cut_size {100 * r['limited']:4.1f}%  (load {r['load_s']:.1f} s; "
                  + ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items()) + ")",
                  flush=True)
    if a.output:
        from lightcuts_mi.bench import write_rows
        print("rows:", write_rows(a.output, rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
