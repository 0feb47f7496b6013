"""The Hall (``scenes/hall.xml``): a 20 x 48 m columned hall, 3.02M triangles: two arcades
of fluted columns with bases and capitals, moulded arches, coffered ceilings with rosettes,
a clerestory balustrade, steps up to an open doorway, windows, an open roof strip (the
environment map shines in); sixteen sphere lamps (:data:`HALL_LAMPS`, the spheres
themselves are in the XML)."""
from __future__ import annotations

import math

import numpy as np

from .mesh import (Mesh, boxes, cylinders, grid, lathe, place, rboxes, rot_x, rot_y,
                   walls_with_openings)

def _fluted_shaft(R0, R1, h, flutes=20, seg=192, rings=40, depth=0.035) -> Mesh:
    """A column shaft with entasis (radius R0 at the foot, R1 at the top) and ``flutes``."""
    t = np.linspace(0, 1, rings)[:, None]
    phi = np.linspace(0, 2 * np.pi, seg, endpoint=False)[None, :]
    Ry = R0 + (R1 - R0) * t ** 1.5 + 0.015 * R0 * np.sin(np.pi * t)
    dRy = ((R1 - R0) * 1.5 * t ** 0.5 + 0.015 * R0 * np.pi * np.cos(np.pi * t)) / h
    gph = 1 - depth * 0.5 * (1 - np.cos(flutes * phi))
    dg = -depth * 0.5 * flutes * np.sin(flutes * phi)
    r = Ry * gph
    P = np.stack(np.broadcast_arrays(r * np.cos(phi), t * h, r * np.sin(phi)), -1)
    # d/dy and d/dphi of P; the outward normal is d_y x d_phi
    dy = np.stack(np.broadcast_arrays(dRy * gph * np.cos(phi), np.ones_like(r),
                                      dRy * gph * np.sin(phi)), -1)
    rp = Ry * dg
    dp = np.stack(np.broadcast_arrays(rp * np.cos(phi) - r * np.sin(phi), np.zeros_like(r),
                                      rp * np.sin(phi) + r * np.cos(phi)), -1)
    return grid(P, np.cross(dy, dp), wrap_j=True)


def _moulding(parts, n_per=8):
    """Lathe profile from a list of ('torus', r, y0, y1) / ('line', r0, y0, r1, y1) parts."""
    rr, yy = [], []
    for p in parts:
        if p[0] == "torus":
            _, r, y0, y1 = p
            a = np.linspace(-np.pi / 2, np.pi / 2, n_per)
            c, rad = (y0 + y1) / 2, (y1 - y0) / 2
            rr += list(r + rad * np.cos(a))
            yy += list(c + rad * np.sin(a))
        elif p[0] == "cove":            # concave quarter from (r0, y0) to (r1, y1)
            _, r0, y0, r1, y1 = p
            a = np.linspace(0, np.pi / 2, n_per)
            rr += list(r1 + (r0 - r1) * np.cos(a))
            yy += list(y0 + (y1 - y0) * np.sin(a))
        elif p[0] == "ovolo":           # convex quarter from (r0, y0) to (r1, y1)
            _, r0, y0, r1, y1 = p
            a = np.linspace(0, np.pi / 2, n_per)
            rr += list(r0 + (r1 - r0) * np.sin(a))
            yy += list(y1 - (y1 - y0) * np.cos(a))
        else:
            _, r0, y0, r1, y1 = p
            rr += [r0, r0, r1, r1]
            yy += [y0, y0, y1, y1]
    return np.array(rr), np.array(yy)


def _column(seg=192) -> Mesh:
    """A column (base, fluted shaft, capital) standing at the origin: 7.5 m to the abacus top."""
    R = 0.42
    rb, yb = _moulding([("line", 0.0, 0.0, 0.62, 0.0), ("line", 0.62, 0.0, 0.62, 0.22),
                        ("line", 0.62, 0.22, 0.55, 0.22), ("torus", 0.55, 0.22, 0.38, ),
                        ("cove", 0.5, 0.38, 0.46, 0.5), ("torus", 0.46, 0.5, 0.6),
                        ("line", R + 0.02, 0.6, R, 0.62)], 14)
    base = lathe(rb, yb, seg)
    shaft = _fluted_shaft(R, 0.85 * R, 6.1, seg=seg)
    rc, yc = _moulding([("line", 0.37, 0.0, 0.39, 0.0), ("torus", 0.39, 0.0, 0.08),
                        ("line", 0.36, 0.08, 0.36, 0.25), ("torus", 0.37, 0.25, 0.32),
                        ("ovolo", 0.38, 0.32, 0.56, 0.52), ("line", 0.56, 0.52, 0.0, 0.52)], 14)
    cap = lathe(rc, yc, seg)
    abacus = rboxes([[0, 0.62 + 6.1 + 0.52 + 0.08, 0]], [0.62, 0.08, 0.62], 0.015, 2)
    return Mesh.merge([base, place(shaft, [[0, 0.62, 0]]),
                       place(cap, [[0, 0.62 + 6.1, 0]]), abacus])


