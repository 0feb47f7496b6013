"""The marginal cost of a camera sample against Mitsuba's ``path``: the path loop and the
wavefront of the stochastic estimator side by side.

    python benchmarks/bench_camera_sample.py [--scenes cbox:128x128:-1 room:160x120:3 ...]
        [--params '{"cut_size": 8}'] [--repeats 3] [-o results.json]

A scene is ``name:WxH:max_depth``; ``name`` is a project scene (``scenes/NAME.xml``), or
``cbox`` (Mitsuba's Cornell box, ``../shared/scenes/mitsuba-data/cbox/cbox.xml``) or
``living-room`` (``../shared/scenes/living-room/scene_mi3.xml``). Every configuration
renders with ``hide_emitters`` at that ``max_depth``: ``path``, and the default
``lightcuts`` with ``estimator="stochastic"`` on each ``stochastic_engine`` (``--params``
adds to both). The marginal cost of a camera sample is ``(t(8 spp) - t(2 spp)) / (6
pixels)`` for lightcuts and ``(t(64) - t(16)) / (48 pixels)`` for ``path``; the fixed cost
is the rest of the smaller render (``t(lo) - lo x pixels x marginal``). Every measurement is
a fresh child process (``bench_engine.spawn``): it loads the scene, renders once untimed
(kernel compilation), then times the renders; rounds alternate the configurations and the
table shows medians, the ratios taken against ``path`` of the same run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_engine import ROOT, alternated, answer, timed_renders  # noqa: E402  (the harness)

SHARED = os.path.join(os.path.dirname(ROOT), "shared", "scenes")
FILES = {"cbox": os.path.join(SHARED, "mitsuba-data", "cbox", "cbox.xml"),
         "living-room": os.path.join(SHARED, "living-room", "scene_mi3.xml")}
SPP = {"path": (16, 64), "lightcuts": (2, 8)}


def scene_file(name: str) -> str:
    return FILES.get(name, os.path.join(ROOT, "scenes", name + ".xml"))


def child(job: dict) -> dict:
    """Renders of one integrator at each spp of ``job['spps']`` after a warm-up."""
    return timed_renders(job, ("stochastic_engine", "avg_cut_size"))[0]


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--scenes", nargs="+", default=["cbox:128x128:-1", "cbox:128x128:3",
                                                   "room:160x120:-1", "room:160x120:3",
                                                   "living-room:160x90:3",
                                                   "bulbs:160x120:3"])
    p.add_argument("--params", default="{}", help="JSON: more lightcuts parameters")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("-o", "--output", help="rows as JSON (or .csv)")
    args = p.parse_args(argv)
    if args.child:
        answer(args.child, child)
        return []
    sys.path.insert(0, ROOT)
    from lightcuts_mi.bench import print_rows, write_rows

    extra = json.loads(args.params)
    rows = []
    for spec in args.scenes:
        name, res, depth = spec.split(":")
        wh = [int(v) for v in res.lower().split("x")]
        depth = int(depth)
        base = {"max_depth": depth, "hide_emitters": True}
        configs = {"path": ({"type": "path", **base}, SPP["path"])}
        for engine in ("loop", "wavefront"):
            configs[engine] = ({"type": "lightcuts", "estimator": "stochastic",
                                "stochastic_engine": engine, **base, **extra},
                               SPP["lightcuts"])
        runs = alternated(configs, args.repeats, lambda c: {
            "tree": ROOT, "scene": scene_file(name), "res": wh, "params": configs[c][0],
            "spps": list(configs[c][1])}, os.path.abspath(__file__), spec)
        px = wh[0] * wh[1]
        cost = {}
        for c, (_, (lo, hi)) in configs.items():
            t_lo = statistics.median(x[str(lo)]["wall_s"] for x in runs[c])
            t_hi = statistics.median(x[str(hi)]["wall_s"] for x in runs[c])
            marginal = (t_hi - t_lo) / ((hi - lo) * px)
            cost[c] = (marginal, t_lo - lo * px * marginal, t_lo, t_hi)
        for c in ("loop", "wavefront"):
            m, f, t_lo, t_hi = cost[c]
            rows.append({"scene": name, "resolution": res, "max_depth": depth, "engine": c,
                         "us_per_sample": m * 1e6, "path_us_per_sample": cost["path"][0] * 1e6,
                         "ratio_vs_path": m / cost["path"][0], "fixed_s": f,
                         "path_fixed_s": cost["path"][1],
                         "avg_cut_size": statistics.median(x["8"]["avg_cut_size"]
                                                           for x in runs[c]),
                         "t2_s": t_lo, "t8_s": t_hi, **extra})
        print_rows(rows[-2:], cols=("scene", "resolution", "max_depth", "engine",
                                    "us_per_sample", "path_us_per_sample", "ratio_vs_path",
                                    "fixed_s", "path_fixed_s", "avg_cut_size"),
                   widths={"engine": 10})
    if args.output:
        print("rows:", write_rows(args.output, rows))
    return rows


if __name__ == "__main__":
    main()
