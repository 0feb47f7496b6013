"""Camera pass -> shading points, and the per-(point, light) terms every integrator shares.

The camera pass traces ``spp`` jittered primary rays per pixel. At each hit:

* emitted radiance of a directly seen emitter (or the environment on a miss) is added to the
  pixel;
* if the BSDF has a non-delta component, the hit becomes a *shading point*, lit by the VPLs
  (``bsdf.eval`` ignores delta lobes, so only the non-delta part is lit);
* if it has a delta component (mirror, glass, the coat of ``plastic``), the path is *split*:
  a delta-only BSDF sample continues the ray, up to ``max_delta_depth`` delta bounces;
* a *near mirror* (only microfacet lobes no rougher than ``near_mirror_alpha``) is not lit:
  its BSDF sample continues the ray as a delta one does (lights sampled as points would
  light its narrow lobe as a starfield).

So a smooth plastic is its lit diffuse base plus its mirror reflection, and a chain of
mirrors and glass ends at the first non-delta surface, as in a path tracer restricted to
delta continuations.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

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
    pos: object = None       #: the camera sample's position in the crop window (Point2f,
                             #: pixels): where the reconstruction filter splats it
    depth: int = 0           #: the path depth of the points (the camera's delta bounces)
    #: pixel index in the film's crop window (a tile's pixels have their frame's index;
    #: default: ``pixel``): with the pass, the key of the point's random numbers, so that
    #: a point's estimate does not depend on how the frame is split into tiles
    film_pixel: object = None

    def __post_init__(self):
        if self.bsdf is None:
            self.bsdf = self.si.bsdf()
        if self.film_pixel is None:
            self.film_pixel = self.pixel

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
                            None if self.sample is None else dr.gather(mi.UInt32, self.sample, idx),
                            None if self.pos is None else dr.gather(mi.Point2f, self.pos, idx),
                            self.depth, dr.gather(mi.UInt32, self.film_pixel, idx))
        dr.eval(out.si, out.weight, out.pixel, out.bsdf, out.film_pixel)
        return out

    def slice(self, start: int, stop: int) -> "ShadingPoints":
        # an opaque offset: a literal one would give every batch its own kernels
        stop = min(stop, self.count)
        return self.take(index_range(start, stop - start))


@dataclass
class CameraPass:
    """Result of :func:`camera_pass`."""

    points: list           #: ShadingPoints batches, one per delta depth (may be empty)
    emitted: "mi.Float64"  #: flat RGB image (width*height*3) of seen emitted radiance,
                           #: filtered (:class:`Splat`), before the division by the weights
    width: int
    height: int
    spp: int
    weights: "mi.Float64" = None   #: per pixel, the sum of the filter weights of its samples
    #: per pixel, the filter weights of the samples whose camera ray hit the scene (or saw
    #: an environment emitter that is not hidden): the film's alpha, as Mitsuba's ``path``
    alpha: "mi.Float64" = None
    #: pixels each side of a tile that its samples' splats reach (``emitted``, ``weights``
    #: and ``alpha`` cover ``(width + 2 border) x (height + 2 border)``; 0 for a whole frame)
    border: int = 0
    origin: tuple = (0, 0)   #: the tile's first pixel in the crop window ((0, 0): a frame)
    #: shading points already estimated in ``emitted`` (the path loop's camera vertices)
    shaded: int = 0

    def splat(self, film: "mi.Film") -> "Splat":
        """The :class:`Splat` of this pass's window (its size, border and origin)."""
        return Splat(film, self.width, self.height, self.border, self.origin)

    def of_sample(self, s: int) -> "CameraPass":
        """The points of sample ``s`` of every pixel (one pass of a progressive render;
        ``emitted`` is left out: it is the whole camera pass's)."""
        pts = []
        for p in self.points:
            idx = dr.compress(p.sample == dr.opaque(mi.UInt32, s)) if self.spp > 1 \
                else dr.arange(mi.UInt32, p.count)
            if dr.width(idx):
                pts.append(p.take(idx))
        return CameraPass(pts, None, self.width, self.height, 1, border=self.border,
                          origin=self.origin)


