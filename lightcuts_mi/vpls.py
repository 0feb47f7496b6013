"""Lights -> virtual point lights (VPLs), through Mitsuba's own emitter sampling.

Every emitter of a scene becomes point lights of one of three kinds, stored as a structure
of arrays per kind (:class:`PointLights`):

========================  ===============  ==================================================
emitter                   kind             how
========================  ===============  ==================================================
area (any shape)          ``oriented``     ``area_vpls`` stratified ``sample_position`` samples;
                                           intensity ``L_e(y) / (N p(y))`` (``emitter.eval``,
                                           so textured radiance is honoured), normal of the
                                           surface; emission ``∝ cos`` (Lambertian)
``point``, ``spot``       ``omni``         position and peak intensity; the spot's falloff is
                                           evaluated by the emitter itself at every receiver
                                           (``sample_direction``), never re-implemented
``envmap``, ``constant``  ``directional``  ``env_vpls`` stratified, importance-sampled
                                           directions, intensity ``L(w) / (N p(w))``
``directional``           ``directional``  one light, its irradiance
indirect light            ``oriented``     ``indirect_vpls`` light paths (instant radiosity):
                                           at each non-delta hit a VPL of intensity
                                           ``flux * rho / pi`` (rho: albedo of the smooth
                                           reflection lobes, :func:`albedo`),
                                           continued by BSDF sampling, Russian roulette,
                                           at most ``indirect_depth`` bounces
========================  ===============  ==================================================

The geometric term of a light at a receiver x (:func:`geometry`) is
``omni: falloff / d^2``, ``oriented: max(0, cos_y) / d^2``, ``directional: 1``, and then
``min(G, clamp)``. Direct VPLs are unclamped (``clamp = inf``: they converge to the exact
direct lighting); indirect VPLs have ``clamp = 1 / (indirect_clamp * scene_diagonal)^2``,
i.e. a minimum distance, which removes the singular 1/d^2 spikes of instant radiosity at
the cost of a darkening bias in corners. The same function is used by the brute-force sum,
the lightcut estimates and (as a per-node maximum) the bounds, so all agree on the clamp.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from .arrays import from_numpy, u32, vec3
from .props import Param, Schema

from .lighttree import KINDS  # noqa: E402  (the one list of light kinds)
SOURCE_DIRECT, SOURCE_INDIRECT = 0, 1


#: the VPL parameters, shared by every many-light integrator
VPL_PARAMS = Schema(
    Param("area_vpls", int, 1024, "oriented VPLs per area emitter (stratified "
          "``sample_position``)", minimum=0),
    Param("env_vpls", int, 1024, "directional VPLs per ``envmap``/``constant`` emitter "
          "(importance-sampled)", minimum=0),
    Param("indirect_vpls", int, -1, "light paths traced for indirect VPLs (instant "
          "radiosity); 0: direct lighting only; -1: chosen from the image size (the "
          "pixels / 4, 4096 to 65536) when ``max_depth`` asks for indirect light, else 0 "
          "(``integrator.stats['indirect_vpls']`` says what was used)", minimum=-1,
          default_text="-1 (auto)"),
    Param("indirect_depth", int, -1, "bounces of indirect light carried by the indirect VPLs; "
          "-1: ``max_depth - 2`` (unbounded ``max_depth``: up to 32, the light paths end "
          "by Russian roulette)", minimum=-1, default_text="-1 (from ``max_depth``)"),
    Param("indirect_clamp", float, 0.05, "minimum distance for indirect VPLs, as a fraction "
          "of the scene's bounding-box diagonal (their geometric term is clamped to "
          "``1/d_min^2``); direct VPLs are unclamped", minimum=0.0),
    Param("vpl_seed", int, 0, "seed of the VPL generation (same seed, same VPLs, in every "
          "process)", minimum=0),
    Param("fresh_vpls", bool, True, "a render of ``spp`` samples is ``spp`` passes of one "
          "sample per pixel; each pass after the first draws its own VPLs (new seed; the "
          "indirect clamp distance shrinks as ``(pass + 1)^(-1/6)``), so the average "
          "converges to the emitters' own light; false: every pass uses pass 0's VPLs "
          "(their exact sum, e.g. to test against). Lights that no pass draws anew (emitter "
          "leaves, point, spot and directional emitters) are pass 0's in every pass, and "
          "then the passes of a camera pass are shaded together"),
)


@dataclass
class VPLOptions:
    """VPL generation parameters (:data:`VPL_PARAMS`; defaults there)."""

    area_vpls: int = VPL_PARAMS["area_vpls"].default
    env_vpls: int = VPL_PARAMS["env_vpls"].default
    #: (the XML's -1 defaults are resolved by :meth:`from_values` and :meth:`resolved`)
    indirect_vpls: int = 0
    indirect_depth: int = 1
    indirect_clamp: float = VPL_PARAMS["indirect_clamp"].default
    vpl_seed: int = VPL_PARAMS["vpl_seed"].default
    fresh_vpls: bool = VPL_PARAMS["fresh_vpls"].default

    #: the indirect clamp distance shrinks over the passes as (pass + 1)^-CLAMP_DECAY
    CLAMP_DECAY = 1.0 / 6.0
    #: indirect bounces of the VPLs' light paths at an unbounded ``max_depth``
    UNBOUNDED_DEPTH = 32

    @classmethod
    def from_values(cls, values: dict, max_depth: int = -1) -> "VPLOptions":
        """The options from a :meth:`Schema.read` of (a schema containing) VPL_PARAMS;
        ``indirect_depth`` -1 becomes ``max_depth - 2``, ``indirect_vpls`` -1 (auto)
        stays -1 for :meth:`resolved` (0 when ``max_depth`` asks for direct light only)."""
        o = cls(**{k: values[k] for k in VPL_PARAMS.names()})
        if o.indirect_depth == -1:
            o.indirect_depth = cls.UNBOUNDED_DEPTH if max_depth < 0 else max(max_depth - 2, 0)
        if o.indirect_vpls == -1 and o.indirect_depth == 0:
            o.indirect_vpls = 0
        o.validate()
        return o

    @staticmethod
    def auto_indirect_vpls(pixels: int) -> int:
        """The indirect light paths of ``indirect_vpls=-1`` for an image of ``pixels``."""
        return int(np.clip(pixels // 4, 4096, 65536))

    def resolved(self, pixels: int) -> "VPLOptions":
        """These options with ``indirect_vpls`` -1 (auto) chosen for an image of ``pixels``."""
        if self.indirect_vpls != -1:
            return self
        o = VPLOptions(**vars(self))
        o.indirect_vpls = self.auto_indirect_vpls(pixels)
        return o

    def for_pass(self, p: int) -> "VPLOptions":
        """The options of pass ``p`` (one sample per pixel each). Pass 0 is these options;
        with ``fresh_vpls`` every later pass has its own seed (new stratified emitter
        samples, new light paths: an average over passes converges to the emitters' own
        integral, where any fixed VPL set stops at its own error) and a smaller indirect
        clamp, ``d_min (p + 1)^(-1/6)``: the clamp's bias (the energy of the paths closer
        than d_min) vanishes as the passes go on, while the largest clamped G grows only
        as ``p^(1/3)``, the schedule of progressive photon mapping's radius (Knaus & Zwicker
        2011, alpha = 2/3), so that no pass's variance explodes."""
        if p == 0 or not self.fresh_vpls:
            return self
        o = VPLOptions(**vars(self))
        o.vpl_seed = (self.vpl_seed * 0x9E3779B1 + p * 0x85EBCA6B + 1) & 0x7FFFFFFF
        o.indirect_clamp = self.indirect_clamp * (p + 1) ** -self.CLAMP_DECAY
        return o

    def validate(self) -> None:
        for p in VPL_PARAMS.params:
            p.check(getattr(self, p.name))
        if self.indirect_vpls > 0 and self.indirect_depth < 1:
            raise ValueError("parameter 'indirect_depth' must be >= 1 when indirect_vpls > 0 "
                             f"(got {self.indirect_depth}; max_depth=2 means direct light "
                             "only)")


