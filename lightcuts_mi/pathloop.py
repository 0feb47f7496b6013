"""The stochastic estimator as one symbolic loop per camera sample (``stochastic_engine="loop"``).

Mitsuba's own Python integrators trace a whole path in one ``dr.while_loop`` inside
``sample()`` (``prb.py``): one kernel per render, whatever the depth. :class:`PathLoop` is
that loop with the light trees in place of Mitsuba's emitter sampling; every lane is one
camera sample, and one iteration is one path vertex:

1. *the cut*: every tree's root; at a *camera vertex* (the camera ray's hit, or a hit
   after delta bounces from it) the cut is refined by Walter's rule without visibility,
   as the wavefront's stochastic cuts are (the largest bound first, until every node's
   bound is within ``error_threshold`` of the unshadowed total, at most ``cut_size``
   nodes), the cut a max-heap by bound in the lane's local memory (``dr.alloc_local``,
   the heap of :mod:`lightcuts_mi.cutsearch`);
2. *one light below each cut node*: the descent by importance (a nested loop over the
   levels, :meth:`~lightcuts_mi.stochastic.LightSampler.descent_step`), the light's
   sample (a VPL's ``M G I / p``, or an emitter leaf's own direction,
   :meth:`~lightcuts_mi.stochastic.LightSampler.emitter_sample_at`) and its shadow ray;
3. *the BSDF direction* (every lobe, as ``path``): the surface it hits; an emitter there
   counts whole through a delta lobe, and through a smooth one with the MIS weight
   against ``p(leaf | cut) p_e`` when a leaf stands for it (``mis``; the cut's probability
   of its leaf: the cut node that holds it, then the descent toward it, in the loop);
4. *the next vertex*: the hit, with Russian roulette as ``path``'s from ``rr_depth``;
   with ``indirect="vpls"`` only a delta bounce from a camera vertex goes on (up to
   ``max_delta_depth``), as the camera pass's chains. A near mirror at a camera vertex
   (``near_mirror_alpha``) is a delta one: no lights, its BSDF sample counted whole.

So a camera sample is one path (``path``'s one BSDF sample per vertex) where the wavefront
splits a vertex with delta and smooth lobes into a shading point and a delta chain; both
are unbiased estimates of the same image (``tests/test_pathloop.py``). The random numbers
are a function of (seed, pass, the film's pixel): the camera sample's stream
(:class:`~lightcuts_mi.shading.CameraRandom`) for the camera ray, the BSDF directions and
Russian roulette, and hashes of the vertex, the cut slot and the level for the lights: the
same seed gives the same image in every process, in any tiles.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .cutsearch import heap_push, lane_rule, loop_work_units, put_children, split_top
from .shading import CameraPass, camera_rays, light_terms_at, light_terms_lanes, skip_area_emitters
from .stochastic import NO_LEAF, LightSampler, mis_weight

#: the lane's hash key term per cut slot (per vertex and level: LightSampler's)
SLOT_MIX = 0x68E31DA4


class PathLoop:
    """One symbolic loop per camera sample for ``estimator="stochastic"`` (see the module
    docstring): :meth:`render` traces a camera pass and returns its splatted radiance."""

    def __init__(self, sampler: LightSampler, cut_size: int, error_threshold: float,
                 max_depth: int, max_delta_depth: int, hide_emitters: bool, paths: bool,
                 rr_depth: int, mirror=None):
        if len(sampler.search.trees) > 4:
            raise ValueError("the path loop: at most 4 light kinds")
        self.ls = sampler
        self.search = sampler.search
        self.scene = sampler.scene
        self.kinds = list(self.search.trees)
        self.trees = list(self.search.trees.values())
        self.cut_size = int(cut_size)
        self.error_threshold = float(error_threshold)
        self.max_depth = int(max_depth)       #: path's counting (-1: unbounded)
        self.max_delta_depth = int(max_delta_depth)
        self.hide_emitters = bool(hide_emitters)
        self.paths = bool(paths)              #: indirect="paths": every vertex goes on
        self.rr_depth = int(rr_depth)
        self.mirror = mirror                  #: the near mirrors' mask (camera_pass's)
        #: every tree one leaf (one emitter leaf or light per kind: the Cornell box's one
        #: light as a leaf): no cut to refine, no descent, no material bounds at a vertex
        self.flat = all(t.n_lights == 1 for t in self.trees)

    # ------------------------------------------------------------------ the render
    def render(self, sensor: "mi.Sensor", seed: int, spp: int, tile=None,
               first_pass: int = 0) -> tuple:
        """The camera pass of ``spp`` passes from ``first_pass`` (``tile``: a window of the
        crop window, as :func:`~lightcuts_mi.shading.camera_pass`), every sample's whole
        path in one kernel: a :class:`~lightcuts_mi.shading.CameraPass` without shading
        points whose ``emitted`` holds the whole radiance, and the pass's statistics
        (shadow rays, cut nodes and camera vertices, summed)."""
        scene = self.scene
        cr = camera_rays(scene, sensor, seed, spp, tile, first_pass)
        n = dr.width(cr.pixel)
        key = dr.opaque(mi.UInt32, (int(seed) * 0x9E3779B1) & 0xFFFFFFFF) + \
            (dr.opaque(mi.UInt32, int(first_pass)) + cr.sample) * LightSampler.PASS_MIX
        lane = cr.film_pixel * 0x9E3779B1
        active = mi.Bool(True)
        si = skip_area_emitters(scene, cr.ray, active) if self.hide_emitters else \
            scene.ray_intersect(cr.ray, active)
        shown = not self.hide_emitters
        L = mi.Color3f(0.0)
        if shown:   # (the camera's emitters: area emitters and the environment on a miss)
            L = cr.throughput * mi.Color3f(si.emitter(scene).eval(si))
        seen = si.is_valid() | (shown and scene.environment() is not None)
        # (a heap's children are read past its end, masked; the roots take a slot each,
        # however small ``cut_size``; a flat cut: its roots alone)
        K = (len(self.trees) if self.flat else max(len(self.trees), self.cut_size)) + 2
        z = lambda T: dr.alloc_local(T, K, dr.zeros(T))  # noqa: E731
        u0 = lambda: dr.zeros(mi.UInt32, n)  # noqa: E731
        state = (si, si.is_valid(), mi.Color3f(cr.throughput), L, u0(), mi.Bool(True), u0(),
                 cr.sampler.rng, u0(), u0(), u0(), u0(), (z(mi.Float), z(mi.UInt32)),
                 (z(mi.UInt32), z(mi.Color3f)))
        consts = self._constants()

        def body(si, active, beta, L, depth, cam, chain, rng, rays, cut_nodes, cut_max,
                 cam_pts, heap, slots):
            return self._vertex(consts, key, lane, si, active, beta, L, depth, cam, chain,
                                rng, rays, cut_nodes, cut_max, cam_pts, heap, slots)

        state = dr.while_loop(state, lambda si, active, *_: active, body, label="path_loop")
        L, rays, cut_nodes, cut_max, cam_pts = state[3], state[8], state[9], state[10], \
            state[11]
        n_px = (cr.width + 2 * cr.border) * (cr.height + 2 * cr.border)
        image = dr.zeros(mi.Float64, n_px * 3)
        alpha = dr.zeros(mi.Float64, n_px)
        cr.splat.add(image, 3, [L.x, L.y, L.z], cr.pos)
        cr.splat.add(alpha, 1, [mi.Float(1.0)], cr.pos, seen)
        # (one kernel: the loop, its splats and counters; the sums after it, of evaluated
        # arrays: a reduction evaluates its input alone, and each such kernel would trace
        # the camera rays and their first hits again)
        with loop_work_units(n):
            dr.eval(image, cr.weights, alpha, rays, cut_nodes, cut_max, cam_pts)
        totals = [dr.sum(mi.UInt64(v)) for v in (rays, cut_nodes, cam_pts)] + \
            [dr.max(cut_max)]
        stats = dict(zip(("shadow_rays", "cut_nodes", "camera_vertices", "max_cut"),
                         (int(t[0]) for t in totals)))
        return CameraPass([], image, cr.width, cr.height, spp, cr.weights, alpha, cr.border,
                          cr.origin), stats

    def _constants(self) -> dict:
        """Per tree, its root and light count as opaque values (literals would compile a
        kernel per tree) and the loop's parameters."""
        o = lambda v: dr.opaque(mi.UInt32, int(v))  # noqa: E731
        return {"root": [o(t.root) for t in self.trees],
                "n_lights": [o(t.n_lights) for t in self.trees],
                "eps": dr.opaque(mi.Float, self.error_threshold),
                "cut_size": o(self.cut_size)}

    # ------------------------------------------------------------------ one vertex
    def _vertex(self, c, key, lane, si, active, beta, L, depth, cam, chain, rng, rays,
                cut_nodes, cut_max, cam_pts, heap, slots):
        ls, scene = self.ls, self.scene
        bsdf = si.bsdf()
        # a vertex is lit (lights and a BSDF direction) if the next depth is a path's
        lit = active if self.max_depth < 0 else active & (depth + 1 < self.max_depth)
        smooth = lit & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        near = mi.Bool(False)
        if self.mirror is not None:   # (followed from the camera like a delta lobe)
            near = self.mirror(si, smooth & cam)
            smooth &= ~near
        pd = None if self.flat else self.search.point_data_at(si)
        vkey = key + depth * LightSampler.DEPTH_MIX
        camv = smooth & cam
        refine = mi.Bool(False) if self.flat else camv
        size, heap, slots = self._cut(c, pd, si, bsdf, smooth, refine, heap, slots)
        Ln, r = self._lights(c, pd, si, bsdf, size, slots, smooth, lane, vkey)
        L += beta * Ln
        rays += r
        cut_nodes += dr.select(camv, size, 0)
        cut_max = dr.maximum(cut_max, dr.select(camv, size, 0))
        cam_pts += mi.UInt32(camv)

        # the BSDF direction (every lobe) and the surface it reaches
        ctx = mi.BSDFContext()
        u1 = rng.next_float32(lit)
        u2 = mi.Point2f(rng.next_float32(lit), rng.next_float32(lit))
        bs, w = bsdf.sample(ctx, si, u1, u2, lit)
        w = mi.Color3f(w)
        go = lit & (bs.pdf > 0) & (dr.max(w) > 0)
        hit = scene.ray_intersect(si.spawn_ray(si.to_world(bs.wo)), go)
        rays += mi.UInt32(go)
        delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta) | near
        eid, Le, p_e = ls.hit_emission(si, hit, go)
        lit_e = go & (eid > 0) & (dr.max(Le) > 0)
        wb = dr.select(delta, 1.0, 0.0)
        if ls.leaf_of_emitter:
            q, kind, leaf = self._leaf_of(eid, lit_e & ~delta)
            p_cut = self._leaf_probability(c, pd, size, slots, q, kind, leaf)
            wb = dr.select(q, mis_weight(bs.pdf, p_cut * p_e, ls.heuristic), wb)
        L += dr.select(lit_e, beta * w * Le * wb, 0.0)

        # the next vertex: the hit, with Russian roulette as path's
        beta *= w
        cam_next = cam & delta & (chain < self.max_delta_depth)
        cont = go & hit.is_valid()
        if not self.paths:
            cont &= cam_next
        depth += 1
        rr = depth >= self.rr_depth
        q_rr = dr.minimum(dr.max(beta), 0.95)
        u_rr = rng.next_float32(cont & rr)
        cont &= ~rr | (u_rr < q_rr)
        beta = dr.select(rr, beta / q_rr, beta)
        chain = dr.select(delta, chain + 1, chain)
        return (hit, cont, beta, L, depth, cam_next, chain, rng, rays, cut_nodes, cut_max,
                cam_pts, heap, slots)

    # ------------------------------------------------------------------ the cut
    def _cut(self, c, pd, si, bsdf, active, refine, heap, slots) -> tuple:
        """The lane's cut in ``slots`` (node << 2 | kind, the representative's unshadowed
        ``M G``): every tree's root; where ``refine``, refined by Walter's rule without
        visibility (:func:`~lightcuts_mi.cutsearch.lane_rule`, at most
        ``cut_size`` nodes), a max-heap by bound (bound, slot) choosing the next node.
        Returns the cut's size and the buffers."""
        s = self.search
        size = dr.zeros(mi.UInt32, dr.width(active))
        if self.flat:   # (the roots are the leaves: nothing to refine)
            for ki in range(len(self.trees)):
                slots[0].write((c["root"][ki] << 2) | ki, size, active)
                size += 1
            return size, heap, slots
        count = dr.zeros(mi.UInt32, dr.width(active))
        total = mi.Color3f(0.0)
        for ki, tree in enumerate(self.trees):
            root = c["root"][ki] + size * 0
            j = dr.gather(mi.UInt32, tree.rep, root, refine)
            mg, _, _ = light_terms_at(si, bsdf, tree.lights, j, refine)
            err = dr.select(refine, s.bound_at(tree, pd, root), 0.0)
            slots[0].write((root << 2) | ki, size, active)
            slots[1].write(mg, size, active)
            count, heap = heap_push(heap, count, (err, mi.UInt32(size)), refine & (err > 0))
            total += mg * dr.gather(mi.Color3f, tree.intensity, root, refine)
            size += 1
        trees = self.trees

        def go_on(total, count, size, heap):
            top = heap[0].read(0, refine & (count > 0))
            return refine & lane_rule(top, count, size, c["cut_size"], total, c["eps"])[0]

        lights = [t.lights for t in trees]

        def terms(kind, j, m):
            return light_terms_lanes(si, bsdf, lights, kind, j, m)

        def bound(kind, node):
            return s.bound_lanes(trees, pd, kind, node)

        def body(total, count, size, heap, slots):
            go = go_on(total, count, size, heap)
            sp = split_top(trees, heap, slots, go, terms, bound)
            mgv, est = sp.children_terms(sp.mg)   # (no visibility: the cut's rule)
            total = dr.select(go, total + est[0] + est[1] - sp.mgv_p * sp.i_p, total)
            count, heap, size = put_children(heap, count, slots, size, sp, mgv, go)
            return total, count, size, heap, slots

        total, count, size, heap, slots = dr.while_loop(
            (total, count, size, heap, slots), lambda t, n, sz, h, sl: go_on(t, n, sz, h),
            body, label="path_cut")
        return size, heap, slots

    # ------------------------------------------------------------------ the lights
    def _n_lights(self, c, kind):
        """Per lane, the light count of the tree of ``kind`` (leaves are below it)."""
        out = c["n_lights"][0] + kind * 0
        for ki in range(1, len(self.trees)):
            out = dr.select(kind == ki, c["n_lights"][ki], out)
        return out

    def _lights(self, c, pd, si, bsdf, size, slots, active, lane, vkey) -> tuple:
        """One light drawn below each of the ``size`` cut nodes in ``slots``, its sample
        and its shadow ray (:class:`~lightcuts_mi.stochastic.LightSampler`'s estimate at
        the lane's own vertex): the radiance and the rays traced."""
        ls, scene, trees = self.ls, self.scene, self.trees
        z = dr.zeros(mi.UInt32, dr.width(active))

        def body(i, Lsum, rays):
            m = active & (i < size)
            ident = slots[0].read(i, m)
            kind = ident & 3
            n_l = self._n_lights(c, kind)
            seed = lane + i * SLOT_MIX

            def dbody(level, cur, pdf):
                go = m & (cur >= n_l)
                u = mi.sample_tea_float32(seed, vkey + level * LightSampler.LEVEL_MIX)
                for ki, tree in enumerate(trees):
                    mk = go & (kind == ki)
                    nxt, p = ls.descent_step(tree, pd, cur, u, None, mk)
                    cur = dr.select(mk, nxt, cur)
                    pdf = dr.select(mk, pdf * p, pdf)
                return level + 1, cur, pdf

            if self.flat:
                light, pdf = ident >> 2, mi.Float(1.0)
            else:
                _, light, pdf = dr.while_loop(
                    (mi.UInt32(0), ident >> 2, mi.Float(1.0)),
                    lambda level, cur, pdf: m & (cur >= n_l), dbody, label="path_descent")
            rnd = lambda salt: mi.sample_tea_float32(seed, vkey ^ salt)  # noqa: E731
            Lk, ray, act = mi.Color3f(0.0), dr.zeros(mi.Ray3f), mi.Bool(False)
            for ki, (kname, tree) in enumerate(zip(self.kinds, trees)):
                mk = m & (kind == ki)
                shares = ls.standins.get(kname)
                share = dr.gather(mi.Float, shares, light, mk) if shares is not None \
                    else mi.Float(0.0)
                standin = share > 0
                if kname not in ls.all_standins:
                    mg, ray_v, act_v = light_terms_at(si, bsdf, tree.lights, light,
                                                      mk & ~standin)
                    Lv = mg * dr.gather(mi.Color3f, tree.intensity, light, mk) / pdf
                    Lk = dr.select(mk & ~standin, Lv, Lk)
                    ray = dr.select(mk & ~standin, ray_v, ray)
                    act |= mk & ~standin & act_v
                if shares is not None:
                    Le, ray_e, act_e = ls.emitter_sample_at(
                        si, bsdf, tree, light, pdf, rnd, mk & standin,
                        ls.near_mis and kname == "oriented")
                    Lk = dr.select(mk & standin, Le * share, Lk)
                    ray = dr.select(mk & standin, ray_e, ray)
                    act |= mk & standin & act_e
            visible = act & ~scene.ray_test(ray, act)
            return i + 1, Lsum + dr.select(visible, Lk, 0.0), rays + mi.UInt32(act)

        _, Lsum, rays = dr.while_loop((z, mi.Color3f(0.0), z),
                                      lambda i, Lsum, rays: active & (i < size), body,
                                      label="path_lights")
        return Lsum, rays

    # ------------------------------------------------------------------ MIS
    def _leaf_of(self, eid, active) -> tuple:
        """The tree light that stands for emitter ``eid`` (``leaf_of_emitter``): whether
        one does, its kind's index and the light."""
        q, kind, leaf = mi.Bool(False), dr.zeros(mi.UInt32, dr.width(eid)), \
            dr.zeros(mi.UInt32, dr.width(eid))
        for ki, kname in enumerate(self.kinds):
            table = self.ls.leaf_of_emitter.get(kname)
            if table is None:
                continue
            ok = active & ~q & (eid < dr.width(table))
            lf = dr.gather(mi.UInt32, table, eid, ok)
            found = ok & (lf != NO_LEAF)
            kind = dr.select(found, ki, kind)
            leaf = dr.select(found, lf, leaf)
            q |= found
        return q, kind, leaf

    def _leaf_probability(self, c, pd, size, slots, active, kind, leaf) -> "mi.Float":
        """The probability that the lane's cut draws ``leaf`` (of the tree ``kind``): the
        cut node that holds it, then the descent's choices toward it
        (:meth:`~lightcuts_mi.stochastic.LightSampler.leaf_probability` of one lane); 0
        where no cut node holds it."""
        if self.flat:   # (every cut holds every root, the only leaf of its tree)
            return dr.select(active, 1.0, 0.0)
        trees = self.trees
        pre_t = dr.zeros(mi.UInt32, dr.width(active))
        for ki, tree in enumerate(trees):
            pre_t = dr.select(kind == ki, dr.gather(mi.UInt32, tree.pre, leaf,
                                                    active & (kind == ki)), pre_t)
        z = dr.zeros(mi.UInt32, dr.width(active))

        def hbody(i, holder, found):
            m = active & (i < size) & ~found
            ident = slots[0].read(i, m)
            for ki, tree in enumerate(trees):
                mk = m & ((ident & 3) == ki) & (kind == ki)
                h = tree.holds(ident >> 2, pre_t, mk)
                holder = dr.select(h, ident >> 2, holder)
                found |= h
            return i + 1, holder, found

        _, holder, found = dr.while_loop((z, z, mi.Bool(False)),
                                         lambda i, h, f: active & (i < size) & ~f, hbody,
                                         label="path_leaf_holder")
        n_l = self._n_lights(c, kind)

        def dbody(cur, pdf):
            go = found & (cur >= n_l)
            for ki, tree in enumerate(trees):
                mk = go & (kind == ki)
                nxt, p = self.ls.descent_step(tree, pd, cur, None, pre_t, mk)
                cur = dr.select(mk, nxt, cur)
                pdf = dr.select(mk, pdf * p, pdf)
            return cur, pdf

        _, pdf = dr.while_loop((holder, mi.Float(1.0)), lambda cur, pdf: found & (cur >= n_l),
                               dbody, label="path_leaf_descent")
        return dr.select(found, pdf, 0.0)

