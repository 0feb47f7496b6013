"""The marginal cost of a light sample against Mitsuba's ``path``, and the per-pass set-up.

    python benchmarks/bench_sample_cost.py [--scenes room:160x120 room:320x240 bulbs:320x240]
        [--old COMMIT_OR_DIR] [--repeats 3] [-o results.json]

A light sample of the stochastic estimator is one cut node: a descent to a light, its
sample and its shadow ray. Its marginal cost is the time of an ``8``-spp render minus that
of a ``2``-spp render over ``6 x pixels x mean cut nodes``; ``path``'s marginal cost per
sample is ``(t(64 spp) - t(16 spp)) / (48 x pixels)`` at the ``max_depth`` of the
estimator's light (2: direct only; ``indirect_depth + 2`` with indirect VPLs). The ratio
(lightcuts over path) is the issue's target (<= 2). The 4-spp render's phases give the
share of VPL generation and light trees in it (the per-pass set-up; target <= 10%): of the
integrator that rendered before (its per-scene tables kept), and of a new integrator.

Every measurement is a fresh child process (of this checkout, or of ``--old`` as a git
worktree, as in ``bench_engine.py``): it loads the scene, renders once untimed (kernel
compilation), then times the renders of one integrator at each spp; rounds alternate the
configurations and the tables show medians.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_engine import ROOT, alternated, answer, checkout, timed_renders  # noqa: E402  (the harness)

#: scene -> VPL parameters of the stochastic renders (the scenes' intended counts)
VPLS = {"room": {"area_vpls": 1024, "indirect_vpls": 32000, "indirect_depth": 1},
        "bulbs": {"area_vpls": 8}}
LIGHTCUTS = {"type": "lightcuts", "estimator": "stochastic", "coherence": "spatial",
             "hide_emitters": True}
SPP = {"lightcuts": (2, 4, 8), "path": (16, 64)}


def child(job: dict) -> dict:
    """Renders of one integrator at each spp of ``job['spps']`` after a warm-up."""
    import drjit as dr
    import mitsuba as mi
    import time

    out, scene, _ = timed_renders(job, ("avg_cut_size", "shading_points", "time_vpls_s",
                                        "time_prepare_s", "time_camera_s", "time_shading_s"))
    if job["params"]["type"] == "lightcuts":
        # the set-up share of a 4-spp render by a new integrator (which reads the scene's
        # emitters and materials again, once)
        fresh = mi.load_dict(job["params"])
        dr.sync_thread()
        t0 = time.perf_counter()
        dr.eval(mi.render(scene, integrator=fresh, spp=4, seed=2))
        dr.sync_thread()
        s = fresh.stats
        out["fresh4"] = {"wall_s": time.perf_counter() - t0,
                         "setup_s": s["time_vpls_s"] + s["time_prepare_s"]}
    return out


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--scenes", nargs="+", default=["room:160x120", "room:320x240",
                                                   "bulbs:320x240"])
    p.add_argument("--old", help="a commit (or folder) whose lightcuts is measured too")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("-o", "--output", help="rows as JSON (or .csv)")
    args = p.parse_args(argv)
    if args.child:
        answer(args.child, child)
        return []
    sys.path.insert(0, ROOT)
    from lightcuts_mi.bench import print_rows, write_rows
    from lightcuts_mi.reference import path_max_depth

    trees = {"new": checkout(ROOT)[0]}
    if args.old:
        trees["old"] = checkout(args.old)[0]
    rows = []
    for spec in args.scenes:
        name, res = spec.split(":")
        wh = [int(v) for v in res.lower().split("x")]
        vpl = VPLS.get(name, {})
        depth = path_max_depth(vpl["indirect_depth"]) if vpl.get("indirect_vpls") else 2
        configs = {f"lightcuts-{t}": (trees[t], {**LIGHTCUTS, **vpl}, SPP["lightcuts"])
                   for t in trees}
        configs["path"] = (trees["new"], {"type": "path", "max_depth": depth,
                                          "hide_emitters": True}, SPP["path"])
        runs = alternated(configs, args.repeats, lambda c: {
            "tree": configs[c][0], "scene": os.path.join(ROOT, "scenes", name + ".xml"),
            "res": wh, "params": configs[c][1], "spps": list(configs[c][2])},
            os.path.abspath(__file__), spec)
        med = lambda c, spp, k="wall_s": statistics.median(x[str(spp)][k] for x in runs[c])  # noqa: E731
        px = wh[0] * wh[1]
        t_path = (med("path", 64) - med("path", 16)) / (48 * px)
        for c in configs:
            if c == "path":
                continue
            cut = med(c, 8, "avg_cut_size")
            t_light = (med(c, 8) - med(c, 2)) / (6 * px * cut)
            setup = (med(c, 4, "time_vpls_s") + med(c, 4, "time_prepare_s")) / med(c, 4)
            fresh = statistics.median(x["fresh4"]["setup_s"] / x["fresh4"]["wall_s"]
                                      for x in runs[c])
            rows.append({"scene": name, "resolution": res, "config": c, "max_depth": depth,
                         "t2_s": med(c, 2), "t4_s": med(c, 4), "t8_s": med(c, 8),
                         "mean_cut": cut, "ns_per_light_sample": t_light * 1e9,
                         "path_t16_s": med("path", 16), "path_t64_s": med("path", 64),
                         "path_ns_per_sample": t_path * 1e9,
                         "ratio_vs_path": t_light / t_path,
                         "setup_share_4spp": setup, "setup_share_4spp_new_integrator": fresh,
                         **{f"{k}_4spp": med(c, 4, k) for k in (
                             "time_vpls_s", "time_prepare_s", "time_camera_s",
                             "time_shading_s")}})
        print_rows([r for r in rows if r["scene"] == name and r["resolution"] == res],
                   cols=("scene", "resolution", "config", "t2_s", "t8_s", "mean_cut",
                         "ns_per_light_sample", "path_ns_per_sample", "ratio_vs_path",
                         "setup_share_4spp", "setup_share_4spp_new_integrator"),
                   widths={"config": 15})
    if args.output:
        print("rows:", write_rows(args.output, rows))
    return rows


if __name__ == "__main__":
    main()
