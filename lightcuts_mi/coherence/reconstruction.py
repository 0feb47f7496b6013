"""Reconstruction cuts (Walter et al. 2005, §5; ``coherence="reconstruction"``), on the
image blocks of :mod:`lightcuts_mi.coherence.image_blocks`.

A block is subdivided while its corners differ in material (BSDF pointer), have
normals more than ``normal_deg`` apart (any pair), or one of them misses the scene (no
first-hit shading point); a ``min_block`` block that still fails is a *fallback* block
whose pixels get full lightcuts, as does a point of another block that lies on another
material than its corners or has a normal more than ``normal_deg`` from one of theirs
(a thin object between the corners: a pixel's sample, or with several samples per pixel
one between the pixel centres). The other pixels compute a *reconstruction cut*: a
top-down traversal of every light tree (the cut search with a
:class:`ReconstructionPolicy`) that uses the four corner samples' cuts. For a node ``n`` and a corner ``c``, the corner's
data about ``n`` comes from its (kept) cut: if ``n`` is at or above ``c``'s cut, the
cut nodes ``m`` under ``n``: the sum of their ``G_c(j_m) V_c(j_m) I_m`` (``j_m`` the
representative, ``G`` the clamped geometric term, ``V`` the cut's visibility flag), and
whether it sees none or all of them; if ``n`` is strictly below ``c``'s cut node ``m``, the
corner's own cluster approximation: ``G_c(j_m) V_c(j_m) I_n``, visible iff ``m`` is.
These per-corner records (each corner's cut and its ancestors, with the sums built
bottom-up) are built on the host once per frame; a traversal entry carries its record
index per corner, so going down the tree is a gather. As Walter et al.'s traversal, a
pixel's refines every node strictly above all four corners' cuts without evaluating it:
it starts at its block's *meet cut* (:func:`~.image_blocks.meet_cuts`, the coarsest cut in the union of
the corners' cuts, with each entry's records from :func:`meet_states`), whose entries
have no running total yet; so while a pixel's running total is below the bilinear
interpolation of its corners' totals, the tests below are relative to that instead. At
each entry:

1. ``n`` strictly below every corner's cut -> a normal lightcut node (4.).
2. ``n`` at or below every corner's cut, every corner sees none of its cut nodes under
   (or containing) ``n``, and the pixel's own bound ``M_up G_up I`` of ``n`` is within
   ``error_threshold`` of its running total -> dropped: no ray, contributes 0.
3. ``n`` at or below every corner's cut, every corner sees all of them, the four
   ``M_p g_c`` (``M_p`` the pixel's own material term toward ``n``'s representative,
   BSDF x cosine, no ray; ``g_c`` the corner's ``G V I`` of ``n``: its cut's estimate
   of ``n`` divided by its own ``M`` toward the representative, or the coarser
   ``G V I_n`` above) are > 0 and spread by at most ``error_threshold`` times the
   pixel's running total (mean RGB), and the pixel's own bound of ``n`` is within
   ``error_threshold`` of that total and at least ``M_p`` times the bilinear
   interpolation (the pixel's position in the block) of the ``g_c`` -> interpolated: that
   product, no shadow ray.
4. otherwise a normal lightcut node: the traversal *is* ``CutSearch.search`` with a
   :class:`ReconstructionPolicy` that settles the entries of 2. and 3. (they are final cut
   nodes); the rest are evaluated (shadow ray unless the child shares its parent's
   representative), refined when their bound exceeds ``error_threshold`` times the
   pixel's running total (which includes its interpolated nodes) and re-checked against
   the final totals, as every lightcut.

Interpolated and dropped nodes are final (not refined). On the loop engine (the
integrator's ``cut_engine`` default) only the meet cut's entries are offered to 2. and 3.
(``SearchPolicy.loop_start``: the lanes hold no traversal state below it; on the Room
two thirds of the wavefront's settled nodes are there); below them the lightcut rule.
The wavefront (``cut_engine="wavefront"``) settles the children too. Choices and
simplifications the paper leaves open or that an engine needs, and why:

* only nodes at or below every corner's cut (nodes the corners accepted as clusters)
  are interpolated or dropped; nodes above some corner's cut are evaluated with a ray
  and refined. Interpolating higher nodes (e.g. a whole sky cluster) scales a cluster
  sum by ``M_p / M_c`` of one direction and erred by up to 5% (mean) on the courtyard;
* the pixel's own bound must be small (as for a lightcut node): without it a thin
  shadow between lit corners (a pillar's) was interpolated as lit, errors up to 30x on
  single pixels. With it, and no interpolated estimate above it (the corners' ``G``
  can exceed the pixel's, near a light; a leaf's bound is its unshadowed ``M G I``), an
  interpolated or dropped node errs at most as much as a lightcut node would (its
  bound assumes V = 1), relative to the pixel's running total or its corners'
  interpolated one: the latter errs where the pixel is darker than its corners (a
  shadow none of them sees), and neither is re-checked where a later split lowers the
  total. Points of a fallback block are not reconstructed from its corners of their
  own material: at 48x48 on the Cornell box that interpolated points in the gap beside
  the light as lit (346x their value);
* the agreement test is relative to the pixel's running total (a lightcut-style node
  criterion); relative to the node itself interpolation almost never passes on nearby area lights (G varies by more than 2% across a block);
* "occluded" at a corner is the cut's visibility flag (a representative behind the
  corner's surface or facing away from it counts as not seen);
* ``max_cut_size``: as every search, a pixel whose refinement candidates do not fit
  refines its largest bounds that fit; ``bound`` in the result sums the evaluated
  nodes' bounds only.

Rays *saved* counts the interpolated and dropped nodes whose representative has
``M G > 0`` at the pixel and differs from the parent's (those would have cost a ray).
"""
from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import from_numpy, host3, mean_rgb, u32, vec3
from ..cutsearch import CutSearch, SearchPolicy
from ..shading import light_terms
from .image_blocks import (ImageCoherenceOptions, ImageCoherence, Leaves, meet_cuts,
                           sorted_search, upper_trees)
