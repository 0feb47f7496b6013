"""Triangle meshes of the generated scenes and the primitives they are built of.

:class:`Mesh` holds vertices, vertex normals and faces; the primitives (boxes, rounded
boxes, surfaces of revolution, cylinders, quad grids, leaves, icospheres, walls with
openings) are templates instanced with ``einsum`` by :func:`place`. Numpy only. Every
triangle's winding agrees with its vertex normals (outward), which the one-sided BSDFs need.
"""
from __future__ import annotations

import numpy as np

class Mesh:
    """Triangles with per-vertex normals: ``v`` (N,3), ``n`` (N,3) float64, ``f`` (M,3) int64."""

    __slots__ = ("v", "n", "f")

    def __init__(self, v, n, f):
        self.v = np.asarray(v, np.float64).reshape(-1, 3)
        self.n = np.asarray(n, np.float64).reshape(-1, 3)
        self.f = np.asarray(f, np.int64).reshape(-1, 3)

    @property
    def triangles(self) -> int:
        return len(self.f)

    @staticmethod
    def merge(meshes) -> "Mesh":
        meshes = [m for m in meshes if m.triangles]
        if not meshes:
            return Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.int64))
        off = np.cumsum([0] + [len(m.v) for m in meshes[:-1]])
        return Mesh(np.concatenate([m.v for m in meshes]), np.concatenate([m.n for m in meshes]),
                    np.concatenate([m.f + o for m, o in zip(meshes, off)]))

    def bbox(self):
        return self.v.min(0), self.v.max(0)


def _unit(a, axis=-1):
    n = np.linalg.norm(a, axis=axis, keepdims=True)
    return a / np.where(n > 0, n, 1.0)


