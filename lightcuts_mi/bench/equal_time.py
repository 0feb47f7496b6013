"""Equal time (``lightcuts-mi bench --sweep equal-time``): bounded and stochastic lightcuts
and Mitsuba's ``path`` at equal time against a cached high-spp ``path`` reference."""
from __future__ import annotations

import time
from typing import Callable

import drjit as dr
import mitsuba as mi
import numpy as np

from .rows import scene_name

__all__ = ["EQUAL_TIME_MODES", "equal_time_rows"]

#: (label, integrator dict) of the equal-time sweep; "path" is Mitsuba's own
EQUAL_TIME_MODES = (
    ("bounded-none", {"type": "lightcuts", "estimator": "bounded", "coherence": "none"}),
    ("bounded-spatial", {"type": "lightcuts", "estimator": "bounded", "coherence": "spatial"}),
    ("stochastic-none", {"type": "lightcuts", "estimator": "stochastic", "coherence": "none"}),
    ("stochastic-spatial", {"type": "lightcuts", "estimator": "stochastic",
                            "coherence": "spatial"}),
    ("path", {"type": "path"}))


def _timed_render(scene, integ, spp: int, seed: int) -> tuple[np.ndarray, float]:
    """A render, after an untimed one at the same spp: Mitsuba's own integrators compile
    a kernel per sample count (it is a literal in their kernels), on first use."""
    mi.render(scene, integrator=integ, spp=spp, seed=seed + 7919)
    dr.sync_thread()
    t0 = time.perf_counter()
    img = np.array(mi.render(scene, integrator=integ, spp=spp, seed=seed))
    dr.sync_thread()
    return img, time.perf_counter() - t0


def equal_time_rows(scene_path: str, res: tuple[int, int], budgets=(1, 4, 16),
                    vpl: dict | None = None, ref_spp: int = 4096, cache_dir: str | None = None,
                    modes=EQUAL_TIME_MODES, tick: Callable[[str], None] | None = None,
                    max_depth: int | None = None, budget_of: str | None = None,
                    every_pixel: bool = False, seconds: dict | None = None) -> list[dict]:
    """Every mode and Mitsuba's ``path`` at equal time, against a cached high-spp ``path``
    reference (same ``max_depth``; emitters hidden, and the pixels that see an emitter left
    out of the metrics: :func:`~lightcuts_mi.reference.emitter_pixels`, unless
    ``every_pixel``). A budget ``b`` is ``b`` times the time of one frame (1 spp) of
    ``stochastic-spatial``, or (``budget_of`` names a mode, e.g. ``"path"``) the time that
    mode takes for ``b`` spp; each mode gets the spp that fits the budget,
    from a fit ``a + b spp`` of its renders at 1 and 4 spp or more (until the samples cost
    as much as the call; every mode pays a fixed cost
    per call: Mitsuba traces the shapes' and emitters' calls anew, about a second with
    thousands of emitters), and is then timed at that spp. ``max_depth``: given, the
    reference's, ``path``'s and every mode's (``indirect="paths"`` modes need it). Rows: scene,
    budget, mode, spp, time, relMSE (floor 0.01), mean relative error, bias of the mean,
    and each mode's fitted cost per call and per spp (``fixed_s``, ``per_spp_s``).
    ``seconds``: filled with each mode's measured (fixed, per spp) when given.
    ``scene_path``: a scene file whose meshes exist (``lightcuts-mi bench`` writes a
    generated scene's first)."""
    from ..metrics import compare
    from ..reference import emitter_pixels, path_max_depth, render_reference
    from ..scene_io import load_scene

    tick = tick or (lambda phase: None)
    vpl = dict(vpl or {})
    name = scene_name(scene_path)
    depth = path_max_depth(int(vpl.get("indirect_depth", 1))) if vpl.get("indirect_vpls") \
        else 2
    if max_depth is not None:
        depth = int(max_depth)
    scene = load_scene(scene_path, res=res)
    tick(f"{name} reference ({ref_spp} spp)")
    # passes of up to 4M paths (Mitsuba's path pays a fixed cost per call)
    per_pass = min(ref_spp, max(32, (1 << 22) // (res[0] * res[1])))
    ref, _ = render_reference(scene_path, max_depth=depth, spp=ref_spp, res=res,
                              spp_per_pass=per_pass, cache_dir=cache_dir, hide_emitters=True)
    # (see emitter_pixels: lightcuts' hidden emitters once differed from path's)
    keep = None if every_pixel else ~emitter_pixels(scene)
    integ = {}
    for m, d in modes:
        d = dict(d, hide_emitters=True)
        if d["type"] == "path":
            d["max_depth"] = depth
        else:
            d.update(vpl)
            if max_depth is not None:
                d["max_depth"] = depth
        integ[m] = mi.load_dict(d)
    frame, fixed, per = {}, {}, {}
    for m, _ in modes:                    # the cost per call and per spp
        tick(f"{name} {m} frame")
        frame[m] = _timed_render(scene, integ[m], 1, 1)[1]
        # the second point of the fit: 4 spp, or more until the samples cost as much as
        # the call (path's cost per call can be 100 of its samples)
        k = 4
        while True:
            tk = _timed_render(scene, integ[m], k, 2)[1]
            if tk > 1.5 * frame[m] or k >= 4096:
                break
            k *= 4
        per[m] = max((tk - frame[m]) / (k - 1), 1e-6)
        fixed[m] = max(frame[m] - per[m], 0.0)
    unit = frame.get("stochastic-spatial", min(frame.values()))
    if seconds is not None:
        seconds.update({m: (fixed[m], per[m]) for m in fixed})
    rows = []
    for b in budgets:
        T = fixed[budget_of] + b * per[budget_of] if budget_of else b * unit
        for m, _ in modes:
            spp = max(1, int(round((T - fixed[m]) / per[m])))
            tick(f"{name} budget {b} {m} ({spp} spp)")
            img, t = _timed_render(scene, integ[m], spp, 100 + b)
            c = compare(img, ref, mask=keep, with_flip=False)
            rows.append({"sweep": "equal-time", "scene": name,
                         "resolution": f"{res[0]}x{res[1]}",
                         "budget": b, "budget_s": T, "mode": m, "spp": spp, "time": t,
                         "relmse": c["relmse"], "mean_rel_err": c["mean_rel_err"],
                         "bias": c["mean_bias"], "ref_spp": ref_spp, "max_depth": depth,
                         "fixed_s": fixed[m], "per_spp_s": per[m],
                         "every_pixel": bool(every_pixel)})
    for r in rows:                        # path's relMSE at the same budget, side by side
        p = [q for q in rows if q["budget"] == r["budget"] and q["mode"] == "path"]
        r["relmse_vs_path"] = r["relmse"] / p[0]["relmse"] if p and p[0]["relmse"] > 0 \
            else float("nan")
        # (relMSE x time: the fits miss the budget by some tens of percent, and an
        # unbiased image's relMSE falls as 1 / time)
        r["relmse_time_vs_path"] = r["relmse"] * r["time"] / (p[0]["relmse"] * p[0]["time"]) \
            if p and p[0]["relmse"] > 0 else float("nan")
    return rows
