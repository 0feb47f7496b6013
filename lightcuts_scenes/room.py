"""The Room (``scenes/room.xml``): a closed 10 x 8 x 3 m room, 524K triangles: dining table
and eight chairs, sofa and armchair, coffee table, three bookshelves full of books,
sideboard, vases, a potted plant, stacked boxes; three ceiling area lights
(:data:`ROOM_LIGHTS`, the emitters themselves are in the XML)."""
from __future__ import annotations

import numpy as np

from .mesh import Mesh, boxes, cylinders, lathe, leaf, place, rboxes, rot_x, rot_y, rot_z

def _turned(h, r, seg, rings=24, bulges=((0.3, 0.35), (0.8, 0.25))):
    """A turned (lathe) leg of height h and radius r: a slim shaft with bulges."""
    t = np.linspace(0, 1, rings)
    prof = r * (0.65 + 0.1 * np.cos(np.pi * t))
    for c, a in bulges:
        prof = prof + r * a * np.exp(-((t - c) / 0.05) ** 2)
    rr = np.concatenate([[0], prof, [0]])
    yy = np.concatenate([[0], t * h, [h]])
    rr = np.concatenate([rr[:1], rr[1:2], rr[1:-1], rr[-2:-1], rr[-1:]])
    yy = np.concatenate([yy[:1], yy[1:2], yy[1:-1], yy[-2:-1], yy[-1:]])
    return lathe(rr, yy, seg)


def _chair() -> dict:
    """A dining chair in local coordinates: seat centred at x=z=0, facing +z."""
    sw, sd, sh = 0.22, 0.21, 0.45
    leg = _turned(sh - 0.03, 0.022, 24, 26)
    legs = place(leg, [[-sw + 0.03, 0, -sd + 0.03], [sw - 0.03, 0, -sd + 0.03],
                       [-sw + 0.03, 0, sd - 0.03], [sw - 0.03, 0, sd - 0.03]])
    seat = rboxes([0, sh, 0], [sw, 0.025, sd], 0.015, 4)
    post = _turned(0.5, 0.02, 24, 30, bulges=((0.15, 0.3), (0.55, 0.2), (0.95, 0.4)))
    posts = place(post, [[-sw + 0.03, sh + 0.02, -sd + 0.03], [sw - 0.03, sh + 0.02, -sd + 0.03]])
    spindle = _turned(0.32, 0.009, 16, 18, bulges=((0.5, 0.6),))
    xs = np.linspace(-sw + 0.09, sw - 0.09, 5)
    spind = place(spindle, np.stack([xs, np.full(5, sh + 0.05), np.full(5, -sd + 0.03)], -1))
    rail = rboxes([0, sh + 0.42, -sd + 0.03], [sw - 0.01, 0.04, 0.018], 0.012, 4)
    stretch = cylinders([[-sw + 0.03, 0.15, -sd + 0.03], [-sw + 0.03, 0.15, -sd + 0.03]],
                        [[sw - 0.03, 0.15, -sd + 0.03], [-sw + 0.03, 0.15, sd - 0.03]], 0.01, 16)
    return {"wood": Mesh.merge([legs, seat, posts, spind, rail, stretch])}


def _sofa(seats: int, rng) -> dict:
    """A sofa with ``seats`` seat and back cushions; local: centred, back towards -z."""
    W = 0.75 * seats / 2 + 0.18          # half width incl. arms
    D, H = 0.45, 0.42
    frame = [rboxes([0, 0.25, 0], [W, 0.13, D], 0.05, 6),                       # base
             rboxes([0, 0.62, -D + 0.11], [W, 0.32, 0.11], 0.06, 6),            # back
             rboxes([[-W + 0.09, 0.5, 0.0], [W - 0.09, 0.5, 0.0]],
                    [0.09, 0.2, D], 0.07, 7)]                                  # arms
    cw = (W - 0.18) / seats
    cx = -W + 0.18 + cw * (2 * np.arange(seats) + 1)
    jit = rng.uniform(-0.008, 0.008, (seats, 3))
    seat = rboxes(np.stack([cx, np.full(seats, H), np.full(seats, 0.08)], -1) + jit,
                  [cw - 0.01, 0.06, D - 0.1], 0.05, 8)
    back = rboxes(np.stack([cx, np.full(seats, 0.78), np.full(seats, -D + 0.3)], -1) + jit,
                  [cw - 0.01, 0.2, 0.08], 0.07, 8, R=rot_x(-0.12))
    foot = lathe([0, 0.03, 0.025, 0.02, 0], [0, 0, 0.06, 0.12, 0.12], 24)
    feet = place(foot, [[-W + 0.06, 0, -D + 0.06], [W - 0.06, 0, -D + 0.06],
                        [-W + 0.06, 0, D - 0.06], [W - 0.06, 0, D - 0.06]])
    pillow = rboxes([[-W + 0.35, 0.6, -0.05], [W - 0.35, 0.6, -0.05]], [0.16, 0.16, 0.05], 0.05, 8,
                    R=rot_y(np.array([0.3, -0.3])) @ rot_x(-0.3))
    return {"fabric": Mesh.merge(frame + [seat, back]), "wood": feet, "cushion": pillow}