from .spatial import expand_csr


#: bits of a record's ``flags`` (one gather a corner where a traversal entry reads them):
#: the corner sees none / all of its cut nodes under the node, the node is in the
#: corner's cut, the corner's mean ``M`` toward the node's representative is > 0
SEEN_NONE, SEEN_ALL, IN_CUT, M_POS = 1, 2, 4, 8


@dataclass
class _Records:
    """Per-corner records of one kind (device arrays; see the module docstring)."""

    est: "mi.Color3f"    #: sum of the estimates M G V I of the corner's cut nodes under the node
    gv: "mi.Float"       #: cut records: G V of the node's representative at the corner
    flags: "mi.UInt32"   #: SEEN_NONE | SEEN_ALL | IN_CUT | M_POS
    left: "mi.UInt32"
    right: "mi.UInt32"
    root: "mi.UInt32"    #: per corner: the record of the tree's root
    corner: "mi.UInt32" = None  #: the record's corner
    node: "mi.UInt32" = None    #: the record's node
    g_at: "mi.Color3f" = None   #: est / M_c(j_node): the corner's G V I of the node
    keys: np.ndarray = None     #: (host) ``corner * M + node`` of every record, sorted
    M: int = 0


def meet_states(host, rec: "_Records", cp: np.ndarray, nd: np.ndarray, corners: np.ndarray,
                node: np.ndarray) -> tuple:
    """Per meet entry (``node``, of a block with corner ids ``corners``: (n, 4)), its record
    per corner and whether it lies strictly below that corner's cut (the traversal state
    of :class:`ReconstructionPolicy`): the record of (corner, node) where the node is at
    or above the corner's cut, else that of the corner's cut node holding it."""
    pre = host.preorder().astype(np.int64)
    span = 2 * host.n_lights
    cut_key = np.sort(cp * span + pre[nd])
    cut_node = nd[np.lexsort((pre[nd], cp))]
    r, b = np.zeros(corners.shape, np.int64), np.zeros(corners.shape, bool)
    for c in range(4):
        key = corners[:, c] * rec.M + node
        i = np.minimum(sorted_search(rec.keys, key), rec.keys.size - 1)
        b[:, c] = rec.keys[i] != key
        r[:, c] = i
        e = np.flatnonzero(b[:, c])   # (below the corner's cut: its cut node holding it)
        j = sorted_search(cut_key, corners[e, c] * span + pre[node[e]], side="right") - 1
        r[e, c] = sorted_search(rec.keys, corners[e, c] * rec.M + cut_node[np.maximum(j, 0)])
    return r, b


