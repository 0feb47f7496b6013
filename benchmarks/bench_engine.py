"""Two commits of the renderer side by side: the engine's speed-up with the same cuts.

    python benchmarks/bench_engine.py --old ba4709d [--new DIR_OR_COMMIT] \
        [--scene scenes/room.xml] [--res 320x240 1024x768] [--modes none spatial ...] \
        [--repeats 5] [-o results.json]

``--old`` (and ``--new`` when it is a commit, not a folder) is checked out as a detached
git worktree under ``$TMPDIR/lightcuts_bench_worktrees/<sha[:12]>`` (reused); ``--new`` defaults
to this script's own checkout, working tree as it is. Every measurement is a fresh child
process that imports the package of one checkout (checked by ``lightcuts_mi.__file__``),
loads the same scene file (this checkout's), renders once untimed (kernel compilation),
then times one ``mi.render`` (``--spp``, default 1; seed 0) with a new integrator: VPL
generation, tree build, camera pass and shading. Rounds alternate the commits (old-new, then new-old) and
the tables show medians per (commit, mode, resolution).

"The same cuts": both commits get the same VPL parameters; the new one also those of
``COMPAT`` that restore the old behaviour in the bounded modes (printed; ``--no-compat``
leaves the new defaults). A commit without ``vpls.emitter_order`` draws its VPLs in the
order of ``scene.emitters()``, which Mitsuba's parallel loading changes from process to
process: its child reloads the scene until that order is the new commit's. The tables
compare node and shadow-ray counts, a hash of the VPL arrays and the images (mean and
largest relative difference). A mode a commit lacks (the stochastic estimator) is skipped
for it with a note. Ray tracing's share (``ray_share``) is measured: a commit with the
ray clock renders once more with ``time_rays=true`` (its shadow rays traced in kernels of
their own, timed), and the share is their time over the (unclocked) render time; the old
commit traces the same rays (equal counts), so their time over its render time is its
share.
``--old-params``/``--new-params`` (JSON) add parameters to one side only: two engines of
one checkout side by side, e.g. ``--old . --new . --modes none --new-params
'{"cut_engine": "loop"}'``. The loop engine's rays are inside its kernel and cannot be
clocked (a clocked render uses the wavefront: its ``ray_share`` is then the wavefront's
rays, within 2% of the loop's, over the loop's render time); ``--rays-twice`` renders once
more with every shadow ray traced twice (the second one a hair shorter, so that it is not
the same operation), and ``ray_share_2x`` is the extra time over the render time: the rays'
share inside any engine's kernels. ``lane_util``/``packet_util``: the loop's active lanes
over the batch's lanes (resp. its SIMD packets' lanes) times their iterations.
``ray_share_est`` beside it is the older estimate, shadow rays times the cost of rays to
random lights (``bench.shadow_ray_cost``): it overstates the share, those rays are costlier
than a cut's.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODES = {"none": {"coherence": "none"}, "spatial": {"coherence": "spatial"},
         "sharing": {"coherence": "sharing"}, "reconstruction": {"coherence": "reconstruction"},
         "stochastic-none": {"coherence": "none", "estimator": "stochastic"},
         "stochastic-spatial": {"coherence": "spatial", "estimator": "stochastic"}}
#: the Room's VPLs (lab.SCENE_VPLS); parameter names that ba4709d has too
VPLS = {"area_vpls": 1024, "env_vpls": 1024, "indirect_vpls": 32000, "indirect_depth": 1,
        "indirect_clamp": 0.05, "vpl_seed": 0}
#: new-commit parameters set to the old behaviour in the bounded modes (mode: params)
COMPAT = {"*": {"error_bound": "node", "max_cut_size": 1000, "fresh_vpls": False,
                "estimator": "bounded"},
          "spatial": {"coarsen_start_cuts": False}}
STATS = ("time_total_s", "time_vpls_s", "time_prepare_s", "time_camera_s", "time_shading_s",
         "time_cpu_s", "shadow_rays", "nodes_evaluated", "avg_cut_size", "cut_limited_points",
         "vpls_total", "cut_engine", "loop_lane_utilization", "loop_packet_utilization")


# ----------------------------------------------------------------------------- child
def _signature(emitters) -> list:
    return [[round(float(v), 5) for b in (e.bbox().min, e.bbox().max) for v in b]
            for e in emitters]


def import_checkout(tree: str):
    """``lightcuts_mi`` of the checkout ``tree`` in this (child) process, on the CPU
    variant; exits if another copy of the package was imported."""
    sys.path.insert(0, tree)
    import lightcuts_mi
    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    want = os.path.realpath(os.path.join(tree, "lightcuts_mi", "__init__.py"))
    if os.path.realpath(lightcuts_mi.__file__) != want:
        raise SystemExit(f"imported {lightcuts_mi.__file__}, expected {want}")
    return lightcuts_mi


def child(job: dict) -> dict:
    """One measurement in this process (imports the checkout ``job['tree']``)."""
    lightcuts_mi = import_checkout(job["tree"])
    import mitsuba as mi
    import drjit as dr
    import numpy as np
    import time
    from lightcuts_mi import vpls as vmod
    from lightcuts_mi.scene_io import load_scene

    out = {"file": lightcuts_mi.__file__}
    if job["kind"] == "probe":
        from lab import ensure_scene   # (this script's folder: benchmarks/)
        ensure_scene(job["scene"])
    scene, loads = load_scene(job["scene"], res=tuple(job["res"])), 1
    if job.get("emitters") and not hasattr(vmod, "emitter_order"):
        while _signature(scene.emitters()) != job["emitters"] and loads < 200:
            scene, loads = load_scene(job["scene"], res=tuple(job["res"])), loads + 1
        out["emitter_order_matched"] = _signature(scene.emitters()) == job["emitters"]
    out["scene_loads"] = loads
    make = lambda: mi.load_dict({"type": "lightcuts", **job["params"]})  # noqa: E731
    if job["kind"] == "probe":
        from lightcuts_mi.bench import shadow_ray_cost
        from lightcuts_mi.shading import camera_pass
        integ = make()
        vs = integ.vpls(scene)
        cam = camera_pass(scene, scene.sensors()[0], 0, 1, integ.max_delta_depth)
        lights = max(vs.lights.values(), key=lambda l: l.count)
        out["t_ray"] = shadow_ray_cost(scene, cam.points[0], lights, job["rays"])
        out["emitters"] = _signature([scene.emitters()[i] for i in vmod.emitter_order(scene)])
        return out
    try:
        integ = make()
    except Exception as e:  # an unknown coherence mode
        return {**out, "skipped": f"{type(e).__name__}: {e}"}
    for k in ("coherence", "estimator"):
        if getattr(integ, k, "bounded") != job["params"].get(k, "bounded"):
            return {**out, "skipped": f"no parameter {k}={job['params'][k]!r}"}
    mi.render(scene, integrator=integ, spp=1, seed=0)      # warm-up: kernel compilation
    integ = make()                                         # VPLs and trees again
    dr.sync_thread()
    t0, c0 = time.perf_counter(), time.process_time()
    img = mi.render(scene, integrator=integ, spp=job.get("spp", 1), seed=0)
    dr.eval(img)
    dr.sync_thread()
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    out.update({k: integ.stats.get(k) for k in STATS})
    try:   # the rays' own time, in one more render with them in kernels of their own
        clocked = mi.load_dict({"type": "lightcuts", **job["params"], "time_rays": True})
    except Exception:   # (a commit without the ray clock)
        clocked = None
    if clocked is not None:
        mi.render(scene, integrator=clocked, spp=job.get("spp", 1), seed=0)
        out["time_rays_s"] = clocked.stats["time_rays_s"]
        out["clocked_total_s"] = clocked.stats["time_total_s"]
    if job.get("rays_twice"):   # every shadow ray traced twice: the rays' time in the kernels
        import importlib
        import importlib.util
        # (the modules that trace the searches' rays: cutsearch.py before it was a
        # package, its engines' modules since)
        mods = [importlib.import_module(f"lightcuts_mi.cutsearch{m}")
                for m in ("", ".search", ".loop", ".wavefront")
                if m == "" or importlib.util.find_spec(f"lightcuts_mi.cutsearch{m}")]
        mods = [m for m in mods if hasattr(m, "occluded")]
        once = mods[0].occluded

        def twice(scene_, ray, active, clock=None):
            shorter = mi.Ray3f(ray)
            shorter.maxt = ray.maxt * (1 - 1e-6)
            return once(scene_, ray, active, clock) | once(scene_, shorter, active, clock)
        for m in mods:
            m.occluded = twice
        try:
            integ2 = make()
            mi.render(scene, integrator=integ2, spp=1, seed=0)   # (its kernels compiled)
            integ2 = make()
            dr.sync_thread()
            t0 = time.perf_counter()
            dr.eval(mi.render(scene, integrator=integ2, spp=job.get("spp", 1), seed=0))
            dr.sync_thread()
            out["rays_twice_s"] = time.perf_counter() - t0
        finally:
            for m in mods:
                m.occluded = once
    out["clusters"] = integ.stats.get("spatial", {}).get("clusters")
    img = np.array(img)[..., :3]
    out["image_mean"] = float(img.mean())
    np.save(job["prefix"] + ".npy", img)
    h = hashlib.sha1()
    # (commits before the public last_vpls kept the set in _vpl_cache)
    vpls = integ.last_vpls if hasattr(integ, "last_vpls") else integ._vpl_cache[1]
    for kind, pl in sorted(vpls.lights.items()):
        for k, a in sorted(pl.numpy().items()):
            h.update(kind.encode() + k.encode() + np.ascontiguousarray(a).tobytes())
    out["vpl_sha"] = h.hexdigest()[:12]
    return out


# ----------------------------------------------------------------------------- parent
def git(*args: str) -> str:
    return subprocess.run(["git", "-C", ROOT, *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def checkout(ref: str) -> tuple[str, str]:
    """(folder, label) of a folder as it is, or of a worktree of a commit."""
    if os.path.isdir(ref):
        return os.path.abspath(ref), os.path.abspath(ref)
    sha = git("rev-parse", "--verify", ref + "^{commit}")
    path = os.path.join(tempfile.gettempdir(), "lightcuts_bench_worktrees", sha[:12])
    if not (os.path.isdir(path) and subprocess.run(
            ["git", "-C", path, "rev-parse", "HEAD"], capture_output=True,
            text=True).stdout.strip() == sha):
        git("worktree", "add", "--detach", "--force", path, sha)
    return path, sha[:12]


#: the line a child prints its result on (:func:`answer`, read by :func:`spawn`)
MARK = "BENCH_JSON "


def spawn(job: dict, script: str = os.path.abspath(__file__)) -> dict:
    """Run ``script --child JOB`` in a fresh process of the checkout ``job['tree']`` and
    return the JSON it printed (:func:`answer`)."""
    env = {**os.environ, "PYTHONPATH": job["tree"]}
    p = subprocess.run([sys.executable, script, "--child", json.dumps(job)],
                       cwd=job["tree"], env=env, capture_output=True, text=True)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith(MARK)]
    if p.returncode or not lines:
        raise RuntimeError(f"child failed ({p.returncode}): {job}\n{p.stderr[-3000:]}")
    return json.loads(lines[-1][len(MARK):])


def answer(job: str, child) -> None:
    """A child's side of :func:`spawn`: run ``child`` on the JSON job and print its result."""
    print(MARK + json.dumps(child(json.loads(job))), flush=True)


