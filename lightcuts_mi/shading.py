"""Camera pass -> shading points, and the per-(point, light) terms every integrator shares.

The camera pass traces ``spp`` jittered primary rays per pixel. At each hit:

* emitted radiance of a directly seen emitter (or the environment on a miss) is added to the
  pixel;
* if the BSDF has a non-delta component, the hit becomes a *shading point*, lit by the VPLs
  (``bsdf.eval`` ignores delta lobes, so only the non-delta part is lit);
* if it has a delta component (mirror, glass, the coat of ``plastic``), the path is *split*:
  a delta-only BSDF sample continues the ray, up to ``max_delta_depth`` delta bounces.

So a smooth plastic is its lit diffuse base plus its mirror reflection, and a chain of
mirrors and glass ends at the first non-delta surface, as in a path tracer restricted to
delta continuations.
"""
from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi

from .arrays import index_range, scatter_add
from .vpls import PointLights, geometry, shadow_ray


@dataclass
class ShadingPoints:
    """A batch of shading points (one lane each) and the pixels they contribute to."""

    si: "mi.SurfaceInteraction3f"
    weight: "mi.Color3f"     #: path throughput (delta chain × sensor weight), before 1/spp
    pixel: "mi.UInt32"       #: pixel index y * width + x
    bsdf: object = None      #: BSDFPtr per point (looked up once, not per light)
    sample: object = None    #: sample index within its pixel in the camera pass (UInt32)

    def __post_init__(self):
        if self.bsdf is None:
            self.bsdf = self.si.bsdf()

    @property
    def count(self) -> int:
        return dr.width(self.pixel)

    def take(self, idx: "mi.UInt32") -> "ShadingPoints":
        """The points ``idx``, evaluated: every kernel of a search reads them, and an
        unevaluated gather would be recomputed (and hashed) in each."""
        out = ShadingPoints(dr.gather(mi.SurfaceInteraction3f, self.si, idx),
                            dr.gather(mi.Color3f, self.weight, idx),
                            dr.gather(mi.UInt32, self.pixel, idx),
                            dr.gather(mi.BSDFPtr, self.bsdf, idx),
                            None if self.sample is None else dr.gather(mi.UInt32, self.sample, idx))
        dr.eval(out.si, out.weight, out.pixel, out.bsdf)
        return out

    def slice(self, start: int, stop: int) -> "ShadingPoints":
        # an opaque offset: a literal one would give every batch its own kernels
        stop = min(stop, self.count)
        return self.take(index_range(start, stop - start))


@dataclass
class CameraPass:
    """Result of :func:`camera_pass`."""

    points: list           #: ShadingPoints batches, one per delta depth (may be empty)
    emitted: "mi.Float64"  #: flat RGB image (width*height*3) of seen emitted radiance, before 1/spp
    width: int
    height: int
    spp: int

    def of_sample(self, s: int) -> "CameraPass":
        """The points of sample ``s`` of every pixel (one pass of a progressive render;
        ``emitted`` is left out: it is the whole camera pass's)."""
        pts = []
        for p in self.points:
            idx = dr.compress(p.sample == dr.opaque(mi.UInt32, s)) if self.spp > 1 \
                else dr.arange(mi.UInt32, p.count)
            if dr.width(idx):
                pts.append(p.take(idx))
        return CameraPass(pts, None, self.width, self.height, 1)


