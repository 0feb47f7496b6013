"""Upper bound of the material term over a cluster of lights: ``M_up``, per shading point
(:func:`point_material`: coefficients, textures evaluated) and per (point, cluster) entry
(:func:`m_upper`).

It must dominate the exact per-light value of the VPL estimate (``vpls.py``):
``M = bsdf.eval(ctx, si, si.to_local(wi))`` (Mitsuba's BSDF value *with* the receiver
cosine). Each BSDF's recipe comes from the material table
(:mod:`lightcuts_mi.bounds.materials`). Scalar variants are not supported by
:func:`point_material` (no registry ids).

Derivations
-----------
``m_upper`` -- per family, with ``c_up = max(0, box_cos_bound(box, n'))`` (``n'``: the shading normal,
flipped to the side of ``wo`` for two-sided materials) bounding ``cos_o`` at the light side:

* diffuse part (``diffuse``, ``plastic``, ``roughplastic`` and diffuse-only unknown BSDFs):
  all of them evaluate as ``k(x, wi_cam) * tau(cos_o) * cos_o`` with ``tau(1) = 1``.  Per shading
  point we *measure* ``k`` with one BSDF call restricted to the diffuse lobe at ``wo = n``
  (this picks up textures, ``1/(1 - Fdr)``, ``1/eta^2``, the camera-side Fresnel/transmittance
  factor and ``nonlinear``).  ``tau`` is 1 for ``diffuse``; for ``plastic`` it is
  ``(1-F(cos_o))/(1-F(1)) <= 1`` and for ``roughplastic`` ``t(cos_o)/t(1)`` with ``t`` Mitsuba's
  tabulated rough transmittance; its maximum over ``cos_o`` is measured once per material on a
  clone with constant reflectance (64-entry table, linearly interpolated: the max over a grid that
  contains the nodes is the max).  Bound: ``k * tau_max * c_up``.
* microfacet lobe (``roughconductor`` GGX/Beckmann, iso- or anisotropic, and ``roughplastic``):
  Mitsuba evaluates ``F D(H) G(wi, wo, H) S / (4 cos_i)`` (``cos_i``: camera side).
  ``G <= G1(wi_cam)`` (the other Smith factor is <= 1, Beckmann's rational fit <= 1.00007),
  computed exactly per point with Mitsuba's formula, together with ``1/(4 cos_i)``.
  ``S``: the specular reflectance (per point, textured or not); ``F <= 1`` for conductors;
  dielectric ``F`` (roughplastic) decreases with ``cos_d = wo.H``, bounded at the largest angle
  between ``wo`` and the half-vector cone below.  Half-vector cone: the light directions lie in a
  cone around the box centre ``c`` whose half-angle ``theta_l`` is the max over the 8 corners (valid
  when that max is < 90 deg: the cone is then convex and holds the hull of the corners, the box);
  ``wo + wi`` lies in the ball of radius ``r = 2 sin(theta_l/2)`` around ``s0 = wo + c``, so ``H``
  is within ``asin(r/|s0|)`` of ``s0/|s0|`` when ``r < |s0|``.  ``theta_h_min = max(0, angle(n', s0) -
  asin(r/|s0|))`` (minus 2e-5 rad for rounding); when no cone exists, ``theta_h_min = 0``.
  ``D``: isotropic GGX ``a^2 / (pi (sin^2 + a^2 cos^2)^2)`` is monotone in theta (decreasing for
  ``a <= 1``, increasing for ``a > 1``), so its sup over ``[theta_h_min, 90]`` is
  ``max(D(theta_h_min), a^2/pi)``; Beckmann ``exp(-u/a^2)(1+u)^2/(pi a^2)`` (``u = tan^2``) peaks at
  ``u = 2a^2 - 1``, so the sup is at ``u = max(u_min, 2a^2 - 1)`` (only ``a <= 1/sqrt 2`` peaks at the
  normal).  Anisotropic ``D(H) <= (a_max/a_min) D_iso(a_max, theta)`` for both distributions.
  The lobe is multiplied by ``[c_up > 0]`` (Mitsuba requires ``cos_o > 0``) and by 1.001.
* ``conductor``, ``dielectric``, ``thindielectric`` (3.9: Null | DeltaReflection), ``null`` and any
  BSDF whose flags hold no diffuse or glossy lobe: ``M = 0`` exactly (delta lobes evaluate to 0
  for point lights).
* one-sided BSDFs seen from the back (``cos_i <= 0``): 0 exactly (all families above require
  ``cos_i > 0``); ``twosided``: each side is classified separately and ``n'`` is flipped.
* ``pplastic`` (RGB mode): ``(1-F(cos_i))(1-F(cos_o)) rho/pi cos_o`` + ``S F D G/(4 cos_i)``: the
  diffuse part is measured like ``plastic`` with ``tau = 1`` (``F(cos_o) >= F(1)``), the lobe is
  the roughplastic one (dielectric F of ``eta``; a textured eta gives ``F <= 1``).
* ``roughdielectric``: both sides are lit.  Reflection: the microfacet lobe above (Fresnel of
  ``eta`` seen from outside; from inside ``F <= 1``, total internal reflection).  Transmission
  (light on the other side, ``c_dn = box_cos_bound(box, -n') > 0``): Mitsuba evaluates
  ``(1-F) D(m) G |wi.m||wo.m| / (|cos_i| (wi.m + e wo.m)^2)`` with ``e`` the relative eta of the
  camera side (``eta`` or ``1/eta``; the radiance-mode ``1/e^2`` cancels the ``e^2``) and
  ``m = h/|h|``, ``h = wi + e wo`` (flipped to the normal's side).  Then ``wi.m + e wo.m = |h|``,
  ``|wi.m||wo.m| <= 1``, ``1 - F <= 1``, ``G <= G1(wi)``: value ``<= S_t G1/|cos_i| D(m)/|h|^2``.
  With the light cone ``(c, theta_l)``, ``h`` lies in the ball ``B(wi + e c, e r)``, so ``m`` is
  within ``asin(e r/|s0|)`` of ``s0 = wi + e c`` (the angle to the normal *line* is used: ``m`` is
  flipped), bounding ``D`` as above, and ``|h| >= max(|s0| - e r, |1 - e|)`` (triangle
  inequality; exact at the refraction peak ``wi = n``, ``m = n``).  ``e -> 1`` is a delta peak:
  the bound grows like ``1/(e-1)^2``, as the lobe does.
* ``mask``: ``opacity * nested`` (the pass-through is a delta transmission: 0).  ``blendbsdf``:
  ``(1-w) A + w B``.  The diffuse part is measured through the composite (so textured weights
  are exact) with ``tau = max(tau_A, tau_B)``; each nested microfacet lobe is scaled by the
  weight's upper bound (constant: exact; texture: its ``max()`` for bitmaps, else 1).  Rows
  hold up to two reflection lobes and one transmission lobe (a :class:`PointMaterialExt`);
  identical constant lobes are summed; more lobes, or parts in different bump frames:
  unbounded.  Composites nest recursively (``mask(twosided(...))``, blend of blend, ...).
* ``bumpmap`` / ``normalmap``: Mitsuba evaluates the nested BSDF in a perturbed frame ``n_p``
  times a shadowing term ``<= 1``, and 0 unless ``wo`` is on the same side in both frames.  Per
  point we recompute ``n_p`` as Mitsuba 3.9's ``frame()`` does (normal map: ``2 t - 1``; bump
  map: the height gradient; ``flip_invalid_normals = true``, the default, mirrors it to the side
  of ``wi``), and bound the nested recipe with ``n' = +-n_p``: ``cos_o`` w.r.t. ``n_p``, the
  half-vector cones around ``n_p``, ``G1`` at ``wi.n_p`` with ``min(alpha)`` (the tangent frame is
  not reconstructed; ``G1/cos`` decreases with roughness).  The diffuse probe is sent along
  ``+-n_p`` and divided by the shadowing term there.  Behind ``twosided`` the nested BSDF sees
  ``wi.z`` mirrored: ``n_p`` is computed for the mirrored ``wi`` and mirrored back.  Lanes where
  ``wi`` changes side in the perturbed frame or ``n_p.z <= 1e-4``: unbounded.
* ``principled`` / ``principledthin`` (3.9's principled.cpp, principledthin.cpp): their eval
  ignores the context's lobe mask, so nothing is measured; every parameter (base_color,
  roughness, metallic, spec_trans, ...) is evaluated per point with its own texture (exact), and
  the bound is a sum of per-lobe bounds (``w(c) = (1-c)^5`` the Schlick weight, ``Fi = w(cos_i)``,
  ``|.|`` on every weight so out-of-range textures stay bounded; a :class:`PointMaterialPr`):

  - Disney diffuse + retro: ``f_diff + f_retro = g(Fo)`` is linear in ``Fo = w(cos_o)`` and
    increasing in ``Rr = 2 r cos_d^2 <= 2 r``; with ``alpha = g(0)``, ``beta = g(1) - g(0)`` at
    ``Rr = 2r``, ``c (alpha + beta w(c))`` is increasing in ``c`` when ``beta <= 5.06 alpha``
    (``min (1-c)^4 (1-6c) = -0.1975``), so ``M <= W rho/pi (alpha + beta w(c_up)) c_up``
    (else ``max(g(0), g(1)) c_up``).  Fake subsurface: ``f_ss <= 1.25 (Fss_max (1/cos_i - 1/2)
    + 1/2)``, ``Fss_max = max(1, r)(1 + Fi (r - 1))``; ``lerp(., ., flat) <= |1-flat| . +
    |flat| .``.  Sheen: ``<= sheen W c_sheen w(cos_d) c_up`` (cos_d: the Fresnel bound below).
    ``W = (1-metallic)(1-spec_trans)`` (thin: ``(1-spec_trans)(1-diff_trans/2)``); front only.
  - specular (GGX, ``calc_dist_params`` alphas): the microfacet lobe above with
    ``F <= |(1-m)(1-t)| F_diel(eta) + sum |a| (|R0| + |1-R0| w(cos_d))`` (Schlick terms of the
    metallic ``R0 = base_color`` and the spec tint ``R0 = c_tint R0(eta)``; for ``eta <= 1``,
    Schlick's ``cos_t`` form: ``w <= 1``); inside (principled's back): ``bsdf F_diel(1/eta)``.
    Thin: ``spec_trans ((1-t) F_diel(eta_t) + t Schlick)``.
  - clearcoat (principled, front): Mitsuba evaluates ``0.25 cc F_schlick(0.04) D_GTR1(H) G_cc
    cos_o`` (no ``1/(4 cos_i)``); ``G_cc <= smith_ggx1(wi, 0.25)``, ``D_GTR1`` is monotone in
    ``theta_h`` (its sup at ``theta_h_min`` for ``a^2 < 1``; the float32 ``1 + (a^2-1) cos^2``
    is covered by ``-3e-7``), times ``c_up``: the second reflection slot (``DIST_GTR1``).
  - principled transmission: exactly roughdielectric's form with ``S_t = sqrt(base_color)
    (1-m) spec_trans`` and the relative eta ``eta`` / ``1/eta``.  Thin transmission:
    ``spec_trans base_color (1-F) D_s(H') G_s/(4 cos_i)`` with ``H'`` the half-vector of the
    light mirrored at the surface: the reflection-lobe bound of the mirrored light cone with
    the scaled roughness ``(0.65 eta - 0.35) r`` (``DIST_GGX_MIRROR``).  Thin diffuse
    transmission: ``(1-t) diff_trans/2 rho/pi cos`` on the other side (``kdt``).
  - ``mask`` / ``twosided`` / ``bumpmap`` / ``normalmap`` around them as above (weights scale
    every coefficient); ``blendbsdf`` with a principled part and another non-zero part:
    unbounded (the blend's diffuse probe would include principled's glossy lobes, and the
    lobes exceed the row's slots).
* scenes whose table needs none of the extended slots (no second / transmission lobe, no bump)
  keep the plain :class:`PointMaterial` and the original kernels.
"""
from __future__ import annotations