def _build_records(host, cp, nd, gvi, vis, gv, n_corners: int) -> _Records:
    keys, is_cut, M = upper_trees(host, cp, nd)
    R = keys.size
    c, n = np.divmod(keys, M)
    acc = np.zeros((R, 3))
    nv = np.zeros(R, np.int64)
    ncut = np.zeros(R, np.int64)
    ci = sorted_search(keys, cp * M + nd)   # (a corner's cut holds a node once)
    acc[ci] = gvi
    nv[ci] = vis
    ncut[ci] = 1
    gvr = np.zeros(R)
    gvr[ci] = gv
    # an upper tree's inner node has both children in it (its corner's cut covers the
    # node): their sums, bottom-up, one depth at a time
    own = np.arange(R)
    inner = np.flatnonzero(~is_cut)
    left, right = own.copy(), own.copy()
    hl, hr = host.left.astype(np.int64), host.right.astype(np.int64)
    for side, child in ((left, hl), (right, hr)):
        want = c[inner] * M + child[n[inner]]
        side[inner] = np.minimum(sorted_search(keys, want), max(R - 1, 0))
        if not np.array_equal(keys[side[inner]], want):
            raise ValueError("reconstruction: a corner's cut does not cover its tree")
    depth = host.depth.astype(np.int64)[n[inner]]
    o = np.argsort(-depth, kind="stable")
    inner, depth = inner[o], depth[o]
    bounds = np.flatnonzero(np.diff(depth)) + 1
    for lv in np.split(inner, bounds):
        for a in (acc, nv, ncut):
            a[lv] = a[left[lv]] + a[right[lv]]
    root = np.searchsorted(keys, np.arange(n_corners) * M + host.root)
    root = np.minimum(root, max(R - 1, 0))
    flags = np.where(nv == 0, SEEN_NONE, 0) | np.where(nv == ncut, SEEN_ALL, 0) | \
        np.where(is_cut, IN_CUT, 0)
    return _Records(vec3(mi.Color3f, acc), from_numpy(mi.Float, gvr), u32(flags),
                    u32(left), u32(right), u32(root), u32(c), u32(n), keys=keys, M=M)


