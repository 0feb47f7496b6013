"""Stochastic lightcuts: one light sampled below every node of a cut (Yuksel 2019).

For a shading point x and a cut C (any set of nodes covering every light once), the
estimate is ``L(x) = sum_{n in C} f(x, l_n) I_{l_n} / p(l_n | n)`` with ``f = M G V`` of
light ``l_n``, drawn below n by a descent: at each inner node the walk goes to child c with
probability ``w(c) / (w(left) + w(right))`` and ``p(l_n | n)`` is the product of those
choices. For any cut chosen independently of these random numbers and any ``w`` that is
> 0 wherever a light can contribute, the estimate is unbiased with respect to the exact
VPL sum (DESIGN.md §4). ``w`` is :meth:`~lightcuts_mi.cutsearch.CutSearch.importance`:
the material bound times intensity times a distance-clamped geometric bound, so a near
light in a big cluster is drawn often, and a glossy lobe draws the lights in its peak.

Emitter leaves: a drawn VPL is a point of its emitter, and the VPLs of a small emitter put
the 1/d^2 of a point light centimetres from a surface (a bulb by its socket) into the
estimate; that near field is where the estimator's variance lives, and a fixed point set
never converges there. So (``emitter_leaves``, on by default) the direct VPLs of each small
area emitter are replaced in the tree by one leaf that stands for the emitter
(:func:`emitter_lights`: the emitter's power, the box of its shape, a whole-sphere cone:
:func:`~lightcuts_mi.lighttree.widen_leaves`, with the ancestors refitted, so that its
importance bounds the emitter wherever it can light the point); drawn, the leaf's estimate
is ``M L_e V / (p(leaf) p(w))`` with the direction w drawn by the emitter itself (Mitsuba's
``sample_direction``: solid-angle sampling of a sphere, area sampling of a mesh, as in
``path``). Direct light then converges to the emitters' own integral whatever the VPLs
(they only place the leaf's representative for the cut selection), and the tree has one
leaf per bulb instead of one per VPL. (Multiple importance sampling of these leaves with
one BSDF sample per point was tried and measured worse on the bulb street: the rare BSDF
hits of small bulbs add more variance than they remove.)

The random number of each (point, node) entry, and of each level of its descent, is a
hash of the point's pixel, the node, the level and the render key (seed, pass): the same
seed gives the same image, and the estimate of a point does not depend on the batch.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

import numpy as np

from .arrays import from_numpy, scatter_add, u32, vec3
from .cutsearch import _add3
from .shading import ShadingPoints, light_terms, occluded
from .vpls import SOURCE_DIRECT, PointLights

#: emitters whose box diagonal is at most this share of the scene's diagonal are sampled
#: by themselves at the leaves (larger ones keep their VPLs: their leaves' small boxes and
#: cones are what makes the importance of a big light local)
EMITTER_LEAF_SIZE = 0.125


def emitter_boxes(scene: "mi.Scene", scene_diag: float) -> tuple:
    """The box of every emitter of ``scene`` with a shape (lo, hi: (E,3)) and whether it is
    small enough to be a leaf of its own (diagonal at most ``EMITTER_LEAF_SIZE`` of the
    scene's). Once per scene: it does not change between passes."""
    emitters = scene.emitters()
    E = len(emitters)
    lo = np.zeros((E, 3), np.float32)
    hi = np.zeros((E, 3), np.float32)
    small = np.zeros(E, bool)
    for i, e in enumerate(emitters):
        if e.get_shape() is None:
            continue
        bb = e.bbox()
        lo[i], hi[i] = np.array(bb.min, np.float32), np.array(bb.max, np.float32)
        small[i] = np.linalg.norm(hi[i] - lo[i]) <= EMITTER_LEAF_SIZE * scene_diag
    return lo, hi, small


def emitter_lights(lights: PointLights, boxes: tuple) -> tuple:
    """``lights`` with the direct VPLs of every small area emitter (``boxes``:
    :func:`emitter_boxes`) replaced by one light per emitter, which stands for it (its
    brightest VPL's position and normal, the emitter's power): the lights, the indices of
    those leaves, their emitters' boxes (lo, hi: (n,3) each) and which lights stand for
    their emitter (Bool per light)."""
    lo, hi, small = boxes
    em = np.asarray(lights.emitter, np.int64)
    direct = np.asarray(lights.source) == SOURCE_DIRECT
    h = lights.numpy()
    h["emitter"], h["source"] = em, np.asarray(lights.source)
    stand = direct & small[em]
    if not stand.any():
        return lights, np.zeros(0, np.int64), lo[:0], hi[:0], \
            from_numpy(mi.Bool, np.zeros(em.size, bool))
    keep = np.flatnonzero(~stand)
    idx = np.flatnonzero(stand)
    I = h["intensity"][idx].astype(np.float64)
    ems, inv = np.unique(em[idx], return_inverse=True)
    power = np.zeros((ems.size, 3))
    np.add.at(power, inv, I)
    best = np.full(ems.size, -1, np.int64)          # each emitter's brightest VPL
    order = np.lexsort((I.mean(axis=1), inv))
    best[inv[order]] = idx[order]
    sel = np.concatenate([keep, best])
    out = {k: v[sel].copy() for k, v in h.items()}
    out["intensity"][keep.size:] = power
    leaves = np.arange(keep.size, sel.size)
    standin = np.zeros(sel.size, bool)
    standin[leaves] = True
    new = PointLights(lights.kind, vec3(mi.Point3f, out["p"]), vec3(mi.Vector3f, out["n"]),
                      vec3(mi.Color3f, out["intensity"]), from_numpy(mi.Float, out["clamp"]),
                      u32(out["emitter"]), u32(out["source"]), lights.emitters_dr)
    return new, leaves, lo[ems], hi[ems], from_numpy(mi.Bool, standin)


class StochasticEstimator:
    """Estimates of points from their cuts, one sampled light (and ray) per cut node."""

    def __init__(self, search, scene: "mi.Scene", standins: dict | None = None):
        """``standins``: kind -> Bool per light of its tree, whether the light stands for
        its emitter (:func:`emitter_lights`)."""
        self.search = search
        self.scene = scene
        self.standins = standins or {}

    def estimate(self, pts: ShadingPoints, cuts: dict, key: int) -> tuple:
        """``cuts``: kind -> (point, node) entries (each point's cut). Returns the radiance
        (Color3f per point), the shadow rays per point (UInt32) and the cut size per point."""
        s = self.search
        P = pts.count
        total = dr.zeros(mi.Color3d, P)
        rays = dr.zeros(mi.UInt32, P)
        size = dr.zeros(mi.UInt32, P)
        if P == 0:
            return mi.Color3f(total), rays, size
        pdata = s.point_data(pts)
        k = dr.opaque(mi.UInt32, key & 0xFFFFFFFF)
        for kind, (point, node) in cuts.items():
            if not dr.width(point):
                continue
            tree = s.trees[kind]
            seed = dr.gather(mi.UInt32, pts.pixel, point) * 0x9E3779B1 + node
            light, pdf = self.descend(tree, pdata, point, node, seed, k)
            mask = self.standins.get(kind)
            standin = dr.gather(mi.Bool, mask, light) if mask is not None else mi.Bool(False)
            mg, ray, active = light_terms(pts, point, tree.lights, light, ~standin)
            visible = active & ~occluded(self.scene, ray, active, s.ray_clock)
            L = dr.select(visible, mg * dr.gather(mi.Color3f, tree.intensity, light) / pdf, 0.0)
            _add3(total, L, point)
            scatter_add(rays, mi.UInt32(active), point)
            scatter_add(size, 1, point)
            dr.eval(total, rays, size)
            idx = dr.compress(standin) if mask is not None else None
            if idx is not None and dr.width(idx):
                pt = dr.gather(mi.UInt32, point, idx)
                l = dr.gather(mi.UInt32, light, idx)
                L, active = self._emitter_sample(pts, tree.lights, pt, l,
                                                 dr.gather(mi.Float, pdf, idx),
                                                 dr.gather(mi.UInt32, seed, idx), k)
                _add3(total, L, pt)
                scatter_add(rays, mi.UInt32(active), pt)
                dr.eval(total, rays)
        return mi.Color3f(total), rays, size

    def _emitter_sample(self, pts: ShadingPoints, lights: PointLights, pt, light, p_light,
                        seed, key):
        """Per entry, ``M L_e V / (p_light p_e)`` of a direction drawn by the emitter of its
        light (Mitsuba's ``sample_direction``, density ``p_e``), the light drawn with
        probability ``p_light``; and whether a ray was traced."""
        si = dr.gather(mi.SurfaceInteraction3f, pts.si, pt)
        emitter = dr.gather(mi.EmitterPtr, self.scene.emitters_dr(),
                            dr.gather(mi.UInt32, lights.emitter, light))
        u = mi.Point2f(mi.sample_tea_float32(seed, key ^ 0x5BD1E995),
                       mi.sample_tea_float32(seed, key ^ 0x27D4EB2F))
        ds, spec = emitter.sample_direction(si, u, True)     # spec = L_e / p_e
        active = (ds.pdf > 0) & (dr.max(mi.Color3f(spec)) > 0)
        bsdf = dr.gather(mi.BSDFPtr, pts.bsdf, pt)
        M = mi.Color3f(bsdf.eval(mi.BSDFContext(), si, si.to_local(ds.d), active))
        active &= dr.max(M) > 0
        visible = active & ~occluded(self.scene, si.spawn_ray_to(ds.p), active,
                                     self.search.ray_clock)
        return dr.select(visible, M * mi.Color3f(spec) / p_light, 0.0), active

    def descend(self, tree, pdata: dict, point, node, seed, key):
        """A light below each entry's node and its probability (see the module doc)."""
        s = self.search
        cur = mi.UInt32(node)
        pdf = dr.full(mi.Float, 1.0, dr.width(node))
        idx = dr.compress(cur >= tree.n_lights)       # the entries at inner nodes
        level = 0
        while dr.width(idx):
            pt, at = dr.gather(mi.UInt32, point, idx), dr.gather(mi.UInt32, cur, idx)
            left = dr.gather(mi.UInt32, tree.left, at)
            right = dr.gather(mi.UInt32, tree.right, at)
            wl = s.importance(tree, pdata, pt, left)
            wr = s.importance(tree, pdata, pt, right)
            # both 0: neither child can contribute, either will do
            pl = dr.select(wl + wr > 0, wl / (wl + wr), 0.5)
            u = mi.sample_tea_float32(dr.gather(mi.UInt32, seed, idx),
                                      key + dr.opaque(mi.UInt32, (level * 0x632BE5AB) & 0xFFFFFFFF))
            go_left = u < pl
            dr.scatter(cur, dr.select(go_left, left, right), idx)
            dr.scatter(pdf, dr.gather(mi.Float, pdf, idx) * dr.select(go_left, pl, 1 - pl), idx)
            dr.eval(cur, pdf)
            idx = dr.gather(mi.UInt32, idx, dr.compress(dr.gather(mi.UInt32, cur, idx)
                                                        >= tree.n_lights))
            level += 1
        return cur, pdf