from typing import Any

import drjit as dr
import mitsuba as mi

from .geometric import box_cos_bound
from .materials import (DIST_GGX, DIST_GGX_MIRROR, DIST_GTR1, DIST_NONE, MaterialTable, children,
                        diffuse_context)

_SPEC_MARGIN = 1.001      # covers Beckmann's G1 fit (<= 1.0000613) and float rounding
_ANGLE_EPS = 2e-5         # radians subtracted from the half-vector angle (rounding)


class _PMMeta(type):
    """Makes DRJIT_STRUCT resolve the field types of the current variant at access time."""

    @property
    def DRJIT_STRUCT(cls):  # noqa: N802 - Dr.Jit protocol name
        return {"kd": mi.Color3f, "ks": mi.Color3f, "alpha": mi.Float, "dist": mi.UInt32,
                "eta": mi.Float, "sign": mi.Float, "unbounded": mi.Bool}


class PointMaterial(metaclass=_PMMeta):
    """Per-shading-point bound coefficients (a Dr.Jit struct: gather/select/zeros work).

    kd: diffuse coefficient (M_diff <= kd * cos_up); ks: microfacet coefficient
    (S F_max G1(wi)/(4 cos_i), times a_max/a_min); alpha: a_max; dist: 0 none, 1 Beckmann, 2 GGX;
    eta: dielectric Fresnel eta (0: F <= 1); sign: +-1, side of wo; unbounded: M_up = +inf.
    """

    def __init__(self, kd=None, ks=None, alpha=None, dist=None, eta=None, sign=None,
                 unbounded=None):
        self.kd, self.ks, self.alpha, self.dist = kd, ks, alpha, dist
        self.eta, self.sign, self.unbounded = eta, sign, unbounded


