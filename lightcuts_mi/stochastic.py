"""Stochastic lightcuts: one light sampled below every node of a cut (Yuksel 2019).

For a shading point x and a cut C (any set of nodes covering every light once), the
estimate is ``L(x) = sum_{n in C} f(x, l_n) I_{l_n} / p(l_n | n)`` with ``f = M G V`` of
light ``l_n``, drawn below n by a descent: at each inner node the walk goes to child c with
probability ``w(c) / (w(left) + w(right))`` and ``p(l_n | n)`` is the product of those
choices. For any cut chosen independently of these random numbers and any ``w`` that is
> 0 wherever a light can contribute, the estimate is unbiased with respect to the exact
VPL sum (docs/DESIGN.md §4). ``w`` is :meth:`LightSampler.importance`:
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
leaf per bulb instead of one per VPL. An environment emitter is one leaf too
(``env_leaves``), drawn by its own importance map.

MIS (``mis``, on by default): every point also draws one BSDF direction (its smooth lobes:
the camera pass follows the delta ones). An emitter it hits that a leaf stands for adds
``f L_e / p_b`` with the weight of ``p_b`` against ``p(leaf | cut) p_e`` (balance or power
heuristic), and each leaf's own sample gets the complementary weight: ``p(leaf | cut)`` is
the probability that the point's cut draws the leaf (:meth:`LightSampler.
leaf_probability`: the cut node that holds it, then the descent's choices toward it, as
pbrt-v4's ``BVHLightSampler::PMF``), the very number the descent drew it with, so the
two weights of a direction sum to 1. On a near-specular lobe the BSDF direction finds the
bulb that a light drawn by importance misses. The variance it removes, split by material,
is measured by ``benchmarks/bench_mis_variance.py`` (docs/results.md).

Path-traced indirect light (``max_depth``, ``indirect="paths"``): the BSDF direction
continues a path; every vertex it reaches is estimated like a point whose cut is the trees'
roots (one light per kind), with its own BSDF direction (every lobe: a delta lobe sees the
emitters whole), Russian roulette as ``path``'s: :meth:`LightSampler.estimate`.

The random number of each (point, node) entry, and of each level of its descent, is a
hash of the point's pixel in the film (``ShadingPoints.film_pixel``: a tile's pixel has its
frame's index), the node, the level and the render key (seed, the point's pass): the same
seed gives the same image, and the estimate of a point does not depend on the batch, on
the tiles, nor on whether its pass is shaded alone or with the other passes of its camera
pass (pass-independent lights: ``integrators.base``).
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

import numpy as np

from .arrays import from_numpy, mean_rgb, scatter_add, scatter_add3, u32, vec3
from .bounds import box_cos_bound, cos_cone_box
from .shading import ShadingPoints, light_terms, occluded
from .vpls import SOURCE_DIRECT, PointLights, SceneEmitters

#: emitters whose box diagonal is at most this share of the scene's diagonal are sampled
#: by themselves at the leaves; 1: every area emitter (the lights then the same in every
#: pass, so that all passes share one camera pass and light tree; equal time against
#: path in docs/results.md). A smaller value keeps the larger emitters' VPLs, whose small
#: boxes and cones make a big light's importance local, but drawn again in every pass
EMITTER_LEAF_SIZE = 1.0
#: leaves (samples of a cut) that stand for one environment emitter, each for its share
ENV_LEAVES = 16
#: share of an emitter leaf's directions drawn by the BSDF (one-sample MIS) at points near
#: an emitter that Mitsuba samples by area (:meth:`LightSampler._emitter_sample`)
NEAR_BSDF_SHARE = 0.5


def emitter_boxes(emitters: "SceneEmitters", scene_diag: float, kind: str = "oriented",
                  env_copies: int = ENV_LEAVES, leaf_size: float = EMITTER_LEAF_SIZE) -> tuple:
    """The box of every emitter in the space of a light kind's tree (lo, hi: (E,3), by index
    into ``scene.emitters()``) and whether the emitter is a leaf of its own.

    ``oriented``: the box of the emitter's shape; a leaf when its diagonal is at most
    ``leaf_size`` (default ``EMITTER_LEAF_SIZE``) of the scene's. ``directional`` (a tree over directions): an
    environment emitter is ``env_copies`` leaves (one with MIS: its BSDF side needs the
    one leaf that stands for it), each with its share of the environment's
    power and a box that holds every direction, [-1, 1]^3 (so that a cut holds up to that
    many samples of it); drawn, a leaf samples the environment's own direction (its
    importance map). The last item: the leaves per emitter."""
    if kind == "directional":
        E = emitters.kind.size
        return (np.full((E, 3), -1, np.float32), np.full((E, 3), 1, np.float32),
                emitters.kind == "env", int(env_copies))
    lo, hi = emitters.lo, emitters.hi
    return lo, hi, np.linalg.norm(hi - lo, axis=1) <= leaf_size * scene_diag, 1


def emitter_lights(lights: PointLights, boxes: tuple) -> tuple:
    """``lights`` with the direct VPLs of every small area emitter (``boxes``:
    :func:`emitter_boxes`) replaced by one light per emitter (or as many as ``boxes``
    says), which stands for it (its brightest VPL's position and normal, the emitter's
    power, or its share): the lights, the indices of
    those leaves, their emitters' boxes (lo, hi: (n,3) each) and which lights stand for
    their emitter, by their share of it (Float per light: 0 for the other lights)."""
    lo, hi, small, copies = boxes
    em = np.asarray(lights.emitter, np.int64)
    direct = np.asarray(lights.source) == SOURCE_DIRECT
    h = lights.numpy()
    h["emitter"], h["source"] = em, np.asarray(lights.source)
    stand = direct & small[em]
    if not stand.any():
        return lights, np.zeros(0, np.int64), lo[:0], hi[:0], \
            from_numpy(mi.Float, np.zeros(em.size, np.float32))
    keep = np.flatnonzero(~stand)
    idx = np.flatnonzero(stand)
    I = h["intensity"][idx].astype(np.float64)
    # the stand-ins in the order of their emitters' first VPLs (the process-independent
    # emitter order), not of the emitters' indices (which change from process to process)
    ems, first, inv = np.unique(em[idx], return_index=True, return_inverse=True)
    rank = np.empty(ems.size, np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(ems.size)
    ems, inv = ems[np.argsort(first, kind="stable")], rank[inv.reshape(-1)]
    power = np.zeros((ems.size, 3))
    np.add.at(power, inv, I)
    best = np.full(ems.size, -1, np.int64)          # each emitter's brightest VPL
    order = np.lexsort((I.mean(axis=1), inv))
    best[inv[order]] = idx[order]
    # ``copies`` leaves per emitter, each with its share of the power
    best, power, ems = (np.repeat(a, copies, axis=0) for a in (best, power / copies, ems))
    sel = np.concatenate([keep, best])
    out = {k: v[sel].copy() for k, v in h.items()}
    out["intensity"][keep.size:] = power
    leaves = np.arange(keep.size, sel.size)
    share = np.zeros(sel.size, np.float32)
    share[leaves] = 1.0 / copies
    new = PointLights(lights.kind, vec3(mi.Point3f, out["p"]), vec3(mi.Vector3f, out["n"]),
                      vec3(mi.Color3f, out["intensity"]), from_numpy(mi.Float, out["clamp"]),
                      u32(out["emitter"]), u32(out["source"]), lights.emitters_dr)
    return new, leaves, lo[ems], hi[ems], from_numpy(mi.Float, share)


#: the default Russian roulette depth of indirect paths (Mitsuba's ``path``: ``rr_depth``)
RR_DEPTH = 5
#: the id -> leaf tables' "no leaf" value
NO_LEAF = 0xFFFFFFFF


def mis_weight(a, b, heuristic: str = "balance"):
    """The MIS weight of a strategy of density ``a`` against one of density ``b``:
    ``a / (a + b)`` (balance) or ``a^2 / (a^2 + b^2)`` (power); 0 where both are 0."""
    if heuristic == "power":
        a, b = a * a, b * b
    s = a + b
    return dr.select(s > 0, a / s, 0.0)


class LightSampler:
    """The light sampler of stochastic lightcuts (``estimator="stochastic"``; as pbrt-v4's
    ``BVHLightSampler`` over the light tree): estimates of points from their cuts, one
    light sampled (and its ray traced) below each cut node, plus, with ``bsdf_mis``, one
    BSDF sample per point combined with the emitter leaves by MIS, and with ``max_depth``
    path-traced indirect light (see :meth:`estimate`)."""

    def __init__(self, search, scene: "mi.Scene", standins: dict | None = None,
                 near_mis: bool = True, leaf_of_emitter: dict | None = None,
                 heuristic: str = "balance", max_depth: int = 0, rr_depth: int = RR_DEPTH):
        """``standins``: kind -> Float per light of its tree, the share of its emitter the
        light stands for, 0 for a VPL (:func:`emitter_lights`); ``near_mis``: whether some
        of those emitters are sampled by area (not a sphere: Mitsuba samples a sphere by its
        solid angle, whose weight is bounded), which then get BSDF directions near them
        (without ``leaf_of_emitter`` only). ``leaf_of_emitter``: kind -> UInt32 table, an
        emitter's id (``dr.reinterpret_array(UInt32, EmitterPtr)``) -> the one tree light
        that stands for it (``NO_LEAF``): given, every point also draws one BSDF direction,
        and an emitter it hits counts with the MIS weight against the cut's probability of
        drawing its leaf, times the emitter's own density (``heuristic``: balance or
        power). ``max_depth``: 0 for direct light only, else Mitsuba's ``path`` depth (-1:
        unbounded): the BSDF direction continues a path whose vertices get one light per
        kind drawn from the tree roots and their own BSDF direction, with Russian roulette
        from ``rr_depth`` on."""
        self.search = search
        self.scene = scene
        self.standins = standins or {}
        self.leaf_of_emitter = leaf_of_emitter or {}
        self.bsdf_mis = bool(self.leaf_of_emitter)
        self.near_mis = near_mis and not self.bsdf_mis
        self.heuristic = heuristic
        self.max_depth = int(max_depth)
        self.rr_depth = int(rr_depth)
        #: the kinds whose every light stands for its emitter (the estimate has no VPL term)
        self.all_standins = {k for k, m in self.standins.items() if bool(dr.all(m > 0))}
        #: the camera points' lobes (the camera pass follows the delta ones itself)
        self.ctx_smooth = mi.BSDFContext()
        self.ctx_smooth.type_mask = mi.BSDFFlags.Smooth

    #: the pass's term of the random key (``seed * A + pass * PASS_MIX``, wrapping)
    PASS_MIX = 0x85EBCA6B
    #: the key's term per path vertex (indirect paths)
    DEPTH_MIX = 0xC2B2AE35
    #: the key's term per level of a descent
    LEVEL_MIX = 0x632BE5AB

    def estimate(self, pts: ShadingPoints, cuts: dict, key: tuple) -> tuple:
        """``cuts``: kind -> (point, node) entries (each point's cut); ``key``: (the
        render seed's term, the first pass of the points' camera group): a point's pass is
        that plus its ``sample``, so the points of several passes shaded together draw
        what each would have drawn in its own pass. Returns the radiance (Color3f per
        point), the shadow rays per point (UInt32) and the cut size per point.

        The points' own estimate (:meth:`vertex`), then, with ``max_depth`` other than 0,
        the paths that their BSDF directions start: every vertex that the paths reach is
        estimated as a point whose cut is the trees' roots (one light per kind, drawn from
        the root) with its own BSDF direction (any lobe: delta ones too), and that
        direction continues the path, with Russian roulette (as ``path``: from
        ``rr_depth`` on, survival ``min(max(throughput), 0.95)``). A vertex at depth d
        (the camera points: 0) is lit when ``d + 1 < max_depth`` (Mitsuba's counting: 2 is
        direct light only)."""
        P = pts.count
        if P == 0:
            return dr.zeros(mi.Color3f, 0), dr.zeros(mi.UInt32, 0), dr.zeros(mi.UInt32, 0)
        first = dr.opaque(mi.UInt32, key[1])
        sample = pts.sample if pts.sample is not None else dr.zeros(mi.UInt32, P)
        pkey = dr.opaque(mi.UInt32, key[0]) + (first + sample) * self.PASS_MIX   # per point
        dr.eval(pkey)
        total, rays, size, nxt = self.vertex(pts, cuts, pkey, self.ctx_smooth,
                                             continue_path=self._lit(pts.depth + 1))
        total = mi.Color3d(total)
        depth = pts.depth + 1
        # origin: each vertex's camera point; beta: its throughput from that point
        while nxt is not None and dr.width(nxt[0].pixel) and self._lit(depth):
            vpts, origin, beta, vkey = nxt
            # Russian roulette (path's rule, on the throughput with the camera weight)
            if depth >= self.rr_depth:
                q = dr.minimum(dr.max(beta * vpts.weight), 0.95)
                u = mi.sample_tea_float32(vpts.film_pixel * 0x9E3779B1 + 0x68E31DA4,
                                          vkey ^ 0x1B873593)
                alive = u < q
                beta = beta / dr.select(alive, q, 1.0)
                keep = dr.compress(alive)
                if not dr.width(keep):
                    break
                vpts, origin, beta, vkey = (vpts.take(keep), dr.gather(mi.UInt32, origin, keep),
                                            dr.gather(mi.Color3f, beta, keep),
                                            dr.gather(mi.UInt32, vkey, keep))
            # (the root's index opaque: it changes with the tree, a literal would recompile)
            roots = {k: (dr.arange(mi.UInt32, vpts.count),
                         dr.opaque(mi.UInt32, t.root) + dr.zeros(mi.UInt32, vpts.count))
                     for k, t in self.search.trees.items()}
            L, r, _, nxt2 = self.vertex(vpts, roots, vkey, None,
                                        continue_path=self._lit(depth + 1))
            scatter_add3(total, beta * L, origin)
            scatter_add(rays, r, origin)
            dr.eval(total, rays)
            if nxt2 is not None:   # (throughputs from the camera points)
                v2, o2, b2, k2 = nxt2
                nxt2 = (v2, dr.gather(mi.UInt32, origin, o2),
                        dr.gather(mi.Color3f, beta, o2) * b2, k2)
            nxt = nxt2
            depth += 1
        return mi.Color3f(total), rays, size

    def _lit(self, depth: int) -> bool:
        """Whether a path vertex at ``depth`` gets light (``max_depth``: path's counting)."""
        if self.max_depth == 0:
            return depth == 0
        return self.max_depth < 0 or depth + 1 < self.max_depth

    def vertex(self, pts: ShadingPoints, cuts: dict, pkey, ctx, continue_path: bool = False):
        """The estimate of the points from their cuts, one kernel per light kind after the
        descent to a light (:meth:`descend`): for every entry the light's sample (a VPL's
        ``M G I``, or the emitter's own direction for a leaf that stands for its emitter),
        its one shadow ray and the sums per point; then the BSDF direction
        (:meth:`bsdf_sample`), when there is MIS or a path to continue. ``ctx``: the BSDF
        context of both (None: every lobe). Returns the radiance, rays and cut size per
        point and the path's next vertices (None if not ``continue_path``)."""
        s = self.search
        P = pts.count
        ctx = ctx if ctx is not None else mi.BSDFContext()
        total = dr.zeros(mi.Color3d, P)
        rays = dr.zeros(mi.UInt32, P)
        size = dr.zeros(mi.UInt32, P)
        pdata = s.point_data(pts)
        for kind, (point, node) in cuts.items():
            if not dr.width(point):
                continue
            tree = s.trees[kind]
            seed = dr.gather(mi.UInt32, pts.film_pixel, point) * 0x9E3779B1 + node
            k = dr.gather(mi.UInt32, pkey, point)
            light, pdf = self.descend(tree, pdata, point, node, seed, k)
            shares = self.standins.get(kind)
            share = dr.gather(mi.Float, shares, light) if shares is not None else mi.Float(0)
            standin = share > 0
            if kind not in self.all_standins:
                mg, ray, active = light_terms(pts, point, tree.lights, light, ~standin)
                L = mg * dr.gather(mi.Color3f, tree.intensity, light) / pdf
            if shares is not None:
                # the leaves that stand for their emitter: M L_e / (p_light p_e) of a
                # direction the emitter draws; either way one shadow ray per entry
                Le, ray_e, active_e = self._emitter_sample(
                    pts, tree, point, light, pdf, seed, k, standin,
                    self.near_mis and kind == "oriented", ctx)
                Le *= share                     # (the leaf's share of its emitter)
                if kind in self.all_standins:   # (no VPL in the tree: no VPL terms)
                    L, ray, active = Le, ray_e, active_e
                else:
                    L = dr.select(standin, Le, L)
                    ray = dr.select(standin, ray_e, ray)
                    active = dr.select(standin, active_e, active)
            visible = active & ~occluded(self.scene, ray, active, s.ray_clock)
            scatter_add3(total, dr.select(visible, L, 0.0), point)
            scatter_add(rays, mi.UInt32(active), point)
            scatter_add(size, 1, point)
            dr.eval(total, rays, size)
        nxt = None
        # (a path vertex's delta lobes: the light of an emitter seen through them)
        delta_lobes = ctx.type_mask != self.ctx_smooth.type_mask
        if self.bsdf_mis or continue_path or delta_lobes:
            L, traced, nxt = self.bsdf_sample(pts, pdata, cuts, pkey, ctx, continue_path,
                                              delta_lobes)
            total += mi.Color3d(L)
            rays += traced
            dr.eval(total, rays)
        return mi.Color3f(total), rays, size, nxt

    def bsdf_sample(self, pts: ShadingPoints, pdata: dict, cuts: dict, pkey, ctx,
                    continue_path: bool, delta_lobes: bool) -> tuple:
        """One BSDF direction per point (``ctx``'s lobes) and the first surface it hits.

        An emitter hit (or the environment, on a miss) that a tree light stands for adds
        ``f L_e / p_b`` times the MIS weight of density ``p_b`` against the light side's
        ``p(leaf | cut) p_e(w)``: the probability that the point's cut draws the emitter's
        leaf (:meth:`leaf_probability`) times the emitter's own density of the direction
        (``pdf_direction``: what the leaf's sample draws). A delta lobe's direction has
        weight 1 (no light sample reaches it). An emitter that is VPLs in the tree adds
        nothing (its VPLs estimate it whole). Returns that radiance, the rays traced (1
        per point that drew a direction) and, with ``continue_path``, the next path
        vertices: (their points, the index of their point in ``pts``, the BSDF weight,
        their random key). ``delta_lobes``: ``ctx`` holds delta lobes (a path vertex)."""
        P = pts.count
        si, bsdf = pts.si, pts.bsdf
        seed = pts.film_pixel * 0x9E3779B1 + 0x7F4A7C15
        u1 = mi.sample_tea_float32(seed, pkey ^ 0x2545F491)
        u2 = mi.Point2f(mi.sample_tea_float32(seed, pkey ^ 0x9E3779B9),
                        mi.sample_tea_float32(seed, pkey ^ 0x61C88647))
        bs, w = bsdf.sample(ctx, si, u1, u2)
        w = mi.Color3f(w)
        active = (bs.pdf > 0) & (dr.max(w) > 0)
        ray = si.spawn_ray(si.to_world(bs.wo))
        hit = self.scene.ray_intersect(ray, active)
        L = dr.zeros(mi.Color3f, P)
        if self.leaf_of_emitter or delta_lobes:
            eid, Le, p_e = self.hit_emission(si, hit, active)
            delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            # (one kernel holds the calls over the emitters: see shading.camera_pass)
            dr.eval(hit, eid, Le, p_e, delta)
            lit = active & (eid > 0) & (dr.max(Le) > 0)
            leafless = mi.Bool(lit)
            for kind, table in self.leaf_of_emitter.items():
                ok = lit & (eid < dr.width(table))
                leaf = dr.gather(mi.UInt32, table, eid, ok)
                q = ok & (leaf != NO_LEAF)
                leafless &= ~q
                if not dr.any(q):
                    continue
                p_cut = self.leaf_probability(kind, pdata, cuts.get(kind), leaf, q, P)
                wb = dr.select(delta, 1.0, mis_weight(bs.pdf, p_cut * p_e, self.heuristic))
                L += dr.select(q, w * Le * wb, 0.0)
            if delta_lobes:
                # an emitter that is VPLs: they light the smooth lobes, not the delta ones
                # (light through glass onto a deeper vertex: its caustic)
                L += dr.select(leafless & delta, w * Le, 0.0)
        traced = mi.UInt32(active)
        dr.eval(L, traced)
        if not continue_path:
            return L, traced, None
        go = dr.compress(active & hit.is_valid())
        if not dr.width(go):
            return L, traced, None
        vsi = dr.gather(mi.SurfaceInteraction3f, hit, go)
        vpts = ShadingPoints(vsi, dr.gather(mi.Color3f, pts.weight, go),
                             dr.gather(mi.UInt32, pts.pixel, go), vsi.bsdf(),
                             None if pts.sample is None else dr.gather(mi.UInt32, pts.sample, go),
                             None, pts.depth + 1, dr.gather(mi.UInt32, pts.film_pixel, go))
        vkey = dr.gather(mi.UInt32, pkey, go) * self.DEPTH_MIX + 0x27D4EB2F
        out = (vpts, go, dr.gather(mi.Color3f, w, go), vkey)
        dr.eval(vpts.si, vpts.bsdf, vpts.weight, vpts.pixel, vpts.film_pixel, out[2], vkey)
        return L, traced, out

    def hit_emission(self, si, hit, active) -> tuple:
        """The emitter that a BSDF direction from ``si`` reaches at ``hit`` (the
        environment on a miss): its id (``dr.reinterpret_array(UInt32, EmitterPtr)``, 0:
        none), its radiance toward ``si`` and its own density of the direction
        (``pdf_direction``: what its leaf's sample draws)."""
        emitter = hit.emitter(self.scene, active)
        eid = dr.reinterpret_array(mi.UInt32, emitter)
        Le = mi.Color3f(emitter.eval(hit, active))
        ds = mi.DirectionSample3f(self.scene, hit, si)
        return eid, Le, emitter.pdf_direction(si, ds, mi.Bool(active) & (eid > 0))

    def leaf_probability(self, kind: str, pdata: dict, cut, leaf, query, P: int) -> "mi.Float":
        """Per point (``query``), the probability that its cut (``cut``: (point, node)
        entries) draws the tree light ``leaf``: the cut node that holds the leaf
        (:meth:`DeviceTree.holds`, at most one per point) times the descent's choices
        from there to the leaf (:meth:`descend` toward a target: the same importance, so
        exactly the probability the light side draws it with). 0 where no cut node holds
        it."""
        out = dr.zeros(mi.Float, P)
        if cut is None or not dr.width(cut[0]):
            return out
        tree = self.search.trees[kind]
        point, node = cut
        ok = dr.gather(mi.Bool, query, point)
        lf = dr.gather(mi.UInt32, leaf, point, ok)
        inside = tree.holds(node, dr.gather(mi.UInt32, tree.pre, lf, ok), ok)
        idx = dr.compress(inside)
        if not dr.width(idx):
            return out
        pt = dr.gather(mi.UInt32, point, idx)
        _, pdf = self.descend(tree, pdata, pt, dr.gather(mi.UInt32, node, idx), None, None,
                              target=dr.gather(mi.UInt32, lf, idx))
        dr.scatter(out, pdf, pt)
        return out

    def _emitter_sample(self, pts: ShadingPoints, tree, pt, light, p_light, seed, key,
                        active, near_mis: bool, ctx=None):
        """Per entry, ``M L_e / (p_light p_w)`` of one direction w toward the emitter of its
        light, drawn by the emitter (Mitsuba's ``sample_direction``, density ``p_e``).

        With BSDF samples (``bsdf_mis``), times the MIS weight of ``p_light p_e``
        against the BSDF's density ``p_b`` of w (:meth:`bsdf_sample` is the other side).
        Without, and ``near_mis``: the direction is drawn by the emitter with probability
        ``1 - c`` and by the BSDF with probability ``c``: ``p_w = (1 - c) p_e + c p_b``
        (one-sample MIS, balance heuristic: unbiased for any ``c`` that depends on the
        point only). ``c = NEAR_BSDF_SHARE`` within one diagonal of the emitter's box (the
        leaf's box), 0 elsewhere: near an emitter sampled by area the weight
        ``A cos cos / d^2`` is unbounded as d -> 0 (a lamp's housing by the light's edge:
        the Room's fireflies), and the BSDF's share bounds it (``M L_e / p_w <= rho L_e /
        c`` for a diffuse BSDF). Returns the estimate, its shadow ray, and whether the ray
        is to be traced."""
        si = dr.gather(mi.SurfaceInteraction3f, pts.si, pt, active)
        bsdf = dr.gather(mi.BSDFPtr, pts.bsdf, pt, active)
        return self.emitter_sample_at(si, bsdf, tree, light, p_light,
                                      lambda salt: mi.sample_tea_float32(seed, key ^ salt),
                                      active, near_mis, ctx)

    def emitter_sample_at(self, si, bsdf, tree, light, p_light, rnd, active, near_mis: bool,
                          ctx=None):
        """:meth:`_emitter_sample` at the lanes' own points (``si``, ``bsdf``); ``rnd(salt)``:
        the lane's random number of that salt."""
        emitter = dr.gather(mi.EmitterPtr, self.scene.emitters_dr(),
                            dr.gather(mi.UInt32, tree.lights.emitter, light, active), active)
        ctx = ctx if ctx is not None else mi.BSDFContext()
        u = mi.Point2f(rnd(0x5BD1E995), rnd(0x27D4EB2F))
        if self.bsdf_mis:
            ds, spec = emitter.sample_direction(si, u, active)   # spec = L_e / p_e
            M, p_b = bsdf.eval_pdf(ctx, si, si.to_local(ds.d), active)
            M = mi.Color3f(M)
            a = p_light * ds.pdf
            active = mi.Bool(active) & (ds.pdf > 0) & (dr.max(mi.Color3f(spec)) > 0) & \
                (dr.max(M) > 0)
            return M * mi.Color3f(spec) * (mis_weight(a, p_b, self.heuristic) / p_light), \
                si.spawn_ray_to(ds.p), active
        if not near_mis:
            ds, spec = emitter.sample_direction(si, u, active)   # spec = L_e / p_e
            M = mi.Color3f(bsdf.eval(ctx, si, si.to_local(ds.d), active))
            active = mi.Bool(active) & (ds.pdf > 0) & (dr.max(mi.Color3f(spec)) > 0) & \
                (dr.max(M) > 0)
            return M * mi.Color3f(spec) / p_light, si.spawn_ray_to(ds.p), active
        lo = dr.gather(mi.Vector3f, tree.bmin, light, active)
        hi = dr.gather(mi.Vector3f, tree.bmax, light, active)
        gap = dr.norm(dr.maximum(dr.maximum(lo - si.p, si.p - hi), 0.0))
        c = dr.select(gap < dr.norm(hi - lo), NEAR_BSDF_SHARE, 0.0)
        by_bsdf = mi.Bool(active) & (rnd(0x165667B1) < c)
        by_em = mi.Bool(active) & ~by_bsdf
        ds, spec = emitter.sample_direction(si, u, by_em)     # spec = L_e / p_e
        Le, p_e = mi.Color3f(spec) * ds.pdf, mi.Float(ds.pdf)
        # a BSDF direction: the emitter's point where it hits the emitter first, if it does
        bs, _ = bsdf.sample(ctx, si, rnd(0x3C6EF372), u, by_bsdf)
        hit = self.scene.ray_intersect(si.spawn_ray(si.to_world(bs.wo)),
                                       mi.RayFlags.Minimal | mi.RayFlags.ShadingFrame, False,
                                       by_bsdf)
        by_bsdf &= hit.emitter(self.scene, by_bsdf) == emitter
        ds = dr.select(by_bsdf, mi.DirectionSample3f(self.scene, hit, si), ds)
        Le = dr.select(by_bsdf, mi.Color3f(emitter.eval_direction(si, ds, by_bsdf)), Le)
        p_e = dr.select(by_bsdf, emitter.pdf_direction(si, ds, by_bsdf), p_e)
        active = by_em | by_bsdf
        M, p_b = bsdf.eval_pdf(ctx, si, si.to_local(ds.d), active)
        M = mi.Color3f(M)
        p_w = (1 - c) * p_e + c * p_b
        active &= (p_e > 0) & (p_w > 0) & (dr.max(M) > 0) & (dr.max(Le) > 0)
        # (a BSDF direction's shadow ray re-tests the segment its intersection found clear)
        return M * Le / (p_w * p_light), si.spawn_ray_to(ds.p), active

    def importance(self, tree, pd: dict, node) -> "mi.Float":
        """Importance of the entries (their point data ``pd``: :meth:`CutSearch.entry_data`,
        or a path vertex's ``point_data_at``; ``node``) for sampling a light below a node
        (stochastic lightcuts): ``M_up I G_w``, with ``G_w`` the geometric bound with the
        distance to the box's centre clamped below by half its diagonal (pbrt-v4's
        ``LightBounds::Importance``: a point inside or near the box gets no infinite
        weight), times the cone cosine bound for oriented lights, and the node's clamp.
        It is > 0 wherever a light of the node can contribute (M_up and the cosine
        bounds dominate the exact terms); where the material has no bound, ``I G_w``."""
        x, bmin, bmax, axis, cos_half, clamp = self.search.node_data(tree, pd, node)
        if tree.kind == "directional":
            g = mi.Float(1.0)
        else:
            c = (bmin + bmax) * 0.5
            d2 = dr.maximum(dr.squared_norm(mi.Vector3f(x) - c),
                            0.25 * dr.squared_norm(bmax - bmin))
            g = dr.rcp(d2)
            if tree.kind == "oriented":
                xv = mi.Vector3f(x)
                g *= cos_cone_box(box_cos_bound(xv - bmax, xv - bmin, axis), cos_half)
            g = dr.minimum(g, clamp)
        I = dr.gather(mi.Color3f, tree.intensity, node)
        m = mean_rgb(self.search.m_up(tree, pd, x, bmin, bmax) * I)
        m = dr.select(dr.isfinite(m), m, mean_rgb(I))
        return dr.select(dr.isfinite(g), m * g, 0.0)

    def descent_step(self, tree, pd: dict, at, u=None, pre_target=None, active=True) -> tuple:
        """One step of the descent from the inner nodes ``at`` (point data ``pd``): the
        child drawn with probability ``w(c) / (w(left) + w(right))`` by ``u`` (or, with
        ``pre_target``, the child that holds the target's depth-first position) and the
        probability of that choice."""
        left = dr.gather(mi.UInt32, tree.left, at, active)
        right = dr.gather(mi.UInt32, tree.right, at, active)
        wl = self.importance(tree, pd, left)
        wr = self.importance(tree, pd, right)
        # both 0: neither child can contribute, either will do
        pl = dr.select(wl + wr > 0, wl / (wl + wr), 0.5)
        go_left = (u < pl) if pre_target is None else tree.holds(left, pre_target, active)
        return dr.select(go_left, left, right), dr.select(go_left, pl, 1 - pl)

    def descend(self, tree, pdata: dict, point, node, seed, key, target=None):
        """A light below each entry's node and its probability (see the module doc); with
        ``target`` (a light per entry, below its node), the walk goes to it instead of
        drawing: the probability that the descent draws it.

        A wavefront over the levels: each step takes the entries still at inner nodes
        (compressed), so every lane of a kernel does work. (A symbolic loop over the
        levels, the walk of every entry in one kernel, was measured slower on the CPU: the
        entries' walks differ in length and a SIMD packet runs to its longest.)"""
        cur = mi.UInt32(node)
        pdf = dr.full(mi.Float, 1.0, dr.width(node))
        pre_t = None if target is None else dr.gather(mi.UInt32, tree.pre, target)
        dr.eval(cur, pdf, key, pre_t)
        n_lights = dr.opaque(mi.UInt32, tree.n_lights)   # (a literal: a kernel per tree)
        idx = dr.compress(cur >= n_lights)               # the entries at inner nodes
        level = 0
        while dr.width(idx):
            pt, at = dr.gather(mi.UInt32, point, idx), dr.gather(mi.UInt32, cur, idx)
            u = pre = None
            if target is None:
                u = mi.sample_tea_float32(dr.gather(mi.UInt32, seed, idx),
                                          dr.gather(mi.UInt32, key, idx) +
                                          dr.opaque(mi.UInt32, (level * self.LEVEL_MIX) & 0xFFFFFFFF))
            else:
                pre = dr.gather(mi.UInt32, pre_t, idx)
            nxt, p = self.descent_step(tree, self.search.entry_data(pdata, pt), at, u, pre)
            dr.scatter(cur, nxt, idx)
            dr.scatter(pdf, dr.gather(mi.Float, pdf, idx) * p, idx)
            dr.eval(cur, pdf)
            idx = dr.gather(mi.UInt32, idx, dr.compress(dr.gather(mi.UInt32, cur, idx)
                                                        >= n_lights))
            level += 1
        return cur, pdf