def timed_renders(job: dict, stats: tuple = ()) -> tuple[dict, object, object]:
    """In a child of ``job['tree']``: its scene (``job['scene']``, generated where needed,
    at ``job['res']``), an integrator of ``job['params']``, one untimed render (kernel
    compilation), then one timed ``mi.render`` at each spp of ``job['spps']`` (seed 1).
    Returns {spp: {"wall_s", and the integrator's ``stats`` keys}}, the scene and the
    integrator."""
    import_checkout(job["tree"])
    import time

    import drjit as dr
    import mitsuba as mi

    import lightcuts_scenes
    from lightcuts_mi.scene_io import load_scene

    lightcuts_scenes.ensure_for(job["scene"])
    scene = load_scene(job["scene"], res=tuple(job["res"]))
    integ = mi.load_dict(job["params"])
    dr.eval(mi.render(scene, integrator=integ, spp=1, seed=0))
    out = {}
    for spp in job["spps"]:
        dr.sync_thread()
        t0 = time.perf_counter()
        dr.eval(mi.render(scene, integrator=integ, spp=spp, seed=1))
        dr.sync_thread()
        out[str(spp)] = {"wall_s": time.perf_counter() - t0,
                         **({k: integ.stats[k] for k in stats}
                            if job["params"]["type"] == "lightcuts" else {})}
    return out, scene, integ


