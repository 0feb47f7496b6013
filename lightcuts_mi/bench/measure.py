"""The errors and costs beside every time of a sweep (:mod:`lightcuts_mi.bench.sweeps`).

Against the brute-force VPL sum at a stratified subset of the first-hit shading points
(:func:`brute_force_subset`) and against Mitsuba's path tracer on the same pixels (cached,
emitters hidden: :func:`reference_at`); the shadow rays' share of a render's time from the
measured cost of one ray (:func:`shadow_ray_cost`).
"""
from __future__ import annotations

import time

import drjit as dr
import mitsuba as mi
import numpy as np

__all__ = ["shadow_ray_cost", "rel_errors", "brute_force_subset", "reference_at"]


def shadow_ray_cost(scene: "mi.Scene", pts, lights, n: int = 1 << 20) -> float:
    """Seconds per shadow ray (``scene.ray_test``) from these points to random lights.

    The rays are ordered by point, as the cut search's entries are (a point's entries are
    adjacent in its wavefront; Embree traces rays in packets, and neighbouring origins make
    a packet more coherent). Rays to random lights still cost more than a cut's, whose
    lights are mostly near clusters: the measured share of the integrators' ``time_rays``
    (docs/results.md) is the one to quote."""
    from ..shading import light_terms

    rng = np.random.default_rng(1)
    pidx = mi.UInt32(np.sort(rng.integers(0, pts.count, n)).astype(np.uint32))
    j = mi.UInt32(rng.integers(0, lights.count, n).astype(np.uint32))
    _, ray, active = light_terms(pts, pidx, lights, j)
    dr.eval(ray, active)
    dr.sync_thread()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        occ = scene.ray_test(ray, active)
        dr.eval(occ)
        dr.sync_thread()  # kernels run asynchronously
        best = min(best, time.perf_counter() - t0)
    return best / max(int(dr.count(active)[0]), 1)


def rel_errors(test: np.ndarray, ref: np.ndarray, floor: float) -> np.ndarray:
    """|test - ref| / ref where ref > floor (the lit samples)."""
    lit = ref > floor
    return np.abs(test - ref)[lit] / ref[lit]


def brute_force_subset(scene: "mi.Scene", lc, vpl: dict, n_points: int):
    """Brute force over ``lc``'s VPLs at a stratified subset (every k-th, at least
    ``n_points``) of the camera pass's first-hit points (seed 0, 1 spp). Returns
    ``(subset, L_bf (n,) mean RGB, estimated full-frame brute-force shading time, camera pass)``."""
    from ..shading import camera_pass

    vpls = lc.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, lc.max_delta_depth)
    pts = cam.points[0]
    k = max(1, pts.count // n_points)
    sub = pts.take(dr.arange(mi.UInt32, 0, pts.count, k))
    bf = mi.load_dict({"type": "vpl", **vpl})
    bf.begin_shading(scene, vpls, cam)
    dr.sync_thread()
    t0 = time.perf_counter()
    L_bf = bf.shade_points(scene, vpls, sub)
    dr.eval(L_bf)
    dr.sync_thread()
    t_sub = time.perf_counter() - t0
    n_all = sum(p.count for p in cam.points)
    return sub, np.array(L_bf).mean(0), t_sub * n_all / sub.count, cam


def reference_at(scene_path: str, res: tuple[int, int], sub, *, indirect_depth: int,
                 spp: int, cache_dir: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The path-traced reference (emitters hidden, cached) at ``res``: ``(mean RGB at the
    subset's pixels times their weights, full image (H,W,3))``."""
    from ..reference import path_max_depth, render_reference

    ref, _ = render_reference(scene_path, max_depth=path_max_depth(indirect_depth), spp=spp,
                              res=res, hide_emitters=True, cache_dir=cache_dir)
    return ref.mean(2).ravel()[np.array(sub.pixel)] * np.array(sub.weight).mean(0), ref
