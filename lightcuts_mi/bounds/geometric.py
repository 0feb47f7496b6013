"""Upper bound of the geometric term over a cluster of lights: ``G_up``.

It must dominate the exact per-light value of the VPL estimate (``vpls.py``): omni
``G = 1/d^2``; oriented ``G = max(0, n_y . (x-y)/d) / d^2``; directional ``G = 1``; then
``G := min(G, clamp)``. The box-cosine lemma (:func:`box_cos_bound`) bounds the cosines of
the material bound too (:mod:`lightcuts_mi.bounds.material_bounds`).

Derivations
-----------
``box_cos_bound(bmin, bmax, a)`` -- max of ``cos(v, a)`` over the box.  Rotate the box into a frame
``(s, t, a)``; the AABB of its 8 rotated corners is ``centre' +- |R| h`` and contains the rotated box.
Over that AABB ``cos = z / sqrt(x^2+y^2+z^2)`` increases with ``z`` (derivative
``(x^2+y^2)/r^3 >= 0``), so ``z = Mz``.  If ``Mz > 0`` the cosine grows as ``x^2+y^2`` shrinks: take the
nearest-to-zero x and y extents (0 when the interval contains 0).  If ``Mz < 0`` it grows as
``x^2+y^2`` grows: take the farthest extents.  A box containing the origin gives 1.  The rotated
extents are padded by 1e-6 (relative) against rounding.

``dist2_to_box`` -- squared distance to the nearest point of the box (0 inside).

``g_upper`` -- omni: ``1/d2min`` (inf inside the box).  Oriented: the emission cosine is
``cos(n_y, x-y)`` with ``n_y`` in the cone ``(axis, theta_c)`` and ``x-y`` in the box
``[x-bmax, x-bmin]``; with ``theta_min`` the smallest angle between the axis and that box
(``cos theta_min = box_cos_bound``), the angle between ``n_y`` and ``x-y`` is at least
``max(0, theta_min - theta_c)``, hence ``cos_up = 1`` if ``theta_min <= theta_c`` else
``cos(theta_min - theta_c)`` (clamped at 0; ``cos_half = -1`` means 1).  ``G_up = cos_up/d2min``
(0 if ``cos_up = 0``).  Directional: 1.  Finally ``min(G_up, clamp)``: ``min`` is monotone, so the
node clamp (max over its lights) keeps the bound.
"""
from __future__ import annotations

from typing import Any, Optional

import drjit as dr
import mitsuba as mi

from ..lighttree import KINDS as _KINDS

_BOX_PAD = 1e-6           # relative padding of the rotated box


def box_cos_bound(bmin: mi.Vector3f, bmax: mi.Vector3f, axis: mi.Vector3f) -> mi.Float:
    """Max over v in the box [bmin, bmax] of dot(v/|v|, axis), axis a unit vector.

    Box-cosine lemma (see module docstring): AABB of the box in a frame whose z is ``axis``,
    ``Mz / sqrt(mx^2 + my^2 + Mz^2)`` with nearest-to-zero x/y extents for ``Mz > 0``, farthest for
    ``Mz < 0``; 1 when the box contains the origin.
    """
    bmin, bmax, axis = mi.Vector3f(bmin), mi.Vector3f(bmax), mi.Vector3f(axis)
    frame = mi.Frame3f(axis)
    c = (bmin + bmax) * 0.5
    h = (bmax - bmin) * 0.5
    cl = frame.to_local(c)
    el = mi.Vector3f(dr.dot(dr.abs(frame.s), h), dr.dot(dr.abs(frame.t), h),
                     dr.dot(dr.abs(frame.n), h))
    el = el + _BOX_PAD * (dr.abs(cl) + el) + 1e-30
    lo, hi = cl - el, cl + el
    near = dr.maximum(dr.maximum(lo, -hi), 0.0)          # distance of the interval to 0
    far = dr.abs(cl) + el
    mz = hi.z
    r2 = dr.select(mz > 0, dr.square(near.x) + dr.square(near.y),
                   dr.square(far.x) + dr.square(far.y))
    den2 = r2 + dr.square(mz)
    cosv = dr.select(den2 > 0, mz * dr.rsqrt(dr.maximum(den2, 1e-38)), 1.0)
    inside = dr.all((bmin <= 0) & (bmax >= 0))
    return dr.select(inside, 1.0, dr.minimum(cosv, 1.0))


def dist2_to_box(x: mi.Point3f, bmin: mi.Vector3f, bmax: mi.Vector3f) -> mi.Float:
    """Squared distance from x to the box [bmin, bmax] (0 inside)."""
    x, bmin, bmax = mi.Vector3f(x), mi.Vector3f(bmin), mi.Vector3f(bmax)
    d = dr.maximum(dr.maximum(bmin - x, x - bmax), 0.0)
    return dr.squared_norm(d)


def cos_cone_box(cb: mi.Float, cos_half: mi.Float) -> mi.Float:
    """Upper bound of the emission cosine of an oriented cluster: ``cos(max(0, theta_min -
    theta_cone))``, clamped at 0, where ``cb = cos theta_min`` bounds the cosine between the
    cone's axis and the directions towards the point (:func:`box_cos_bound`) and
    ``cos_half = cos theta_cone``; ``cos_half <= -1`` (a whole-sphere cone) gives 1."""
    cb = dr.clip(cb, -1.0, 1.0)
    ch = dr.clip(mi.Float(cos_half), -1.0, 1.0)
    c = cb * ch + dr.safe_sqrt(1 - dr.square(cb)) * dr.safe_sqrt(1 - dr.square(ch))
    c = dr.select((cb >= ch) | (ch <= -1.0), 1.0, c)
    return dr.clip(c, 0.0, 1.0)


def g_upper(kind: str, x: mi.Point3f, bmin: mi.Vector3f, bmax: mi.Vector3f,
            axis: Optional[mi.Vector3f] = None, cos_half: Any = -1.0,
            clamp: Any = None) -> mi.Float:
    """Upper bound of the (clamped) geometric term over a cluster.

    kind: 'omni' (1/d2min), 'oriented' (cos_up/d2min, cone (axis, cos_half)) or 'directional' (1);
    ``clamp`` is the node's max clamp (None = unclamped).  Inside the box: inf (then the clamp).
    """
    if kind not in _KINDS:
        raise ValueError(f"g_upper: kind must be one of {_KINDS}, got {kind!r}")
    if kind == "directional":
        width = dr.width(bmin) if bmin is not None else 1
        g = dr.full(mi.Float, 1.0, width)
    else:
        d2 = dist2_to_box(x, bmin, bmax)
        if kind == "omni":
            g = dr.rcp(d2)                                     # inf where d2 == 0
        else:
            if axis is None:
                raise ValueError("g_upper: kind='oriented' needs axis and cos_half")
            xv = mi.Vector3f(x)
            cb = box_cos_bound(xv - mi.Vector3f(bmax), xv - mi.Vector3f(bmin), axis)
            cos_up = cos_cone_box(cb, cos_half)
            g = dr.select(cos_up > 0, cos_up / d2, 0.0)
    if clamp is not None:
        g = dr.minimum(g, mi.Float(clamp))
    return g