def alternated(configs: dict, repeats: int, job_of, script: str, label: str) -> dict:
    """Each configuration's child results over ``repeats`` rounds, the configurations in
    turn and the order reversed every other round (drifts of a noisy machine hit them
    alike): {config: [result per round]}; ``job_of(config)`` is its child's job."""
    runs = {c: [] for c in configs}
    for r in range(repeats):
        for c in (list(configs) if r % 2 == 0 else list(configs)[::-1]):
            runs[c].append(spawn(job_of(c), script=script))
            print(f"  {label} round {r} {c}: " + ", ".join(
                f"{s} spp {v['wall_s']:.3f} s" for s, v in runs[c][-1].items()), flush=True)
    return runs


def image_diff(a_path: str, b_path: str) -> tuple[float, float]:
    """(mean, largest) relative difference of image a against b (per pixel, RGB summed;
    pixels below 1e-3 of the mean are compared against that floor)."""
    import numpy as np
    a, b = np.load(a_path).sum(-1), np.load(b_path).sum(-1)
    d = np.abs(a - b)
    return float(d.sum() / max(b.sum(), 1e-30)), float((d / np.maximum(b, 1e-3 * b.mean())).max())


def summarize(runs: list[dict], t_ray: float) -> dict:
    med = lambda k: statistics.median(r[k] for r in runs)  # noqa: E731
    s = {k: med(k) for k in ("wall_s", "cpu_s", "time_vpls_s", "time_prepare_s", "time_camera_s",
                             "time_shading_s")}
    s.update({k: runs[0][k] for k in ("shadow_rays", "nodes_evaluated", "vpl_sha",
                                      "cut_engine", "avg_cut_size", "cut_limited_points")})
    s["lane_util"] = runs[0].get("loop_lane_utilization")
    s["packet_util"] = runs[0].get("loop_packet_utilization")
    if all("rays_twice_s" in r for r in runs):
        s["rays_twice_s"] = med("rays_twice_s")
        s["ray_share_2x"] = (s["rays_twice_s"] - s["wall_s"]) / s["wall_s"]
    s["counts_stable"] = len({(r["shadow_rays"], r["nodes_evaluated"]) for r in runs}) == 1
    s["ray_share_est"] = s["shadow_rays"] * t_ray / s["wall_s"]
    if all("time_rays_s" in r for r in runs):
        s["time_rays_s"] = med("time_rays_s")
        # (over the unclocked render's time: the clock itself splits kernels and syncs)
        s["ray_share"] = s["time_rays_s"] / s["wall_s"]
    return s


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--old", default="ba4709d")
    p.add_argument("--new", default=ROOT)
    p.add_argument("--scene", default=os.path.join(ROOT, "scenes", "room.xml"))
    p.add_argument("--res", nargs="+", default=["320x240", "1024x768"])
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--spp", type=int, default=1, help="samples (passes) of the timed render")
    p.add_argument("--vpls", type=json.loads, default=VPLS,
                   help=f"VPL parameters as JSON (default: the Room's, {json.dumps(VPLS)})")
    p.add_argument("--ray-cost-rays", type=int, default=1 << 20)
    p.add_argument("--no-compat", action="store_true", help="the new commit's own defaults")
    p.add_argument("--old-params", type=json.loads, default={},
                   help="integrator parameters (JSON) of the old side only")
    p.add_argument("--new-params", type=json.loads, default={},
                   help="integrator parameters (JSON) of the new side only")
    p.add_argument("--rays-twice", action="store_true",
                   help="one more render per run with every shadow ray traced twice")
    p.add_argument("-o", "--output", help="rows as JSON (or .csv)")
    args = p.parse_args(argv)
    if args.child:
        answer(args.child, child)
        return []
    sys.path.insert(0, ROOT)
    from lightcuts_mi.bench import print_rows, write_rows

    trees = {"old": checkout(args.old), "new": checkout(args.new)}
    scene = os.path.abspath(args.scene)
    print(f"old {trees['old'][1]} ({trees['old'][0]})\nnew {trees['new'][1]}\nscene {scene}  "
          f"VPLs {args.vpls}  spp {args.spp}\nold params {args.old_params}  new params "
          f"{args.new_params}\nnew-commit compat: {'off' if args.no_compat else COMPAT}", flush=True)
    tmp = tempfile.mkdtemp(prefix="bench_engine_")
    rows: list[dict] = []
    try:
        for res in args.res:
            wh = [int(v) for v in res.lower().split("x")]
            probe = spawn({"kind": "probe", "tree": trees["new"][0], "scene": scene, "res": wh,
                           "params": args.vpls, "rays": args.ray_cost_rays})
            em = probe["emitters"]
            print(f"\n{res}: ray_test {probe['t_ray'] * 1e9:.1f} ns/ray; emitter order (new) "
                  f"{em if len(em) <= 8 else f'{em[:2]} ... ({len(em)} emitters)'}", flush=True)
            runs: dict = {(c, m): [] for c in trees for m in args.modes}
            for r in range(args.repeats):
                for i, m in enumerate(args.modes):
                    for c in (("old", "new") if (r + i) % 2 == 0 else ("new", "old")):
                        bounded = MODES[m].get("estimator", "bounded") == "bounded"
                        compat = {} if c == "old" or args.no_compat or not bounded else \
                            {**COMPAT["*"], **COMPAT.get(MODES[m]["coherence"], {})}
                        params = {**args.vpls, **MODES[m], **compat,
                                  **(args.old_params if c == "old" else args.new_params)}
                        runs[c, m].append(spawn({
                            "kind": "render", "tree": trees[c][0], "scene": scene, "res": wh,
                            "params": params, "emitters": probe["emitters"], "spp": args.spp,
                            "rays_twice": args.rays_twice,
                            "prefix": os.path.join(tmp, f"{res}_{m}_{c}_{r}")}))
                        got = runs[c, m][-1]
                        print(f"  round {r} {m:>18} {c}: " + (f"skipped ({got['skipped']})"
                              if "skipped" in got else f"{got['wall_s']:.3f} s, "
                              f"loads {got['scene_loads']}"), flush=True)
            for m in args.modes:
                ok = {c: [x for x in runs[c, m] if "skipped" not in x] for c in trees}
                s = {c: summarize(ok[c], probe["t_ray"]) for c in trees if ok[c]}
                row = {"res": res, "mode": m, **{f"{c}_{k}": v for c in s for k, v in s[c].items()}}
                if len(s) == 2:
                    o, n = s["old"], s["new"]
                    if "time_rays_s" in n and "time_rays_s" not in o:   # the same rays
                        row["old_ray_share"] = n["time_rays_s"] / o["wall_s"]
                    row.update(speedup=o["wall_s"] / n["wall_s"],
                               speedup_shading=o["time_shading_s"] / n["time_shading_s"],
                               speedup_cpu=o["cpu_s"] / n["cpu_s"],
                               same_counts=(o["nodes_evaluated"], o["shadow_rays"]) ==
                               (n["nodes_evaluated"], n["shadow_rays"]),
                               same_vpls=o["vpl_sha"] == n["vpl_sha"],
                               nodes_ratio=n["nodes_evaluated"] / o["nodes_evaluated"],
                               rays_ratio=n["shadow_rays"] / o["shadow_rays"])
                    row["img_rel_mean"], row["img_rel_max"] = image_diff(
                        os.path.join(tmp, f"{res}_{m}_new_0.npy"),
                        os.path.join(tmp, f"{res}_{m}_old_0.npy"))
                row["note"] = "; ".join(f"{c}: skipped" for c in trees if not ok[c]) or "-"
                row["old_order_matched"] = all(x.get("emitter_order_matched", True)
                                               for x in ok["old"])
                rows.append(row)
            here = [r for r in rows if r["res"] == res]
            print_rows(here, cols=("mode", "old_wall_s", "new_wall_s", "speedup",
                                   "old_time_shading_s", "new_time_shading_s", "speedup_shading",
                                   "speedup_cpu", "old_ray_share", "new_ray_share",
                                   "new_ray_share_est"), widths={"mode": 18})
            print_rows(here, cols=("mode", *(f"{c}_time_{ph}_s" for ph in ("vpls", "prepare",
                                                                         "camera", "shading")
                                             for c in ("old", "new"))), widths={"mode": 18})
            print_rows(here, cols=("mode", "old_cut_engine", "new_cut_engine", "old_ray_share_2x",
                                   "new_ray_share_2x", "new_lane_util", "new_packet_util",
                                   "nodes_ratio", "rays_ratio"), widths={"mode": 18})
            print_rows(here, cols=("mode", "old_nodes_evaluated", "new_nodes_evaluated",
                                   "old_shadow_rays", "new_shadow_rays", "same_counts",
                                   "same_vpls", "img_rel_mean", "img_rel_max", "note"),
                       widths={"mode": 18})
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if args.output:
        print("rows:", write_rows(args.output, rows))
    return rows


if __name__ == "__main__":
    main()
