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

The random number of each (point, node) entry, and of each level of its descent, is a
hash of the point's pixel, the node, the level and the render key (seed, pass): the same
seed gives the same image, and the estimate of a point does not depend on the batch.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .arrays import scatter_add
from .cutsearch import _add3
from .shading import ShadingPoints, light_terms


class StochasticEstimator:
    """Estimates of points from their cuts, one sampled light (and ray) per cut node."""

    def __init__(self, search, scene: "mi.Scene"):
        self.search = search
        self.scene = scene
        self.rays = 0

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
            mg, ray, active = light_terms(pts, point, tree.lights, light)
            visible = active & ~self.scene.ray_test(ray, active)
            L = dr.select(visible, mg * dr.gather(mi.Color3f, tree.intensity, light) / pdf, 0.0)
            _add3(total, L, point)
            scatter_add(rays, mi.UInt32(active), point)
            scatter_add(size, 1, point)
            dr.eval(total, rays, size)
        self.rays += int(dr.sum(rays)[0])
        return mi.Color3f(total), rays, size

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