@dataclass
class PointLights:
    """Point lights of one kind, as a structure of arrays (one lane per light)."""

    kind: str
    p: "mi.Point3f"            #: position; for ``directional``: unit direction towards the light
    n: "mi.Vector3f"           #: emission normal (``oriented``), zero otherwise
    intensity: "mi.Color3f"    #: RGB intensity (omni: peak intensity before the falloff)
    clamp: "mi.Float"          #: upper limit of the geometric term (inf: unclamped)
    emitter: "mi.UInt32"       #: index into ``scene.emitters()`` of the source emitter
    source: "mi.UInt32"        #: SOURCE_DIRECT or SOURCE_INDIRECT
    emitters_dr: object = None #: ``scene.emitters_dr()`` for the omni falloff

    @property
    def count(self) -> int:
        return dr.width(self.intensity) if dr.width(self.p) > 0 else 0

    def numpy(self) -> dict:
        """Host copies for the tree builder: p, n, intensity (N,3), clamp (N,)."""
        def a3(v):
            return np.stack([np.asarray(v[i], dtype=np.float32) for i in range(3)], axis=1)
        return {"p": a3(self.p), "n": a3(self.n), "intensity": a3(self.intensity),
                "clamp": np.asarray(self.clamp, dtype=np.float32)}


@dataclass
class VPLSet:
    """All VPLs of a scene, one :class:`PointLights` per kind, plus their provenance."""

    lights: dict                     #: kind -> PointLights (kinds without lights are absent)
    scene_diag: float
    clamp_g: float                   #: clamp of the indirect VPLs' geometric term
    counts: dict = field(default_factory=dict)

    @property
    def total(self) -> int:
        return sum(l.count for l in self.lights.values())

    def by_kind(self) -> dict:
        return {k: (self.lights[k].count if k in self.lights else 0) for k in KINDS}