def _vase(rng, h, r, seg=64, n=44):
    t = np.linspace(0, 1, n)
    a, b = rng.uniform(0.2, 0.5), rng.uniform(0.55, 0.85)
    prof = r * (0.55 + 0.45 * np.sin(np.pi * (t * 0.9 + 0.05)) ** 1.5
                - 0.35 * np.exp(-((t - b) / 0.08) ** 2) + 0.1 * np.exp(-((t - a) / 0.1) ** 2))
    prof[-4:] = prof[-5] + np.array([0.02, 0.03, 0.03, 0.03]) * r * 8
    rr = np.concatenate([[0], prof, [0.85 * prof[-1]]])
    yy = np.concatenate([[0], t * h, [h - 0.01]])
    return lathe(rr, yy, seg)


BOOK_K = 3        #: rounding segments of a book: 12 * (2k+1)^2 triangles each


def _books(rng, x0, x1, y, z, depth) -> Mesh:
    """Rows of books standing on a shelf from x0 to x1 at height y, spines at +z."""
    cs, hs, ts, ds, tilts = [], [], [], [], []
    x = x0 + 0.01
    while True:
        t = rng.uniform(0.012, 0.028)
        h = rng.uniform(0.09, 0.15)
        d = rng.uniform(0.7, 0.95) * depth / 2
        if x + 2 * t > x1 - 0.01:
            break
        gap = rng.random() < 0.06
        if gap:
            x += rng.uniform(0.05, 0.12)
            continue
        tilt = 0.0
        cs.append([x + t, y + h, z + depth - d - 0.01])
        hs.append(h), ts.append(t), ds.append(d), tilts.append(tilt)
        x += 2 * t + 0.002
    cs = np.array(cs)
    half = np.stack([ts, hs, ds], -1)
    return rboxes(cs, half, np.minimum(0.006, 0.8 * np.array(ts)), BOOK_K)


def _bookshelf(rng, x0, x1, z_back, height=2.1, depth=0.36, shelves=6):
    th = 0.018
    z1 = z_back + depth
    ys = np.linspace(0.08, height - th, shelves)
    parts = [boxes([[x0, 0, z_back], [x1 - th, 0, z_back]], [[x0 + th, height, z1], [x1, height, z1]]),
             boxes(np.stack([np.full(shelves, x0 + th), ys, np.full(shelves, z_back)], -1),
                   np.stack([np.full(shelves, x1 - th), ys + th, np.full(shelves, z1)], -1)),
             boxes([[x0, 0, z_back - 0.01]], [[x1, height, z_back]])]
    books = [_books(rng, x0 + th, x1 - th, y + th, z_back, depth) for y in ys[:-1]]
    return Mesh.merge(parts), books


def _plant(rng, base, n_leaves=260) -> dict:
    pot = lathe([0, 0.16, 0.2, 0.21, 0.19, 0.19, 0],
                [0, 0, 0.36, 0.38, 0.38, 0.34, 0.34], 48)
    lf = leaf(0.28, 0.07, 10, 3)
    ang = rng.uniform(0, 2 * np.pi, n_leaves)
    elev = rng.uniform(-0.3, 0.9, n_leaves)
    hgt = rng.uniform(0.45, 1.35, n_leaves)
    R = rot_y(ang) @ rot_x(-elev)
    t = np.stack([np.zeros(n_leaves), hgt, np.zeros(n_leaves)], -1) \
        + rng.uniform(-0.02, 0.02, (n_leaves, 3))
    leaves = place(lf, t, R, rng.uniform(0.8, 1.25, n_leaves)[:, None] * np.ones(3))
    stems = cylinders([[0, 0.3, 0]] * 3, [[0.05, 1.4, 0.02], [-0.04, 1.2, 0.05],
                                          [0.01, 1.0, -0.05]], 0.012, 12)
    b = np.asarray(base, np.float64)
    return {"glossy": place(pot, b[None]),
            "leaves": place(Mesh.merge([leaves, stems]), b[None])}