class _PMExtMeta(_PMMeta):
    @property
    def DRJIT_STRUCT(cls):  # noqa: N802
        d = dict(_PMMeta.DRJIT_STRUCT.fget(cls))
        d.update({"ks2": mi.Color3f, "alpha2": mi.Float, "dist2": mi.UInt32, "eta2": mi.Float,
                  "kt": mi.Color3f, "alpha_t": mi.Float, "dist_t": mi.UInt32,
                  "eta_t": mi.Float, "nrm": mi.Vector3f})
        return d


class PointMaterialExt(PointMaterial, metaclass=_PMExtMeta):
    """PointMaterial of scenes with composite / two-lobe / transmissive / bump-mapped BSDFs.

    Extra fields: second reflection lobe (ks2, alpha2, dist2, eta2); transmission lobe
    (kt = S_t G1(wi)/|cos_i| a_max/a_min, alpha_t, dist_t, eta_t: relative eta of the camera
    side); nrm: world shading normal the bound uses (the perturbed one for bump/normal maps).
    """

    def __init__(self, ks2=None, alpha2=None, dist2=None, eta2=None, kt=None, alpha_t=None,
                 dist_t=None, eta_t=None, nrm=None, **kw):
        super().__init__(**kw)
        self.ks2, self.alpha2, self.dist2, self.eta2 = ks2, alpha2, dist2, eta2
        self.kt, self.alpha_t, self.dist_t, self.eta_t = kt, alpha_t, dist_t, eta_t
        self.nrm = nrm


class _PMPrMeta(_PMExtMeta):
    @property
    def DRJIT_STRUCT(cls):  # noqa: N802
        d = dict(_PMExtMeta.DRJIT_STRUCT.fget(cls))
        d.update({"fw": mi.Color3f, "f0": mi.Color3f, "kdt": mi.Color3f, "kdw": mi.Color3f,
                  "ksh": mi.Color3f})
        return d


class PointMaterialPr(PointMaterialExt, metaclass=_PMPrMeta):
    """PointMaterialExt of scenes with ``principled`` / ``principledthin`` rows.

    Extra fields: the first reflection lobe's Fresnel is bounded by
    ``ks F_diel(cos_d, eta) + (fw w(cos_d) + f0)`` (``w``: the Schlick weight; fw / f0 already
    carry the lobe's geometric factor); kdt: diffuse transmission (``M <= kdt * cos`` on the
    other side); kdw: Disney diffuse Schlick-weight part (``M_diff <= (kd + kdw w(c_up)) c_up``);
    ksh: sheen (``M_sheen <= ksh w(cos_d) c_up``, cos_d: lower bound of wo.H).
    Slot 2 may be ``DIST_GTR1`` (clearcoat, Schlick Fresnel of ``R0 = -eta2``
    when ``eta2 < 0``), the transmission slot ``DIST_GGX_MIRROR`` (thin transmission).
    """

    def __init__(self, fw=None, f0=None, kdt=None, kdw=None, ksh=None, **kw):
        super().__init__(**kw)
        self.fw, self.f0, self.kdt, self.kdw, self.ksh = fw, f0, kdt, kdw, ksh


def _g1_over_4cos(dist, au, av, wi, iso=None):
    """Mitsuba's Smith G1(wi) / (4 |cos_i|), in a form stable at grazing angles.

    ``iso`` (lanes whose tangent frame is unknown, e.g. bump-mapped): use min(au, av) for both
    axes -- G1 / cos decreases with the projected roughness, so this is an upper bound.
    """
    xy = dr.square(au * wi.x) + dr.square(av * wi.y)
    if iso is not None:
        amin = dr.minimum(au, av)
        xy = dr.select(iso, dr.square(amin) * (dr.square(wi.x) + dr.square(wi.y)), xy)
    z = dr.abs(wi.z)
    ggx = 0.5 * dr.rcp(z + dr.sqrt(dr.square(z) + xy))
    a = z * dr.rsqrt(xy)                                   # inf when xy == 0
    a_f = dr.minimum(a, 1.6)
    beck = dr.select(a >= 1.6, 0.25 * dr.rcp(z),
                     (3.535 + 2.181 * a_f) / (1 + 2.276 * a_f + 2.577 * dr.square(a_f))
                     * 0.25 * dr.rsqrt(xy))
    return dr.select(dist == DIST_GGX, ggx, beck)


