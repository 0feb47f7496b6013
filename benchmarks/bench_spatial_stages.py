"""Where ``spatial``'s time goes on the loop engine: its root searches (representatives and
singletons) against its members' searches, beside ``none``.

    python benchmarks/bench_spatial_stages.py [--scene scenes/room.xml] [--res 320x240]
        [--repeats 3] [-o rows.json]

One process, the Room's VPLs of :data:`lab.SCENE_VPLS` (the Figure 3 set), one untimed
render per mode, then ``--repeats`` renders of ``spatial`` and ``none`` alternated. Every
search ``spatial`` runs is timed with a sync on each side (``SpatialCoherence.run``
wrapped) and split into the searches from the roots and those from common cuts (members).
Per part: points, nodes, seconds, nanoseconds per node, the loop's SIMD packets' busy
share (lane iterations over packet slots: what a packet's lanes wait for each other) and
the refinement iterations per point, its own and its packet's (the start cut's load is
not counted: each iteration of it loads one start entry);
``none``'s beside them (its shading time over its nodes). Medians over the repeats.

``--op-costs``: then what one cut entry's three operations cost, each in a kernel of its
own over the final cuts' entries of ``none`` (the wavefront's, kept, at most 4M): its
error bound, its representative's light term (BSDF and geometric term) and its shadow
ray, nanoseconds per entry (the best of 4), beside ``none``'s nanoseconds per node.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit)
import drjit as dr
import mitsuba as mi

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from lab import SCENE_VPLS, ensure_scene  # noqa: E402


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=os.path.join(HERE, "..", "scenes", "room.xml"))
    ap.add_argument("--res", default="320x240")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--op-costs", action="store_true")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    from lightcuts_mi.coherence.spatial import SpatialCoherence
    from lightcuts_mi.scene_io import load_scene

    ensure_scene(a.scene)
    w, h = (int(v) for v in a.res.split("x"))
    scene = load_scene(a.scene, res=(w, h))
    stem = os.path.splitext(os.path.basename(a.scene))[0]
    vpls = dict(SCENE_VPLS.get(stem, {}), vpl_seed=0)
    searches: list = []
    plain_run = SpatialCoherence.run

    def timed_run(self, pts, **kw):
        dr.sync_thread()
        t0 = time.perf_counter()
        res = plain_run(self, pts, **kw)
        dr.eval(res.radiance)
        dr.sync_thread()
        c = res.counters
        searches.append(("members" if kw.get("start") is not None else "roots", pts.count,
                         time.perf_counter() - t0, c["nodes_evaluated"],
                         c.get("loop_lane_iterations", 0), c.get("loop_packet_slots", 0)))
        return res

    SpatialCoherence.run = timed_run
    integ = {m: mi.load_dict({"type": "lightcuts", "coherence": m, "estimator": "bounded",
                              **vpls}) for m in ("spatial", "none")}
    for i in integ.values():
        i.render(scene, seed=0, spp=1)
    runs: dict = {m: [] for m in integ}
    for r in range(a.repeats):
        for m in (("spatial", "none") if r % 2 == 0 else ("none", "spatial")):
            searches.clear()
            integ[m].render(scene, seed=0, spp=1)
            s = integ[m].stats
            row = {"total_s": s["time_total_s"], "nodes": s["nodes_evaluated"],
                   "packet_busy": s.get("loop_packet_utilization")}
            if m == "none":
                row["ns_per_node"] = 1e9 * s["time_shading_s"] / max(s["nodes_evaluated"], 1)
            for part in ("roots", "members"):
                got = [x for x in searches if x[0] == part]
                if got:
                    secs, nodes = sum(x[2] for x in got), sum(x[3] for x in got)
                    n, it, slots = (sum(x[i] for x in got) for i in (1, 4, 5))
                    row[part] = {"points": n, "s": secs, "nodes": nodes,
                                 "ns_per_node": 1e9 * secs / max(nodes, 1),
                                 "packet_busy": it / max(slots, 1),
                                 # refinement iterations per point: its own, and its
                                 # packet's (the most of its lanes: what it waits for)
                                 "iterations": it / max(n, 1),
                                 "packet_iterations": slots / max(n, 1)}
            runs[m].append(row)
    SpatialCoherence.run = plain_run
    med = lambda xs: statistics.median(xs)  # noqa: E731
    rows = []
    for m, rs in runs.items():
        out = {"scene": stem, "res": a.res, "mode": m, "repeats": a.repeats,
               "total_s": med([r["total_s"] for r in rs]), "nodes": rs[0]["nodes"],
               "packet_busy": rs[0]["packet_busy"]}
        if m == "none":
            out["ns_per_node"] = med([r["ns_per_node"] for r in rs])
        for part in ("roots", "members"):
            if part in rs[0]:
                out[part] = {k: (med([r[part][k] for r in rs]) if k in ("s", "ns_per_node")
                                 else rs[0][part][k]) for k in rs[0][part]}
                out[part]["share_of_time"] = out[part]["s"] / out["total_s"]
        rows.append(out)
        print(json.dumps(out), flush=True)
    if a.op_costs:
        rows.append(op_costs(scene, integ["none"], rows[-1]["ns_per_node"]))
        print(json.dumps(rows[-1]), flush=True)
    if a.output:
        from lightcuts_mi.bench import write_rows
        write_rows(a.output, rows)
    return rows


def op_costs(scene, integ, ns_per_node: float, most: int = 1 << 22) -> dict:
    """Nanoseconds per entry of a bound, a light term and a shadow ray, on the final cuts
    of ``integ``'s points (its trees, the wavefront's kept cuts)."""
    from lightcuts_mi.arrays import index_range
    from lightcuts_mi.cutsearch import CutSearch
    from lightcuts_mi.shading import camera_pass, light_terms, occluded

    pts = camera_pass(scene, scene.sensors()[0], 0, 1, 6).points[0]
    cs = CutSearch(scene, integ.trees, integ.materials, integ.error_threshold,
                   integ.max_cut_size, "node")
    pdata = cs.point_data(pts)
    dr.eval(pdata)
    kind, tree = max(cs.trees.items(), key=lambda kt: kt[1].n_lights)
    cut = cs.search(pts, keep_cuts=True).cuts[kind]
    n = min(cut.count, most)
    take = index_range(0, n)
    p, node = dr.gather(mi.UInt32, cut.point, take), dr.gather(mi.UInt32, cut.node, take)
    j = dr.gather(mi.UInt32, tree.rep, node)
    _, ray, act = light_terms(pts, p, tree.lights, j)
    dr.eval(p, node, j, ray, act)

    def ns(f) -> float:
        best = float("inf")
        for _ in range(4):
            dr.sync_thread()
            t0 = time.perf_counter()
            dr.eval(f())
            dr.sync_thread()
            best = min(best, time.perf_counter() - t0)
        return 1e9 * best / n

    out = {"op_costs": True, "kind": kind, "entries": n,
           "bound_ns": ns(lambda: cs.bound(tree, pdata, p, node)),
           "light_term_ns": ns(lambda: light_terms(pts, p, tree.lights, j)[0]),
           "shadow_ray_ns": ns(lambda: occluded(scene, ray, act)),
           "none_ns_per_node": ns_per_node}
    return out


if __name__ == "__main__":
    main()
