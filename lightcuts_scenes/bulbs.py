"""The night street (``scenes/bulbs.xml``, ``scenes/bulbs_mesh.xml``): facades with
windows, a theatre with a marquee and a sign, awnings, cars, lamp posts, benches, a wet
road (68K triangles), lit by 2,194 bulbs on festoon strings and the marquee.
``bulbs.xml``: each bulb its own sphere emitter (the generated fragment
``generated/bulbs_lights.xml``); ``bulbs_mesh.xml`` (244K triangles): the same street, all
bulbs in one mesh emitter; ``bulbs_panels.xml``: bulbs.xml with a few big panel emitters
among the bulbs (:data:`STREET_PANELS`, mixed emitter sizes). :func:`bulbs_xml` writes the
XML files."""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from .files import XML_HEAD, fmt, write_scene_xml
from .mesh import (Mesh, boxes, cylinders, icosphere, lathe, place, rboxes, rot_z,
                   walls_with_openings)

#: the night street of ``bulbs.xml`` / ``bulbs_mesh.xml``: a street along -z between two
#: rows of facades (x = -+STREET_FACADE), the road (|x| < STREET_ROAD) between raised
#: sidewalks, a closing building at z = STREET_END
STREET_ROAD, STREET_FACADE, STREET_CURB, STREET_END, STREET_NEAR = 4.0, 6.5, 0.15, -44.0, 8.0
#: festoon strings across the street: their z, anchor x, anchor heights (alternating per
#: side), sag at mid-span, bulbs per string and how far a bulb hangs below its wire
FESTOON_Z = tuple(2.0 - 0.9 * k for k in range(43))
FESTOON_X, FESTOON_Y, FESTOON_SAG, FESTOON_BULBS, FESTOON_DROP = 6.35, (5.5, 6.1), 0.7, 42, 0.09
#: the theatre on the right side: its z range, the marquee canopy (x0, x1, y0, y1, z0, z1)
THEATRE = (-20.0, -8.0)
MARQUEE = (3.7, STREET_FACADE, 3.5, 4.1, -18.5, -9.5)
#: the theatre's blade sign (x0, x1, y0, y1), half thickness (it stands at _festoon_sign_z())
SIGN, SIGN_HALF_T = (5.0, STREET_FACADE, 4.6, 10.6), 0.1
#: every bulb: its radius; radiance scale of a warm-white bulb, the colours
BULB_RADIUS = 0.035
BULB_RADIANCE = 50.0
BULB_WARM = (1.0, 0.72, 0.42)
BULB_COLOURS = ((1.0, 0.03, 0.02), (0.05, 1.0, 0.08), (0.06, 0.15, 1.0), (1.0, 0.35, 0.02),
                (1.0, 0.04, 0.6))
#: icosphere subdivision of a bulb in bulbs_mesh.xml (80 triangles)
BULB_ICO_LEVEL = 1
#: bulbs_panels.xml's big emitters among the bulbs: (name, centre, outward normal, half
#: sizes along the panel's two axes, RGB radiance): the marquee's lit ceiling, two
#: billboards on the left facades, a screen on the building closing the street
STREET_PANELS = (
    ("marquee", (0.5 * (MARQUEE[0] + MARQUEE[1]), MARQUEE[2] - 0.005, 0.5 * (MARQUEE[4] + MARQUEE[5])),
     (0, -1, 0), (0.5 * (MARQUEE[1] - MARQUEE[0]) - 0.02, 0.5 * (MARQUEE[5] - MARQUEE[4]) - 0.02),
     (12.0, 10.5, 8.0)),
    ("billboard_near", (-STREET_FACADE + 0.2, 7.1, -10.0), (1, 0, 0), (2.0, 0.8), (13.0, 18.0, 25.0)),
    ("billboard_far", (-STREET_FACADE + 0.2, 7.1, -28.0), (1, 0, 0), (2.0, 0.8), (25.0, 12.0, 20.0)),
    ("screen", (0.0, 5.2, STREET_END + 0.05), (0, 0, 1), (3.0, 1.2), (15.0, 7.5, 3.0)),
)


def _festoon_sign_z() -> float:
    """z of the theatre's blade sign: midway between the two strings around the theatre's
    middle, so no string runs through it."""
    z = np.array(FESTOON_Z)
    mid = sum(THEATRE) / 2
    k = int(np.argmin(np.abs(z - mid)))
    k2 = k + 1 if z[k] > mid else k - 1
    return float((z[k] + z[k2]) / 2)