COL_TOP = 0.62 + 6.1 + 0.52 + 0.16      # springing height of the arches (7.4 m)


def _arch(span=4.0, r0=1.38, depth=1.0, top=2.5, seg=128) -> Mesh:
    """An arch with its spandrel wall, local frame: springing at y=0 between a = -span/2
    and +span/2 along x (the arcade direction), depth along z (centred)."""
    th = np.linspace(0, np.pi, seg + 1)
    hw = span / 2
    tc = math.atan2(top, hw)
    th = np.unique(np.concatenate([th, [tc, np.pi - tc]]))
    c, s = np.cos(th), np.sin(th)
    with np.errstate(divide="ignore"):
        tout = np.minimum(np.where(np.abs(c) > 1e-12, hw / np.abs(c), np.inf),
                          np.where(s > 1e-12, top / s, np.inf))
    inner = np.stack([r0 * c, r0 * s], -1)
    outer = np.stack([tout * c, tout * s], -1)
    faces = []
    for zf, nz in ((depth / 2, 1.0), (-depth / 2, -1.0)):
        P = np.stack([inner, outer])                       # (2, T, 2)
        P3 = np.concatenate([P, np.full(P.shape[:2] + (1,), zf)], -1)
        N = np.zeros_like(P3)
        N[..., 2] = nz
        faces.append(grid(P3, N))
    # soffit
    zs = np.linspace(-depth / 2, depth / 2, 6)
    P = np.stack(np.broadcast_arrays(r0 * c[None], r0 * s[None], zs[:, None]), -1)
    N = np.stack(np.broadcast_arrays(-c[None], -s[None], 0 * zs[:, None]), -1)
    faces.append(grid(P, N))
    # archivolt mouldings (half-round tori) on both faces
    psi = np.linspace(0, np.pi, 16)
    rho, Rm = 0.07, r0 + 0.16
    for zf, sz in ((depth / 2, 1.0), (-depth / 2, -1.0)):
        rad = Rm + rho * np.cos(psi)[:, None]
        P = np.stack(np.broadcast_arrays(rad * c[None], rad * s[None],
                                         zf + sz * rho * np.sin(psi)[:, None]), -1)
        N = np.stack(np.broadcast_arrays(np.cos(psi)[:, None] * c[None], np.cos(psi)[:, None] * s[None],
                                         sz * np.sin(psi)[:, None] + 0 * c[None]), -1)
        faces.append(grid(P, N))
    # keystone
    faces.append(rboxes([[0, r0 + 0.2, 0]], [0.14, 0.24, depth / 2 + 0.04], 0.02, 2))
    return Mesh.merge(faces)


def _ring(so, si, y0, y1) -> Mesh:
    """A square frame of four boxes between half sizes ``si`` < ``so``, from y0 to y1."""
    return boxes([[-so, y0, -so], [-so, y0, si], [-so, y0, -si], [si, y0, -si]],
                 [[so, y1, -si], [so, y1, so], [-si, y1, si], [so, y1, si]])


def _coffer(size=1.0, seg=24) -> Mesh:
    """One coffer of the ceiling (local: the cell centred at the origin, its deepest recess
    at y=0, hanging down; the beams of :func:`_coffered` frame it): two stepped frames and
    a rosette with petals."""
    s = size / 2 - 0.07
    step = [_ring(s, s - 0.08, -0.12, 0.0), _ring(s - 0.08, s - 0.14, -0.06, 0.0)]
    a = np.linspace(np.pi / 2, 0, 10)
    rr = np.concatenate([0.13 * np.cos(a), [0.13]])
    yy = np.concatenate([-0.015 - 0.06 * np.sin(a), [0.0]])
    rr[0] = 0.0
    rosette = lathe(rr, yy, seg)
    # petals: small flattened lathe bumps around the centre
    petal = lathe([0, 0.035, 0.03, 0.0], [0, 0, 0.02, 0.025], 8)
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    pet = place(petal, np.stack([0.1 * np.cos(ang), np.full(8, -0.01), 0.1 * np.sin(ang)], -1),
                rot_x(np.full(8, np.pi)))
    return Mesh.merge(step + [rosette, pet])