def room_meshes() -> dict:
    """The Room's meshes by material group (see ``scenes/room.xml``)."""
    rng = np.random.default_rng(20250514)
    g = {k: [] for k in ("walls", "floor", "ceiling", "white", "wood", "fabric", "cushion",
                         "books_a", "books_b", "books_c", "cardboard", "glossy", "leaves")}
    X, Y, Z, T = 5.0, 3.0, 4.0, 0.2
    # shell: floor, ceiling, four walls (boxes: their inner faces face the room)
    g["floor"].append(boxes([[-X - T, -T, -Z - T]], [[X + T, 0, Z + T]]))
    g["ceiling"].append(boxes([[-X - T, Y, -Z - T]], [[X + T, Y + T, Z + T]]))
    g["walls"].append(boxes([[-X - T, 0, -Z - T], [-X - T, 0, Z], [-X - T, 0, -Z], [X, 0, -Z]],
                            [[X + T, Y, -Z], [X + T, Y, Z + T], [-X, Y, Z], [X + T, Y, Z]]))
    # skirting boards and a cornice
    for y0, y1, d in ((0.0, 0.1, 0.015), (Y - 0.08, Y, 0.04)):
        g["white"].append(boxes([[-X, y0, -Z], [-X, y0, Z - d], [-X, y0, -Z], [X - d, y0, -Z]],
                                [[X, y1, -Z + d], [X, y1, Z], [-X + d, y1, Z], [X, y1, Z]]))
    # ceiling light housings (frames around the three emitter rectangles of room.xml)
    for cx, cz, hx, hz in ROOM_LIGHTS:
        x0, x1, z0, z1, y0, e = cx - hx, cx + hx, cz - hz, cz + hz, Y - 0.05, 0.06
        g["white"].append(boxes([[x0 - e, y0, z0 - e], [x0 - e, y0, z1], [x0 - e, y0, z0], [x1, y0, z0]],
                                [[x1 + e, Y, z0], [x1 + e, Y, z1 + e], [x0, Y, z1], [x1 + e, Y, z1]]))
    # rug
    g["fabric"].append(rboxes([[-2.6, 0.006, 0.7]], [1.5, 0.006, 1.1], 0.005, 2))
    # dining table with turned legs, six chairs
    tx, tz = 1.3, -1.5
    g["wood"].append(rboxes([[tx, 0.735, tz]], [0.95, 0.025, 0.5], 0.02, 5))
    leg = _turned(0.71, 0.04, 32, 48, bulges=((0.2, 0.4), (0.5, 0.25), (0.8, 0.35)))
    g["wood"].append(place(leg, [[tx - 0.85, 0, tz - 0.4], [tx + 0.85, 0, tz - 0.4],
                                 [tx - 0.85, 0, tz + 0.4], [tx + 0.85, 0, tz + 0.4]]))
    g["wood"].append(boxes([[tx - 0.82, 0.62, tz - 0.42], [tx - 0.82, 0.62, tz + 0.4],
                            [tx - 0.87, 0.62, tz - 0.4], [tx + 0.83, 0.62, tz - 0.4]],
                           [[tx + 0.82, 0.71, tz - 0.4], [tx + 0.82, 0.71, tz + 0.42],
                            [tx - 0.83, 0.71, tz + 0.4], [tx + 0.87, 0.71, tz + 0.4]]))
    chair = _chair()["wood"]
    cxs = np.array([tx - 0.55, tx, tx + 0.55, tx - 0.55, tx, tx + 0.55, tx - 1.2, tx + 1.2])
    czs = np.array([tz - 0.62, tz - 0.68, tz - 0.6, tz + 0.6, tz + 0.66, tz + 0.62, tz, tz])
    yaw = np.array([0, 0, 0, np.pi, np.pi, np.pi, np.pi / 2, -np.pi / 2])
    yaw = yaw + rng.uniform(-0.12, 0.12, len(yaw))
    g["wood"].append(place(chair, np.stack([cxs, np.zeros_like(cxs), czs], -1), rot_y(yaw)))
    # bowl and vases on the table
    bowl = lathe([0, 0.06, 0.14, 0.16, 0.155, 0.13, 0.05, 0],
                 [0, 0, 0.04, 0.09, 0.09, 0.05, 0.012, 0.012], 64)
    g["glossy"].append(place(bowl, [[tx + 0.2, 0.76, tz + 0.05]]))
    # living corner: sofa against the left wall facing +x, armchair, coffee table
    sofa = _sofa(3, rng)
    arm = _sofa(1, rng)
    for key, m in sofa.items():
        g[key].append(place(m, [[-X + 0.5, 0, 0.7]], rot_y(np.pi / 2)))
    for key, m in arm.items():
        g[key].append(place(m, [[-2.2, 0, 2.75]], rot_y(np.pi + 0.5)))
    top = lathe([0, 0.5, 0.52, 0.53, 0.52, 0.5, 0], [0, 0, 0.005, 0.02, 0.035, 0.04, 0.04], 128)
    g["glossy"].append(place(top, [[-2.7, 0.42, 0.7]]))
    t = np.linspace(0, 1, 80)
    ped_r = 0.05 + 0.03 * np.cos(2 * np.pi * t) ** 2 + 0.18 * np.exp(-(t / 0.12) ** 2)
    g["wood"].append(place(lathe(np.concatenate([[0], ped_r, [0]]),
                                 np.concatenate([[0], t * 0.42, [0.42]]), 64), [[-2.7, 0, 0.7]]))
    # two bookshelves against the back wall, books in three colours
    books = []
    for x0, x1 in ((-4.6, -3.0), (-2.9, -1.3), (-1.2, 0.0)):
        frame, bks = _bookshelf(rng, x0, x1, -Z)
        g["white"].append(frame)
        books += bks
    books = Mesh.merge(books)
    per = 12 * (2 * BOOK_K + 1) ** 2
    nb = books.triangles // per
    colour = rng.integers(0, 3, nb)
    fb = books.f.reshape(nb, per, 3)
    for c, key in enumerate(("books_a", "books_b", "books_c")):
        sel = fb[colour == c].reshape(-1, 3)
        used, inv = np.unique(sel, return_inverse=True)
        g[key].append(Mesh(books.v[used], books.n[used], inv.reshape(-1, 3)))
    # vases on the bookshelves and the sideboard
    # (x, y, z, height): on the bookshelves, the sideboard, the coffee table, the floor
    spots = [(-4.2, 2.1, -3.82, 0.3), (-3.4, 2.1, -3.82, 0.22), (-2.1, 2.1, -3.82, 0.32),
             (-0.6, 2.1, -3.82, 0.26), (4.72, 0.91, -2.65, 0.3), (4.72, 0.91, -1.55, 0.22),
             (-2.85, 0.46, 0.55, 0.2), (-4.55, 0.0, -1.0, 0.62)]
    for x, y, z, h in spots:
        g["glossy"].append(place(_vase(rng, h, h * rng.uniform(0.25, 0.38)), [[x, y, z]]))
    # sideboard against the right wall
    sbx, sbz = X - 0.25, -2.1
    g["wood"].append(rboxes([[sbx, 0.5, sbz]], [0.23, 0.38, 0.9], 0.01, 3))
    g["wood"].append(rboxes([[sbx - 0.005, 0.895, sbz]], [0.26, 0.015, 0.95], 0.01, 3))
    dz = np.array([-0.67, -0.22, 0.22, 0.67])
    g["white"].append(rboxes(np.stack([np.full(4, sbx - 0.235), np.full(4, 0.5), sbz + dz], -1),
                             [0.01, 0.33, 0.21], 0.006, 2))
    knob = lathe([0, 0.012, 0.015, 0.008, 0], [0, 0, 0.01, 0.025, 0.025], 24)
    g["glossy"].append(place(knob, np.stack([np.full(4, sbx - 0.245), np.full(4, 0.6),
                                             sbz + dz + np.array([0.15, -0.15, 0.15, -0.15])], -1),
                             rot_z(np.pi / 2)))
    feet = lathe([0, 0.025, 0.02, 0], [0, 0, 0.12, 0.12], 24)
    g["wood"].append(place(feet, [[sbx - 0.18, 0, sbz - 0.85], [sbx + 0.18, 0, sbz - 0.85],
                                  [sbx - 0.18, 0, sbz + 0.85], [sbx + 0.18, 0, sbz + 0.85]]))
    # stacked boxes in the back-right corner
    bc, bh = [], []
    y = 0.0
    for i in range(4):
        h = rng.uniform(0.18, 0.3)
        bc.append([X - 0.45 + rng.uniform(-0.06, 0.06), y + h, -Z + 0.5 + rng.uniform(-0.06, 0.06)])
        bh.append([0.32 - 0.03 * i, h, 0.3 - 0.02 * i])
        y += 2 * h
    bc += [[X - 1.15, 0.2, -Z + 0.4], [X - 1.1, 0.55, -Z + 0.45]]
    bh += [[0.25, 0.2, 0.3], [0.2, 0.15, 0.2]]
    yaws = rng.uniform(-0.25, 0.25, len(bc))
    g["cardboard"].append(rboxes(bc, bh, 0.01, 2, R=rot_y(yaws)))
    # a potted plant beside the sofa
    for key, m in _plant(rng, [-4.45, 0, 2.5]).items():
        g[key].append(m)
    return {k: Mesh.merge(v) for k, v in g.items()}


#: the Room's ceiling lights: centre x, z and half sizes (must match scenes/room.xml)
ROOM_LIGHTS = ((1.3, -1.5, 0.6, 0.25), (-2.7, 0.7, 0.45, 0.45), (2.6, 2.2, 0.5, 0.3))