class Splat:
    """Samples splatted into a flat image with the film's reconstruction filter, as
    Mitsuba's ``ImageBlock.put`` does: a sample at ``pos`` (pixels, in the crop window)
    adds ``w(x) w(y)`` times its value to every pixel whose centre is within the filter's
    radius, ``w`` the filter's ``eval``; the image is the sum divided by the sum of the
    weights (:attr:`CameraPass.weights`). Sums are in float64 and so independent of the
    order in which the threads add (the same seed gives the same image). A box filter of
    radius 0.5 is the pixel's own samples' mean. The target is the window of ``width x
    height`` pixels at ``origin`` (a tile; plus ``border``): the weights are computed in
    the crop window's coordinates, so a tile's are the whole frame's, bit for bit."""

    def __init__(self, film: "mi.Film", width: int, height: int, border: int = 0,
                 origin: tuple = (0, 0)):
        #: opaque: one kernel for every tile of a size
        self.origin = (dr.opaque(mi.Int32, int(origin[0])), dr.opaque(mi.Int32, int(origin[1])))
        self.rfilter = film.rfilter()
        self.radius = float(self.rfilter.radius())
        self.taps = int(np.floor(2 * self.radius)) + 1
        self.width, self.height = width, height
        #: the target also has ``border`` pixels each side (a tile's splats past its edges)
        self.border = int(border)

    @staticmethod
    def reach(film: "mi.Film") -> int:
        """Pixels past a window's edge that splats of samples inside it reach (the border
        of a tile: its pixel centres within the filter's radius of the window)."""
        return int(np.floor(float(film.rfilter().radius()) + 0.5))

    def footprint(self, pos: "mi.Point2f"):
        """The (pixel index, weight, valid) of each of the ``taps**2`` pixels a sample at
        ``pos`` may reach."""
        r, b = self.radius, self.border
        lo = mi.Vector2i(dr.ceil(pos - 0.5 - r))
        for ty in range(self.taps):
            for tx in range(self.taps):
                ix, iy = lo.x + tx, lo.y + ty
                dx = mi.Float(ix) + 0.5 - pos.x
                dy = mi.Float(iy) + 0.5 - pos.y
                # (the target's pixels, border included)
                ix, iy = ix - self.origin[0] + b, iy - self.origin[1] + b
                ok = (ix >= 0) & (ix < self.width + 2 * b) & (iy >= 0) & \
                    (iy < self.height + 2 * b) & (dr.abs(dx) <= r) & (dr.abs(dy) <= r)
                w = self.rfilter.eval(dx, ok) * self.rfilter.eval(dy, ok)
                yield mi.UInt32(dr.select(ok, iy * (self.width + 2 * b) + ix, 0)), w, \
                    ok & (w != 0)

    def add(self, target: "mi.Float64", channels: int, values: list, pos: "mi.Point2f",
            active=True) -> None:
        """Splat ``values`` (one Float per channel) of the samples at ``pos`` into the flat
        image ``target`` (``(width + 2 border) * (height + 2 border) * channels``)."""
        for pixel, w, ok in self.footprint(pos):
            ok = ok & active
            for c, v in enumerate(values):
                scatter_add(target, mi.Float64(w * v), pixel * channels + c, ok)