# --------------------------------------------------------------------------- sampling

def _shifted(base: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """The Hammersley set ``base`` ((n,2) float64) shifted (Cranley-Patterson) by each row
    of ``shift`` ((m,2)): (m*n, 2) float32, each shift's points contiguous."""
    pts = (base[None, :, :] + shift[:, None, :]) % 1.0
    return np.minimum(pts, 1.0 - 1e-7).astype(np.float32).reshape(-1, 2)


def _hammersley(n: int) -> np.ndarray:
    """The first ``n`` points of the Hammersley set in [0,1)^2, (n, 2) float64."""
    i = np.arange(n, dtype=np.uint32)
    b = i.copy()  # radical inverse in base 2 (bit reversal)
    b = ((b >> 1) & 0x55555555) | ((b & 0x55555555) << 1)
    b = ((b >> 2) & 0x33333333) | ((b & 0x33333333) << 2)
    b = ((b >> 4) & 0x0F0F0F0F) | ((b & 0x0F0F0F0F) << 4)
    b = ((b >> 8) & 0x00FF00FF) | ((b & 0x00FF00FF) << 8)
    b = (b >> 16) | (b << 16)
    return np.stack([(i.astype(np.float64) + 0.5) / n, b.astype(np.float64) / 2.0**32], axis=1)


def stratified_2d(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` stratified points in [0,1)^2: a randomly shifted Hammersley set."""
    if n == 0:
        return np.zeros((0, 2), np.float32)
    return _shifted(_hammersley(n), rng.random((1, 2)))


def _point2(a: np.ndarray) -> "mi.Point2f":
    return mi.Point2f(mi.Float(a[:, 0]), mi.Float(a[:, 1]))


def _emitter_kind(e) -> str:
    f = e.flags()
    if mi.has_flag(f, mi.EmitterFlags.Surface):
        return "area"
    if mi.has_flag(f, mi.EmitterFlags.DeltaPosition):
        return "point"
    if mi.has_flag(f, mi.EmitterFlags.DeltaDirection):
        return "directional"
    if mi.has_flag(f, mi.EmitterFlags.Infinite):
        return "env"
    return "unknown"


def _np3(v, n: int | None = None) -> np.ndarray:
    """(N,3) host copy of a 3-vector array, broadcasting width-1 arrays to ``n`` lanes."""
    a = np.stack([np.asarray(v[i], dtype=np.float32).reshape(-1) for i in range(3)], axis=1)
    return np.ascontiguousarray(np.broadcast_to(a, (n, 3))) if n is not None else a


def _emitter_key(e, level: int = 0) -> tuple:
    """A key of an emitter that does not depend on the order in which the scene was loaded:
    kind, id, class, bounding box, surface area, sampling weight; ``level`` 1 adds its
    transform, 2 also its radiance at one position / direction (for emitters that the
    previous level leaves equal: :meth:`SceneEmitters.of` asks for them only then)."""
    def nums(v):   # (as np.nan_to_num(posinf=3e38, neginf=-3e38))
        return tuple(0.0 if x != x else 3e38 if x == np.inf else -3e38 if x == -np.inf else x
                     for x in v)
    bb = e.bbox()
    shape = e.get_shape()
    key = (_emitter_kind(e), e.id(), e.class_name(), nums(list(bb.min)), nums(list(bb.max)),
           nums([float(shape.surface_area()[0])]) if shape is not None else (),
           float(e.sampling_weight()))
    if level >= 1:
        key += (nums(np.asarray(e.world_transform().matrix, np.float64).ravel().tolist()),)
    if level >= 2:
        if shape is not None:
            ps, _ = e.sample_position(0.0, mi.Point2f(0.5, 0.5))
            si = mi.SurfaceInteraction3f(ps, dr.zeros(mi.Color0f))
            si.wi = mi.Vector3f(0, 0, 1)
            v = e.eval(si)
        else:
            it = dr.zeros(mi.Interaction3f)
            _, v = e.sample_direction(it, mi.Point2f(0.5, 0.5))
        key += (nums(np.asarray(mi.Color3f(v), np.float64).ravel().tolist()),)
    return key


def emitter_order(scene: "mi.Scene") -> list:
    """Indices into ``scene.emitters()`` in an order that is the same in every process.

    ``mi.load_file`` loads in parallel, so ``scene.emitters()`` comes back in a different
    order from one process to the next; everything seeded iterates the emitters in this
    order instead (emitters equal in every key are interchangeable)."""
    return SceneEmitters.of(scene).order.tolist()


@dataclass
class SceneEmitters:
    """What VPL generation needs of a scene's emitters, read once per scene (the emitters
    do not change between passes): their process-independent order (:func:`emitter_order`),
    kinds, sampling weights and boxes, and the VPLs that use no random number (point,
    spot and directional emitters: the same in every pass). With it, a pass draws the VPLs
    of all the emitters of a kind in one vectorized call (:func:`generate_vpls`)."""

    order: np.ndarray        #: emitter indices in the process-independent order
    kind: np.ndarray         #: kind per emitter index (:func:`_emitter_kind`)
    weight: np.ndarray       #: ``sampling_weight()`` per emitter index
    lo: np.ndarray           #: (E,3) box of each emitter with a shape (zeros otherwise)
    hi: np.ndarray
    fixed: dict              #: kind -> (p, n, I, emitter) of the seedless VPLs, in order
    emitters_dr: object      #: ``scene.emitters_dr()``
    #: per emitter index: its shape is sampled by area (not a sphere, which Mitsuba samples
    #: by its solid angle)
    by_area: np.ndarray = None
    #: per emitter index: an ``envmap`` (whose rays :func:`light_rays` starts anew)
    envmap: np.ndarray = None

    @classmethod
    def of(cls, scene: "mi.Scene") -> "SceneEmitters":
        emitters = scene.emitters()
        E = len(emitters)
        if E == 0:
            raise ValueError("the scene has no emitters: add an area, point, spot, directional, "
                             "envmap or constant emitter")
        keys = [_emitter_key(e) for e in emitters]
        for level in (1, 2):   # more of the emitters that tie (equal keys are interchangeable)
            if len(set(keys)) == len(keys):
                break
            count = {}
            for k in keys:
                count[k] = count.get(k, 0) + 1
            keys = [_emitter_key(e, level) if count[k] > 1 else k
                    for k, e in zip(keys, emitters)]
        order = np.array(sorted(range(E), key=lambda i: keys[i]), np.int64)
        kind = np.array([k[0] for k in keys])
        bad = np.flatnonzero(kind == "unknown")
        if bad.size:
            e = emitters[bad[0]]
            raise ValueError(f"emitter {bad[0]} ({e.class_name()}, id {e.id()!r}) is of a kind "
                             "lightcuts_mi cannot convert to VPLs; accepted: area, point, spot, "
                             "directional, envmap, constant")
        weight = np.array([k[6] for k in keys], np.float64)
        lo = np.zeros((E, 3), np.float32)
        hi = np.zeros((E, 3), np.float32)
        for i, k in enumerate(keys):
            if k[5]:                            # (a shape's surface area: it has one)
                lo[i], hi[i] = k[3], k[4]
        shapes = [e.get_shape() for e in emitters]
        by_area = np.array([s is not None and s.class_name() != "Sphere" for s in shapes])
        envmap = np.array([e.class_name() == "EnvironmentMapEmitter" for e in emitters])
        self = cls(order, kind, weight, lo, hi, {}, scene.emitters_dr(), by_area, envmap)
        self.fixed = self._fixed(scene, emitters)
        return self

    def in_order(self, kind: str) -> np.ndarray:
        """The indices of the emitters of ``kind``, in :attr:`order`."""
        return self.order[self.kind[self.order] == kind]

    def ptrs(self, index: np.ndarray) -> "mi.EmitterPtr":
        """The emitters of ``index`` (indices into ``scene.emitters()``) as one array."""
        return dr.gather(mi.EmitterPtr, self.emitters_dr, u32(index))

    def _fixed(self, scene, emitters: list) -> dict:
        """The point/spot and directional VPLs (no random numbers: once per scene)."""
        out = {}
        center = scene.bbox().center()
        pts = self.in_order("point")
        if pts.size:
            # Peak intensity: the emitter's own sample_direction from a point on its axis at
            # distance 1 (weight = I * falloff / d^2, falloff = 1 on the axis).
            m = pts.size
            ep = self.ptrs(pts)
            ps, _ = ep.sample_position(0.0, mi.Point2f(0.5, 0.5))
            to_world = np.stack([np.asarray(emitters[i].world_transform().matrix,
                                            np.float64).reshape(4, 4) for i in pts])
            axis = to_world[:, :3, 2].astype(np.float32)     # the local z axis
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            it = dr.zeros(mi.Interaction3f, m)
            it.p = ps.p + vec3(mi.Vector3f, axis)
            ds, w = ep.sample_direction(it, mi.Point2f(0.5, 0.5))
            p = _np3(mi.Point3f(ds.p), m)
            out["point"] = (p, np.zeros_like(p), _np3(mi.Color3f(w) * dr.square(ds.dist), m), pts)
        dirs = self.in_order("directional")
        if dirs.size:
            m = dirs.size
            it = dr.zeros(mi.Interaction3f, m)
            it.p = mi.Point3f(center)
            ds, w = self.ptrs(dirs).sample_direction(it, mi.Point2f(0.5, 0.5))
            d = _np3(ds.d, m)
            out["directional"] = (d, np.zeros_like(d), _np3(mi.Color3f(w), m), dirs)
        return out


def generate_vpls(scene: "mi.Scene", opts: VPLOptions,
                  emitters: SceneEmitters | None = None) -> VPLSet:
    """Convert every emitter of ``scene`` (and, optionally, indirect light) to VPLs.

    ``emitters``: the scene's :class:`SceneEmitters` (read here when not given; a caller
    that renders several passes keeps it). The emitters of a kind are sampled together, in
    one call over an array of emitters, never one call per emitter; the random numbers are
    drawn per emitter in the emitters' process-independent order, so a seed gives the same
    VPLs in every process."""
    if opts.indirect_vpls < 0:
        raise ValueError("parameter 'indirect_vpls': -1 (auto) is chosen per image by the "
                         "integrators; resolve it first (VPLOptions.resolved(pixels)) or give "
                         "a count >= 0")
    opts.validate()
    em = emitters if emitters is not None else SceneEmitters.of(scene)
    rng = np.random.default_rng(opts.vpl_seed)
    bbox = scene.bbox()
    diag = float(dr.norm(bbox.max - bbox.min)) if bbox.valid() else 1.0
    center = bbox.center()
    counts = {"area": 0, "point": 0, "env": 0, "directional": 0, "indirect": 0}
    # blocks: kind -> list of (p, n, I, clamp, emitter, source) of equal length each
    blocks = {k: [] for k in KINDS}

    # One random shift per area / environment emitter that draws VPLs, in emitter order
    # (the stream of one rng.random(2) per such emitter).
    kind_o = em.kind[em.order]
    draws = ((kind_o == "area") & (opts.area_vpls > 0)) | ((kind_o == "env") & (opts.env_vpls > 0))
    shift = np.zeros((em.order.size, 2))
    shift[draws] = rng.random((int(draws.sum()), 2))
    rank = np.empty(em.kind.size, np.int64)      # emitter index -> position in the order
    rank[em.order] = np.arange(em.order.size)

    def sampled(kind, n):
        """The emitters of ``kind`` that draw ``n`` VPLs each, as an array repeated per VPL,
        their indices and the shifted stratified samples (one block per emitter)."""
        idx = em.in_order(kind)
        u = _shifted(_hammersley(n), shift[rank[idx]])
        return em.ptrs(np.repeat(idx, n)), np.repeat(idx, n), _point2(u)

    n_s = opts.area_vpls
    if n_s and em.in_order("area").size:
        ep, idx, u = sampled("area", n_s)
        m = idx.size
        ps, w = ep.sample_position(0.0, u)
        si = mi.SurfaceInteraction3f(ps, dr.zeros(mi.Color0f))
        si.wi = mi.Vector3f(0, 0, 1)  # local frame: the emitting side
        L = mi.Color3f(ep.eval(si)) * w / n_s
        dr.eval(ps.p, ps.n, L)   # one kernel: its code holds every emitter's
        blocks["oriented"].append((_np3(ps.p, m), _np3(ps.n, m), _np3(L, m), np.inf, idx,
                                   SOURCE_DIRECT))
        counts["area"] += m
    if "point" in em.fixed:
        p, n, I, idx = em.fixed["point"]
        blocks["omni"].append((p, n, I, np.inf, idx, SOURCE_DIRECT))
        counts["point"] += idx.size
    directional = []
    n_s = opts.env_vpls
    if n_s and em.in_order("env").size:
        ep, idx, u = sampled("env", n_s)
        m = idx.size
        it = dr.zeros(mi.Interaction3f, m)
        it.p = mi.Point3f(center)
        ds, w = ep.sample_direction(it, u)
        w = mi.Color3f(w) / n_s
        dr.eval(ds.d, w)
        d = _np3(ds.d, m)
        directional.append((d, np.zeros_like(d), _np3(w, m), idx))
        counts["env"] += m
    if "directional" in em.fixed:
        directional.append(em.fixed["directional"])
        counts["directional"] += em.fixed["directional"][3].size
    if directional:   # environment and directional emitters interleaved in emitter order
        p, n, I, idx = (np.concatenate(x) for x in zip(*directional))
        s = np.argsort(rank[idx], kind="stable")
        blocks["directional"].append((p[s], n[s], I[s], np.inf, idx[s], SOURCE_DIRECT))

    clamp_g = float(np.inf)
    if opts.indirect_vpls > 0:
        d_min = opts.indirect_clamp * diag
        clamp_g = float(1.0 / d_min**2) if d_min > 0 else float(np.inf)
        ind = _indirect_vpls(scene, opts, rng, em)
        if ind is not None:
            p, n, I, ems = ind
            blocks["oriented"].append((p, n, I, clamp_g, ems, SOURCE_INDIRECT))
            counts["indirect"] = p.shape[0]

    lights = {}
    for k in KINDS:
        pl = _concat(k, blocks[k], em.emitters_dr)
        if pl is not None:
            lights[k] = pl
    if not lights:
        raise ValueError("the scene's emitters produced no VPL with non-zero power (check the "
                         "area_vpls/env_vpls counts and the emitters' radiance)")
    return VPLSet(lights=lights, scene_diag=diag, clamp_g=clamp_g, counts=counts)


def _concat(kind: str, blocks: list, emitters_dr) -> PointLights | None:
    """The blocks of one kind as :class:`PointLights`, without lights of no power."""
    if not blocks:
        return None
    cat = lambda i: np.concatenate([b[i] for b in blocks], axis=0)  # noqa: E731
    p, n, I = cat(0), cat(1), cat(2)
    full = lambda i, dt: np.concatenate([np.broadcast_to(np.asarray(b[i], dt), len(b[0]))  # noqa: E731
                                         for b in blocks])
    keep = np.isfinite(I).all(axis=1) & (I.max(axis=1) > 0) & np.isfinite(p).all(axis=1)
    if not keep.any():
        return None
    return PointLights(
        kind=kind, p=vec3(mi.Point3f, p[keep]), n=vec3(mi.Vector3f, n[keep]),
        intensity=vec3(mi.Color3f, I[keep]), clamp=from_numpy(mi.Float, full(3, np.float32)[keep]),
        emitter=u32(full(4, np.uint32)[keep]), source=u32(full(5, np.uint32)[keep]),
        emitters_dr=emitters_dr if kind == "omni" else None)


def light_rays(scene: "mi.Scene", em: SceneEmitters, index: "mi.UInt32", u: "mi.Float",
               u_pos: "mi.Point2f", u_dir: "mi.Point2f") -> tuple:
    """Rays leaving the emitters ``index`` (indices into ``scene.emitters()``) and their flux
    (``emitter.sample_ray``; ``u``: the wavelength sample, ``u_pos``/``u_dir``: the spatial and
    directional samples).

    Environment emitters' rays start anew on the disk perpendicular to their world direction.
    Mitsuba's ``envmap.sample_ray`` (3.9.1) puts the disk perpendicular to the direction in
    the map's *local* frame, so with a rotating ``to_world`` the disk, seen along the ray, is
    foreshortened by the cosine between the two directions while the weight is still that of
    the whole disk (``pi r^2 / pdf``): the light paths carry too much flux, without bound as
    the two directions become orthogonal (1.8x on a plane under the living room's sky).
    The disk, its radius and the weight are Mitsuba's; only the origin is recomputed
    (``constant`` draws its rays another way, correctly, and keeps them)."""
    emitter = dr.gather(mi.EmitterPtr, em.emitters_dr, index)
    ray, flux = emitter.sample_ray(0.0, u, u_pos, u_dir, True)
    if em.envmap.any() and scene.bbox().valid():
        is_env = dr.gather(mi.Bool, from_numpy(mi.Bool, em.envmap), index)
        sphere = scene.bbox().bounding_sphere()
        radius = dr.maximum(mi.math.RayEpsilon, sphere.radius * (1.0 + mi.math.RayEpsilon))
        offset = mi.warp.square_to_uniform_disk_concentric(u_pos)
        perpendicular = mi.Frame3f(ray.d).to_world(mi.Vector3f(offset.x, offset.y, 0.0))
        origin = mi.Point3f(sphere.center) + (perpendicular - ray.d) * radius
        ray.o = dr.select(is_env, origin, ray.o)
    return ray, mi.Color3f(flux)


#: BSDF samples that estimate an indirect VPL's reflectance (:func:`albedo`)
ALBEDO_SAMPLES = 4


def albedo(bsdf: "mi.BSDFPtr", si: "mi.SurfaceInteraction3f", sampler: "mi.Sampler",
           active=True) -> "mi.Color3f":
    """The share of the light arriving from ``si.wi`` that the smooth reflection lobes send
    back, estimated by :data:`ALBEDO_SAMPLES` BSDF samples of those lobes: an indirect VPL's
    reflectance ``rho`` (its intensity ``flux * rho / pi``).

    The VPL re-emits that light diffusely, so the light it adds is the surface's: its
    diffuse reflectance alone would count a coating's whole texture (rough plastic: 0.8 of
    which ~0.6 leaves diffusely) and lose its glossy share. Delta and transmission lobes are
    left to the light path, which continues through them to deposit the light where it lands.
    A one-sided BSDF hit from behind gives 0."""
    ctx = mi.BSDFContext(mi.TransportMode.Importance,
                         mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection)
    rho = mi.Color3f(0.0)
    for _ in range(ALBEDO_SAMPLES):
        _, w = bsdf.sample(ctx, si, sampler.next_1d(active), sampler.next_2d(active), active)
        rho += mi.Color3f(w)
    return dr.select(active, rho / ALBEDO_SAMPLES, 0.0)


def _indirect_vpls(scene, opts: VPLOptions, rng, em: SceneEmitters):
    """Instant radiosity: trace light paths and deposit a VPL at each non-delta hit.

    The paths start as in ``scene.sample_emitter_ray`` (an emitter chosen by its sampling
    weight, then its ``sample_ray``), but the emitter is chosen among the emitters in the
    process-independent order (:attr:`SceneEmitters.order`), so a seed gives the same paths in
    every process."""
    m = opts.indirect_vpls
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(int(rng.integers(0, 2**31 - 1)), m)
    dist = mi.DiscreteDistribution(from_numpy(mi.Float, em.weight[em.order].astype(np.float32)))
    k, u, pick_w = dist.sample_reuse_pmf(sampler.next_1d())
    index = dr.gather(mi.UInt32, u32(em.order), k)
    ray, flux = light_rays(scene, em, index, u, sampler.next_2d(), sampler.next_2d())
    flux = flux / pick_w / m
    # every kernel that holds a call over the emitters or BSDFs holds each instance's code:
    # evaluate what the calls give at once, never re-traced by later reads
    dr.eval(ray, flux)
    beta = mi.Float(1.0)  # throughput relative to the emitted flux, for Russian roulette
    active = mi.Bool(True)
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    out = []
    for depth in range(opts.indirect_depth):
        si = scene.ray_intersect(ray, active)
        active &= si.is_valid()
        bsdf = si.bsdf(ray)
        smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        side = dr.sign(mi.Frame3f.cos_theta(si.wi))
        rho = albedo(bsdf, si, sampler, active & smooth)
        I = flux * rho * dr.inv_pi
        store = active & smooth & (dr.max(I) > 0)
        n = mi.Vector3f(si.sh_frame.n) * side
        dr.eval(si, n, I, store)
        idx = dr.compress(store)
        if dr.width(idx) > 0:
            g = lambda v, T: dr.gather(T, v, idx)  # noqa: E731
            n = g(n, mi.Vector3f)
            k = dr.width(idx)
            out.append((_np3(g(si.p, mi.Point3f), k), _np3(n, k), _np3(g(I, mi.Color3f), k)))
        if depth + 1 == opts.indirect_depth:
            break
        bs, w = bsdf.sample(ctx, si, sampler.next_1d(active), sampler.next_2d(active), active)
        w = mi.Color3f(w)
        flux *= w
        beta *= dr.max(w)
        q = dr.minimum(beta, 0.95)
        survive = sampler.next_1d(active) < q
        flux = dr.select(survive, flux / q, 0.0)
        beta = dr.select(survive, beta / q, 0.0)
        active &= survive & (dr.max(flux) > 0)
        ray = si.spawn_ray(si.to_world(bs.wo))
        dr.eval(ray, flux, beta, active)
    if not out:
        return None
    p = np.concatenate([o[0] for o in out])
    return p, np.concatenate([o[1] for o in out]), np.concatenate([o[2] for o in out]), \
        np.zeros(p.shape[0], np.uint32)


# ---------------------------------------------------------------------- evaluation

def geometry(lights: PointLights, j: "mi.UInt32", x: "mi.Point3f", active=True):
    """Direction, distance and geometric term of lights ``j`` at receivers ``x``.

    Returns ``(wi, dist, G)``: ``wi`` the unit direction from x towards the light, ``dist`` the
    distance (inf for directional lights), ``G`` the clamped geometric term described in the
    module docstring. One lane per (receiver, light) pair.
    """
    kind = lights.kind
    p = dr.gather(mi.Point3f, lights.p, j, active)
    if kind == "directional":
        return mi.Vector3f(p), mi.Float(dr.inf), mi.Float(1.0)
    d = p - x
    dist2 = dr.squared_norm(d)
    dist = dr.sqrt(dist2)
    wi = d / dist
    if kind == "oriented":
        n = dr.gather(mi.Vector3f, lights.n, j, active)
        G = dr.maximum(-dr.dot(n, wi), 0.0) / dist2
    else:  # omni: the emitter's own falloff (1 for point lights)
        em = dr.gather(mi.EmitterPtr, lights.emitters_dr,
                       dr.gather(mi.UInt32, lights.emitter, j, active), active)
        it = dr.zeros(mi.Interaction3f)
        it.p = x
        ds, w = em.sample_direction(it, mi.Point2f(0.5, 0.5), active)
        I = dr.gather(mi.Color3f, lights.intensity, j, active)
        G = dr.select(dr.mean(I) > 0, dr.mean(mi.Color3f(w)) / dr.mean(I), 0.0)
    clamp = dr.gather(mi.Float, lights.clamp, j, active)
    G = dr.minimum(G, clamp)
    return wi, dist, dr.select(active & (dist2 > 0), G, 0.0)


def shadow_ray(it: "mi.Interaction3f", lights: PointLights, wi, dist) -> "mi.Ray3f":
    """The shadow ray from receiver ``it`` towards a light at direction ``wi``/distance ``dist``."""
    if lights.kind == "directional":
        return it.spawn_ray(wi)
    return it.spawn_ray_to(it.p + wi * dist)