def _perturbed_normal(bump, si: mi.SurfaceInteraction3f, m) -> mi.Vector3f:
    """Local perturbed normal of a BumpMap / NormalMap (Mitsuba 3.9's ``frame()``, with
    ``flip_invalid_normals = true``, the default)."""
    ch = children(bump)
    wi = si.wi
    if bump.class_name() == "NormalMap":
        c = mi.Color3f(ch["normalmap"].eval(si, m))
        n = mi.Vector3f(c[0], c[1], c[2]) * 2.0 - 1.0
        flip = wi.z * dr.dot(wi, n) <= 0
        n = dr.select(flip, mi.Vector3f(-n.x, -n.y, n.z), n)
        return dr.normalize(n)
    scale = float(ch.get("scale", 1.0))
    grad = ch["nested_texture"].eval_1_grad(si, m) * scale
    ns = si.sh_frame.n
    dpdu = ns * (grad.x - dr.dot(ns, si.dp_du)) + si.dp_du
    dpdv = ns * (grad.y - dr.dot(ns, si.dp_dv)) + si.dp_dv
    n = dr.normalize(dr.cross(dpdu, dpdv))
    n = dr.select(dr.dot(si.n, n) < 0, -n, n)
    n = si.to_local(n)
    flip = wi.z * dr.dot(wi, n) <= 0
    return dr.select(flip, mi.Vector3f(-n.x, -n.y, n.z), n)


def _shadow_terminator(n_loc: mi.Vector3f) -> mi.Float:
    """Mitsuba's bump shadowing term at wo = n (<= 1): the diffuse probe's attenuation."""
    z2 = dr.square(n_loc.z)
    t2 = dr.maximum(1 - z2, 0.0) / dr.maximum(z2, 1e-12)
    a2 = dr.minimum(0.125 * t2, 1.0)
    return 2.0 / (1.0 + dr.sqrt(1.0 + a2 * t2))


def _slot_coeffs(table, arrays, j, row, active, si, wi, iso, trans=False):
    """(k, alpha_max, dist, eta) of microfacet slot j for each point."""
    dist = dr.gather(mi.UInt32, arrays["dist"], row, active)
    au = dr.gather(mi.Float, arrays["alpha_u"], row)
    av = dr.gather(mi.Float, arrays["alpha_v"], row)
    eta = dr.gather(mi.Float, arrays["eta"], row)
    spec = dr.gather(mi.Color3f, arrays["spec"], row)
    for r, jj, s in table.textured_slots:
        if jj != j:
            continue
        m = active & (row == r)
        if s.alpha_u.texture is not None:
            au = dr.select(m, s.alpha_u.texture.eval_1(si, m), au)
        if s.alpha_v.texture is not None:
            av = dr.select(m, s.alpha_v.texture.eval_1(si, m), av)
        if s.spec.texture is not None:
            spec = dr.select(m, mi.Color3f(s.spec.texture.eval(si, m)) * s.scale, spec)
    has_s = active & (dist != DIST_NONE)
    au, av = dr.abs(au), dr.abs(av)
    amin = dr.maximum(dr.minimum(au, av), 1e-7)
    amax = dr.maximum(dr.maximum(au, av), 1e-7)
    g = _g1_over_4cos(dist, au, av, wi, iso) * (amax / amin) * _SPEC_MARGIN
    if trans:
        g = g * 4.0                                  # G1 / |cos_i|
    return dr.select(has_s, spec * g, 0.0), mi.Float(amax), dr.select(has_s, dist, 0), eta


def _schlick_w(c):
    """Mitsuba's schlick_weight: clip(1 - c, 0, 1)^5."""
    m = dr.clip(1.0 - c, 0.0, 1.0)
    return dr.square(dr.square(m)) * m


def _calc_dist_params(aniso, rough):
    """principledhelpers.h calc_dist_params (anisotropic=0 equals the isotropic branch)."""
    r2 = dr.square(rough)
    aspect = dr.sqrt(1.0 - 0.9 * aniso)
    return dr.maximum(0.001, r2 / aspect), dr.maximum(0.001, r2 * aspect)