class CameraRandom:
    """The random numbers of a camera pass's samples, one PCG32 stream per sample, seeded
    by (the render's seed, the sample's pass, its pixel in the film's crop window) alone:
    a camera sample is the same whatever the passes traced together, the passes of a farm
    task and the tiles of the frame (Mitsuba's ``independent`` sampler's numbers, but keyed
    by the sample instead of by its lane in the wavefront; the scene's sampler sets only
    the sample count)."""

    PASS_MIX = 0x85EBCA6B   #: the pass's term of a stream's key (wrapping)

    def __init__(self, seed: int, passes: "mi.UInt32", film_pixel: "mi.UInt32"):
        # opaque: a literal seed would compile a camera pass per render
        key = dr.opaque(mi.UInt32, (int(seed) * 0x9E3779B1) & 0xFFFFFFFF) \
            + passes * self.PASS_MIX
        s0, s1 = mi.sample_tea_32(film_pixel, key)
        q0, q1 = mi.sample_tea_32(key, film_pixel ^ 0x7F4A7C15)
        self.rng = mi.PCG32()
        self.rng.seed(mi.UInt64(s0) | (mi.UInt64(s1) << 32),
                      mi.UInt64(q0) | (mi.UInt64(q1) << 32))

    def next_1d(self, active=True) -> "mi.Float":
        return self.rng.next_float32(active)

    def next_2d(self, active=True) -> "mi.Point2f":
        x = self.rng.next_float32(active)
        return mi.Point2f(x, self.rng.next_float32(active))


@dataclass
class CameraRays:
    """The camera rays of a camera pass (:func:`camera_rays`), one lane per sample."""

    ray: "mi.Ray3f"
    throughput: "mi.Color3f"   #: the sensor's weight
    pos: "mi.Point2f"          #: position in the crop window (pixels)
    pixel: "mi.UInt32"         #: the window's (tile's) pixel index
    film_pixel: "mi.UInt32"    #: the crop window's pixel index
    sample: "mi.UInt32"        #: the sample's index in its pixel (its pass: first + sample)
    sampler: "CameraRandom"    #: each sample's stream, after the ray's numbers
    splat: "Splat"
    weights: "mi.Float64"      #: the filter weights of the samples (:attr:`CameraPass.weights`)
    width: int
    height: int
    border: int
    origin: tuple


def camera_rays(scene: "mi.Scene", sensor: "mi.Sensor", seed: int, spp: int, tile=None,
                first_pass: int = 0, centre: bool = False) -> CameraRays:
    """One camera ray per pixel of each of the passes ``first_pass ... first_pass + spp -
    1`` of the crop window (or of ``tile = (x, y, width, height)`` in it), drawn by
    :class:`CameraRandom` (a function of ``seed``, the pass and the pixel), and the sums
    of their filter weights: what :func:`camera_pass` and the path loop
    (:mod:`lightcuts_mi.pathloop`) start from. ``centre``: through the pixels' centres
    (the image-space modes' corner samples)."""
    film = sensor.film()
    size = film.crop_size()
    w, h = (int(size[0]), int(size[1])) if tile is None else (int(tile[2]), int(tile[3]))
    border = 0 if tile is None else Splat.reach(film)
    n = w * h * spp
    idx = dr.arange(mi.UInt32, n)
    spp_o = dr.opaque(mi.UInt32, int(spp))   # (a literal would compile a pass per spp)
    pixel = idx // spp_o
    # the frame's pixel index (opaque tile offsets: one kernel for every tile of a size)
    x0, y0 = (0, 0) if tile is None else (int(tile[0]), int(tile[1]))
    fx = pixel % w + dr.opaque(mi.UInt32, x0)   # (opaque: one kernel for every tile of a size)
    fy = pixel // w + dr.opaque(mi.UInt32, y0)
    film_pixel = fy * int(size[0]) + fx
    sample = idx - pixel * spp_o
    sampler = CameraRandom(seed, dr.opaque(mi.UInt32, int(first_pass)) + sample, film_pixel)
    splat = Splat(film, w, h, border, (x0, y0))
    # a sample's position may lie in the filter's reach of neighbouring pixels: Mitsuba's
    # films draw samples over the pixel only (sample_border off), and so does this pass;
    # in the crop window (a tile's samples are the frame's, bit for bit)
    pos = mi.Point2f(mi.Float(fx), mi.Float(fy)) + \
        (mi.Point2f(0.5, 0.5) if centre else sampler.next_2d())
    # the sensor maps [0, 1]^2 to the crop window (as in Mitsuba's SamplingIntegrator)
    pos_adj = mi.Vector2f(pos) * dr.rcp(mi.ScalarVector2f(size))
    time = sensor.shutter_open()
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    ray, ray_w = sensor.sample_ray(time, sampler.next_1d(), pos_adj, sampler.next_2d())
    throughput = mi.Color3f(ray_w)
    n_px = (w + 2 * border) * (h + 2 * border)
    weights = dr.zeros(mi.Float64, n_px)
    splat.add(weights, 1, [mi.Float(1.0)], pos)
    return CameraRays(ray, throughput, pos, pixel, film_pixel, sample, sampler, splat,
                      weights, w, h, border, (x0, y0))