def _runs(mask):
    """(start, end) index pairs of the runs of True in a 1-D mask (end exclusive)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(d[::2], d[1::2]))


def _coffered(x0, x1, z0, z1, y, cell=1.0, holes=()) -> Mesh:
    """A coffered ceiling slab over [x0,x1] x [z0,z1] with its underside at y; ``holes``:
    (xa, xb, za, zb) rectangles left open (no slab, no coffers)."""
    nx, nz = int(round((x1 - x0) / cell)), int(round((z1 - z0) / cell))
    cx, cz = (x1 - x0) / nx, (z1 - z0) / nz
    xc = x0 + cx * (np.arange(nx) + 0.5)
    zc = z0 + cz * (np.arange(nz) + 0.5)
    X, Z = np.meshgrid(xc, zc, indexing="ij")
    keep = np.ones_like(X, bool)
    for xa, xb, za, zb in holes:
        keep &= ~((X > xa) & (X < xb) & (Z > za) & (Z < zb))
    cof = place(_coffer(1.0), np.stack([X[keep], np.full(keep.sum(), y), Z[keep]], -1),
                s=[cx, 1.0, cz])
    # slab: one box per run of kept cells along z, so holes stay open
    slab_lo, slab_hi = [], []
    for i in range(nx):
        for a, b in _runs(keep[i]):
            slab_lo.append([xc[i] - cx / 2, y, z0 + cz * a])
            slab_hi.append([xc[i] + cx / 2, y + 0.3, z0 + cz * b])
    slab = boxes(slab_lo, slab_hi)
    # beams on the cell borders, split into runs where a neighbouring cell is kept
    xe = x0 + cx * np.arange(nx + 1)
    ze = z0 + cz * np.arange(nz + 1)
    pad = np.zeros((nx + 2, nz + 2), bool)
    pad[1:-1, 1:-1] = keep
    along_x = pad[1:-1, :-1] | pad[1:-1, 1:]        # (nx, nz+1): cell i borders line j
    along_z = pad[:-1, 1:-1] | pad[1:, 1:-1]        # (nx+1, nz)
    c, h = [], []
    for j in range(nz + 1):
        for a, b in _runs(along_x[:, j]):
            c.append([(xe[a] + xe[b]) / 2, y - 0.09, ze[j]])
            h.append([(xe[b] - xe[a]) / 2 + 0.07, 0.09, 0.07])
    for i in range(nx + 1):
        for a, b in _runs(along_z[i]):
            c.append([xe[i], y - 0.09, (ze[a] + ze[b]) / 2])
            h.append([0.07, 0.09, (ze[b] - ze[a]) / 2 + 0.07])
    bm = rboxes(c, h, 0.02, 2)
    return Mesh.merge([cof, slab, bm])


def _baluster(h=0.8, seg=36) -> Mesh:
    t = np.linspace(0, 1, 40)
    prof = 0.035 + 0.055 * np.exp(-((t - 0.32) / 0.16) ** 2) + 0.02 * np.exp(-((t - 0.8) / 0.05) ** 2)
    prof[:3] = 0.075
    prof[-3:] = 0.07
    rr = np.concatenate([[0], prof, [0]])
    yy = np.concatenate([[0], t * h, [h]])
    return lathe(rr, yy, seg)


def _balustrade(p0, p1, y, spacing=0.3, h=0.9) -> Mesh:
    """A straight balustrade from p0 to p1 (x, z) standing at height y: plinth, balusters,
    handrail."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    L = np.linalg.norm(p1 - p0)
    n = int(L // spacing)
    t = (np.arange(n) + 0.5) / n
    pts = p0[None] + (p1 - p0)[None] * t[:, None]
    bal = place(_baluster(h - 0.2), np.stack([pts[:, 0], np.full(n, y + 0.1), pts[:, 1]], -1))
    ang = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    mid = (p0 + p1) / 2
    R = rot_y(-ang)
    rails = rboxes([[mid[0], y + 0.05, mid[1]], [mid[0], y + h - 0.05, mid[1]]],
                   [[L / 2, 0.05, 0.13], [L / 2, 0.05, 0.12]], 0.025, 3, R=R)
    return Mesh.merge([bal, rails])


#: the hall's lamps: sphere centres (must match scenes/hall.xml) and radius
HALL_LAMP_RADIUS = 0.25
HALL_LAMPS = tuple((sx * 7.5, 6.4, z) for sx in (-1, 1) for z in (-14, -10, -6, -2, 2, 6, 10, 14))


def hall_meshes() -> dict:
    """The Hall's meshes by material group (see ``scenes/hall.xml``)."""
    g = {k: [] for k in ("stone", "walls", "ceiling", "floor", "metal")}
    XW, ZW, T = 10.0, 24.0, 0.8           # half width, half length, wall thickness
    XC = 5.0                              # colonnade lines at x = +-5
    Y_AISLE, Y_NAVE = 10.0, 13.0          # ceiling heights
    zcols = -20.0 + 4.0 * np.arange(11)
    # floor (the building's footprint) and the plaza outside the doorway
    g["floor"].append(boxes([[-XW - T, -0.3, -ZW - T], [-6, -0.3, -ZW - 12]],
                            [[XW + T, 0, ZW + T], [6, 1.2, -ZW - T]]))
    # columns
    col = _column()
    cols = np.array([[sx * XC, 0, z] for sx in (-1, 1) for z in zcols])
    g["stone"].append(place(col, cols))
    # arches with spandrels between neighbouring columns, rotated so the arcade runs along z
    arch = _arch()
    mids = np.array([[sx * XC, COL_TOP, z + 2.0] for sx in (-1, 1) for z in zcols[:-1]])
    g["stone"].append(place(arch, mids, rot_y(np.full(len(mids), -np.pi / 2))))
    # arcade ends: solid piers to the end walls, and the wall above the arches to the aisle
    # ceiling (a cornice along the nave side)
    y_sp_top = COL_TOP + 2.5
    for sx in (-1, 1):
        x0, x1 = sx * XC - 0.5, sx * XC + 0.5
        ya = COL_TOP - 0.16
        g["walls"].append(boxes([[x0, 0, -ZW], [x0, 0, zcols[-1] + 0.62], [x0, y_sp_top, -ZW],
                                 [x0, ya, zcols[0] - 0.62], [x0, ya, zcols[-1]]],
                                [[x1, Y_AISLE, zcols[0] - 0.62], [x1, Y_AISLE, ZW], [x1, Y_AISLE, ZW],
                                 [x1, Y_AISLE, zcols[0]], [x1, Y_AISLE, zcols[-1] + 0.62]]))
        # clerestory wall with windows above the aisle roof, to the nave ceiling
        wins = [(z + 1.0, z + 3.0, Y_AISLE + 0.9, Y_NAVE - 0.5) for z in zcols[:-1]]
        g["walls"].append(walls_with_openings("x", x0, x1, -ZW, ZW, Y_AISLE, Y_NAVE + 0.3, wins))
        # a ledge and a balustrade along the clerestory, facing the nave
        lx0, lx1 = (x0 - 0.5, x0) if sx > 0 else (x1, x1 + 0.5)
        g["stone"].append(boxes([[lx0, Y_AISLE - 0.25, -ZW]], [[lx1, Y_AISLE, ZW]]))
        bx = (lx0 + lx1) / 2
        g["stone"].append(_balustrade([bx, -ZW + 0.4], [bx, ZW - 0.4], Y_AISLE, 0.3, 0.9))
    # outer side walls with windows (one per bay), mullions
    for sx in (-1, 1):
        x0, x1 = (XW, XW + T) if sx > 0 else (-XW - T, -XW)
        wins = [(z + 0.9, z + 3.1, 2.4, 6.8) for z in zcols[:-1]]
        g["walls"].append(walls_with_openings("x", x0, x1, -ZW - T, ZW + T, 0, Y_AISLE + 0.3, wins))
        zm = zcols[:-1] + 2.0
        xm = (x0 + x1) / 2
        g["stone"].append(cylinders(np.stack([np.full(10, xm), np.full(10, 2.4), zm], -1),
                                    np.stack([np.full(10, xm), np.full(10, 6.8), zm], -1), 0.07, 24))
        g["stone"].append(boxes(np.stack([np.full(10, x0 - 0.15), np.full(10, 2.25), zm - 1.2], -1),
                                np.stack([np.full(10, x0 + 0.25), np.full(10, 2.4), zm + 1.2], -1))
                          if sx > 0 else
                          boxes(np.stack([np.full(10, x1 - 0.25), np.full(10, 2.25), zm - 1.2], -1),
                                np.stack([np.full(10, x1 + 0.15), np.full(10, 2.4), zm + 1.2], -1)))
    # end walls: a doorway at the far end (z = -ZW) above the steps; the near end closed
    y_plat = 1.2
    g["walls"].append(walls_with_openings("z", -ZW - T, -ZW, -XW - T, XW + T, 0, Y_NAVE + 0.3,
                                           [(-2.0, 2.0, y_plat, 7.4)]))
    g["walls"].append(boxes([[-XW - T, 0, ZW]], [[XW + T, Y_NAVE + 0.3, ZW + T]]))
    # door frame (architrave) and a pediment-like lintel
    g["stone"].append(rboxes([[-2.25, (y_plat + 7.4) / 2, -ZW + 0.05], [2.25, (y_plat + 7.4) / 2, -ZW + 0.05],
                              [0, 7.65, -ZW + 0.05]],
                             [[0.25, (7.4 - y_plat) / 2, 0.12], [0.25, (7.4 - y_plat) / 2, 0.12],
                              [2.6, 0.25, 0.16]], 0.03, 3))
    # steps up to a platform at the far end of the nave
    n_steps, rise, run = 6, y_plat / 6, 0.36
    z_front = -ZW + 2.0 + n_steps * run
    lo = [[-4.3, 0, -ZW]] + [[-4.3, 0, -ZW] for _ in range(n_steps)]
    hi = [[4.3, y_plat, -ZW + 2.0]] + [[4.3, rise * (i + 1), z_front - i * run] for i in range(n_steps)]
    g["stone"].append(rboxes((np.array(lo) + np.array(hi)) / 2, (np.array(hi) - np.array(lo)) / 2,
                             0.015, 2))
    # the platform's side balustrades
    for sx in (-1, 1):
        g["stone"].append(_balustrade([sx * 4.15, -ZW + 0.3], [sx * 4.15, -ZW + 1.9], y_plat, 0.3, 0.9))
    # ceilings: aisles (flat coffers) and the nave with an open roof strip
    hole = (-1.5, 1.5, -12.0, 12.0)
    g["ceiling"].append(_coffered(-XW, -XC - 0.5, -ZW, ZW, Y_AISLE, 1.0 * 4.5 / 5))
    g["ceiling"].append(_coffered(XC + 0.5, XW, -ZW, ZW, Y_AISLE, 1.0 * 4.5 / 5))
    g["ceiling"].append(_coffered(-XC + 0.5, XC - 0.5, -ZW, ZW, Y_NAVE, 1.0, holes=[hole]))
    # aisle roofs (above the aisle ceilings, to close the building) are the slabs; a roof
    # curb around the opening
    g["walls"].append(boxes([[-1.5, Y_NAVE, -12.2], [-1.5, Y_NAVE, 12.0], [-1.7, Y_NAVE, -12.2],
                             [1.5, Y_NAVE, -12.2]],
                            [[1.5, Y_NAVE + 0.6, -12.0], [1.5, Y_NAVE + 0.6, 12.2],
                             [-1.5, Y_NAVE + 0.6, 12.2], [1.7, Y_NAVE + 0.6, 12.2]]))
    # lamps: a cap and a rod above each sphere (the spheres themselves are in hall.xml)
    caps = lathe([0, 0.1, 0.18, 0.2, 0.05, 0.05, 0], [0, 0, 0.05, 0.1, 0.16, 0.2, 0.2], 32)
    lamps = np.array(HALL_LAMPS)
    g["metal"].append(place(caps, lamps + [0, HALL_LAMP_RADIUS - 0.06, 0], rot_x(np.zeros(len(lamps)))))
    g["metal"].append(cylinders(lamps + [0, HALL_LAMP_RADIUS + 0.1, 0],
                                np.stack([lamps[:, 0], np.full(len(lamps), Y_AISLE - 0.05), lamps[:, 2]], -1),
                                0.015, 8, caps=False))
    return {k: Mesh.merge(v) for k, v in g.items()}