def _principled_point(bsdf, thin: bool, side: str, si, wi, iso, m) -> dict:
    """Per-point bound coefficients of a principled / principledthin recipe (module docstring).

    Every parameter is evaluated with its own texture at the shading point (exact).  ``wi``:
    camera direction in the (possibly bump-perturbed) local frame; only ``|wi.z|`` is used, so
    a mirrored ``wi`` (twosided's back) gives the nested BSDF's values.
    """
    ch = children(bsdf)

    def f1(name, default=0.0):
        t = ch.get(name)
        if isinstance(t, mi.Texture):
            return mi.Float(t.eval_1(si, m))
        return mi.Float(default if t is None else float(dr.ravel(t)[0] if dr.is_array_v(t)
                                                          else t))
    bc = mi.Color3f(ch["base_color"].eval(si, m))
    rough, aniso = f1("roughness", 0.5), f1("anisotropic")
    spec_tint, sheen, sheen_tint, flat = (f1("spec_tint"), f1("sheen"), f1("sheen_tint"),
                                           f1("flatness"))
    ci = dr.abs(wi.z)
    fi = _schlick_w(ci)
    lum = 0.212671 * bc[0] + 0.715160 * bc[1] + 0.072169 * bc[2]
    ctint = dr.select(lum > 0, bc / lum, 1.0)
    abc = dr.abs(bc)
    c_sheen = dr.abs(1.0 + sheen_tint * (ctint - 1.0))
    # Disney diffuse + retro: g(Fo) = alpha + beta Fo at Rr = 2 r (cos_d <= 1);
    # c g(w(c)) is increasing in c when beta <= 5.06 alpha -> (alpha + beta w(c_up)) c_up
    r = dr.maximum(rough, 0.0)
    rr = 2.0 * r
    g_0 = (1 - 0.5 * fi) + rr * fi
    g_1 = 0.5 * (1 - 0.5 * fi) + rr * (1 + fi * rr)
    mono = (g_1 - g_0) <= 5.0 * g_0
    lin = dr.abs(1 - flat)
    # fake subsurface (B): max over Fo, cos_d, with 1/(cos_o + cos_i) <= 1/cos_i
    fss = dr.maximum(1.0, r) * (1 + fi * (r - 1))
    b_ss = 1.25 * (fss * (dr.rcp(dr.maximum(ci, 1e-30)) - 0.5) + 0.5)
    lerp_up = (lin * dr.select(mono, g_0, dr.maximum(g_0, g_1))
               + dr.select(flat == 0, 0.0, dr.abs(flat) * b_ss))
    lerp_w = lin * dr.select(mono, g_1 - g_0, 0.0)
    unb = m & (rough < 0)

    def spec_geom(au, av):
        amin, amax = dr.minimum(au, av), dr.maximum(au, av)
        g = _g1_over_4cos(mi.UInt32(DIST_GGX), au, av, wi, iso) * (amax / amin) * _SPEC_MARGIN
        return g, amax

    def schlick(weight, r0, eta_it):
        """|weight| (|R0| + |1-R0| w): (fw, f0) parts; eta_it <= 1 (cos_t form): w <= 1."""
        aw = dr.abs(weight)
        big = eta_it > 1
        fw = dr.select(big, aw * dr.abs(1 - r0), 0.0)
        f0 = dr.select(big, aw * dr.abs(r0), aw * (dr.abs(r0) + dr.abs(1 - r0)))
        return mi.Color3f(fw), mi.Color3f(f0)

    zero3 = mi.Color3f(0.0)
    au, av = _calc_dist_params(aniso, rough)
    g, amax = spec_geom(au, av)
    out = dict(ks2=zero3, alpha2=mi.Float(1.0), dist2=mi.UInt32(0), eta2=mi.Float(0.0),
               kdt=zero3, kdw=zero3, ksh=zero3, fw=zero3, f0=zero3, alpha=amax,
               dist=mi.UInt32(DIST_GGX))
    if not thin:
        metallic, st = f1("metallic"), f1("spec_trans")
        if "eta" in ch:
            eta = mi.Float(float(dr.ravel(ch["eta"])[0]) if dr.is_array_v(ch["eta"])
                           else float(ch["eta"]))
        else:
            spv = mi.Float(float(dr.ravel(ch["specular"])[0]) if dr.is_array_v(ch["specular"])
                           else float(ch["specular"]))
            eta = 2.0 * dr.rcp(1.0 - dr.sqrt(0.08 * spv)) - 1.0
        w_brdf = (1 - metallic) * (1 - st)
        w_bsdf = dr.abs((1 - metallic) * st)
        g_t = _g1_over_4cos(mi.UInt32(DIST_GGX), au, av, wi, iso) * 4.0 \
            * (amax / dr.minimum(au, av)) * _SPEC_MARGIN
        kt = dr.sqrt(abc) * w_bsdf * g_t
        if side == "front":
            out["kd"] = dr.abs(w_brdf) * abc * dr.inv_pi * lerp_up
            out["ksh"] = dr.abs(sheen * (1 - metallic)) * c_sheen
            out["kdw"] = dr.abs(w_brdf) * abc * dr.inv_pi * lerp_w
            out["ks"] = mi.Color3f(dr.abs((1 - metallic) * (1 - spec_tint)) * g)
            out["eta"] = eta
            fw1, f01 = schlick(metallic, bc, eta)
            r0t = ctint * dr.square((eta - 1) / (eta + 1))
            fw2, f02 = schlick((1 - metallic) * spec_tint, r0t, eta)
            out["fw"], out["f0"] = (fw1 + fw2) * g, (f01 + f02) * g
            # clearcoat: 0.25 cc F_schlick(0.04) D_GTR1 G_cc cos_o, G_cc <= smith_ggx1(wi, 0.25)
            cc, gloss = f1("clearcoat"), f1("clearcoat_gloss")
            t2 = dr.maximum(1 - dr.square(ci), 0.0) / dr.maximum(dr.square(ci), 1e-30)
            g1cc = 2.0 * dr.rcp(1.0 + dr.sqrt(1.0 + 0.0625 * t2))
            out["ks2"] = mi.Color3f(0.25 * dr.abs(cc) * g1cc * _SPEC_MARGIN)
            out["alpha2"] = 0.1 + gloss * (0.001 - 0.1)
            out["dist2"] = dr.select(cc != 0, mi.UInt32(DIST_GTR1), mi.UInt32(0))
            out["eta2"] = dr.select(eta > 1, -0.04, 0.0)
            out["eta_t"] = eta
        else:             # inside: specular reflection (bsdf F_diel) + transmission only
            out["kd"] = zero3
            out["ks"] = mi.Color3f(w_bsdf * g)
            out["eta"] = dr.rcp(eta)
            out["eta_t"] = dr.rcp(eta)
        out["kt"] = mi.Color3f(kt)
        out["alpha_t"] = amax
        out["dist_t"] = dr.select(w_bsdf > 0, mi.UInt32(DIST_GGX), mi.UInt32(0))
    else:
        st, eta_t = f1("spec_trans"), f1("eta", 1.5)
        dt = f1("diff_trans") * 0.5
        w_brdf = (1 - st) * (1 - dt)
        out["kd"] = dr.abs(w_brdf) * abc * dr.inv_pi * lerp_up
        out["ksh"] = dr.abs(sheen * w_brdf) * c_sheen
        out["kdw"] = dr.abs(w_brdf) * abc * dr.inv_pi * lerp_w
        out["ks"] = mi.Color3f(dr.abs(st * (1 - spec_tint)) * g)
        out["eta"] = dr.select(eta_t > 0, eta_t, 0.0)
        r0t = ctint * dr.square((eta_t - 1) / (eta_t + 1))
        fw, f0 = schlick(st * spec_tint, r0t, eta_t)
        out["fw"], out["f0"] = fw * g, f0 * g
        # thin transmission: st bc (1-F) D_s(h) G_s / (4 cos_i), h from the mirrored light
        aus, avs = _calc_dist_params(aniso, (0.65 * eta_t - 0.35) * rough)
        gs, amaxs = spec_geom(aus, avs)
        out["kt"] = mi.Color3f(dr.abs(st) * abc * gs)
        out["alpha_t"] = amaxs
        out["dist_t"] = dr.select(st != 0, mi.UInt32(DIST_GGX_MIRROR), mi.UInt32(0))
        out["eta_t"] = mi.Float(0.0)
        out["kdt"] = mi.Color3f(dr.abs((1 - st) * dt) * abc * dr.inv_pi)
    out["ks"] = dr.select(ci > 0, out["ks"], 0.0)
    return out, unb