def _finish(v, n, f) -> Mesh:
    """Drop degenerate triangles and unused vertices; orient every triangle like its
    vertex normals; a vertex without a normal (a pole) takes its triangles' normal."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    g = np.cross(b - a, c - a)
    area2 = np.linalg.norm(g, axis=1)
    scale = np.maximum(np.abs(v).max() if len(v) else 1.0, 1e-9)
    keep = area2 > 1e-12 * scale * scale
    f, g = f[keep], g[keep]
    used, f = np.unique(f, return_inverse=True)
    f = f.reshape(-1, 3)
    v, n = v[used], n[used].copy()
    bad = np.linalg.norm(n, axis=1) < 0.5
    if bad.any():
        acc = np.zeros_like(n)
        for i in range(3):
            np.add.at(acc, f[:, i], g)
        n[bad] = _unit(acc[bad])
    flip = np.einsum("ij,ij->i", g, n[f].sum(1)) < 0
    f[flip] = f[flip][:, ::-1]
    return Mesh(v, n, f)


def grid(P, N, wrap_j: bool = False) -> Mesh:
    """A quad grid ``P[i, j]`` (I,J,3) with normals ``N`` -> triangles (optionally closed
    in j: the last column joins the first)."""
    I, J = P.shape[:2]
    idx = np.arange(I * J).reshape(I, J)
    if wrap_j:
        idx = np.concatenate([idx, idx[:, :1]], axis=1)
    a, b = idx[:-1, :-1], idx[1:, :-1]
    c, d = idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                        np.stack([a, c, d], -1).reshape(-1, 3)])
    return _finish(P.reshape(-1, 3), _unit(N.reshape(-1, 3)), f)


def rot_y(angle):
    """Rotation(s) about +y by ``angle`` (radians): (3,3) or (K,3,3)."""
    a = np.asarray(angle, np.float64)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def rot_x(angle):
    a = np.asarray(angle, np.float64)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def rot_z(angle):
    a = np.asarray(angle, np.float64)
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


def place(m: Mesh, t, R=None, s=None) -> Mesh:
    """Instances of ``m``: ``R @ (s * v) + t`` for each row of ``t`` (K,3); ``R`` (3,3) or
    (K,3,3), ``s`` a scalar, (3,) or (K,3) positive scale."""
    t = np.asarray(t, np.float64).reshape(-1, 3)
    k = len(t)
    s = np.broadcast_to(np.asarray(1.0 if s is None else s, np.float64), (k, 3)) \
        if np.ndim(s) < 2 else np.asarray(s, np.float64)
    R = np.broadcast_to(np.eye(3) if R is None else np.asarray(R, np.float64), (k, 3, 3))
    v = np.einsum("kij,knj->kni", R, m.v[None] * s[:, None]) + t[:, None]
    n = _unit(np.einsum("kij,knj->kni", R, m.n[None] / s[:, None]))
    f = m.f[None] + (np.arange(k) * len(m.v))[:, None, None]
    return Mesh(v.reshape(-1, 3), n.reshape(-1, 3), f.reshape(-1, 3))


# ----------------------------------------------------------------------- primitives

def _box_template():
    v, n, f = [], [], []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for s in (-1.0, 1.0):
            base = len(v)
            for u, w in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.zeros(3)
                p[a], p[b], p[c] = s, 2 * u - 1, 2 * w - 1
                q = np.zeros(3)
                q[a] = s
                v.append(p)
                n.append(q)
            t = [(0, 1, 2), (0, 2, 3)] if s > 0 else [(0, 2, 1), (0, 3, 2)]
            f += [(base + i, base + j, base + k) for i, j, k in t]
    return Mesh(v, n, f)


_BOX = _box_template()


def boxes(lo, hi) -> Mesh:
    """Axis-aligned boxes [lo, hi] (K,3) each: 12 triangles, flat normals."""
    lo, hi = np.asarray(lo, np.float64).reshape(-1, 3), np.asarray(hi, np.float64).reshape(-1, 3)
    return place(_BOX, (lo + hi) / 2, s=(hi - lo) / 2)


def _rbox_template(k: int):
    """Rounded box as sigma * c + r * d: ``sigma`` in [-1,1]^3 (the inner box's point),
    ``d`` the unit normal; ``k`` segments per quarter of a rounded edge."""
    th = np.linspace(0.0, np.pi / 4, k + 1)
    e1 = np.concatenate([-np.tan(th[::-1]), np.tan(th)])          # offset / r
    s1 = np.concatenate([-np.ones(k + 1), np.ones(k + 1)])         # inner-box fraction
    m = len(e1)
    sig, e, fs = [], [], []
    base = 0
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for s in (-1.0, 1.0):
            S = np.zeros((m, m, 3))
            E = np.zeros((m, m, 3))
            S[..., a], E[..., a] = s, s
            S[..., b], E[..., b] = s1[:, None], e1[:, None]
            S[..., c], E[..., c] = s1[None, :], e1[None, :]
            idx = base + np.arange(m * m).reshape(m, m)
            qa, qb, qc, qd = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            tri = [np.stack([qa, qb, qc], -1), np.stack([qa, qc, qd], -1)]
            if s < 0:
                tri = [t[..., ::-1] for t in tri]
            fs += [t.reshape(-1, 3) for t in tri]
            sig.append(S.reshape(-1, 3))
            e.append(E.reshape(-1, 3))
            base += m * m
    return np.concatenate(sig), _unit(np.concatenate(e)), np.concatenate(fs)


_RBOX = {}


def rboxes(center, half, r, k: int = 4, R=None) -> Mesh:
    """Rounded boxes (edge radius ``r``, ``k`` segments per 45 degrees of rounding):
    centre (K,3), half extents (K,3), radius scalar or (K,), rotation (3,3)/(K,3,3).
    12 (2k+1)^2 triangles each."""
    if k not in _RBOX:
        _RBOX[k] = _rbox_template(k)
    sig, d, f = _RBOX[k]
    center = np.asarray(center, np.float64).reshape(-1, 3)
    K = len(center)
    half = np.broadcast_to(np.asarray(half, np.float64), (K, 3))
    r = np.broadcast_to(np.asarray(r, np.float64), (K,))[:, None]
    c = np.maximum(half - r, 1e-6)
    v = sig[None] * c[:, None] + r[:, :, None] * d[None]
    Rm = np.broadcast_to(np.eye(3) if R is None else np.asarray(R, np.float64), (K, 3, 3))
    v = np.einsum("kij,knj->kni", Rm, v) + center[:, None]
    n = np.einsum("kij,nj->kni", Rm, d)
    ff = f[None] + (np.arange(K) * len(sig))[:, None, None]
    return Mesh(v.reshape(-1, 3), n.reshape(-1, 3), ff.reshape(-1, 3))


def lathe(r, y, segments: int) -> Mesh:
    """Surface of revolution about +y of the profile (r_i, y_i), listed from the bottom up
    (outward normals). Repeat a point for a crease; r = 0 closes a pole."""
    r, y = np.asarray(r, np.float64), np.asarray(y, np.float64)
    dr, dy = np.diff(r), np.diff(y)
    L = np.hypot(dr, dy)
    seg_n = np.stack([dy, -dr], -1) / np.where(L > 0, L, 1.0)[:, None]   # (P-1, 2)
    seg_n[L == 0] = 0
    pad = np.zeros((1, 2))
    vn = np.concatenate([pad, seg_n]) + np.concatenate([seg_n, pad])     # both sides
    # a crease (zero-length segment) keeps the side of the real segment only
    vn = _unit(vn)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    cp, sp = np.cos(phi), np.sin(phi)
    P = np.stack([r[:, None] * cp, np.broadcast_to(y[:, None], (len(r), segments)),
                  r[:, None] * sp], -1)
    N = np.stack([vn[:, 0:1] * cp, np.broadcast_to(vn[:, 1:2], (len(r), segments)),
                  vn[:, 0:1] * sp], -1)
    return grid(P, N, wrap_j=True)


def cylinders(p0, p1, radius, segments: int = 16, caps: bool = True) -> Mesh:
    """Cylinders from p0 to p1 (K,3) of the given radius (scalar or (K,))."""
    p0, p1 = np.asarray(p0, np.float64).reshape(-1, 3), np.asarray(p1, np.float64).reshape(-1, 3)
    K = len(p0)
    if caps:
        t = lathe([0, 1, 1, 1, 1, 0], [0, 0, 0, 1, 1, 1], segments)
    else:
        t = lathe([1, 1], [0, 1], segments)
    d = p1 - p0
    h = np.linalg.norm(d, axis=1)
    ax = d / h[:, None]
    R = _frame_y(ax)
    rad = np.broadcast_to(np.asarray(radius, np.float64), (K,))
    return place(t, p0, R, np.stack([rad, h, rad], -1))


def _frame_y(ax):
    """Rotations (K,3,3) taking +y to the unit vectors ``ax`` (K,3)."""
    ax = _unit(ax)
    ref = np.where(np.abs(ax[:, 1:2]) < 0.9, np.array([[0.0, 1.0, 0.0]]),
                   np.array([[1.0, 0.0, 0.0]]))
    x = _unit(np.cross(ref, ax))
    z = np.cross(x, ax)
    return np.stack([x, ax, z], -1)


def leaf(length: float, width: float, nu: int = 8, nv: int = 3, bend: float = 0.3) -> Mesh:
    """A curved leaf blade along +z (two-sided as two back-to-back sheets)."""
    u = np.linspace(0, 1, nu)[:, None]
    v = np.linspace(-1, 1, nv)[None, :]
    wdt = width * np.sin(np.pi * np.clip(u, 0.03, 0.97)) * 0.5
    P = np.stack(np.broadcast_arrays(wdt * v, bend * length * u**2 - 0.15 * np.abs(v) * wdt,
                                     length * u), -1)
    du = np.gradient(P, axis=0)
    dv = np.gradient(P, axis=1)
    N = _unit(np.cross(du, dv))
    top = grid(P, N)
    bot = grid(P - N * 1e-3, -N)
    return Mesh.merge([top, bot])


def icosphere(level: int) -> Mesh:
    """A unit icosphere (20 * 4^level triangles, vertices on the sphere, outward normals)."""
    p = (1 + 5 ** 0.5) / 2
    v = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p),
         (0, 1, -p), (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    v = [np.array(x, np.float64) / np.linalg.norm(x) for x in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        mid, g = {}, []

        def m(i, j):
            key = (min(i, j), max(i, j))
            if key not in mid:
                mid[key] = len(v)
                v.append(_unit(v[i] + v[j]))
            return mid[key]

        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            g += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = g
    v = np.array(v)
    return _finish(v, v.copy(), np.array(f, np.int64))


def walls_with_openings(axis_fixed, c0, c1, t0, t1, y0, y1, openings) -> Mesh:
    """A wall (box) spanning [t0,t1] along the free horizontal axis and [y0,y1], thickness
    [c0,c1] along the fixed axis ('x' or 'z'), with rectangular ``openings`` (ta, tb, ya, yb)
    cut out: the wall is split into boxes around them."""
    ts = sorted({t0, t1, *[o[0] for o in openings], *[o[1] for o in openings]})
    ys = sorted({y0, y1, *[o[2] for o in openings], *[o[3] for o in openings]})
    lo, hi = [], []
    for i in range(len(ts) - 1):
        for j in range(len(ys) - 1):
            tm, ym = (ts[i] + ts[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2
            if any(o[0] < tm < o[1] and o[2] < ym < o[3] for o in openings):
                continue
            if axis_fixed == "x":
                lo.append([c0, ys[j], ts[i]])
                hi.append([c1, ys[j + 1], ts[i + 1]])
            else:
                lo.append([ts[i], ys[j], c0])
                hi.append([ts[i + 1], ys[j + 1], c1])
    return boxes(lo, hi)