def camera_pass(scene: "mi.Scene", sensor: "mi.Sensor", seed: int, spp: int,
                max_delta_depth: int, emitters: bool = True) -> CameraPass:
    """Trace primary rays (and delta chains) and collect the shading points.
    ``emitters=False``: leave the seen emitters' radiance out (``hide_emitters``; their
    lookup costs about a second per call with thousands of emitters)."""
    film = sensor.film()
    size = film.crop_size()
    offset = film.crop_offset()
    w, h = int(size[0]), int(size[1])
    n = w * h * spp
    sampler = sensor.sampler().clone()
    sampler.seed(seed, n)
    idx = dr.arange(mi.UInt32, n)
    pixel = idx // spp
    pos = mi.Vector2f(mi.Float(pixel % w), mi.Float(pixel // w)) + sampler.next_2d()
    scale = dr.rcp(mi.ScalarVector2f(film.size()))
    pos_adj = (pos + mi.ScalarVector2f(offset)) * scale
    time = sensor.shutter_open()
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    ray, ray_w = sensor.sample_ray(time, sampler.next_1d(), pos_adj, sampler.next_2d())
    throughput = mi.Color3f(ray_w)
    active = mi.Bool(True)
    emitted = dr.zeros(mi.Float64, w * h * 3)   # (double: see integrators/base.py)
    ctx_delta = mi.BSDFContext()
    ctx_delta.type_mask = mi.BSDFFlags.Delta
    points = []
    for depth in range(max_delta_depth + 1):
        si = scene.ray_intersect(ray, active)
        if emitters:
            le = throughput * mi.Color3f(si.emitter(scene, active).eval(si, active))
            _scatter_rgb(emitted, le, pixel, active)
        valid = active & si.is_valid()
        bsdf = si.bsdf(ray)
        flags = bsdf.flags()
        lit = valid & mi.has_flag(flags, mi.BSDFFlags.Smooth)
        sel = dr.compress(lit)
        if dr.width(sel) > 0:
            points.append(ShadingPoints(dr.gather(mi.SurfaceInteraction3f, si, sel),
                                        dr.gather(mi.Color3f, throughput, sel),
                                        dr.gather(mi.UInt32, pixel, sel),
                                        sample=dr.gather(mi.UInt32, idx % spp, sel)))
        active = valid & mi.has_flag(flags, mi.BSDFFlags.Delta)
        if depth == max_delta_depth or not dr.any(active):
            break
        bs, bw = bsdf.sample(ctx_delta, si, sampler.next_1d(active), sampler.next_2d(active), active)
        throughput *= mi.Color3f(bw)
        active &= dr.max(throughput) > 0
        ray = si.spawn_ray(si.to_world(bs.wo))
        dr.eval(ray, throughput, active, emitted)
    dr.eval(emitted)
    return CameraPass(points, emitted, w, h, spp)


def _scatter_rgb(target: "mi.Float", rgb: "mi.Color3f", pixel: "mi.UInt32", active=True) -> None:
    for c in range(3):
        scatter_add(target, rgb[c], pixel * 3 + c, active)


def accumulate(target: "mi.Float", pts: ShadingPoints, radiance: "mi.Color3f") -> None:
    """Add ``pts.weight * radiance`` into the flat RGB image ``target``."""
    _scatter_rgb(target, pts.weight * radiance, pts.pixel)


def exact_sum(scene: "mi.Scene", lights: list, pts: ShadingPoints, max_lanes: int):
    """The exact sum over every light in ``lights`` (a list of :class:`PointLights`) at each
    point of ``pts``: ``sum_j M_j G_j V_j I_j``, one shadow ray per (point, light) pair, in
    kernels of at most ``max_lanes`` pairs. Returns the radiance (Color3f per point) and
    the shadow rays traced per point (UInt32)."""
    n_pts = pts.count
    total = dr.zeros(mi.Color3f, n_pts)
    rays = dr.zeros(mi.UInt32, n_pts)
    if n_pts == 0:
        return total, rays
    for pl in lights:
        n_l = pl.count
        chunk = max(1, min(n_l, max_lanes // n_pts))
        for j0 in range(0, n_l, chunk):
            c = min(chunk, n_l - j0)
            k = dr.arange(mi.UInt32, n_pts * c)
            pidx = k // c
            j = dr.opaque(mi.UInt32, j0) + k % c  # opaque: one kernel for all chunks
            mg, ray, active = light_terms(pts, pidx, pl, j)
            visible = active & ~scene.ray_test(ray, active)
            L = dr.select(visible, mg * dr.gather(mi.Color3f, pl.intensity, j), 0.0)
            total += dr.block_reduce(dr.ReduceOp.Add, L, c)
            rays += dr.block_reduce(dr.ReduceOp.Add, mi.UInt32(active), c)
            dr.eval(total, rays)
    return total, rays


def light_terms(pts: ShadingPoints, pidx: "mi.UInt32", lights: PointLights, j: "mi.UInt32",
                active=True):
    """Unshadowed ``M * G`` of light ``j`` at shading point ``pidx`` and its shadow ray.

    ``M`` is the BSDF value including the receiver cosine (``bsdf.eval``), ``G`` the VPL's
    geometric term (:func:`lightcuts_mi.vpls.geometry`). One lane per (point, light) pair;
    multiply by the light's (or its cluster's) intensity and visibility for the radiance.
    """
    si = dr.gather(mi.SurfaceInteraction3f, pts.si, pidx, active)
    wi, dist, G = geometry(lights, j, si.p, active)
    active = mi.Bool(active) & (G > 0)
    bsdf = dr.gather(mi.BSDFPtr, pts.bsdf, pidx, active)
    M = mi.Color3f(bsdf.eval(mi.BSDFContext(), si, si.to_local(wi), active))
    mg = dr.select(active, M * G, 0.0)
    return mg, shadow_ray(si, lights, wi, dist), active & (dr.max(mg) > 0)