def table_row(table: MaterialTable, si: mi.SurfaceInteraction3f) -> tuple:
    """The table row of each point's BSDF and side, and whether ``wi`` is below it."""
    bid = dr.reinterpret_array(mi.UInt32, si.bsdf())
    nlut = dr.width(table.lut)
    ent = dr.gather(mi.UInt32, table.lut, dr.minimum(bid, nlut - 1))
    ent = dr.select(bid >= nlut, 1, ent)
    back = si.wi.z < 0
    return ent * 2 + dr.select(back, 1, 0), back


def near_mirror(table: MaterialTable, si: mi.SurfaceInteraction3f, alpha: Any,
                active: Any = True) -> mi.Bool:
    """The points whose BSDF side is only microfacet lobes no rougher than ``alpha``: a
    rough mirror or glass whose lobe is narrower than lights sampled as points can light
    well (Mitsuba scenes write a mirror as ``roughconductor`` with ``alpha`` 0.001). The
    camera follows them like delta lobes."""
    active = mi.Bool(active) & si.is_valid()
    row, _ = table_row(table, si)
    return active & (dr.gather(mi.Float, table.mirror_alpha, row, active) <= alpha)


def point_material(table: MaterialTable, si: mi.SurfaceInteraction3f,
                   active: Any = True) -> PointMaterial:
    """Bound coefficients for each shading point (one diffuse-lobe BSDF call + gathers)."""
    active = mi.Bool(active) & si.is_valid()
    row, back = table_row(table, si)
    sign = dr.select(back, -1.0, 1.0)

    unb = dr.gather(mi.Bool, table.unbounded_row, row) & active
    has_d = dr.gather(mi.Bool, table.has_diffuse, row) & active
    tau = dr.gather(mi.Float, table.tau, row)
    bsdf = si.bsdf()
    wi = mi.Vector3f(si.wi)
    iso = None
    if not table.extended:
        arrays0 = dict(dist=table.dist, alpha_u=table.alpha_u, alpha_v=table.alpha_v,
                       eta=table.eta, spec=table.spec)
        ks, amax, dist, eta = _slot_coeffs(table, arrays0, 0, row, active, si, wi, None)
        k = mi.Color3f(bsdf.eval(diffuse_context(), si, mi.Vector3f(0, 0, sign), has_d))
        kd = dr.select(has_d, k * tau, 0.0)
        return PointMaterial(kd=mi.Color3f(kd), ks=mi.Color3f(ks), alpha=amax, dist=dist,
                             eta=mi.Float(eta), sign=mi.Float(sign), unbounded=mi.Bool(unb))

    # bump / normal maps: the perturbed normal (local), wi in that frame, the diffuse probe
    n_loc = mi.Vector3f(0, 0, 1)
    bumped = mi.Bool(False)
    for r, bump, mirror in table.bumps:
        m = active & (row == r)
        if mirror:        # twosided's back: the nested BSDF sees wi.z (and wo.z) mirrored
            sim = mi.SurfaceInteraction3f(si)
            sim.wi = mi.Vector3f(si.wi.x, si.wi.y, -si.wi.z)
            nm = _perturbed_normal(bump, sim, m)
            nm = mi.Vector3f(-nm.x, -nm.y, nm.z)     # ne = sign * n = mirror(n')
        else:
            nm = _perturbed_normal(bump, si, m)
        n_loc = dr.select(m, nm, n_loc)
        bumped |= m
    wo_probe = n_loc * sign
    if table.bumps:
        zp = dr.dot(wi, n_loc)
        # the nested BSDF must see wi on the same side, and the probe wo = +-n_p must pass
        # Mitsuba's same-side check (n_p.z > 0)
        unb |= bumped & ((zp * wi.z <= 0) | (n_loc.z <= 1e-4))
        t = dr.sqrt(dr.maximum(1 - dr.square(zp), 0.0))
        wi = dr.select(bumped, mi.Vector3f(t, 0.0, zp), wi)
        iso = bumped
    arrays0 = dict(dist=table.dist, alpha_u=table.alpha_u, alpha_v=table.alpha_v,
                   eta=table.eta, spec=table.spec)
    ks, amax, dist, eta = _slot_coeffs(table, arrays0, 0, row, active, si, wi, iso)
    ks2, amax2, dist2, eta2 = _slot_coeffs(table, table.slots[0], 1, row, active, si, wi, iso)
    kt, amaxt, distt, etat = _slot_coeffs(table, table.slots[1], 2, row, active, si, wi, iso,
                                          trans=True)
    k = mi.Color3f(bsdf.eval(diffuse_context(), si, wo_probe, has_d))
    if table.bumps:
        k = dr.select(bumped, k * (dr.rcp(_shadow_terminator(n_loc)) * _SPEC_MARGIN), k)
    kd = dr.select(has_d, k * tau, 0.0)
    nrm = dr.select(bumped, si.to_world(n_loc), si.sh_frame.n) if table.bumps \
        else mi.Vector3f(si.sh_frame.n)
    if table.principled:
        f = dict(kd=mi.Color3f(kd), ks=mi.Color3f(ks), alpha=mi.Float(amax), dist=dist,
                 eta=mi.Float(eta), ks2=mi.Color3f(ks2), alpha2=mi.Float(amax2), dist2=dist2,
                 eta2=mi.Float(eta2), kt=mi.Color3f(kt), alpha_t=mi.Float(amaxt), dist_t=distt,
                 eta_t=mi.Float(etat), fw=mi.Color3f(0.0), f0=mi.Color3f(0.0),
                 kdt=mi.Color3f(0.0), kdw=mi.Color3f(0.0), ksh=mi.Color3f(0.0))
        scaled = ("kd", "ks", "ks2", "kt", "fw", "f0", "kdt", "kdw", "ksh")
        for r, pb, thin, side, w in table.principled:
            m = active & (row == r)
            vals, unb_p = _principled_point(pb, thin, side, si, wi, iso, m)
            unb |= unb_p
            for k_, v in vals.items():
                v = v * w if k_ in scaled else v
                f[k_] = dr.select(m, v, f[k_])
        return PointMaterialPr(sign=mi.Float(sign), unbounded=mi.Bool(unb),
                               nrm=mi.Vector3f(nrm), **f)
    return PointMaterialExt(kd=mi.Color3f(kd), ks=mi.Color3f(ks), alpha=amax, dist=dist,
                            eta=mi.Float(eta), sign=mi.Float(sign), unbounded=mi.Bool(unb),
                            ks2=mi.Color3f(ks2), alpha2=amax2, dist2=dist2, eta2=mi.Float(eta2),
                            kt=mi.Color3f(kt), alpha_t=amaxt, dist_t=distt,
                            eta_t=mi.Float(etat), nrm=mi.Vector3f(nrm))