def _festoon_wire(k: int, t):
    """Points at parameters ``t`` (0: left anchor, 1: right) of string ``k``: a parabolic
    catenary between the two facades."""
    t = np.asarray(t, np.float64)
    yl, yr = FESTOON_Y[k % 2], FESTOON_Y[(k + 1) % 2]
    y = yl + (yr - yl) * t - 4 * FESTOON_SAG * t * (1 - t)
    return np.stack([FESTOON_X * (2 * t - 1), y, np.full_like(t, FESTOON_Z[k])], -1)


def street_bulbs() -> dict:
    """The bulbs of the night street: ``center`` (K,3), ``radiance`` (K,3) RGB and
    ``festoon`` (K,) bool (hanging from a string; the others sit on the theatre's marquee
    and sign). Deterministic (a fixed seed)."""
    rng = np.random.default_rng(20250601)
    r = BULB_RADIUS
    warm = np.array(BULB_WARM)
    colours = np.array(BULB_COLOURS)
    cen, rad = [], []
    # festoons: 30% of the strings are coloured (a repeating pattern of 2-5 colours)
    t = (np.arange(FESTOON_BULBS) + 0.5) / FESTOON_BULBS
    for k in range(len(FESTOON_Z)):
        c = _festoon_wire(k, t) - [0, FESTOON_DROP, 0]
        if rng.random() < 0.3:
            pat = colours[rng.permutation(len(colours))[:rng.integers(2, 6)]]
            col = pat[np.arange(FESTOON_BULBS) % len(pat)]
        else:
            col = np.broadcast_to(warm, (FESTOON_BULBS, 3))
        cen.append(c)
        rad.append(col * rng.uniform(0.8, 1.2, (FESTOON_BULBS, 1)))
    n_festoon = sum(len(c) for c in cen)
    # theatre marquee: rows under the canopy, on its front and on its ends (brighter warm)
    x0, x1, y0, y1, z0, z1 = MARQUEE
    e = r + 0.005
    X, Z = np.meshgrid(np.linspace(x0 + 0.3, x1 - 0.55, 4), np.linspace(z0 + 0.2, z1 - 0.2, 35),
                       indexing="ij")
    m = [np.stack([X.ravel(), np.full(X.size, y0 - e), Z.ravel()], -1)]
    Y, Z = np.meshgrid([y0 + 0.15, y1 - 0.15], np.linspace(z0 + 0.15, z1 - 0.15, 40), indexing="ij")
    m.append(np.stack([np.full(Y.size, x0 - e), Y.ravel(), Z.ravel()], -1))
    for zz in (z0 - e, z1 + e):
        Y, X = np.meshgrid([y0 + 0.15, y1 - 0.15], np.linspace(x0 + 0.15, x1 - 0.2, 10), indexing="ij")
        m.append(np.stack([X.ravel(), Y.ravel(), np.full(X.size, zz)], -1))
    # the blade sign: bulbs around its border on both faces
    zs, (sx0, sx1, sy0, sy1) = _festoon_sign_z(), SIGN
    a, b = sx1 - sx0 - 0.2, sy1 - sy0 - 0.2
    s = np.linspace(0, 2 * (a + b), 64, endpoint=False)
    px = np.where(s < a, s, np.where(s < a + b, a, np.where(s < 2 * a + b, 2 * a + b - s, 0)))
    py = np.where(s < a, 0, np.where(s < a + b, s - a, np.where(s < 2 * a + b, b, 2 * (a + b) - s)))
    for zz in (zs - SIGN_HALF_T - e, zs + SIGN_HALF_T + e):
        m.append(np.stack([sx0 + 0.1 + px, sy0 + 0.1 + py, np.full(len(s), zz)], -1))
    m = np.concatenate(m)
    cen.append(m)
    rad.append(np.broadcast_to(warm * 1.3, m.shape) * rng.uniform(0.9, 1.1, (len(m), 1)))
    center = np.concatenate(cen)
    festoon = np.arange(len(center)) < n_festoon
    return {"center": center, "radiance": BULB_RADIANCE * np.concatenate(rad), "festoon": festoon}