def camera_pass(scene: "mi.Scene", sensor: "mi.Sensor", seed: int, spp: int,
                max_delta_depth: int, emitters: bool = True, max_depth: int = -1,
                tile=None, first_pass: int = 0, mirror=None, centre: bool = False) -> CameraPass:
    """Trace primary rays (and delta chains) and collect the shading points: one sample per
    pixel of each of the passes ``first_pass ... first_pass + spp - 1``, drawn by
    :class:`CameraRandom` (a function of ``seed``, the pass and the pixel).
    ``emitters=False`` (``hide_emitters``, as ``path``'s): the camera ray goes on through
    the area emitters it meets (:func:`skip_area_emitters`) and the environment seen
    directly is left out; emitters seen through mirrors and glass stay (their lookup
    costs about a second per call with thousands of emitters). ``max_depth``: as
    ``path``'s (-1: unbounded): an emitter hit at delta depth k counts if k < max_depth,
    and the hit becomes a shading point (lit) if k + 1 < max_depth. ``tile``: ``(x, y,
    width, height)``, a window of the film's crop window to trace alone (pixel indices
    are the tile's, positions the crop window's, as a whole frame's samples, bit for bit;
    the sums have a border of :meth:`Splat.reach`). ``mirror``: ``mask(si, active)`` of
    the near mirrors (:func:`~lightcuts_mi.bounds.near_mirror`), followed like delta lobes
    (every lobe sampled, with its weight) and not lit. ``centre``: through the pixels'
    centres (:func:`camera_rays`)."""
    cr = camera_rays(scene, sensor, seed, spp, tile, first_pass, centre)
    ray, throughput, pos, pixel, sampler, splat = (cr.ray, cr.throughput, cr.pos, cr.pixel,
                                                   cr.sampler, cr.splat)
    w, h, border, (x0, y0), weights = cr.width, cr.height, cr.border, cr.origin, cr.weights
    active = mi.Bool(True)
    n_px = (w + 2 * border) * (h + 2 * border)
    emitted = dr.zeros(mi.Float64, n_px * 3)   # (double: see integrators/base.py)
    alpha = dr.zeros(mi.Float64, n_px)
    ctx_delta = mi.BSDFContext()
    ctx_delta.type_mask = mi.BSDFFlags.Delta
    points = []
    for depth in range(max_delta_depth + 1):
        if depth == 0 and not emitters:
            si = skip_area_emitters(scene, ray, active)
        else:
            si = scene.ray_intersect(ray, active)
        valid = active & si.is_valid()
        bsdf = si.bsdf(ray)
        flags = bsdf.flags()
        # (hidden emitters: only those seen directly, as path's hide_emitters)
        seen_em = (emitters or depth > 0) and (max_depth < 0 or depth < max_depth)
        le = throughput * mi.Color3f(si.emitter(scene, active).eval(si, active)) \
            if seen_em else None
        # one kernel holds the calls over the scene's shapes, emitters and BSDFs (their
        # code is traced per instance: thousands of emitters make it costly); the splats
        # and gathers below read its results instead of re-tracing them
        dr.eval(si, valid, bsdf, flags, le)
        if seen_em:
            splat.add(emitted, 3, [le.x, le.y, le.z], pos, active)
        if depth == 0:
            seen = valid | (emitters and scene.environment() is not None)
            splat.add(alpha, 1, [mi.Float(1.0)], pos, seen)
        follow = valid & mi.has_flag(flags, mi.BSDFFlags.Delta)
        lit = valid & mi.has_flag(flags, mi.BSDFFlags.Smooth)
        if mirror is not None:
            near = mirror(si, lit)
            lit &= ~near
            follow |= near
        sel = dr.compress(lit) if max_depth < 0 or depth + 1 < max_depth else \
            dr.zeros(mi.UInt32, 0)
        if dr.width(sel) > 0:
            points.append(ShadingPoints(dr.gather(mi.SurfaceInteraction3f, si, sel),
                                        dr.gather(mi.Color3f, throughput, sel),
                                        dr.gather(mi.UInt32, pixel, sel),
                                        dr.gather(mi.BSDFPtr, bsdf, sel),
                                        sample=dr.gather(mi.UInt32, cr.sample, sel),
                                        pos=dr.gather(mi.Point2f, pos, sel), depth=depth,
                                        film_pixel=dr.gather(mi.UInt32, cr.film_pixel, sel)))
        active = follow
        if depth == max_delta_depth or not dr.any(active) or depth + 1 == max_depth:
            break
        u1, u2 = sampler.next_1d(active), sampler.next_2d(active)
        delta = active if mirror is None else active & ~near
        bs, bw = bsdf.sample(ctx_delta, si, u1, u2, delta)
        if mirror is not None:   # (a near mirror: all its lobes)
            bs_m, bw_m = bsdf.sample(mi.BSDFContext(), si, u1, u2, active & near)
            bs, bw = dr.select(near, bs_m, bs), dr.select(near, bw_m, bw)
        throughput *= mi.Color3f(bw)
        active &= dr.max(throughput) > 0
        ray = si.spawn_ray(si.to_world(bs.wo))
        dr.eval(ray, throughput, active, emitted)
    dr.eval(emitted, weights, alpha)
    return CameraPass(points, emitted, w, h, spp, weights, alpha, border, (x0, y0))