_ACOS_EPS = 4e-4


def _angle(a: mi.Vector3f, b: mi.Vector3f) -> mi.Float:
    """Angle between two vectors, accurate for small angles (atan2 form)."""
    return dr.atan2(dr.norm(dr.cross(a, b)), dr.dot(a, b))


def _d_sup(dist, alpha, theta_min):
    """sup of the isotropic D over half-vector angles in [theta_min, 90 deg]."""
    c = dr.cos(dr.clip(theta_min, 0.0, dr.pi / 2))
    c2 = dr.square(c)
    s2 = 1 - c2
    a2 = dr.square(alpha)
    ggx = dr.maximum(a2 * dr.rcp(dr.pi * dr.square(s2 + a2 * c2)), a2 * dr.inv_pi)
    u_min = s2 * dr.rcp(dr.maximum(c2, 1e-30))
    u = dr.maximum(u_min, 2 * a2 - 1)
    beck = dr.exp(-u / a2 + 2 * dr.log(1 + u)) * dr.rcp(dr.pi * a2)
    beck = dr.select(u > 1e30, 0.0, beck)
    return dr.select(dist == DIST_GGX, ggx, beck)


def _gtr1_sup(alpha, theta_min):
    """sup of GTR1 D = (a2-1) / (pi log(a2) (1 + (a2-1) cos^2)) over [theta_min, 90 deg].

    The denominator is written ``a2 + (1-a2) sin^2`` (no cancellation) and lowered by 3e-7 for
    Mitsuba's float32 evaluation of ``1 + (a2-1) cos^2``; D is monotone in theta (decreasing for
    a2 < 1), so the sup is the larger endpoint."""
    a2 = dr.square(alpha)
    s2 = dr.square(dr.sin(dr.clip(theta_min, 0.0, dr.pi / 2)))
    q = dr.select(dr.abs(a2 - 1) < 1e-3, dr.maximum(a2, 1.0), (a2 - 1) / dr.log(a2))
    den = dr.maximum(a2 + (1 - a2) * s2 - 3e-7, 0.5 * dr.minimum(a2, 1.0))
    d = dr.maximum(q * dr.rcp(den), q) * dr.inv_pi * (1 + 1e-4)
    return dr.select(dr.isnan(d), dr.inf, d)


def has_glossy(table: MaterialTable) -> bool:
    """Whether any material of the table has a glossy (microfacet) lobe or needs the extended
    bound (second lobe, transmission, bump-mapped frame)."""
    return table.extended or any(getattr(l, "dist", 0) != DIST_NONE for l in table.lobes)


