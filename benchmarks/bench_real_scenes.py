"""The real scenes of ``../shared/scenes`` in every mode, against ``vpl`` on the same VPLs.

    python benchmarks/bench_real_scenes.py [--res 160x120] [--scenes cbox matpreview veach living-room]
                                           [--repeats 3] [--warmup 1] [-o rows.json]

Per scene and mode: median render time, speedup over the ``vpl`` brute-force sum, time and
shadow rays relative to ``none`` (the ``-total`` modes: to ``none-total``), the share of lit
pixels within 2% of ``vpl`` and the errors (:func:`real_scene_rows`).
VPLs: area 1024, env 1024, indirect 4096, seed 7.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Callable

import lightcuts_mi  # noqa: F401
import mitsuba as mi
import numpy as np

COLS = ("scene", "mode", "time", "speedup_vpl", "time_vs_none", "cpu_vs_none", "rays_vs_none", "cut",
        "within_2pct", "err_mean", "err_p95", "limited")


#: (label, lightcuts parameters) of the real-scenes benchmark
REAL_MODES = (("none", {"coherence": "none"}),
              ("spatial", {"coherence": "spatial"}),
              ("spatial-nocoarsen", {"coherence": "spatial", "coarsen_start_cuts": False}),
              ("sharing", {"coherence": "sharing"}),
              ("reconstruction", {"coherence": "reconstruction"}),
              ("none-total", {"coherence": "none", "error_bound": "total"}),
              ("spatial-total", {"coherence": "spatial", "error_bound": "total"}))
#: the real scenes' VPLs (issue 12's setting)
REAL_VPLS = {"area_vpls": 1024, "env_vpls": 1024, "indirect_vpls": 4096, "vpl_seed": 7}


def real_scene_rows(name: str, res: tuple[int, int], modes=REAL_MODES, vpl: dict = REAL_VPLS,
                    repeats: int = 3, warmup: int = 1,
                    tick: Callable[[str], None] | None = None) -> list[dict]:
    """One scene (a real scene's name, :mod:`lightcuts_mi.real_scenes`, or an XML path)
    in every mode against ``vpl``: all
    integrators share one VPL set; ``vpl`` renders once after a warm-up (its time is the
    baseline of ``speedup_vpl``), the modes in alternating rounds after ``warmup`` (median
    times). Per mode: time, speedup over ``vpl``, time and shadow rays relative to
    ``none`` (or to ``none-total`` for the total bound), nodes and cut size, and errors
    against the ``vpl`` image over its lit pixels: the share within 2% and 5%, mean, p95."""
    from lab import ensure_scene
    from lightcuts_mi.bench import rel_errors
    from lightcuts_mi.bench.rows import scene_name
    from lightcuts_mi.real_scenes import real_scene_path
    from lightcuts_mi.scene_io import load_scene

    tick = tick or (lambda phase: None)
    if name.endswith(".xml"):
        ensure_scene(name)
        scene = load_scene(name, res=res)
        name = scene_name(name)
    else:
        scene = load_scene(real_scene_path(name), res=res)
    integ = {m: mi.load_dict({"type": "lightcuts", **p, **vpl}) for m, p in modes}
    base = integ[modes[0][0]]
    base.vpls(scene)
    for m, _ in modes[1:]:
        integ[m].share_vpls(base)
    bf_int = mi.load_dict({"type": "vpl", **vpl})
    bf_int.share_vpls(base)
    tick(f"{name} vpl")
    bf_int.render(scene, seed=0, spp=1)
    bf = np.array(bf_int.render(scene, seed=0, spp=1))
    t_vpl = bf_int.stats["time_total_s"]
    lit = bf.mean(2) > 1e-3 * bf.mean()
    for _ in range(warmup):
        for m, _ in modes:
            tick(f"{name} {m} warm-up")
            integ[m].render(scene, seed=0, spp=1)
    runs = {m: [] for m, _ in modes}
    images = {}
    for _ in range(repeats):
        for m, _ in modes:
            tick(f"{name} {m}")
            images[m] = np.array(integ[m].render(scene, seed=0, spp=1))
            runs[m].append(dict(integ[m].stats))
    med = {m: statistics.median(s["time_total_s"] for s in r) for m, r in runs.items()}
    cpu = {m: statistics.median(s["time_cpu_s"] for s in r) for m, r in runs.items()}
    stats = {m: sorted(r, key=lambda s: s["time_total_s"])[len(r) // 2] for m, r in runs.items()}
    rows = []
    for m, _ in modes:
        s = stats[m]
        ref = "none-total" if m.endswith("-total") and "none-total" in med else "none"
        e = rel_errors(images[m].mean(2)[lit], bf.mean(2)[lit], -1.0)
        rows.append({
            "scene": name, "resolution": f"{res[0]}x{res[1]}", "mode": m,
            "vpls": s["vpls_total"], "time": med[m], "time_vpl": t_vpl,
            "speedup_vpl": t_vpl / med[m],
            "time_vs_none": med[m] / med[ref] if ref in med else float("nan"),
            "cpu": cpu[m], "cpu_vs_none": cpu[m] / cpu[ref] if ref in cpu else float("nan"),
            "rays_vs_none": s["shadow_rays"] / max(stats[ref]["shadow_rays"], 1)
            if ref in stats else float("nan"),
            "rays_per_px": s["shadow_rays_per_pixel"], "nodes_per_px": s["nodes_per_pixel"],
            "cut": s["avg_cut_size"],
            "within_2pct": float(np.mean(e <= 0.02)), "within_5pct": float(np.mean(e <= 0.05)),
            "err_mean": float(e.mean()), "err_p95": float(np.percentile(e, 95)),
            "limited": s["cut_limited_points"] / max(s["shading_points"], 1),
            "exact_points": s["exact_points"], "unbounded": s["unbounded_points"],
            "repeats": repeats,
        })
    return rows


def main(argv=None) -> int:
    from lightcuts_mi.bench import format_table
    from lightcuts_mi.real_scenes import REAL_SCENES

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", default="160x120")
    ap.add_argument("--scenes", nargs="+", default=list(REAL_SCENES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    w, h = (int(v) for v in a.res.lower().split("x"))
    rows = []
    for i, name in enumerate(a.scenes):
        r = real_scene_rows(name, (w, h), repeats=a.repeats, warmup=a.warmup,
                            tick=lambda p: print(f"  .. {p}", file=sys.stderr, flush=True))
        rows += r
        print(format_table(r, COLS, header=i == 0), flush=True)
        if a.output:
            with open(a.output, "w") as f:
                json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