def skip_area_emitters(scene: "mi.Scene", ray: "mi.Ray3f", active) -> "mi.SurfaceInteraction3f":
    """The first surface along ``ray`` that is not an area emitter: with ``hide_emitters``
    a camera ray goes on through every area emitter it meets (as Mitsuba 3.9's ``path``
    and ``prb``, ``Integrator.skip_area_emitters``), so the surface behind a hidden lamp
    is seen, and lit. One symbolic loop, whatever the number of emitters in a row."""
    si = scene.ray_intersect(ray, active)
    skip = active & si.is_valid() & si.shape.is_emitter()

    def body(ray, si, skip):
        ray = dr.select(skip, si.spawn_ray(ray.d), ray)
        nxt = scene.ray_intersect(ray, skip)
        si[skip] = nxt
        skip &= nxt.is_valid() & nxt.shape.is_emitter()
        return ray, si, skip

    ray, si, skip = dr.while_loop((ray, si, skip), lambda ray, si, skip: skip, body,
                                  labels=("ray", "si", "skip"), label="skip_area_emitters")
    return si


def accumulate(target: "mi.Float64", pts: ShadingPoints, radiance: "mi.Color3f",
               splat: Splat) -> None:
    """Splat ``pts.weight * radiance`` into the flat RGB image ``target``."""
    v = pts.weight * radiance
    splat.add(target, 3, [v.x, v.y, v.z], pts.pos)


class RayClock:
    """Time spent tracing shadow rays, measured (a profiling aid for the benchmarks): with
    a clock, :func:`occluded` traces its rays in a kernel of their own, between two
    syncs, so that the time of ``scene.ray_test`` alone is known. That splits a fused
    kernel in two (the rays are stored), so a clocked render is a little slower."""

    def __init__(self):
        self.seconds = 0.0