class ReconstructionCoherence(ImageCoherence):
    """Walter et al. 2005 reconstruction cuts (see the module docstring)."""

    allow_drop = True           #: False: never drop nodes (for tests / ablations)
    allow_interpolation = True  #: False: never interpolate
    #: False: the interior pixels' traversals start at the roots and evaluate the nodes
    #: above every corner's cut (an ablation); True: at their block's meet cut
    #: (:func:`meet_cuts`), as Walter et al. 2005's traversal reaches it
    start_at_meet = True
    CORNER_STATE = ImageCoherence.CORNER_STATE + (
        "_records", "_block_cid", "_meet", "_pts0", "_pix2pt", "_corner_pts", "_corner_mat",
        "_corner_n")

    def __init__(self, search: CutSearch, scene, opts: ImageCoherenceOptions, width: int,
                 height: int, batch_points: int, centres=None, cache=None):
        super().__init__(search, scene, opts, width, height, batch_points, centres, cache)
        self.stats.update({"interpolated_nodes": 0, "dropped_nodes": 0, "evaluated_nodes": 0,
                           "below_nodes": 0, "shadow_rays_saved": 0, "limited_points": 0})

    @staticmethod
    def _surface(pts) -> tuple:
        """The points' material (BSDF pointer) and shading normal (host arrays): what the
        block test and :meth:`_usable` compare."""
        return (np.asarray(dr.reinterpret_array(mi.UInt32, pts.si.bsdf()), np.int64),
                host3(pts.si.sh_frame.n))

    def _normals_close(self, cos: np.ndarray) -> np.ndarray:
        """Whether normals with these cosines are within ``normal_deg``."""
        return cos >= np.cos(np.radians(self.opts.normal_deg)) - 1e-6

    def _context(self, pts, pix2pt):
        mat, n = self._surface(pts)
        return {"pts": pts, "pix2pt": pix2pt, "mat": mat, "n": n}

    def _block_test(self, level, corners, ctx):
        pt = ctx["pix2pt"][corners]                      # (B, 4)
        valid = np.all(pt >= 0, axis=1)
        q = np.maximum(pt, 0)
        mat = ctx["mat"][q]
        same = np.all(mat == mat[:, :1], axis=1)
        n = ctx["n"][q]                                  # (B, 4, 3)
        cos = np.einsum("bik,bjk->bij", n, n).min(axis=(1, 2))
        return valid & same & self._normals_close(cos)

    def _finish_corners(self, pts, pix2pt, leaves, ctx):
        self._pts0, self._pix2pt = pts, pix2pt
        self._compute_corners(pts, pix2pt, leaves.corners[leaves.ok].ravel())
        q = np.maximum(pix2pt[leaves.corners], 0)
        self._corner_mat, self._corner_n = ctx["mat"][q], ctx["n"][q]

    def _usable(self, pts, leaf):
        # a point of its corners' material, its normal within normal_deg of theirs (a
        # point between the samples of a block can lie on another surface: a full cut)
        mat, n = self._surface(pts)
        cos = np.einsum("pik,pk->pi", self._corner_n[leaf], n)
        return self.leaves.ok[leaf] & (self._corner_mat[leaf, 0] == mat) & \
            np.all(self._normals_close(cos), axis=1)

    def _prepare(self, leaves: Leaves) -> None:
        self._records = {}
        px = np.concatenate(self._c_pixel) if self._c_pixel else np.zeros(0, np.int64)
        self._corner_pts = self._pts0.take(u32(self._pix2pt[px])) if px.size else None
        for kind, tree in self.search.trees.items():
            rec = _build_records(tree.host, *self.corner_cuts(kind), self.n_corners)
            # the corners' own material terms toward each record's representative, once per
            # record (not once per traversal entry and corner)
            if self._corner_pts is not None and dr.width(rec.node):
                j = dr.gather(mi.UInt32, tree.rep, rec.node)
                Mc = light_terms(self._corner_pts, rec.corner, tree.lights, j, True, True)[3]
                rec.g_at = dr.select(Mc > 0, rec.est / Mc, 0.0)
                rec.flags = rec.flags | dr.select(mean_rgb(Mc) > 0, mi.UInt32(M_POS), 0)
            else:
                rec.g_at = dr.zeros(mi.Color3f, dr.width(rec.node))
            dr.eval(rec.g_at, rec.flags)
            self._records[kind] = rec
        self._block_cid = self.pixel_corner[leaves.corners]
        self._meet = {}
        if not self.start_at_meet:
            return
        ok = np.flatnonzero(leaves.ok & np.all(self._block_cid >= 0, axis=1))
        n_leaves = leaves.ok.size
        for kind, tree in self.search.trees.items():
            cp, nd = self.corner_cuts(kind)[:2]
            if not cp.size or not ok.size:
                continue
            corners = self._block_cid[ok]
            blk, node = meet_cuts(tree.host, cp, nd, corners)
            r, b = meet_states(tree.host, self._records[kind], cp, nd, corners[blk], node)
            off = np.concatenate([[0], np.cumsum(np.bincount(ok[blk], minlength=n_leaves))])
            self._meet[kind] = (off, u32(node), *(u32(r[:, c]) for c in range(4)),
                                u32((b * (1 << np.arange(4))).sum(axis=1)))
            self.stats["meet_entries"] = self.stats.get("meet_entries", 0) + int(node.size)

    def _shade_interior(self, pts, leaf, pix):
        lv = self.leaves
        x, y = pix % self.W, pix // self.W
        if self.centres is not None and pts.pos is not None:   # (the corners are the pixel
            # centres: the samples' own positions between them)
            x = np.clip(np.asarray(pts.pos.x, np.float64) - 0.5, lv.x0[leaf], lv.x1[leaf])
            y = np.clip(np.asarray(pts.pos.y, np.float64) - 0.5, lv.y0[leaf], lv.y1[leaf])
        u = (x - lv.x0[leaf]) / np.maximum(lv.x1[leaf] - lv.x0[leaf], 1)
        v = (y - lv.y0[leaf]) / np.maximum(lv.y1[leaf] - lv.y0[leaf], 1)
        w = np.stack([(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v], 1)
        cids = self._block_cid[leaf]
        start, states = None, None
        if self._meet:   # each pixel starts at its block's meet cut, with its traversal state
            start, states = {}, {}
            for kind, (off, nodes, *rb) in self._meet.items():
                rank, node, _, *more = expand_csr(off, nodes, leaf, *rb)
                start[kind] = (rank, node)
                states[kind] = {**{f"r{c}": more[c] for c in range(4)}, "below": more[4]}
            roots = self.search.start_entries(pts.count)   # (a kind no corner cut holds)
            start.update({k: v for k, v in roots.items() if k not in start})
        expect = None
        if self._meet:   # (their running totals start at 0: the corners' totals, bilinear)
            tc = self._corner_radiance().mean(axis=1)[cids]
            expect = from_numpy(mi.Float, (w * tc).sum(axis=1).astype(np.float32))
        policy = ReconstructionPolicy(self.search, self._records, w, cids,
                                      self.allow_drop, self.allow_interpolation, states,
                                      expect)
        res = self.run(pts, start=start, policy=policy)
        for k, v in policy.counts.items():
            self.stats[k] += int(v[0])
        self.stats["evaluated_nodes"] += res.counters["nodes_evaluated"]
        self.stats["limited_points"] += res.counters["limited_points"]
        return res


class ReconstructionPolicy(SearchPolicy):
    """The interior pixels' reconstruction cuts as a policy of the cut search: entries
    carry their record per corner (``r0..r3``) and whether they are below that corner's
    cut (bit ``c`` of ``below``); :meth:`settle` drops or interpolates (steps 2-3 of the module
    docstring), the search evaluates and refines the rest as lightcut nodes."""

    stateful = settles = True

    def __init__(self, search: CutSearch, records: dict, weights: np.ndarray,
                 corners: np.ndarray, allow_drop: bool = True, allow_interpolation: bool = True,
                 start_states: dict | None = None, expect=None):
        """``weights``, ``corners``: (P, 4) bilinear weights and corner ids per pixel;
        ``start_states``: kind -> the state of each start entry (their meet cuts'), None:
        the search starts at the roots; ``expect``: per pixel, the total its tests are
        relative to while its running total is lower (None: the running total)."""
        self.search, self.records = search, records
        self.start_states, self.expect = start_states, expect
        #: from the meet cuts the loop engine runs it: the start entries are where the
        #: settled nodes are (below them the lightcut rule; the wavefront settles there too)
        self.loop_start = start_states is not None
        self.wts = [from_numpy(mi.Float, weights[:, c]) for c in range(4)]
        self.cids = [u32(corners[:, c]) for c in range(4)]
        self.allow_drop, self.allow_interpolation = allow_drop, allow_interpolation
        self.eps = dr.opaque(mi.Float, search.error_threshold)
        #: nodes interpolated / dropped / strictly below every corner's cut; rays saved
        self.counts = {"interpolated_nodes": mi.UInt32(0), "dropped_nodes": mi.UInt32(0),
                       "below_nodes": mi.UInt32(0), "shadow_rays_saved": mi.UInt32(0)}

    def start_state(self, kind, point, node):
        if self.start_states is not None and kind in self.start_states:
            return self.start_states[kind]
        rec = self.records[kind]
        out = {f"r{c}": dr.gather(mi.UInt32, rec.root, dr.gather(mi.UInt32, self.cids[c], point))
               for c in range(4)}
        out["below"] = dr.zeros(mi.UInt32, dr.width(point))
        return out

    def child_state(self, kind, state, node, left):
        rec = self.records[kind]
        out, below = {}, state["below"]
        for c in range(4):
            r = state[f"r{c}"]
            b = ((state["below"] >> c) & 1) != 0
            cut = (dr.gather(mi.UInt32, rec.flags, r) & IN_CUT) != 0
            down = dr.select(left, dr.gather(mi.UInt32, rec.left, r),
                             dr.gather(mi.UInt32, rec.right, r))
            out[f"r{c}"] = dr.select(b | cut, r, down)
            below = below | dr.select(cut, mi.UInt32(1 << c), 0)
        out["below"] = below
        return out

    def settle(self, kind, pts, pdata, point, node, state, total, start=False):
        final, est, masks = self.settle_lanes(kind, pts, pdata, point, node, state,
                                              dr.gather(mi.Float, total, point), start)
        for k, m in masks.items():
            self.counts[k] += mi.UInt32(dr.count(m))
        return final, est

    def settle_lanes(self, kind, pts, pdata, point, node, state, total, start=False,
                     err=None, terms=None):
        """:meth:`settle` of entries whose point's running total (mean RGB) is ``total``
        (one per entry: a loop's lanes too); ``err``: their bounds if known; ``terms``:
        their :func:`~lightcuts_mi.shading.light_terms` with ``material`` if known.
        Returns (settled, estimate, the masks :attr:`counts` counts)."""
        s, rec, eps = self.search, self.records[kind], self.eps
        tree = s.trees[kind]
        I = dr.gather(mi.Color3f, tree.intensity, node)
        j = dr.gather(mi.UInt32, tree.rep, node)
        below_all = state["below"] == 15
        cand = ~below_all
        if terms is None:
            terms = light_terms(pts, point, tree.lights, j, cand, True)
        act, M = cand & terms[2], terms[3]
        occ_all, vis_all, at_below = mi.Bool(True), mi.Bool(True), mi.Bool(True)
        lo, hi = mi.Float(dr.inf), mi.Float(-dr.inf)
        interp = dr.zeros(mi.Color3f, dr.width(point))
        for c in range(4):
            r = state[f"r{c}"]
            b = ((state["below"] >> c) & 1) != 0
            f = dr.gather(mi.UInt32, rec.flags, r)
            at_below &= b | ((f & IN_CUT) != 0)
            occ_all &= (f & SEEN_NONE) != 0
            vis_all &= (f & SEEN_ALL) != 0
            # the corner's illumination G V I of the cluster: at/above its cut, its cut's
            # estimate of the cluster divided by its own M toward j_n; below its cut node
            # m, m's G V times I_n
            g = dr.select(b, dr.gather(mi.Float, rec.gv, r) * I,
                          dr.gather(mi.Color3f, rec.g_at, r, cand & ~b))
            vis_all &= b | ((f & M_POS) != 0)
            mv = mean_rgb(M * g)
            lo, hi = dr.minimum(lo, mv), dr.maximum(hi, mv)
            interp += dr.gather(mi.Float, self.wts[c], point) * g
        drop = cand & occ_all & at_below & self.allow_drop
        tot_p = total
        if self.expect is not None:
            tot_p = dr.maximum(tot_p, dr.gather(mi.Float, self.expect, point))
        agree = hi - lo <= eps * tot_p
        do_int = cand & at_below & ~occ_all & vis_all & (lo > 0) & agree & \
            self.allow_interpolation
        # the pixel's own bound (V_up = 1) within the threshold of its running total, and
        # the interpolated estimate within that bound (the corners' G can exceed the
        # pixel's: near a light): an interpolated (or dropped) node then errs at most as
        # a lightcut node
        if err is None:
            err = s.bound(tree, pdata, point, node)
        # (a leaf's bound is 0, its estimate being exact with its ray: without the ray its
        # error is up to its unshadowed M G I)
        err = dr.select(node < tree.n_lights, mean_rgb(terms[0] * I), err)
        ok = err <= eps * tot_p
        est = M * interp
        do_int &= ok & (mean_rgb(est) <= err)
        drop &= ok
        # rays saved: settled nodes whose representative has M G > 0 and is not the
        # parent's (whose visibility a child reuses); every start entry's costs a ray
        fresh = mi.Bool(True)
        if not start:
            parent = dr.gather(mi.UInt32, tree.parent, node)
            fresh = (node == tree.root) | (j != dr.gather(mi.UInt32, tree.rep, parent))
        masks = {"shadow_rays_saved": (drop | do_int) & act & fresh,
                 "interpolated_nodes": do_int, "dropped_nodes": drop,
                 "below_nodes": below_all}
        return drop | do_int, dr.select(do_int, est, 0.0), masks