def m_upper(pm: PointMaterial, n: mi.Vector3f, wo: mi.Vector3f, bmin_rel: mi.Vector3f,
            bmax_rel: mi.Vector3f, glossy: bool = True) -> mi.Color3f:
    """Per-channel upper bound of bsdf.eval over wi = v/|v|, v in [bmin_rel, bmax_rel].

    n: world shading normal (replaced by ``pm.nrm`` for a :class:`PointMaterialExt`); wo: unit
    world direction towards the camera.  Pure arithmetic.  ``glossy=False`` (no glossy lobe in
    the scene: :func:`has_glossy`) skips the microfacet lobes.
    """
    ext = isinstance(pm, PointMaterialExt)
    pr = isinstance(pm, PointMaterialPr)
    bmin_rel, bmax_rel = mi.Vector3f(bmin_rel), mi.Vector3f(bmax_rel)
    ne = mi.Vector3f(pm.nrm if ext else n) * pm.sign
    wo = mi.Vector3f(wo)
    cos_up = box_cos_bound(bmin_rel, bmax_rel, ne)
    res = pm.kd * dr.maximum(cos_up, 0.0)
    if pr:    # Disney diffuse: + kdw w(c_up) c_up (kdw may be negative: see PointMaterialPr)
        c_p = dr.maximum(cos_up, 0.0)
        res += pm.kdw * (_schlick_w(c_p) * c_p)
    if not glossy:
        return dr.select(pm.unbounded, dr.inf, res)

    # cone of light directions around the box centre
    ctr = (bmin_rel + bmax_rel) * 0.5
    cdir = dr.normalize(ctr)
    ok = dr.squared_norm(ctr) > 0
    # the widest corner: smallest cosine (one acos instead of eight atan2; float32 acos is
    # off by at most ~3.5e-4 rad near 0, covered by the margin)
    min_cos = mi.Float(1.0)
    for i in range(8):
        corner = mi.Vector3f(bmax_rel.x if i & 1 else bmin_rel.x,
                             bmax_rel.y if i & 2 else bmin_rel.y,
                             bmax_rel.z if i & 4 else bmin_rel.z)
        l2 = dr.squared_norm(corner)
        ok &= l2 > 0
        min_cos = dr.minimum(min_cos, dr.dot(corner, cdir) * dr.rsqrt(l2))
    theta_l = dr.acos(dr.clip(min_cos, -1.0, 1.0)) + _ACOS_EPS
    ok &= theta_l < 0.5 * dr.pi - 1e-4
    r = 2 * dr.sin(0.5 * theta_l)
    # half-vector cone: (wo + wi) in the ball B(wo + c, 2 sin(theta_l / 2))
    s0 = wo + cdir
    ls0 = dr.norm(s0)
    okr = ok & (r < ls0 * (1 - 1e-6))
    theta_h = dr.asin(dr.clip(r / ls0, 0.0, 1.0))
    h0 = s0 / ls0
    theta_min = dr.select(okr, dr.maximum(_angle(ne, h0) - theta_h - _ANGLE_EPS, 0.0), 0.0)
    # Fresnel (dielectric, decreasing in cos_d = wo.H): cos_d >= cos(angle(wo, h0) + theta_h)
    ang_d = dr.minimum(_angle(wo, h0) + theta_h + _ANGLE_EPS, 0.5 * dr.pi)
    cos_d = dr.select(okr, dr.maximum(dr.cos(ang_d), 0.0), 0.0)
    refl = (pm.dist != DIST_NONE) & (cos_up > 0)
    d_up = _d_sup(pm.dist, pm.alpha, theta_min)
    f = mi.fresnel(cos_d, dr.select(pm.eta > 0, pm.eta, 1.5))[0]
    f = dr.select(pm.eta > 0, dr.minimum(f * (1 + 1e-4), 1.0), 1.0)
    spec = pm.ks * (d_up * f)
    if pr:    # principled Fresnel: + (fw w(cos_d) + f0), both decreasing in cos_d
        w_d = _schlick_w(cos_d) * (1 + 1e-4)
        spec += (pm.fw * w_d + pm.f0) * d_up
        res += pm.ksh * (w_d * dr.maximum(cos_up, 0.0))        # sheen: Fd = w(cos_d)
    res += dr.select(refl, spec, 0.0)
    if ext:
        # second reflection lobe: same half-vector cone, its own alpha / Fresnel
        d2 = _d_sup(pm.dist2, pm.alpha2, theta_min)
        f2 = mi.fresnel(cos_d, dr.select(pm.eta2 > 0, pm.eta2, 1.5))[0]
        f2 = dr.select(pm.eta2 > 0, dr.minimum(f2 * (1 + 1e-4), 1.0), 1.0)
        if pr:    # clearcoat: GTR1 (with the cosine), Schlick Fresnel with R0 = -eta2
            d2 = dr.select(pm.dist2 == DIST_GTR1,
                           _gtr1_sup(pm.alpha2, theta_min) * dr.maximum(cos_up, 0.0), d2)
            f2 = dr.select(pm.eta2 < 0,
                           dr.minimum(-pm.eta2 + (1 + pm.eta2) * _schlick_w(cos_d) * (1 + 1e-4),
                                      1.0), f2)
        res += dr.select((pm.dist2 != DIST_NONE) & (cos_up > 0), pm.ks2 * (d2 * f2), 0.0)
        # transmission lobe: light on the other side; generalized half-vector
        # h = wo + eta wi lies in the ball B(wo + eta c, eta r); |wo.m||wi.m| <= 1 and
        # |h| >= max(|s0t| - eta r, |1 - eta|)
        cos_dn = box_cos_bound(bmin_rel, bmax_rel, -ne)
        et = dr.select(pm.eta_t > 0, pm.eta_t, 1.5)
        s0t = wo + et * cdir
        ls0t = dr.norm(s0t)
        rt = et * r
        okt = ok & (rt < ls0t * (1 - 1e-6))
        th_t = dr.asin(dr.clip(rt / ls0t, 0.0, 1.0))
        a_t = _angle(ne, s0t)
        a_t = dr.minimum(a_t, dr.pi - a_t)            # m is flipped to the normal's side
        theta_t = dr.select(okt, dr.maximum(a_t - th_t - _ANGLE_EPS, 0.0), 0.0)
        dt = _d_sup(pm.dist_t, pm.alpha_t, theta_t)
        hmin = dr.maximum(dr.select(okt, ls0t - rt, 0.0), dr.abs(1 - et)) * (1 - 1e-4)
        jac = dr.rcp(dr.square(hmin))
        if not pr:
            res += dr.select((pm.dist_t != DIST_NONE) & (cos_dn > 0), pm.kt * (dt * jac), 0.0)
        else:
            # thin transmission: the reflection lobe of the light cone mirrored at the surface
            cm = cdir - 2 * dr.dot(cdir, ne) * ne
            s0m = wo + cm
            ls0m = dr.norm(s0m)
            okm = ok & (r < ls0m * (1 - 1e-6))
            th_m = dr.asin(dr.clip(r / ls0m, 0.0, 1.0))
            theta_m = dr.select(okm, dr.maximum(_angle(ne, s0m) - th_m - _ANGLE_EPS, 0.0), 0.0)
            dm = _d_sup(mi.UInt32(DIST_GGX), pm.alpha_t, theta_m)
            mirror = pm.dist_t == DIST_GGX_MIRROR
            tr = pm.kt * dr.select(mirror, dm, dt * jac)
            res += dr.select((pm.dist_t != DIST_NONE) & (cos_dn > 0), tr, 0.0)
            res += pm.kdt * dr.maximum(cos_dn, 0.0)
    return dr.select(pm.unbounded, dr.inf, res)