def bulb_mesh() -> Mesh:
    """All bulbs of :func:`street_bulbs` as icospheres in one mesh, each scaled to the
    analytic sphere's area (so one radiance emits the same power)."""
    ico = icosphere(BULB_ICO_LEVEL)
    a, b, c = (ico.v[ico.f[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    s = BULB_RADIUS * math.sqrt(4 * math.pi / area)
    return place(ico, street_bulbs()["center"], s=s)


def bulb_mesh_radiance() -> tuple:
    """The one radiance of bulbs_mesh.xml's emitter: the bulbs' mean (equal areas: the same
    total power as bulbs.xml)."""
    return tuple(float(x) for x in street_bulbs()["radiance"].mean(0))


def _block(side: int, z0: float, z1: float, h: float, rng, g: dict, facade: str,
           theatre: bool = False) -> None:
    """One building's facade on ``side`` (-1 left, +1 right) from z0 to z1, ``h`` high:
    a wall with recessed window panes and sills, a cornice, shop fronts with awnings (the
    theatre: four glass doors, no awnings)."""
    F = STREET_FACADE
    xs = lambda a, b: (min(side * a, side * b), max(side * a, side * b))  # noqa: E731
    w = z1 - z0
    open_ = []
    n = 4 if theatre else max(1, int((w - 0.8) / 2.2))
    zc = z0 + w * (np.arange(n) + 0.5) / n
    y = 3.9
    while y + 1.7 < h - 0.9:
        open_ += [(z - 0.55, z + 0.55, y, y + 1.7) for z in zc]
        y += 3.0
    ns, hw, top = (4, 0.8, 2.9) if theatre else (max(1, int((w - 1.0) / 3.5)), 1.3, 2.8)
    zsh = z0 + w * (np.arange(ns) + 0.5) / ns
    shop = [(z - hw, z + hw, STREET_CURB + 0.1, top) for z in zsh]
    c0, c1 = xs(F, F + 0.4)
    g[facade].append(walls_with_openings("x", c0, c1, z0, z1, 0, h, open_ + shop))
    o = np.array(open_ + shop)
    p0, p1 = xs(F + 0.12, F + 0.16)
    g["glass"].append(boxes(np.stack([np.full(len(o), p0), o[:, 2], o[:, 0]], -1),
                            np.stack([np.full(len(o), p1), o[:, 3], o[:, 1]], -1)))
    if open_:
        o = np.array(open_)
        s0, s1 = xs(F - 0.12, F)
        g["trim"].append(boxes(np.stack([np.full(len(o), s0), o[:, 2] - 0.07, o[:, 0] - 0.08], -1),
                               np.stack([np.full(len(o), s1), o[:, 2], o[:, 1] + 0.08], -1)))
    k0, k1 = xs(F - 0.3, F)
    g["trim"].append(boxes([[k0, h - 0.35, z0]], [[k1, h, z1]]))
    if not theatre:
        L, a, y_top = 1.5, 0.35, 3.15
        cx = side * (F - 0.5 * L * math.cos(a))
        cy = y_top - 0.5 * L * math.sin(a)
        for z in zsh:
            key = "awning_a" if rng.random() < 0.5 else "awning_b"
            g[key].append(rboxes([[cx, cy, z]], [L / 2, 0.02, 1.5], 0.01, 1, R=rot_z(side * a)))


def _car(x: float, z: float, g: dict, paint: str) -> None:
    g[paint].append(rboxes([[x, 0.62, z], [x, 1.18, z + 0.2]], [[0.88, 0.3, 2.2], [0.76, 0.26, 1.15]],
                           [0.12, 0.18], 3))
    g["glass"].append(rboxes([[x, 1.2, z + 0.2]], [0.78, 0.2, 1.1], 0.12, 2))
    wz = np.array([z - 1.4, z + 1.4, z - 1.4, z + 1.4])
    wx = np.array([x - 0.9, x - 0.9, x + 0.72, x + 0.72])
    g["tyres"].append(cylinders(np.stack([wx, np.full(4, 0.33), wz], -1),
                                np.stack([wx + 0.18, np.full(4, 0.33), wz], -1), 0.33, 20))


def street_meshes() -> dict:
    """The night street's meshes (everything but the bulbs) by material group (see
    ``scenes/bulbs.xml``)."""
    rng = np.random.default_rng(20250602)
    g = {k: [] for k in ("road", "markings", "sidewalk", "facade_a", "facade_b", "theatre",
                         "trim", "glass", "awning_a", "awning_b", "metal", "wood", "paint",
                         "tyres", "wire")}
    R, F, C, Z0, Z1 = STREET_ROAD, STREET_FACADE, STREET_CURB, STREET_END, STREET_NEAR
    g["road"].append(boxes([[-R, -0.2, Z0]], [[R, 0, Z1]]))
    g["sidewalk"].append(boxes([[-F, -0.2, Z0], [R, -0.2, Z0]], [[-R, C, Z1], [F, C, Z1]]))
    dz = np.arange(Z0 + 1.0, Z1 - 3.0, 6.0)
    g["markings"].append(boxes(np.stack([np.full(len(dz), -0.06), np.zeros(len(dz)), dz], -1),
                               np.stack([np.full(len(dz), 0.06), np.full(len(dz), 0.004), dz + 3.0], -1)))
    g["markings"].append(boxes([[-R + 0.2, 0, Z0], [R - 0.3, 0, Z0]],
                               [[-R + 0.3, 0.004, Z1], [R - 0.2, 0.004, Z1]]))
    # facades: buildings of random width and height along both sides, the theatre on the
    # right, a building closing the street
    for side in (-1, 1):
        spans = [(Z0, THEATRE[0]), (THEATRE[1], Z1)] if side > 0 else [(Z0, Z1)]
        for a, b in spans:
            z = a
            while z < b - 0.5:
                w = rng.uniform(6.0, 10.0)
                z_end = b if b - (z + w) < 4.0 else z + w
                _block(side, z, z_end, rng.uniform(9.0, 15.0), rng, g,
                       "facade_a" if rng.random() < 0.5 else "facade_b")
                z = z_end
    _block(1, THEATRE[0], THEATRE[1], 13.5, rng, g, "theatre", theatre=True)
    end = [(x - 0.6, x + 0.6, y, y + 1.7) for x in np.linspace(-5.0, 5.0, 5) for y in (3.9, 6.9)]
    end.append((-1.5, 1.5, C + 0.1, 2.8))
    g["facade_a"].append(walls_with_openings("z", Z0 - 0.4, Z0, -F - 0.4, F + 0.4, 0, 11.0, end))
    o = np.array(end)
    g["glass"].append(boxes(np.stack([o[:, 0], o[:, 2], np.full(len(o), Z0 - 0.16)], -1),
                            np.stack([o[:, 1], o[:, 3], np.full(len(o), Z0 - 0.12)], -1)))
    g["trim"].append(boxes([[-F - 0.4, 10.65, Z0]], [[F + 0.4, 11.0, Z0 + 0.3]]))
    # the theatre's marquee canopy and blade sign
    x0, x1, y0, y1, mz0, mz1 = MARQUEE
    zs, (sx0, sx1, sy0, sy1) = _festoon_sign_z(), SIGN
    g["metal"].append(boxes([[x0, y0, mz0], [sx0, sy0, zs - SIGN_HALF_T]],
                            [[x1, y1, mz1], [sx1, sy1, zs + SIGN_HALF_T]]))
    # festoon wires with their anchors, and a socket above each hanging bulb
    t = np.linspace(0, 1, 49)
    for k in range(len(FESTOON_Z)):
        P = _festoon_wire(k, t)
        g["wire"].append(cylinders(P[:-1], P[1:], 0.005, 5, caps=False))
    anc = np.concatenate([_festoon_wire(k, np.array([0.0, 1.0])) for k in range(len(FESTOON_Z))])
    wall = anc * [[F / FESTOON_X, 1, 1]]                  # brackets from the wall to the wire
    g["metal"].append(boxes(np.minimum(anc, wall) - [0, 0.03, 0.03],
                            np.maximum(anc, wall) + [0, 0.03, 0.03]))
    b = street_bulbs()
    c = b["center"][b["festoon"]]
    top = c + [0, BULB_RADIUS, 0]
    g["wire"].append(boxes(top - [0.012, 0, 0.012], top + [0.012, FESTOON_DROP - BULB_RADIUS, 0.012]))
    # street furniture: unlit lamp posts, benches, bollards, two parked cars
    post = lathe([0, 0.12, 0.12, 0.07, 0.05, 0.05, 0], [0, 0, 0.4, 0.5, 4.3, 4.5, 4.5], 12)
    pts = np.array([[s * (R + 0.35), C, z] for s in (-1, 1) for z in np.arange(-38.0, 6.0, 8.0)
                    if not (s > 0 and MARQUEE[4] - 0.5 < z < MARQUEE[5] + 0.5)])
    g["metal"].append(place(post, pts))
    g["metal"].append(rboxes(pts + [0, 4.65, 0], [0.16, 0.22, 0.16], 0.03, 2))
    bz = np.array([-30.0, -18.0, -2.0])
    bx = -F + 0.7
    for z in bz:
        g["wood"].append(rboxes([[bx, C + 0.45, z], [bx - 0.25, C + 0.75, z]],
                                [[0.22, 0.025, 0.9], [0.025, 0.2, 0.9]], 0.01, 2))
        g["metal"].append(boxes([[bx - 0.2, C, z - 0.8], [bx - 0.2, C, z + 0.75]],
                                [[bx + 0.2, C + 0.43, z - 0.75], [bx + 0.2, C + 0.43, z + 0.8]]))
    bol = lathe([0, 0.09, 0.09, 0.07, 0.0], [0, 0, 0.8, 0.9, 0.95], 16)
    g["metal"].append(place(bol, [[R + 0.3, C, z] for z in np.linspace(MARQUEE[4], MARQUEE[5], 6)]))
    _car(-3.0, -6.0, g, "paint")
    _car(3.0, -27.0, g, "metal")
    return {k: Mesh.merge(v) for k, v in g.items()}


def bulbs_meshes() -> dict:
    """``bulbs.xml``: the street (its bulbs are analytic spheres in generated/bulbs_lights.xml)."""
    return street_meshes()


def bulbs_mesh_meshes() -> dict:
    """``bulbs_mesh.xml``: the same street and all bulbs as one mesh (group ``lamps``)."""
    return {**street_meshes(), "lamps": bulb_mesh()}


def bulbs_lights_xml() -> str:
    """``generated/bulbs_lights.xml``: every bulb as its own sphere with an area emitter, as
    users write them (an include fragment of bulbs.xml, which declares the BSDF ``bulb``)."""
    b = street_bulbs()
    lines = ["<!-- The bulbs of bulbs.xml, written by lightcuts_scenes.bulbs (do not edit). -->",
             '<scene version="3.0.0">']
    for c, L in zip(b["center"], b["radiance"]):
        lines.append(f'    <shape type="sphere"><point name="center" x="{fmt(c[0])}" y="{fmt(c[1])}" '
                     f'z="{fmt(c[2])}"/><float name="radius" value="{fmt(BULB_RADIUS)}"/><ref id="bulb"/>'
                     f'<emitter type="area"><rgb name="radiance" value="{", ".join(fmt(x) for x in L)}"/>'
                     "</emitter></shape>")
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def panel_to_world(centre, normal, half) -> np.ndarray:
    """The 4x4 ``to_world`` of Mitsuba's ``rectangle`` ([-1, 1]^2 in z = 0, normal +z) that
    makes it a panel: ``half`` sizes along two axes orthogonal to ``normal``."""
    n = np.asarray(normal, np.float64)
    u = np.cross([0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0], n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u * half[0], v * half[1], n, centre
    return m


def panels_power() -> np.ndarray:
    """The panels' total emitted power, RGB (pi L area, one-sided)."""
    return sum(np.pi * 4 * h[0] * h[1] * np.asarray(L) for _, _, _, h, L in STREET_PANELS)


def _panels_xml() -> list[str]:
    lines = []
    for name, c, n, h, L in STREET_PANELS:
        m = panel_to_world(c, n, h)
        lines += [f'    <shape type="rectangle" id="panel_{name}">',
                  '        <transform name="to_world"><matrix value="'
                  + " ".join(fmt(x) for x in m.ravel()) + '"/></transform>',
                  '        <ref id="bulb"/>',
                  f'        <emitter type="area"><rgb name="radiance" value="{", ".join(fmt(x) for x in L)}"/></emitter>',
                  "    </shape>"]
    return lines


def _rough(kind: str, alpha: float, **more) -> tuple:
    return (kind, [("string", "distribution", "ggx"), ("float", "alpha", f"{alpha:.6g}")]
            + [(t, n, v) for n, (t, v) in more.items()])


def _diffuse(rgb: str) -> tuple:
    return ("diffuse", [("rgb", "reflectance", rgb)])


#: bulbs.xml / bulbs_mesh.xml: the BSDF of each street mesh group (type, [(tag, name, value)])
_BULBS_BSDFS = {
    "road": _rough("roughplastic", 0.08, int_ior=("float", "1.33"),
                   diffuse_reflectance=("rgb", "0.04, 0.04, 0.045")),
    "markings": _diffuse("0.65, 0.65, 0.6"),
    "sidewalk": _diffuse("0.32, 0.31, 0.3"),
    "facade_a": _diffuse("0.45, 0.24, 0.17"),
    "facade_b": _diffuse("0.62, 0.57, 0.48"),
    "theatre": _diffuse("0.55, 0.5, 0.42"),
    "trim": _diffuse("0.7, 0.68, 0.62"),
    "glass": _rough("roughplastic", 0.05, diffuse_reflectance=("rgb", "0.02, 0.02, 0.025")),
    "awning_a": _diffuse("0.5, 0.08, 0.07"),
    "awning_b": _diffuse("0.1, 0.3, 0.15"),
    "metal": _rough("roughconductor", 0.25, material=("string", "Cr")),
    "wood": _diffuse("0.4, 0.25, 0.13"),
    "paint": _rough("roughplastic", 0.15, diffuse_reflectance=("rgb", "0.45, 0.04, 0.04")),
    "tyres": _diffuse("0.03, 0.03, 0.03"),
    "wire": _diffuse("0.03, 0.03, 0.03"),
}


def _bsdf_xml(bid: str) -> list[str]:
    kind, params = _BULBS_BSDFS[bid]
    el = [f'<{t} name="{n}" value="{v}"/>' for t, n, v in params]
    if len(el) == 1:
        return [f'    <bsdf type="{kind}" id="{bid}">{el[0]}</bsdf>']
    return [f'    <bsdf type="{kind}" id="{bid}">'] + [f"        {e}" for e in el] + ["    </bsdf>"]


#: VPLs per bulb meant for bulbs.xml (area_vpls counts VPLs per area emitter)
BULB_VPLS = 8


def bulbs_xml(name: str) -> str:
    """The text of ``scenes/bulbs.xml`` (``name="bulbs"``: every bulb its own sphere
    emitter, in the generated fragment generated/bulbs_lights.xml) or
    ``scenes/bulbs_mesh.xml`` (``"bulbs_mesh"``: all bulbs in one mesh emitter)."""
    if name not in ("bulbs", "bulbs_mesh", "bulbs_panels"):
        raise ValueError(f"unknown bulbs scene {name!r}; known: bulbs, bulbs_mesh, bulbs_panels")
    b = street_bulbs()
    n, nf = len(b["center"]), int(b["festoon"].sum())
    street = street_meshes()
    tri = sum(m.triangles for m in street.values())
    lamps = bulb_mesh().triangles
    L = bulb_mesh_radiance()
    power = [n * math.pi * 4 * math.pi * BULB_RADIUS ** 2 * x for x in L]
    street_text = (
        f"a {STREET_NEAR - STREET_END:g} m street between two rows of facades (brick and plaster, "
        "recessed dark-glass windows with sills, cornices, shop fronts under red and green "
        "awnings) and a theatre with a marquee canopy and a blade sign; a wet road "
        "(roughplastic, alpha 0.08), sidewalks, unlit lamp posts, benches, bollards, two parked "
        "cars (red paint: roughplastic, alpha 0.15; chrome: roughconductor, alpha 0.25). Lit "
        f"only by {n:,} bulbs (radius {fmt(BULB_RADIUS)} m): {nf:,} hang from {len(FESTOON_Z)} "
        "festoon strings across the street (warm white, 30% of the strings in patterns of "
        f"coloured bulbs), {n - nf:,} sit on the theatre's marquee and sign. ")
    if name == "bulbs":
        head = ("Many-emitter night street: " + street_text
                + "Each bulb is its own analytic sphere with its own area emitter, as users write "
                "them, listed in generated/bulbs_lights.xml (an include fragment). "
                "bulbs_mesh.xml is the same scene with all bulbs in one mesh emitter. "
                f"{tri:,} triangles in generated/bulbs_*.ply. ")
        vpl = (f"Intended VPLs: area_vpls={BULB_VPLS} (VPLs per area emitter: "
               f"{n:,} x {BULB_VPLS} = {n * BULB_VPLS:,} direct).")
    elif name == "bulbs_panels":
        pp = panels_power()
        head = ("Many-emitter night street of mixed emitter sizes: the scene of bulbs.xml, "
                + street_text + f"Among the bulbs, {len(STREET_PANELS)} big panels (rectangle "
                "area emitters, one-sided): the marquee's lit ceiling, two billboards on the "
                "left facades and a screen on the building closing the street, emitting "
                f"{', '.join(fmt(p) for p in pp)} RGB together. It loads bulbs.xml's files "
                "(generated/bulbs_*.ply and the fragment generated/bulbs_lights.xml). ")
        vpl = (f"Intended VPLs: area_vpls={BULB_VPLS} per area emitter (the panels' light is "
               "then coarse: their emitter leaves or more VPLs sample it).")
    else:
        head = ("Many-emitter night street, one mesh emitter: the scene of bulbs.xml, " + street_text
                + f"Here all bulbs are ONE mesh (icospheres of {lamps // n} triangles, each of "
                "its sphere's area) with one area emitter of the bulbs' mean radiance: the same "
                f"total power, one colour. {tri + lamps:,} triangles ({lamps:,} of them bulbs) "
                "in generated/bulbs_mesh_*.ply (the street's files: the bytes of bulbs.xml's). ")
        vpl = (f"Intended VPLs: area_vpls={n * BULB_VPLS:,} (all on the one emitter: as many "
               f"as bulbs.xml's {n:,} x {BULB_VPLS}).")
    head += (f"The meshes are written by lightcuts_scenes (lightcuts_scenes.ensure_for(this file) "
             f"or `python scenes/make_scenes.py {name}`: not committed). Total emitted power "
             f"{', '.join(fmt(p) for p in power)} RGB (pi * L * area over the bulbs). " + vpl
             + " Written by lightcuts_scenes.bulbs.bulbs_xml (scenes/make_scenes.py, option xml).")
    lines = textwrap.wrap(head, 88, initial_indent="<!-- ", subsequent_indent="     ",
                          break_on_hyphens=False)
    lines[-1] += " -->"
    lines += [
        *XML_HEAD,
        '    <sensor type="perspective">',
        '        <float name="fov" value="70"/>',
        '        <string name="fov_axis" value="x"/>',
        '        <transform name="to_world">',
        '            <lookat origin="1.0, 1.7, 5.0" target="-0.8, 3.2, -30.0" up="0, 1, 0"/>',
        "        </transform>",
        '        <sampler type="independent">',
        '            <integer name="sample_count" value="$spp"/>',
        "        </sampler>",
        '        <film type="hdrfilm">',
        '            <integer name="width" value="$res_x"/>',
        '            <integer name="height" value="$res_y"/>',
        '            <string name="pixel_format" value="rgb"/>',
        '            <rfilter type="box"/>',
        "        </film>",
        "    </sensor>",
        "",
    ]
    lines += [x for g in street for x in _bsdf_xml(g)]
    lines += ['    <bsdf type="diffuse" id="bulb"><rgb name="reflectance" value="0, 0, 0"/></bsdf>', ""]
    files = "bulbs" if name == "bulbs_panels" else name
    lines += [f'    <shape type="ply"><string name="filename" value="generated/{files}_{g}.ply"/>'
              f'<ref id="{g}"/></shape>' for g in street]
    lines.append("")
    if name in ("bulbs", "bulbs_panels"):
        lines.append('    <include filename="generated/bulbs_lights.xml"/>')
        if name == "bulbs_panels":
            lines += [""] + _panels_xml()
    else:
        rgb = ", ".join(fmt(x) for x in L)
        lines += ['    <shape type="ply">',
                  f'        <string name="filename" value="generated/{name}_lamps.ply"/>',
                  '        <ref id="bulb"/>',
                  f'        <emitter type="area"><rgb name="radiance" value="{rgb}"/></emitter>',
                  "    </shape>"]
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def write_bulbs_xml(scenes_dir=None) -> list[Path]:
    """Write ``bulbs.xml``, ``bulbs_mesh.xml`` and ``bulbs_panels.xml`` into ``scenes_dir``
    (default ``scenes/``)."""
    return write_scene_xml({name: bulbs_xml(name)
                            for name in ("bulbs", "bulbs_mesh", "bulbs_panels")},
                           scenes_dir)
