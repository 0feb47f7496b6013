"""The material table: every BSDF of the scene read once on the host and classified into a
bound recipe per side (:class:`Lobe`: a diffuse part, microfacet lobes :class:`Spec`
whose parameters are :class:`Param` constants or textures, a bump frame, a principled
recipe), one row per (BSDF, side) (:class:`MaterialTable`, :func:`build_material_table`).
The families and how each is bounded: :mod:`lightcuts_mi.bounds.material_bounds`.

Fallback rule: any BSDF outside those families (unknown class, e.g. ``hair``, ``measured``, or a blend
containing ``principled``) gets ``+inf`` -- the cut search then refines it to exact leaves -- and its class name
(the innermost unbounded one for composites) is recorded in ``MaterialTable.unbounded`` so the
integrator can warn.  Exception: a BSDF whose flags hold only
diffuse reflection is bounded like ``diffuse`` (measured ``k``, ``tau = 1``) *if* it passes a
Lambertian check at table build time (4096 random uv/wi/wo: ``eval <= k cos_o``); otherwise it
is unbounded too.  Never a silent zero: points
whose BSDF id is not in the table are unbounded; only points with no surface (id 0) or inactive
lanes get 0.  Textured ``alpha``/``specular_reflectance`` are evaluated per shading point with the
texture itself (exact, so no conservative guess is needed).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import drjit as dr
import mitsuba as mi

#: microfacet distribution of a table slot (``MaterialTable.dist``, ``slots[..]["dist"]``)
DIST_NONE, DIST_BECKMANN, DIST_GGX = 0, 1, 2
DIST_GTR1 = 3            # principled clearcoat: k D_GTR1(H) cos_o (second reflection slot)
DIST_GGX_MIRROR = 4      # principledthin transmission: a GGX reflection lobe of the mirrored wi


class _ChildCollector(mi.TraversalCallback):
    """Collects the (name -> value/object) pairs an object exposes through traverse()."""

    def __init__(self):
        super().__init__()
        self.items: dict[str, Any] = {}

    def put(self, name, value, flags=None, *args):  # noqa: D401 - mitsuba callback
        self.items[name] = value

    def put_object(self, name, value, flags=None, *args):
        self.items[name] = value

    def put_value(self, name, value, flags=None, *args):
        self.items[name] = value


def children(obj) -> dict[str, Any]:
    """The children a Mitsuba object (BSDF, texture, shape) exposes through ``traverse()``,
    by name: objects as they are, plain values (passed as capsules) read via
    ``mi.traverse``."""
    cb = _ChildCollector()
    obj.traverse(cb)
    items = cb.items
    if any(type(v).__name__ == "PyCapsule" for v in items.values()):
        params = mi.traverse(obj)
        for k, v in list(items.items()):
            if type(v).__name__ == "PyCapsule":
                items[k] = params[k] if k in params.keys() else None
    return items


@dataclass
class Param:
    """A BSDF parameter: a constant (float / 3-tuple) or a texture evaluated per point."""
    const: Any = None
    texture: Any = None


def _read_param(value, default, channels: int) -> Param:
    """Turn a traverse() child (float, Float, texture object) into a Param."""
    if value is None:
        return Param(const=default)
    if isinstance(value, (int, float)):
        v = float(value)
        return Param(const=v if channels == 1 else (v,) * 3)
    if isinstance(value, mi.Texture):
        items = children(value)
        if set(items.keys()) == {"value"}:      # uniform / srgb constant textures
            return _read_param(items["value"], default, channels)
        return Param(texture=value)
    # Dr.Jit array of width 1 (Float or Color3f)
    arr = dr.ravel(value) if dr.is_array_v(value) else value
    flat = [float(a) for a in (arr.numpy() if hasattr(arr, "numpy") else [arr])]
    if channels == 1:
        return Param(const=float(flat[0]) if len(flat) == 1 else max(flat))
    if len(flat) == 1:
        return Param(const=(flat[0],) * 3)
    return Param(const=tuple(flat[:3]))


@dataclass
class Spec:
    """One microfacet lobe: reflection, or (``trans``) transmission through the surface."""
    dist: int
    alpha_u: Param
    alpha_v: Param
    eta: float = 0.0       # reflection: Fresnel eta (0: F <= 1); transmission: relative eta
    spec: Param = field(default_factory=lambda: Param(const=(1.0, 1.0, 1.0)))
    scale: float = 1.0     # upper bound of the blend / mask weight in front of the lobe
    trans: bool = False


@dataclass
class Lobe:
    """Bound recipe for one side of one BSDF: diffuse part + microfacet lobes (+ bump frame)."""
    kind: str = "zero"                 # 'zero' | 'bounded' | 'unbounded'
    has_diffuse: bool = False
    tau: float = 1.0
    specs: list = field(default_factory=list)
    bump: Any = None                   # BumpMap / NormalMap whose perturbed frame the row uses
    mirror: bool = False               # bump reached through twosided's back (wi.z mirrored)
    name: str = ""
    principled: Any = None             # (bsdf, thin, side): coefficients computed per point
    pscale: float = 1.0                # weight upper bound in front of a principled recipe

    def _slot(self, trans: bool, i: int):
        s = [p for p in self.specs if p.trans == trans]
        return s[i] if i < len(s) else None

    @property
    def mirror_alpha(self) -> float:
        """The widest roughness of this side if it is only untextured microfacet lobes
        (a rough mirror or glass: ``roughconductor``, ``roughdielectric``), else +inf."""
        if (self.kind != "bounded" or self.has_diffuse or self.bump is not None
                or self.principled is not None or not self.specs
                or any(p.texture is not None for s in self.specs
                       for p in (s.alpha_u, s.alpha_v))):
            return math.inf
        return max(max(float(s.alpha_u.const), float(s.alpha_v.const)) for s in self.specs)

    @property
    def dist(self) -> int:
        s = self._slot(False, 0)
        return s.dist if (s is not None and self.kind == "bounded") else DIST_NONE

#: a row's microfacet slots as (trans, index): reflection lobe 1, reflection lobe 2,
#: transmission lobe
_SLOT_SPEC = ((False, 0), (False, 1), (True, 0))


@dataclass
class MaterialTable:
    """Per-scene bound recipes, one row per (BSDF, side): row 2*i + (wi below the surface).

    Rows 0/1: no surface (zero); rows 2/3: BSDF id not in the table (unbounded).
    ``lut[registry id] = i``; ``unbounded``: class names bounded by +inf.
    ``dist``..``spec``: first reflection lobe; ``slots``: the same arrays for the second
    reflection lobe and the transmission lobe (only when ``extended``).
    """
    lut: Any
    has_diffuse: Any
    tau: Any
    dist: Any
    alpha_u: Any
    alpha_v: Any
    eta: Any
    spec: Any
    unbounded_row: Any
    lobes: list
    names: list
    unbounded: list
    textured: list                     # (row, lobe) with at least one texture parameter
    extended: bool = False             # second lobe / transmission / bump rows present
    slots: list = field(default_factory=list)     # [slot 1, slot 2] dicts of arrays
    textured_slots: list = field(default_factory=list)   # (row, slot, Spec) textured
    bumps: list = field(default_factory=list)     # (row, BumpMap/NormalMap, mirrored)
    principled: list = field(default_factory=list)  # (row, bsdf, thin, side, weight bound)
    #: per row, the widest roughness of a side made only of untextured microfacet lobes
    #: (no diffuse part, bump or principled recipe), +inf otherwise: what
    #: :func:`~lightcuts_mi.bounds.material_bounds.near_mirror` compares with its alpha
    mirror_alpha: Any = None


def _distribution(bsdf) -> int:
    m = re.search(r"distribution\s*=\s*(\w+)", str(bsdf))
    if m is None:
        raise ValueError(f"cannot read the microfacet distribution of {bsdf.class_name()}")
    d = m.group(1).lower()
    if d == "ggx":
        return DIST_GGX
    if d == "beckmann":
        return DIST_BECKMANN
    raise ValueError(f"unknown microfacet distribution {d!r} in {bsdf.class_name()}")


def _probe_si(n: int, seed: int = 7):
    """A dummy SurfaceInteraction3f (z-up frame, random uv) for build-time probes."""
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    rng = mi.PCG32(size=n, initstate=seed)
    si.uv = mi.Point2f(rng.next_float32(), rng.next_float32())
    si.p = mi.Point3f(si.uv.x, si.uv.y, 0.0)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.dp_du = mi.Vector3f(1, 0, 0)
    si.dp_dv = mi.Vector3f(0, 1, 0)
    return si, rng


def diffuse_context():
    """A BSDFContext restricted to the diffuse reflection lobe: the probe that measures a
    BSDF's diffuse coefficient ``k`` (here at table build time, per point in
    :func:`~lightcuts_mi.bounds.material_bounds.point_material`)."""
    ctx = mi.BSDFContext()
    ctx.type_mask = mi.BSDFFlags.DiffuseReflection
    return ctx


def _measure_tau(bsdf) -> float:
    """max over cos_o of (diffuse eval(wi=n, wo) / cos_o) / (diffuse eval(wi=n, wo=n))."""
    mus = [1e-4] + [k / 63.0 for k in range(1, 64)] + [(k + 0.5) / 1024.0 for k in range(1024)]
    m = len(mus)
    si, _ = _probe_si(m)
    si.wi = mi.Vector3f(0, 0, 1)
    mu = mi.Float(mus)
    wo = mi.Vector3f(dr.safe_sqrt(1 - dr.square(mu)), 0.0, mu)
    ctx = diffuse_context()
    v = bsdf.eval(ctx, si, wo)
    v0 = bsdf.eval(ctx, si, mi.Vector3f(0, 0, 1))
    ratio = (v[0] / mu) / v0[0]
    tau = float(dr.max(ratio)[0])
    if not math.isfinite(tau) or tau <= 0:
        raise ValueError(f"transmittance probe failed for {bsdf.class_name()}")
    return max(1.0, tau) * (1 + 1e-4)


def _is_lambertian(bsdf) -> bool:
    """Build-time check that eval <= k * cos_o, k measured at wo = n (as point_material does)."""
    n = 4096
    try:
        si, rng = _probe_si(n, seed=11)

        def rand_dir():
            return mi.warp.square_to_uniform_sphere(mi.Point2f(rng.next_float32(),
                                                               rng.next_float32()))
        si.wi = rand_dir()
        wo = rand_dir()
        s = dr.mulsign(mi.Float(1.0), si.wi.z)
        k = mi.Color3f(bsdf.eval(diffuse_context(), si, mi.Vector3f(0, 0, s)))
        v = mi.Color3f(bsdf.eval(mi.BSDFContext(), si, wo))
        bound = k * dr.maximum(wo.z * s, 0.0) * 1.001 + 1e-7
        ok = dr.all(dr.all((v <= bound) & dr.isfinite(v) & dr.isfinite(k)), axis=None)
        return bool(ok)
    except Exception:  # any failure to evaluate: not provably Lambertian
        return False



def _const_weight(tex_or_value, default: float) -> tuple[float, float]:
    """(upper bound of 1 - w, upper bound of w) for a blend weight / opacity in [0, 1]."""
    p = _read_param(tex_or_value, default, 1)
    if p.texture is None:
        w = min(max(float(p.const), 0.0), 1.0)
        return 1.0 - w, w
    try:                                          # bitmaps know their maximum
        wmax = min(max(float(p.texture.max()), 0.0), 1.0)
    except Exception:
        wmax = 1.0
    return 1.0, wmax


def _scaled(lb: Lobe, s: float) -> Lobe:
    return Lobe(kind=lb.kind, has_diffuse=lb.has_diffuse, tau=lb.tau,
                 specs=[Spec(**{**p.__dict__, "scale": p.scale * s}) for p in lb.specs],
                 bump=lb.bump, mirror=lb.mirror, name=lb.name, principled=lb.principled,
                 pscale=lb.pscale * s)


def _combine(parts, name: str) -> Lobe:
    """Sum of weighted recipes [(lobe, weight upper bound)] (blendbsdf)."""
    parts = [(lb, w) for lb, w in parts if w > 0 and lb.kind != "zero"]
    if any(lb.kind == "unbounded" for lb, _ in parts):
        return Lobe(kind="unbounded", name=name)
    if not parts:
        return Lobe(kind="zero", name=name)
    bumps = {(id(lb.bump), lb.mirror) if lb.bump is not None else None for lb, _ in parts}
    if len(bumps) > 1:                            # two different shading frames: not supported
        return Lobe(kind="unbounded", name=name)
    if any(lb.principled is not None for lb, _ in parts):
        if len(parts) > 1:     # principled + another lobe: slots full, probe polluted
            return Lobe(kind="unbounded", name=name)
        return _scaled(parts[0][0], parts[0][1])
    diff = [lb for lb, _ in parts if lb.has_diffuse]
    out = Lobe(kind="bounded", has_diffuse=bool(diff),
                tau=max([lb.tau for lb in diff], default=1.0), bump=parts[0][0].bump,
                mirror=parts[0][0].mirror, name=name)
    for lb, w in parts:
        out.specs += _scaled(lb, w).specs
    return out


def _merge_specs(lb: Lobe) -> Lobe:
    """Fold lobes into the table's slots (2 reflection, 1 transmission); identical constant
    lobes are summed; more lobes than slots: unbounded."""
    if lb.kind != "bounded":
        return lb
    merged: list = []
    for p in lb.specs:
        for q in merged:
            same = (q.trans == p.trans and q.dist == p.dist and q.eta == p.eta
                    and all(x.texture is None for x in (p.alpha_u, p.alpha_v, p.spec,
                                                         q.alpha_u, q.alpha_v, q.spec))
                    and q.alpha_u.const == p.alpha_u.const and q.alpha_v.const == p.alpha_v.const)
            if same:
                q.spec = Param(const=tuple(a * q.scale + b * p.scale for a, b in
                                            zip(q.spec.const, p.spec.const)))
                q.scale = 1.0
                break
        else:
            merged.append(Spec(**p.__dict__))
    lb.specs = merged
    if sum(not p.trans for p in merged) > 2 or sum(p.trans for p in merged) > 1:
        return Lobe(kind="unbounded", name=lb.name)
    return lb


def _alpha_uv(ch):
    au = ch.get("alpha_u", ch.get("alpha"))
    av = ch.get("alpha_v", au)
    return _read_param(au, 0.1, 1), _read_param(av, 0.1, 1)


def _classify(bsdf, depth: int = 0) -> tuple[Lobe, Lobe]:
    """(front lobe, back lobe) bound recipes for one BSDF (recursive for composites)."""
    f, b = _classify_raw(bsdf, depth)
    return _merge_specs(f), _merge_specs(b)


def _classify_raw(bsdf, depth: int) -> tuple[Lobe, Lobe]:
    cname = bsdf.class_name()
    flags = int(bsdf.flags())
    F = mi.BSDFFlags
    smooth = int(F.DiffuseReflection | F.GlossyReflection | F.DiffuseTransmission
                 | F.GlossyTransmission)
    zero = Lobe(kind="zero", name=cname)
    unb = Lobe(kind="unbounded", name=cname)
    if depth > 8:
        return unb, unb
    if flags & smooth == 0:
        return zero, zero                                 # delta / null lobes only: M = 0
    ch = children(bsdf)
    if cname.startswith("TwoSided"):
        b0 = ch.get("brdf_0")
        b1 = ch.get("brdf_1", b0)
        if b0 is None:
            return unb, unb
        front, back = _classify(b0, depth + 1)[0], _classify(b1, depth + 1)[0]
        if back.kind == "bounded" and back.bump is not None:
            back = _scaled(back, 1.0)
            back.mirror = True
        return front, back
    if cname == "MaskBSDF":
        nested = ch.get("nested_bsdf")
        if nested is None:
            return unb, unb
        w = _const_weight(ch.get("opacity"), 0.5)[1]
        return tuple(_combine([(lb, w)], lb.name) for lb in _classify(nested, depth + 1))
    if cname == "BlendBSDF":
        b0, b1 = ch.get("bsdf_0"), ch.get("bsdf_1")
        if b0 is None or b1 is None:
            return unb, unb
        w0, w1 = _const_weight(ch.get("weight"), 0.5)
        s0, s1 = _classify(b0, depth + 1), _classify(b1, depth + 1)
        return (_combine([(s0[0], w0), (s1[0], w1)], cname),
                _combine([(s0[1], w0), (s1[1], w1)], cname))
    if cname in ("BumpMap", "NormalMap"):
        nested = ch.get("nested_bsdf")
        if nested is None:
            return unb, unb
        out = []
        for lb in _classify(nested, depth + 1):
            if lb.kind == "bounded":
                if lb.bump is not None:                   # nested bump maps: not supported
                    lb = Lobe(kind="unbounded", name=cname)
                else:
                    lb = Lobe(kind="bounded", has_diffuse=lb.has_diffuse, tau=lb.tau,
                               specs=lb.specs, bump=bsdf, name=lb.name,
                               principled=lb.principled, pscale=lb.pscale)
            out.append(lb)
        return tuple(out)
    if cname == "SmoothDiffuse":
        return Lobe(kind="bounded", has_diffuse=True, tau=1.0, name=cname), zero
    if cname == "SmoothPlastic":
        eta = float(ch["eta"])
        clone = mi.load_dict({"type": "plastic", "int_ior": eta, "ext_ior": 1.0})
        return Lobe(kind="bounded", has_diffuse=True, tau=_measure_tau(clone), name=cname), zero
    if cname == "RoughPlastic":
        eta = _read_param(ch.get("eta"), 1.5, 1).const
        alpha = _read_param(ch.get("alpha"), 0.1, 1).const
        dist = _distribution(bsdf)
        clone = mi.load_dict({"type": "roughplastic", "int_ior": eta, "ext_ior": 1.0,
                              "alpha": alpha,
                              "distribution": "ggx" if dist == DIST_GGX else "beckmann"})
        spec = Spec(dist=dist, alpha_u=Param(const=alpha), alpha_v=Param(const=alpha),
                     eta=eta, spec=_read_param(ch.get("specular_reflectance"), (1.0,) * 3, 3))
        return Lobe(kind="bounded", has_diffuse=True, tau=_measure_tau(clone), specs=[spec],
                     name=cname), zero
    if cname == "PolarizedPlastic":
        # RGB mode: diffuse (1-F(cos_i))(1-F(cos_o)) rho/pi cos_o -> tau <= 1 (F(cos_o) >= F(1));
        # specular F D G S / (4 cos_i) with the dielectric F of eta (textured eta: F <= 1)
        eta = _read_param(ch.get("eta"), 1.49, 1)
        au, av = _alpha_uv(ch)
        spec = Spec(dist=_distribution(bsdf), alpha_u=au, alpha_v=av,
                     eta=float(eta.const) if eta.texture is None else 0.0,
                     spec=_read_param(ch.get("specular_reflectance"), (1.0,) * 3, 3))
        return Lobe(kind="bounded", has_diffuse=True, tau=1.0, specs=[spec], name=cname), zero
    if cname == "RoughConductor":
        au, av = _alpha_uv(ch)
        spec = Spec(dist=_distribution(bsdf), alpha_u=au, alpha_v=av, eta=0.0,
                     spec=_read_param(ch.get("specular_reflectance"), (1.0,) * 3, 3))
        return Lobe(kind="bounded", specs=[spec], name=cname), zero
    if cname == "RoughDielectric":
        au, av = _alpha_uv(ch)
        eta = float(_read_param(ch.get("eta"), 1.5, 1).const)
        dist = _distribution(bsdf)
        sr = _read_param(ch.get("specular_reflectance"), (1.0,) * 3, 3)
        st_ = _read_param(ch.get("specular_transmittance"), (1.0,) * 3, 3)
        sides = []
        for e_refl, e_rel in ((eta, eta), (0.0, 1.0 / eta)):   # camera outside / inside
            sides.append(Lobe(kind="bounded", name=cname, specs=[
                Spec(dist=dist, alpha_u=au, alpha_v=av, eta=e_refl, spec=sr),
                Spec(dist=dist, alpha_u=au, alpha_v=av, eta=e_rel, spec=st_, trans=True)]))
        return sides[0], sides[1]
    if cname in ("Principled", "PrincipledThin"):
        thin = cname == "PrincipledThin"
        return tuple(Lobe(kind="bounded", name=cname, principled=(bsdf, thin, side))
                     for side in ("front", "front" if thin else "back"))
    diffuse_only = flags & smooth == int(F.DiffuseReflection)
    if diffuse_only and _is_lambertian(bsdf):
        lobe = Lobe(kind="bounded", has_diffuse=True, tau=1.0, name=cname)
        return lobe, lobe
    return unb, unb


def _bsdf_id(bsdf) -> int:
    return int(dr.reinterpret_array(mi.UInt32, mi.BSDFPtr(bsdf))[0])


def _collect_bsdfs(obj, out: dict, depth: int = 0) -> None:
    """BSDFs reachable from obj through shapes (also shape groups / instances)."""
    if depth > 8:
        return
    if isinstance(obj, mi.Scene):
        for s in obj.shapes():
            _collect_bsdfs(s, out, depth + 1)
        return
    if isinstance(obj, mi.Shape):
        b = obj.bsdf()
        if b is not None:
            out.setdefault(_bsdf_id(b), b)
        if obj.class_name() not in ("Instance", "ShapeGroup"):
            return   # (a plain shape's one BSDF; its traversal is slow, thousands of times)
    for v in children(obj).values():
        if isinstance(v, mi.BSDF):
            out.setdefault(_bsdf_id(v), v)
        elif isinstance(v, mi.Shape):
            _collect_bsdfs(v, out, depth + 1)


def _slot_arrays(lobes, trans: bool, i: int) -> dict:
    specs = [lb._slot(trans, i) if lb.kind == "bounded" else None for lb in lobes]

    def const(p, default):
        return p.const if p.texture is None else default
    sp = [(1.0,) * 3 if s is None else tuple(c * s.scale for c in const(s.spec, (1.0,) * 3))
          for s in specs]
    return dict(
        dist=mi.UInt32([s.dist if s is not None else 0 for s in specs]),
        alpha_u=mi.Float([float(const(s.alpha_u, 1.0)) if s else 1.0 for s in specs]),
        alpha_v=mi.Float([float(const(s.alpha_v, 1.0)) if s else 1.0 for s in specs]),
        eta=mi.Float([float(s.eta) if s else 0.0 for s in specs]),
        spec=mi.Color3f([c[0] for c in sp], [c[1] for c in sp], [c[2] for c in sp]))


def build_material_table(scene: mi.Scene) -> MaterialTable:
    """Classify every BSDF of the scene once (the families:
    :mod:`lightcuts_mi.bounds.material_bounds`)."""
    if not dr.is_jit_v(mi.Float):
        raise ValueError(f"build_material_table needs a JIT variant, not {mi.variant()!r}")
    bsdfs: dict[int, Any] = {}
    _collect_bsdfs(scene, bsdfs)
    lobes = [Lobe(kind="zero", name="<no surface>"), Lobe(kind="zero", name="<no surface>"),
             Lobe(kind="unbounded", name="<unknown id>"),
             Lobe(kind="unbounded", name="<unknown id>")]
    names = ["<no surface>", "<unknown id>"]
    max_id = max(bsdfs.keys(), default=0)
    lut = [1] * (max_id + 1)
    lut[0] = 0
    unbounded = []
    bumps = []
    principled = []
    for bid, b in sorted(bsdfs.items()):
        front, back = _classify(b)
        lut[bid] = len(names)
        for side, lb in enumerate((front, back)):
            if lb.kind == "bounded" and lb.bump is not None:
                bumps.append((2 * len(names) + side, lb.bump, lb.mirror))
            if lb.kind == "bounded" and lb.principled is not None:
                principled.append((2 * len(names) + side, *lb.principled, lb.pscale))
        names.append(b.class_name())
        lobes += [front, back]
        for lb in (front, back):
            if lb.kind == "unbounded" and lb.name not in unbounded:
                unbounded.append(lb.name)

    s0 = _slot_arrays(lobes, False, 0)
    extended = any(lb.kind == "bounded" and (lb.bump is not None or len(lb.specs) > 1
                                             or any(p.trans for p in lb.specs)
                                             or lb.principled is not None)
                   for lb in lobes)
    textured_slots = []
    for r, lb in enumerate(lobes):
        for j, (tr, i) in enumerate(_SLOT_SPEC):
            s = lb._slot(tr, i) if lb.kind == "bounded" else None
            if s is not None and any(p.texture is not None
                                     for p in (s.alpha_u, s.alpha_v, s.spec)):
                textured_slots.append((r, j, s))
    table = MaterialTable(
        lut=mi.UInt32(lut),
        has_diffuse=mi.Bool([lb.kind == "bounded" and lb.has_diffuse for lb in lobes]),
        tau=mi.Float([lb.tau for lb in lobes]),
        dist=s0["dist"], alpha_u=s0["alpha_u"], alpha_v=s0["alpha_v"], eta=s0["eta"],
        spec=s0["spec"],
        unbounded_row=mi.Bool([lb.kind == "unbounded" for lb in lobes]),
        lobes=lobes, names=names, unbounded=unbounded,
        textured=[(r, s) for r, j, s in textured_slots if j == 0],
        extended=extended,
        slots=[_slot_arrays(lobes, tr, i) for tr, i in _SLOT_SPEC[1:]] if extended else [],
        textured_slots=textured_slots, bumps=bumps, principled=principled,
        mirror_alpha=mi.Float([lb.mirror_alpha for lb in lobes]),
    )
    dr.make_opaque(table.lut, table.has_diffuse, table.tau, table.dist, table.alpha_u,
                   table.alpha_v, table.eta, table.spec, table.unbounded_row,
                   table.mirror_alpha)
    for s in table.slots:
        dr.make_opaque(*s.values())
    return table