def occluded(scene: "mi.Scene", ray: "mi.Ray3f", active, clock: RayClock | None = None):
    """``scene.ray_test(ray, active)``, every shadow ray of the renderer; timed into
    ``clock`` if one is given (:class:`RayClock`)."""
    if clock is None:
        return scene.ray_test(ray, active)
    dr.eval(ray, active)
    dr.sync_thread()
    t0 = time.perf_counter()
    out = scene.ray_test(ray, active)
    dr.eval(out)
    dr.sync_thread()
    clock.seconds += time.perf_counter() - t0
    return out


def exact_sum(scene: "mi.Scene", lights: list, pts: ShadingPoints, max_lanes: int,
              clock: RayClock | None = None):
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
            visible = active & ~occluded(scene, ray, active, clock)
            L = dr.select(visible, mg * dr.gather(mi.Color3f, pl.intensity, j), 0.0)
            total += dr.block_reduce(dr.ReduceOp.Add, L, c)
            rays += dr.block_reduce(dr.ReduceOp.Add, mi.UInt32(active), c)
            dr.eval(total, rays)
    return total, rays


def light_terms(pts: ShadingPoints, pidx: "mi.UInt32", lights: PointLights, j: "mi.UInt32",
                active=True, material: bool = False):
    """Unshadowed ``M * G`` of light ``j`` at shading point ``pidx``, its shadow ray, and
    whether ``M G > 0``; with ``material``, ``M`` too (reconstruction cuts scale their
    corners' ``G V I`` by it).

    ``M`` is the BSDF value including the receiver cosine (``bsdf.eval``), ``G`` the VPL's
    geometric term (:func:`lightcuts_mi.vpls.geometry`). One lane per (point, light) pair;
    multiply by the light's (or its cluster's) intensity and visibility for the radiance.
    """
    si = dr.gather(mi.SurfaceInteraction3f, pts.si, pidx, active)
    return light_terms_at(si, dr.gather(mi.BSDFPtr, pts.bsdf, pidx, active), lights, j,
                          active, material)


def light_terms_at(si: "mi.SurfaceInteraction3f", bsdf, lights: PointLights, j: "mi.UInt32",
                   active=True, material: bool = False):
    """:func:`light_terms` of the lanes' own points (``si``, ``bsdf``: one per lane; the
    path loop's vertices)."""
    return light_terms_lanes(si, bsdf, [lights], 0, j, active, material)


def light_terms_lanes(si: "mi.SurfaceInteraction3f", bsdf, lights: list, kind,
                      j: "mi.UInt32", active=True, material: bool = False) -> tuple:
    """:func:`light_terms_at` of lanes whose light ``j`` is of ``lights[kind]`` (``kind``
    per lane, or one int): each kind's geometric term and shadow ray on its lanes,
    selected, then one BSDF evaluation for all of them (the loop engine's step, however
    many kinds its lanes have)."""
    active = mi.Bool(active)
    wi = G = ray = None
    for ki, lk in enumerate(lights):
        m = active & (kind == ki)
        w_k, d_k, g_k = geometry(lk, j, si.p, m)
        r_k = shadow_ray(si, lk, w_k, d_k)
        if wi is None:
            wi, G, ray = w_k, dr.select(m, g_k, 0.0), r_k
        else:
            wi, G, ray = dr.select(m, w_k, wi), dr.select(m, g_k, G), dr.select(m, r_k, ray)
    active &= G > 0
    M = mi.Color3f(bsdf.eval(mi.BSDFContext(), si, si.to_local(wi), active))
    mg = dr.select(active, M * G, 0.0)
    out = (mg, ray, active & (dr.max(mg) > 0))
    return out + (dr.select(active, M, 0.0),) if material else out
