"""Vectorized lightcut search: a wavefront over (shading point, light-tree node) entries.

For a shading point x and a cut (a set of tree nodes covering every light once) the
radiance estimate is ``sum_C M_j G_j V_j I_C`` (j: the cluster's representative) and the
error of a node is bounded by ``M_up G_up I_C`` (V_up = 1, :mod:`lightcuts_mi.bounds`).
Starting from the roots (or a given starting cut), every node whose bound exceeds
``error_threshold`` times the point's current total is replaced by its two children,
until no node exceeds it or the cut has ``max_cut_size`` nodes. Leaves are exact.

The working set is a flat list of entries per light kind (point, node, ``M G V`` of the
node's representative, estimate, error bound). One step is a few Dr.Jit kernels over the
*frontier* (the entries created by the last step; the others are frozen, with per-point
running totals and cut sizes): the refinement mask, compress, and the evaluation of the
children; the frozen entries are checked against the final totals at the end of a round.
A child that shares its parent's representative re-uses
the parent's ``M G V`` (no BSDF evaluation, no shadow ray). Refining all over-threshold
entries of a point in one step leaves the stopping rule (and so the error guarantee)
unchanged; when that would exceed ``max_cut_size``, only the entries with the largest
bounds are refined (the largest power-of-two classes of bounds that fit), as a
priority queue would.

Errors and totals are compared on the mean of the RGB channels.

This is the one cut engine: what a coherence mode changes (start cuts, entries accepted
without evaluation, adjusted bounds and visibility, the threshold, the final check) is a
:class:`SearchPolicy` or an argument of :meth:`CutSearch.search`, never another loop; a
search's counters come back in its :class:`CutResult`.
"""
from __future__ import annotations

import ctypes
import os
from contextlib import contextmanager
from typing import Iterator
from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from .arrays import (concat, from_numpy, index_range, mean_rgb, scatter, scatter_add,
                     scatter_add3, u32, vec3)
from .bounds import g_upper, has_glossy, m_upper, point_material
from .lighttree import LightTree
from .shading import RayClock, ShadingPoints, exact_sum, light_terms, occluded
from .vpls import PointLights


@dataclass
class DeviceTree:
    """A :class:`~lightcuts_mi.lighttree.LightTree` as Dr.Jit arrays, with its lights."""

    kind: str
    lights: PointLights
    n_lights: int
    root: int
    bmin: "mi.Vector3f"
    bmax: "mi.Vector3f"
    axis: "mi.Vector3f"
    cos_half: "mi.Float"
    intensity: "mi.Color3f"
    rep: "mi.UInt32"
    left: "mi.UInt32"
    right: "mi.UInt32"
    parent: "mi.UInt32"   #: the root's parent is itself
    clamp: "mi.Float"
    host: LightTree = None
    #: every node's depth-first position and its subtree's node count: node n holds
    #: node m iff ``pre[n] <= pre[m] < pre[n] + span[n]`` (which cut node holds a light)
    pre: "mi.UInt32" = None
    span: "mi.UInt32" = None

    @classmethod
    def from_host(cls, tree: LightTree, lights: PointLights) -> "DeviceTree":
        v3 = lambda a, T=mi.Vector3f: vec3(T, a)  # noqa: E731
        u = lambda a: u32(np.where(a < 0, 0, a))  # noqa: E731
        clamp = np.where(np.isfinite(tree.clamp), tree.clamp, np.float32(3.0e38))
        return cls(tree.kind, lights, tree.n_lights, tree.root, v3(tree.bmin), v3(tree.bmax),
                   v3(tree.axis), from_numpy(mi.Float, tree.cos_half), v3(tree.intensity, mi.Color3f),
                   u(tree.rep), u(tree.left), u(tree.right),
                   u32(np.where(tree.parent < 0, tree.root, tree.parent)),
                   from_numpy(mi.Float, clamp), tree, u32(tree.preorder()),
                   u32(tree.subtree_sizes()))

    def holds(self, node, pre_m, active=True) -> "mi.Bool":
        """Whether ``node`` is (or is above) the node at depth-first position ``pre_m``."""
        pre_n = dr.gather(mi.UInt32, self.pre, node, active)
        return mi.Bool(active) & (pre_m >= pre_n) & \
            (pre_m < pre_n + dr.gather(mi.UInt32, self.span, node, active))


@dataclass
class Entries:
    """Cut entries of one light kind (one lane per (point, node))."""

    point: "mi.UInt32"
    node: "mi.UInt32"
    mgv: "mi.Color3f"     #: M * G * V of the node's representative at the point
    est: "mi.Color3f"     #: mgv * I_node
    err: "mi.Float"       #: error bound (mean RGB), 0 for leaves
    vis: "mi.Bool"        #: the representative is visible (unoccluded and M*G > 0)
    state: dict = field(default_factory=dict)   #: the policy's per-entry arrays

    @property
    def count(self) -> int:
        return dr.width(self.point)

    def arrays(self) -> tuple:
        return (self.point, self.node, self.mgv, self.est, self.err, self.vis,
                *self.state.values())

    def take(self, idx) -> "Entries":
        g = lambda v: dr.gather(type(v), v, idx)  # noqa: E731
        return Entries(g(self.point), g(self.node), g(self.mgv), g(self.est), g(self.err),
                       g(self.vis), {k: g(v) for k, v in self.state.items()})


@dataclass
class CutResult:
    """Per-point results of a search, plus the final cuts when asked for."""

    radiance: "mi.Color3f"
    bound: "mi.Float"         #: sum of the final cut's error bounds (mean RGB)
    cut_size: "mi.UInt32"
    rays: "mi.UInt32"
    nodes: "mi.UInt32"
    cuts: dict = field(default_factory=dict)   #: kind -> Entries (final cut) if keep_cuts
    #: the search's counters (:data:`COUNTERS`; ``unbounded_points``: BSDF name -> points)
    counters: dict = field(default_factory=dict)
    #: the cuts' entries are in ascending order of point, then of the node's depth-first
    #: position (the loop engine's; the wavefront's are in no order)
    depth_first: bool = False

    @classmethod
    def empty(cls, counters: dict) -> "CutResult":
        """The result of a search over no points."""
        z = dr.zeros(mi.UInt32, 0)
        return cls(dr.zeros(mi.Color3f, 0), dr.zeros(mi.Float, 0), z, z, z, counters=counters)

    def radiance_mean(self) -> "mi.Float":
        """The per-point total the threshold is relative to (mean of RGB)."""
        return mean_rgb(self.radiance)


#: what a search counts: nodes evaluated (a representative's M G V and the bound), shadow
#: rays traced, children that reused their parent's visibility, wavefront steps, points
#: whose cut reached the size cap before every node met the threshold (limited), and of
#: those the points of a BSDF without a bound, summed exactly (exact)
COUNTERS = ("nodes_evaluated", "shadow_rays", "shadow_rays_reused", "steps",
            "limited_points", "exact_points")


def new_counters() -> dict:
    """Zeroed search counters (:data:`COUNTERS`, ``unbounded_points`` per BSDF name)."""
    return {**dict.fromkeys(COUNTERS, 0), "unbounded_points": {}}


def fold(total: dict, part: dict, settings: tuple = ()) -> dict:
    """Add the numbers of ``part`` into ``total`` (nested dicts too; other values, and the
    keys in ``settings``: the last one's); returns ``total``."""
    for k, v in part.items():
        if k in settings:
            total[k] = v
        elif isinstance(v, dict):
            fold(total.setdefault(k, {}), v, settings)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and \
                isinstance(total.get(k, 0), (int, float)):
            total[k] = total.get(k, 0) + v
        else:
            total[k] = v
    return total


class SearchPolicy:
    """What a coherence mode changes in :meth:`CutSearch.search`; the defaults are Walter's
    lightcuts. The search calls a hook only where its flag is set, so a policy pays for
    nothing it does not change.

    * ``stateful``: entries carry arrays of their own (:meth:`start_state` for the start
      cut, :meth:`child_state` for children), gathered and kept with the entries;
    * ``settles``: :meth:`settle` accepts new entries without evaluating them (no
      representative, no ray: reconstruction's interpolated and dropped nodes): they are
      final cut nodes with the given estimate and no bound;
    * ``adjusts_bound``: :meth:`g_upper` lowers the geometric bound (a common cut's
      geometry-based adjustment);
    * ``adjusts_visibility``: :meth:`visible` may see a light that the point does not (a
      common cut's visibility-based adjustment).
    """

    stateful = settles = adjusts_bound = adjusts_visibility = False

    def start_state(self, kind: str, point, node) -> dict:
        return {}

    def child_state(self, kind: str, state: dict, node, left) -> dict:
        """The state of the children of entries with ``state`` at ``node`` (``left``: the
        left child's lanes)."""
        return {}

    def settle(self, kind: str, pts: ShadingPoints, pdata: dict, point, node, state: dict,
               total: "mi.Float") -> tuple:
        """Per new entry, whether it is accepted as is, and its estimate (Color3f);
        ``total``: the points' running totals (mean RGB)."""
        raise NotImplementedError

    def g_upper(self, kind: str, point, x, bmin, bmax, g_up) -> "mi.Float":
        return g_up

    def visible(self, tree: "DeviceTree", point, j, unseen) -> tuple:
        """Lanes of ``unseen`` (the representative j occluded at the point) that count as
        visible, and the shadow rays that took (UInt32 per lane)."""
        raise NotImplementedError


class CutSearch:
    """Lightcut search over a set of light trees (one per kind) for batches of points."""

    MAX_LANES = 1 << 22  #: entries evaluated by one kernel at most

    ERROR_BOUNDS = ("node", "total")
    ENGINES = ("wavefront", "loop")   #: :attr:`engine`
    MIN_SCALE = 1e-6  #: lowest node threshold (relative) of error_bound="total"

    def __init__(self, scene: "mi.Scene", trees: dict, materials, error_threshold: float,
                 max_cut_size: int, error_bound: str = "node", visibility: bool = True):
        self.scene = scene
        self.trees = trees
        self.materials = materials
        self.glossy = has_glossy(materials)
        self.error_threshold = float(error_threshold)
        self.max_cut_size = int(max_cut_size)
        if error_bound not in self.ERROR_BOUNDS:
            raise ValueError(f"parameter 'error_bound': unknown value {error_bound!r}; "
                             f"accepted: {', '.join(self.ERROR_BOUNDS)}")
        self.error_bound = error_bound
        #: False: no shadow rays, every representative counts as visible (the cuts of the
        #: stochastic estimator, which traces its own rays, are chosen so)
        self.visibility = visibility
        #: if set, every shadow ray of the searches is timed into it (:class:`RayClock`)
        self.ray_clock: RayClock | None = None
        #: ``"loop"``: a search without a policy, threshold scale or skipped final check
        #: runs :meth:`search_loop` (one loop per point) instead of the wavefront
        self.engine = "wavefront"

    # ---------------------------------------------------------------- pieces
    def point_data(self, pts: ShadingPoints) -> dict:
        """Per-point arrays the bounds need, computed once per batch."""
        return self.point_data_at(pts.si)

    def point_data_at(self, si: "mi.SurfaceInteraction3f") -> dict:
        """:meth:`point_data` of interactions (the path loop's vertices, one per lane)."""
        return {"x": mi.Point3f(si.p), "n": mi.Vector3f(si.sh_frame.n),
                "wo": mi.Vector3f(si.to_world(si.wi)),
                "pm": point_material(self.materials, si)}

    @staticmethod
    def entry_data(pdata: dict, point) -> dict:
        """The point data (:meth:`point_data`) of the entries' points."""
        return {k: dr.gather(type(v), v, point) for k, v in pdata.items()}

    def bound(self, tree: DeviceTree, pdata: dict, point, node,
              policy: SearchPolicy | None = None) -> "mi.Float":
        """Error bound ``M_up G_up I`` (mean RGB) of the entries (point, node); 0 for leaves
        (``policy``: its :meth:`SearchPolicy.g_upper` if it adjusts the bound)."""
        adjust = None
        if policy is not None and policy.adjusts_bound:
            def adjust(x, bmin, bmax, g_up):
                return policy.g_upper(tree.kind, point, x, bmin, bmax, g_up)
        return self.bound_at(tree, self.entry_data(pdata, point), node, adjust)

    def bound_at(self, tree: DeviceTree, pd: dict, node, adjust=None) -> "mi.Float":
        """:meth:`bound` of entries whose point data ``pd`` is their own
        (:meth:`entry_data`, or a path vertex's :meth:`point_data_at`); ``adjust(x, bmin,
        bmax, g_up)``: a policy's geometric bound."""
        x, bmin, bmax, axis, cos_half, clamp = self.node_data(tree, pd, node)
        g_up = g_upper(tree.kind, x, bmin, bmax, axis, cos_half, clamp)
        if adjust is not None:
            g_up = adjust(x, bmin, bmax, g_up)
        m_up = self.m_up(tree, pd, x, bmin, bmax)
        I = dr.gather(mi.Color3f, tree.intensity, node)
        leaf = node < tree.n_lights
        err = dr.select(leaf | ~(mean_rgb(I) > 0), 0.0, mean_rgb(mi.Color3f(m_up) * I) * g_up)
        return dr.select(dr.isnan(err), dr.inf, err)

    @staticmethod
    def node_data(tree: DeviceTree, pd: dict, node) -> tuple:
        """The point's position and the node's box, cone and clamp, per entry (``pd``: the
        entries' own point data, :meth:`entry_data` or :meth:`point_data_at`)."""
        return (mi.Point3f(pd["x"]),
                dr.gather(mi.Vector3f, tree.bmin, node), dr.gather(mi.Vector3f, tree.bmax, node),
                dr.gather(mi.Vector3f, tree.axis, node), dr.gather(mi.Float, tree.cos_half, node),
                dr.gather(mi.Float, tree.clamp, node))

    def m_up(self, tree: DeviceTree, pd: dict, x, bmin, bmax) -> "mi.Color3f":
        """``M_up``: the material bound over the node's box of directions at the entries'
        points (``pd``: their own point data)."""
        if tree.kind == "directional":
            rmin, rmax = bmin, bmax
        else:
            rmin, rmax = bmin - mi.Vector3f(x), bmax - mi.Vector3f(x)
        return mi.Color3f(m_upper(pd["pm"], pd["n"], pd["wo"], rmin, rmax, self.glossy))

    def evaluate(self, tree: DeviceTree, pts: ShadingPoints, pdata: dict, point, node,
                 mgv_in=None, reuse=None, vis_in=None,
                 policy: SearchPolicy | None = None) -> tuple:
        """Estimates and bounds of the entries (point, node), and the shadow rays traced per
        entry; ``reuse`` lanes copy ``mgv_in``/``vis_in`` instead of evaluating the
        representative (``policy``: its visibility and bound adjustments)."""
        n_new = dr.width(point)
        if n_new > self.MAX_LANES:  # bound the transient memory of one evaluation
            parts, traced = [], []
            for a in range(0, n_new, self.MAX_LANES):
                # (the offset is opaque: a literal would make a new kernel per value)
                idx = index_range(a, min(n_new - a, self.MAX_LANES))
                g = lambda v: None if v is None else dr.gather(type(v), v, idx)  # noqa: E731
                e, t = self.evaluate(tree, pts, pdata, g(point), g(node), g(mgv_in), g(reuse),
                                     g(vis_in), policy)
                dr.eval(*e.arrays(), t)
                parts.append(e)
                traced.append(t)
            return _concat_many(parts), concat(traced)
        need = mi.Bool(True) if reuse is None else ~reuse
        j = dr.gather(mi.UInt32, tree.rep, node)
        mg, ray, act = light_terms(pts, point, tree.lights, j, need)
        if self.visibility:
            hidden = occluded(self.scene, ray, act, self.ray_clock)
            traced = mi.UInt32(act)
        else:
            hidden, traced = mi.Bool(False), dr.zeros(mi.UInt32, dr.width(point))
        vis = act & ~hidden
        if policy is not None and policy.adjusts_visibility:
            seen, t = policy.visible(tree, point, j, act & hidden)
            vis |= seen
            traced += t
        mgv = dr.select(vis, mg, 0.0)
        if reuse is not None:
            mgv = dr.select(reuse, mgv_in, mgv)
            vis = dr.select(reuse, vis_in, vis)
        I = dr.gather(mi.Color3f, tree.intensity, node)
        err = self.bound(tree, pdata, point, node, policy)
        # (not evaluated here: the caller's accumulators join the same kernel)
        return Entries(mi.UInt32(point), mi.UInt32(node), mgv, mgv * I, err, vis), traced

    def start_entries(self, n_points: int) -> dict:
        """The roots of every tree for every point."""
        out = {}
        for kind, tree in self.trees.items():
            out[kind] = (dr.arange(mi.UInt32, n_points), dr.full(mi.UInt32, tree.root, n_points))
        return out

    @staticmethod
    def _cutoff(eps, total, scale) -> "mi.Float":
        """Per point, the bound above which a node is refined: ``eps`` times the point's
        total (Walter's rule), times the point's ``scale`` (1, but lowered round by round
        by ``error_bound="total"``, see :meth:`search`)."""
        # (a total of ~0 can come out a hair below 0 in floating point: a negative cutoff
        # would make the leaves, whose bound is 0, candidates for refinement)
        return eps * dr.maximum(mi.Float(mean_rgb(total)), 0.0) * scale

    # ---------------------------------------------------------------- search
    def search(self, pts: ShadingPoints, start: dict | None = None, keep_cuts: bool = False,
               policy: SearchPolicy | None = None, threshold_scale: float = 1.0,
               final_check: bool = True, pdata: dict | None = None) -> CutResult:
        """Refine cuts for every point of ``pts``. ``start``: kind -> (point, node) arrays of
        a starting cut (every light of the kind covered once per point), default the roots.
        ``policy``: what a coherence mode changes (:class:`SearchPolicy`). The threshold is
        multiplied by ``threshold_scale``; ``final_check=False`` skips the re-check of the
        frozen entries against the final totals (a common cut only needs to be a valid
        starting cut: the members' own searches apply the full rule).

        Only the *frontier* (the entries created by the last step) is examined in a step:
        an entry that is not refined is frozen, and each point keeps a running total and
        cut size. When the frontier is empty, the frozen entries are checked against the
        final totals (a total can fall when a cluster is split); the entries above the
        threshold re-enter the frontier and the loop goes on. The search so ends exactly
        under Walter's stopping rule, at a cost proportional to the nodes evaluated rather
        than to (steps x cut size). A point whose candidates did not all fit in
        ``max_cut_size`` refines its largest-bound entries that fit and is then final.
        Entries that the policy settles are final cut nodes (never refined, no bound).

        ``error_bound="total"`` (a per-pixel guarantee): at the end of a round, a point
        whose cut's bounds sum to more than ``eps`` times its total lowers its own node
        threshold, by about the ratio of the two (between 1/16 and 0.9 a round), and its
        entries are checked again; the rounds go on until every point's sum is within
        ``eps`` (bounds of children sum to at most their parent's, leaves are 0, so the
        sum falls as the cut is refined) or its cut is at ``max_cut_size``.
        """
        if self.engine == "loop" and policy is None and threshold_scale == 1.0 and \
                final_check and self.ray_clock is None and self.max_cut_size <= LOOP_MAX_CUT:
            return self.search_loop(pts, pdata, start, keep_cuts)
        P = pts.count
        counters = new_counters()
        if P == 0:   # (Dr.Jit refuses some operations on empty arrays)
            return CutResult.empty(counters)
        pdata = self.point_data(pts) if pdata is None else pdata   # (or the caller's)
        start = start if start is not None else self.start_entries(P)
        stateful = policy is not None and policy.stateful
        settles = policy is not None and policy.settles
        Pw = accumulator_width(P)
        rays = dr.zeros(mi.UInt32, Pw)
        reused = dr.zeros(mi.UInt32, Pw)
        nodes = dr.zeros(mi.UInt32, Pw)
        # running sum of the current cut's estimates, in double precision: float atomics
        # add in whatever order the threads run, and a float32 sum would then differ in
        # its last bits from one run to the next (a float64 sum rounds back to the same
        # float32 total: the same seed gives the same image)
        total = dr.zeros(mi.Color3d, Pw)
        scale = dr.full(mi.Float, 1.0, Pw)  # of the node threshold (error_bound="total")
        size = dr.zeros(mi.UInt32, Pw)
        limited = dr.zeros(mi.Bool, Pw)
        frozen = {k: [] for k in start}   # parts checked at the end of a round
        fresh = {k: [] for k in start}    # parts frozen in the current round
        checked = dr.full(mi.Float, dr.inf, Pw)  # totals at the last check

        def enter(kind, point, node, state, mgv_in=None, reuse=None, vis_in=None,
                  debit=None, left=None):
            """New cut nodes: settled by the policy or evaluated; the evaluated ones, as
            Entries (None if none). Children: ``debit`` is their parent's estimate on the
            ``left`` lanes (0 on the others), which leaves the point's total, and the
            cut grows by one per left lane; the accumulators are updated in the kernel
            that evaluates the children."""
            one = mi.UInt32(1)
            if settles:
                scatter_add(nodes, one, point)
                if debit is not None:   # (settle reads the totals without the parent)
                    scatter_add3(total, -debit, point)
                    scatter_add(size, one, point, left)
                    debit = None
                final, est = policy.settle(kind, pts, pdata, point, node, state,
                                           mi.Float(mean_rgb(total)))
                scatter_add3(total, est, point)
                keep = dr.compress(~final)
                if dr.width(keep) == 0:
                    return None
                if dr.width(keep) < dr.width(point):
                    g = lambda v: None if v is None else dr.gather(type(v), v, keep)  # noqa: E731
                    point, node, mgv_in, reuse, vis_in = map(g, (point, node, mgv_in, reuse, vis_in))
                    state = {k: g(v) for k, v in state.items()}
            e, traced = self.evaluate(self.trees[kind], pts, pdata, point, node, mgv_in, reuse,
                                      vis_in, policy)
            e.state = state
            counters["nodes_evaluated"] += e.count
            if not settles:
                scatter_add(nodes, one, e.point)
            scatter_add3(total, e.est if debit is None else e.est - debit, e.point)
            if debit is not None:
                scatter_add(size, one, e.point, left)
            scatter_add(rays, traced, e.point)
            if reuse is not None:
                scatter_add(reused, one, e.point, reuse)
            dr.eval(*e.arrays(), total, size, nodes, rays, reused)
            return e

        front = {}
        for kind, (pidx, node) in start.items():
            scatter_add(size, 1, pidx)
            e = enter(kind, pidx, node,
                      policy.start_state(kind, pidx, node) if stateful else {})
            if e is not None:
                front[kind] = e
        eps = dr.opaque(mi.Float, self.error_threshold * threshold_scale)
        max_cut = dr.opaque(mi.UInt32, self.max_cut_size)
        steps = 0
        while True:
            while any(e.count for e in front.values()):
                cut = self._cutoff(eps, total, scale)
                cand, max_err, n_cand = {}, dr.zeros(mi.Float, Pw), dr.zeros(mi.UInt32, Pw)
                for k, e in front.items():
                    c = (e.err > dr.gather(mi.Float, cut, e.point)) & \
                        ~dr.gather(mi.Bool, limited, e.point)
                    cand[k] = c
                    dr.scatter_reduce(dr.ReduceOp.Max, max_err, e.err, e.point, c)
                    scatter_add(n_cand, 1, e.point, c)
                budget = dr.select(size < max_cut, max_cut - size, 0)
                fits = n_cand <= budget
                # Over budget: refine the candidates of the largest bound classes that fit,
                # class = floor(log2(max_err / err)) (a histogram of 32 classes per point).
                chosen = dr.full(mi.Int32, 31, Pw)  # all classes (points that fit)
                if not dr.all(fits):
                    hist = dr.zeros(mi.UInt32, Pw * NCLASS)
                    for k, e in front.items():
                        cls = _bound_class(e.err, dr.gather(mi.Float, max_err, e.point))
                        over = cand[k] & ~dr.gather(mi.Bool, fits, e.point)
                        scatter_add(hist, 1, e.point * NCLASS + cls, over)
                    acc = dr.zeros(mi.UInt32, Pw)
                    chosen = dr.select(fits, 31, -1)
                    base = dr.arange(mi.UInt32, Pw) * NCLASS
                    for c in range(NCLASS):
                        acc += dr.gather(mi.UInt32, hist, base + c)
                        chosen = dr.select(~fits & (acc > 0) & (acc <= budget), c, chosen)
                    limited |= ~fits
                nxt = {}
                for k, e in front.items():
                    ck = dr.gather(mi.Int32, chosen, e.point)
                    r = cand[k] & (mi.Int32(_bound_class(e.err, dr.gather(mi.Float, max_err, e.point))) <= ck)
                    ridx = dr.compress(r)
                    if dr.width(ridx) == 0:
                        fresh[k].append(e)
                        continue
                    kidx = dr.compress(~r)
                    if dr.width(kidx):
                        fresh[k].append(e.take(kidx))
                    tree = self.trees[k]
                    par = e.take(ridx)
                    # children: lane i < n is the left child of parent i, lane n + i the right
                    # (gathers fused into the evaluation kernel, no copies)
                    n = dr.width(ridx)
                    lane = dr.arange(mi.UInt32, 2 * n)
                    # n is opaque: as a literal it would change the kernel's hash, and the
                    # (fused) evaluation kernel would be recompiled for every new count
                    n = dr.opaque(mi.UInt32, n)
                    left = lane < n
                    pi = dr.select(left, lane, lane - n)
                    pnode = dr.gather(mi.UInt32, par.node, pi)
                    child = dr.select(left, dr.gather(mi.UInt32, tree.left, pnode),
                                      dr.gather(mi.UInt32, tree.right, pnode))
                    reuse = dr.gather(mi.UInt32, tree.rep, child) == \
                        dr.gather(mi.UInt32, tree.rep, pnode)
                    state = {}
                    if stateful:
                        state = policy.child_state(
                            k, {f: dr.gather(type(v), v, pi) for f, v in par.state.items()},
                            pnode, left)
                    debit = dr.select(left, dr.gather(mi.Color3f, par.est, pi), 0.0)
                    new = enter(k, dr.gather(mi.UInt32, par.point, pi), child, state,
                                dr.gather(mi.Color3f, par.mgv, pi), reuse,
                                dr.gather(mi.Bool, par.vis, pi), debit, left)
                    if new is not None:
                        nxt[k] = new
                dr.eval(total, size, limited, nodes, rays, reused)
                front = nxt
                steps += 1
            # the entries frozen in this round are merged into one part (each entry is
            # copied once)
            merged = {}
            for k in frozen:
                new = _concat_many(fresh[k])
                fresh[k] = []
                merged[k] = new is not None
                if merged[k]:
                    frozen[k].append(new)
            if not final_check:
                break
            # the stopping rule against the final totals: the new part is checked; the
            # parts of earlier rounds passed against the totals then, so only their points
            # whose total has fallen since can fail. Failing entries go back to the
            # frontier and are marked refined in place (err < 0).
            tot = mi.Float(mean_rgb(total))
            fell = tot < checked
            if self.error_bound == "total":
                # the sum of the bounds above eps * total: a lower node threshold for the
                # point, about in the ratio of the sums (bounds shrink with the threshold)
                bsum = mi.Float(_bound_sum(frozen, Pw))
                over = (bsum > eps * tot) & ~limited & (size < max_cut)
                # a floor: far below it, bounds are denormal floats that some kernels
                # flush to zero; a point still over there has no guarantee (limited)
                limited |= over & (scale <= self.MIN_SCALE)
                over &= scale > self.MIN_SCALE
                ratio = eps * tot / bsum
                scale = dr.select(over, dr.maximum(scale * dr.clip(0.9 * ratio, 1.0 / 16, 0.9),
                                                   self.MIN_SCALE), scale)
                fell |= over
            cut = self._cutoff(eps, total, scale)
            # (total: a point still over with no node above its lowered cutoff lowers it
            # again in the next round, down to MIN_SCALE)
            again = self.error_bound == "total" and bool(dr.any(over))
            for k in frozen:
                back = []
                last = len(frozen[k]) - 1
                for i, e in enumerate(frozen[k]):
                    viol = (e.err > dr.gather(mi.Float, cut, e.point)) & \
                        ~dr.gather(mi.Bool, limited, e.point) & \
                        (dr.gather(mi.UInt32, size, e.point) < max_cut)
                    if not (merged[k] and i == last):
                        viol &= dr.gather(mi.Bool, fell, e.point)
                    vidx = dr.compress(viol)
                    if dr.width(vidx):
                        back.append(e.take(vidx))
                        scatter(e.err, -1.0, vidx)
                        dr.eval(e.err)
                if back:
                    again = True
                    front[k] = _concat_many(back)
            checked = tot
            if not again:
                break
        counters["steps"] = steps
        counters["shadow_rays_reused"] = int(dr.sum(reused)[0])
        counters["limited_points"] = int(dr.count(limited)[0])
        bound = _bound_sum(frozen, Pw)
        cuts = {}
        for k, parts in frozen.items():
            if keep_cuts and parts:
                live = _concat_many(parts)
                cuts[k] = live.take(dr.compress(live.err >= 0))
        radiance, bound, size, rays, nodes, limited = unpad(P, total, bound, size, rays, nodes,
                                                            limited)
        if final_check and self.visibility:   # (without: the stochastic estimator's cuts)
            self._exact_unbounded(pts, pdata, limited, radiance, bound, rays, counters)
        counters["shadow_rays"] = int(dr.sum(rays)[0])
        return CutResult(radiance, bound, size, rays, nodes, cuts, counters)

    # ---------------------------------------------------------------- the loop engine
    def search_loop(self, pts: ShadingPoints, pdata: dict | None = None,
                    start: dict | None = None, keep_cuts: bool = False) -> CutResult:
        """Walter's search as one Dr.Jit loop over the points (``engine="loop"``): the same
        rules as :meth:`search` without a policy, and no (point, node) arrays in memory
        but the start cut's and the kept cuts'.

        Each lane holds its point's cut in local memory: *slots*, one per cut node (its
        node and kind's index, the representative's ``M G V``), and a max-heap by error
        bound of (bound, slot) over the nodes whose bound is above 0 (the leaves are in
        the cut's total and size but not in the heap). The lane first loads its start cut
        (``start``: kind -> (point, node) arrays, the entries of a point contiguous and the
        points in ascending order, as :meth:`start_entries` and a spatial cluster's common
        cut give them; default the roots), evaluated in one kernel over the entries. An
        iteration then pops the largest bound and, while it is above the cutoff
        (``error_bound="node"``; with ``"total"``: while the heap's bounds sum to more
        than ``eps`` times the total and the largest is above ``MIN_SCALE`` times that)
        and the cut is below ``max_cut_size``, replaces it by its children: the left child
        takes its parent's slot, the right one the next free one; the child with the
        parent's representative reuses its ``M G V``, the other costs one BSDF evaluation
        and one shadow ray. The children's terms are evaluated per tree on the lanes of
        that tree's kind (one shadow ray per iteration for all of them). ``keep_cuts``:
        the lanes write their slots out at the end of the same kernel (``max_cut_size +
        2`` entries per point, in chunks of at most :data:`LOOP_KEEP_ENTRIES`), sorted by
        kind and depth-first position (:meth:`_depth_first`), and
        :attr:`CutResult.cuts` holds them as :meth:`search` does, the entries of each kind
        in ascending order of point and depth-first position (``depth_first``: two
        sibling nodes of a cut are adjacent).

        Its rays are inside the loop's kernel and cannot be timed alone: with a
        :attr:`ray_clock`, :meth:`search` uses the wavefront; so it does for a
        ``max_cut_size`` above :data:`LOOP_MAX_CUT`. Counters: those of
        :data:`COUNTERS` (``steps``: the loop's iterations, the most of any lane) and
        ``loop_lane_iterations`` (the lanes' iterations, summed), ``loop_lane_slots``
        (lanes times the batch's iterations) and ``loop_packet_slots`` (per SIMD packet of
        :data:`LOOP_PACKET` lanes, lanes times the packet's iterations): lane utilization
        is iterations over slots."""
        P = pts.count
        if P == 0:   # (Dr.Jit refuses gathers with empty index arrays)
            return CutResult.empty(new_counters())
        trees = list(self.trees.values())
        if len(trees) > 4 or max(dr.width(t.rep) for t in trees) > (1 << 28) or \
                self.max_cut_size > LOOP_MAX_CUT:
            raise ValueError(f"search_loop: at most 4 light kinds of 2^28 nodes each and "
                             f"max_cut_size <= {LOOP_MAX_CUT}")
        pdata = self.point_data(pts) if pdata is None else pdata
        chunk = max(LOOP_KEEP_ENTRIES // (self.max_cut_size + 2), LOOP_PACKET)
        if not keep_cuts or P <= chunk:
            return self._loop(pts, pdata, start, keep_cuts)
        # kept cuts take max_cut_size + 2 entries a point: chunks of points
        parts, counters = [], new_counters()
        bounds = {k: np.asarray(p_, np.int64) for k, (p_, _) in (start or {}).items()}
        for a in range(0, P, chunk):
            n = min(chunk, P - a)
            idx = index_range(a, n)
            sub = None
            if start is not None:
                sub = {}
                for k, (p_, nd) in start.items():
                    lo, hi = np.searchsorted(bounds[k], [a, a + n])
                    at = index_range(int(lo), int(hi - lo))
                    sub[k] = (dr.gather(mi.UInt32, p_, at) - dr.opaque(mi.UInt32, a),
                              dr.gather(mi.UInt32, nd, at))
            res = self._loop(pts.take(idx), {f: dr.gather(type(v), v, idx)
                                             for f, v in pdata.items()}, sub, True)
            for e in res.cuts.values():
                e.point = e.point + dr.opaque(mi.UInt32, a)
            parts.append(res)
            fold(counters, res.counters)
        cat = lambda f: concat([getattr(r, f) for r in parts])  # noqa: E731
        cuts = {k: _concat_many([r.cuts[k] for r in parts if k in r.cuts]) for k in self.trees}
        return CutResult(cat("radiance"), cat("bound"), cat("cut_size"), cat("rays"),
                         cat("nodes"), {k: e for k, e in cuts.items() if e is not None},
                         counters, depth_first=True)

    def _loop(self, pts: ShadingPoints, pdata: dict, start: dict | None,
              keep_cuts: bool) -> CutResult:
        """:meth:`search_loop` of one batch."""
        P = pts.count
        counters = new_counters()
        dr.eval(pdata)
        trees = list(self.trees.values())
        start = self.start_entries(P) if start is None else start
        # lanes run in the order of interleaved packets of neighbouring points: the
        # kernel's blocks (one per core for a batch of up to 32K points a core) get
        # every part of the image, a packet its neighbours (similar cuts)
        lane_point = _interleaved(P)
        point = u32(lane_point)
        eps = dr.opaque(mi.Float, self.error_threshold)
        max_cut = dr.opaque(mi.UInt32, self.max_cut_size)
        total_rule = self.error_bound == "total"
        K = self.max_cut_size + 2   # (a heap's children are read past its end, masked)
        # the heap orders (bound, slot) pairs; a slot holds its node's id and M G V (a sift
        # moves 8 bytes an entry)
        # (zero-initialized: uninitialized, a kernel run after one with smaller buffers
        # crashed in a gather, from its stack's leftovers; the cost is 3-4% of the loop)
        z = lambda T: dr.alloc_local(T, K, dr.zeros(T))  # noqa: E731
        heap = (z(mi.Float), z(mi.UInt32))
        slots = (z(mi.UInt32), z(mi.Color3f))

        # the start cut: its entries evaluated as the wavefront enters them, then loaded
        # by each lane into its slots and heap (the entries of a point in order)
        loads, n_start = [], dr.zeros(mi.UInt32, P)
        for ki, (kind, tree) in enumerate(self.trees.items()):
            sp, sn = start.get(kind, (dr.zeros(mi.UInt32, 0), None))
            if not dr.width(sp):
                continue
            e, traced = self.evaluate(tree, pts, pdata, sp, sn)
            cnt = dr.zeros(mi.UInt32, P)
            scatter_add(cnt, mi.UInt32(1), sp)
            off = dr.prefix_sum(cnt)   # (exclusive)
            n_start += cnt
            dr.eval(e.err, e.node, e.mgv, e.est, traced, off, cnt)
            loads.append((ki, e, traced, off, cnt))
        if int(dr.max(n_start)[0]) > self.max_cut_size:
            raise ValueError(f"search_loop: a start cut of {int(dr.max(n_start)[0])} nodes "
                             f"is larger than max_cut_size={self.max_cut_size}")
        total = dr.zeros(mi.Color3d, P)
        acc = (dr.zeros(mi.Float64, P), dr.zeros(mi.UInt32, P), dr.zeros(mi.Float64, P))
        count = dr.zeros(mi.UInt32, P)
        size = dr.zeros(mi.UInt32, P)
        rays = dr.zeros(mi.UInt32, P)
        for ki, e, traced, off, cnt in loads:
            first = dr.gather(mi.UInt32, off, point)
            n = dr.gather(mi.UInt32, cnt, point)

            def lbody(i, total, acc, count, size, rays, heap, slots,
                      ki=ki, e=e, traced=traced, first=first, n=n):
                m = i < n
                at = first + i
                err = dr.gather(mi.Float, e.err, at, m)
                mgv = dr.gather(mi.Color3f, e.mgv, at, m)
                slots[0].write((dr.gather(mi.UInt32, e.node, at, m) << 2) | ki, size, m)
                slots[1].write(mgv, size, m)
                count, heap = heap_push(heap, count, (err, mi.UInt32(size)), m & (err > 0))
                acc = _bound_add(acc, err, True)
                return (i + 1, total + mi.Color3d(dr.gather(mi.Color3f, e.est, at, m)), acc,
                        count, size + 1, rays + dr.gather(mi.UInt32, traced, at, m), heap, slots)

            state = dr.while_loop((dr.zeros(mi.UInt32, P), total, acc, count, size, rays,
                                   heap, slots), lambda i, *_, n=n: i < n, lbody,
                                  label="cut_load")
            total, acc, count, size, rays, heap, slots = state[1:]
        nodes = mi.UInt32(size)
        iters = dr.zeros(mi.UInt32, P)

        def over(total, acc, count, size, heap):
            """Whether the cut is refined further, and whether it stopped short of the rule
            (limited) if it is not."""
            top = heap[0].read(0, count > 0)
            if total_rule:
                tot = dr.maximum(mi.Float(mean_rgb(total)), 0.0)
                rule = (acc[1] > 0) | (acc[0] > mi.Float64(eps * tot))
                go = rule & (top > eps * tot * self.MIN_SCALE)
            else:
                rule = go = top > self._cutoff(eps, total, 1.0)
            rule = rule & (count > 0)
            go = go & rule & (size < max_cut)
            return go, rule & ~go

        def cond(total, acc, count, size, nodes, rays, iters, heap, slots):
            return over(total, acc, count, size, heap)[0]

        def body(total, acc, count, size, nodes, rays, iters, heap, slots):
            # (local memory accesses are not masked by the loop: a packet's finished lanes
            # would follow their garbage out of bounds; every access is masked by ``go``)
            go = over(total, acc, count, size, heap)[0]
            err_p = heap[0].read(0, go)
            slot_p = heap[1].read(0, go)
            id_p = slots[0].read(slot_p, go)
            mgv_p = slots[1].read(slot_p, go)
            kind, node = id_p & 3, id_p >> 2
            # per kind, on its lanes: the children, which one reuses the parent's
            # representative, the fresh one's unshadowed terms and ray
            child = [dr.zeros(mi.UInt32, P), dr.zeros(mi.UInt32, P)]
            err = [dr.zeros(mi.Float, P), dr.zeros(mi.Float, P)]
            inten = [dr.zeros(mi.Color3f, P), dr.zeros(mi.Color3f, P)]
            i_p = dr.zeros(mi.Color3f, P)
            left_reuses = dr.zeros(mi.Bool, P)
            mg = dr.zeros(mi.Color3f, P)
            act = dr.zeros(mi.Bool, P)
            ray = None
            for ki, tree in enumerate(trees):
                m = go & (kind == ki)
                c = [dr.gather(mi.UInt32, tree.left, node, m),
                     dr.gather(mi.UInt32, tree.right, node, m)]
                lr = dr.gather(mi.UInt32, tree.rep, c[0], m) == \
                    dr.gather(mi.UInt32, tree.rep, node, m)
                j = dr.gather(mi.UInt32, tree.rep, dr.select(lr, c[1], c[0]), m)
                mg_k, ray_k, act_k = light_terms(pts, point, tree.lights, j, m)
                for s in range(2):
                    child[s] = dr.select(m, c[s], child[s])
                    err[s] = dr.select(m, self.bound(tree, pdata, point, c[s]), err[s])
                    inten[s] = dr.select(m, dr.gather(mi.Color3f, tree.intensity, c[s], m),
                                         inten[s])
                i_p = dr.select(m, dr.gather(mi.Color3f, tree.intensity, node, m), i_p)
                left_reuses |= m & lr
                mg = dr.select(m, mg_k, mg)
                act |= m & act_k
                ray = ray_k if ray is None else dr.select(m, ray_k, ray)
            if self.visibility:
                rays += mi.UInt32(act)
                act &= ~occluded(self.scene, ray, act)
            fresh = dr.select(act, mg, 0.0)
            mgv = [dr.select(left_reuses, mgv_p, fresh), dr.select(left_reuses, fresh, mgv_p)]
            est = [mgv[0] * inten[0], mgv[1] * inten[1]]
            total += mi.Color3d(est[0] + est[1] - mgv_p * i_p)
            if total_rule:
                acc = _bound_add(acc, err_p, False)
                for s in range(2):
                    acc = _bound_add(acc, err[s], True)
            # the left child in its parent's slot, the right one in the next free one
            slot = [slot_p, mi.UInt32(size)]
            for s in range(2):
                slots[0].write((child[s] << 2) | kind, slot[s], go)
                slots[1].write(mgv[s], slot[s], go)
            size += 1
            nodes += 2
            iters += 1
            count, heap = heap_replace_top(heap, count, (err[0], slot[0]), err[0] > 0, go)
            count, heap = heap_push(heap, count, (err[1], slot[1]), go & (err[1] > 0))
            if total_rule:   # a running sum within its rounding error of the rule: again
                tot = dr.maximum(mi.Float(mean_rgb(total)), 0.0)
                unsure = go & (acc[1] == 0) & \
                    (dr.abs(acc[0] - mi.Float64(eps * tot)) <= acc[2])
                acc = (dr.select(unsure, heap_sum(heap, count, unsure), acc[0]), acc[1],
                       dr.select(unsure, 0.0, acc[2]))
            return total, acc, count, size, nodes, rays, iters, heap, slots

        state = dr.while_loop((total, acc, count, size, nodes, rays, iters, heap, slots),
                              cond, body, label="cut_loop")
        total, acc, count, size, nodes, rays, iters, heap, slots = state
        limited = over(total, acc, count, size, heap)[1]
        bound = mi.Float(heap_sum(heap, count))   # (the cut's leaves have bound 0)
        radiance = mi.Color3f(total)
        kept = ()
        if keep_cuts:   # every lane's slots, at point * K (one kernel with the loop)
            kept = (dr.zeros(mi.UInt32, P * K), dr.zeros(mi.Color3f, P * K))

            def xbody(i):
                m = i < size
                for out, buf in zip(kept, slots):
                    dr.scatter(out, buf.read(i, m), point * K + i, m)
                return (i + 1,)
            dr.while_loop((dr.zeros(mi.UInt32, P),), lambda i: i < size, xbody,
                          label="cut_out")
        with loop_work_units(P):
            dr.eval(radiance, bound, size, rays, nodes, iters, limited, *kept)   # (one kernel)
        it = np.asarray(iters, np.int64)   # (in the lanes' order)
        lane_of = np.empty(P, np.int64)
        lane_of[lane_point] = np.arange(P)
        lane_of = u32(lane_of)
        radiance, bound, size, rays, nodes, limited = (
            dr.gather(type(v), v, lane_of) for v in (radiance, bound, size, rays, nodes, limited))
        dr.eval(radiance, bound, size, rays, nodes, limited)
        counters["steps"] = int(it.max())
        counters["shadow_rays_reused"] = int(it.sum())
        counters["limited_points"] = int(dr.count(limited)[0])
        counters["nodes_evaluated"] = int(dr.sum(nodes)[0])
        counters["loop_lane_iterations"] = int(it.sum())
        counters["loop_lane_slots"] = int(it.max()) * P
        packet = np.arange(P) // LOOP_PACKET
        counters["loop_packet_slots"] = int(np.maximum.reduceat(it, np.arange(0, P, LOOP_PACKET))
                                            [packet].sum())
        cuts = self._kept_cuts(pdata, size, K, *self._depth_first(size, K, *kept)) \
            if keep_cuts else {}
        if self.visibility:
            self._exact_unbounded(pts, pdata, limited, radiance, bound, rays, counters)
        counters["shadow_rays"] = int(dr.sum(rays)[0])
        return CutResult(radiance, bound, size, rays, nodes, cuts, counters, depth_first=True)

    def _depth_first(self, size, K: int, ids, mgv) -> tuple:
        """The loop's written-out slots (``K`` per point, the first ``size`` of each in
        use) sorted per point by kind and depth-first position: a heap sort per point in
        local memory, a kernel of its own (in the loop's, it made LLVM's build 4x
        slower)."""
        P = dr.width(size)
        trees = list(self.trees.values())
        z = lambda T: dr.alloc_local(T, K, dr.zeros(T))  # noqa: E731
        order = (z(mi.UInt32), z(mi.UInt32))   # a max-heap of (kind, preorder), slot
        base = dr.arange(mi.UInt32, P) * K
        out = (dr.zeros(mi.UInt32, P * K), dr.zeros(mi.Color3f, P * K))

        def push(i, n, order):
            m = i < size
            id_ = dr.gather(mi.UInt32, ids, base + i, m)
            key = dr.zeros(mi.UInt32, P)
            for ki, tree in enumerate(trees):
                mk = m & ((id_ & 3) == ki)
                key = dr.select(mk, (mi.UInt32(ki) << 28) |
                                dr.gather(mi.UInt32, tree.pre, id_ >> 2, mk), key)
            n, order = heap_push(order, n, (key, mi.UInt32(i)), m)
            return i + 1, n, order

        def pop(i, n, order):   # the largest first, written from the end
            m = i < size
            at = base + order[1].read(0, m)
            to = base + size - 1 - i
            dr.scatter(out[0], dr.gather(mi.UInt32, ids, at, m), to, m)
            dr.scatter(out[1], dr.gather(mi.Color3f, mgv, at, m), to, m)
            n, order = heap_replace_top(order, n, (mi.UInt32(0), mi.UInt32(0)), False, m)
            return i + 1, n, order

        zero = dr.zeros(mi.UInt32, P)
        order = dr.while_loop((zero, zero, order), lambda i, n, o: i < size, push,
                              label="cut_order")[2]
        dr.while_loop((zero, mi.UInt32(size), order), lambda i, n, o: i < size, pop,
                      label="cut_order_out")
        with loop_work_units(P):
            dr.eval(out)
        return out

    def _kept_cuts(self, pdata: dict, size, K: int, ids, mgv) -> dict:
        """The loop's written-out slots (``K`` per point, the first ``size`` of each in
        use) as Entries per kind, points in order (their bounds evaluated again)."""
        e = dr.arange(mi.UInt32, dr.width(ids))
        pt = e // K
        idx = dr.compress(e - pt * K < dr.gather(mi.UInt32, size, pt))
        pt, ids, mgv = idx // K, dr.gather(mi.UInt32, ids, idx), dr.gather(mi.Color3f, mgv, idx)
        dr.eval(pt, ids, mgv)
        cuts = {}
        for ki, (kind, tree) in enumerate(self.trees.items()):
            sel = dr.compress((ids & 3) == ki)
            if not dr.width(sel):
                continue
            p_, node = dr.gather(mi.UInt32, pt, sel), dr.gather(mi.UInt32, ids, sel) >> 2
            m = dr.gather(mi.Color3f, mgv, sel)
            vis = (m.x != 0) | (m.y != 0) | (m.z != 0)
            cuts[kind] = Entries(p_, node, m, m * dr.gather(mi.Color3f, tree.intensity, node),
                                 self.bound(tree, pdata, p_, node), vis)
            dr.eval(*cuts[kind].arrays())
        return cuts

    def _exact_unbounded(self, pts, pdata, limited, radiance, bound, rays, counters) -> None:
        """Points whose BSDF has no bound (+inf) and whose cut stopped at ``max_cut_size``:
        their representatives' estimate has no guarantee at all (a glossy transmission
        lobe came out 26% dark), so they get the exact sum over all lights instead (their
        cut covers every light once): the ``vpl`` integrator's answer, at its cost, for
        these points only. Counted in ``exact_points`` and, per BSDF, in
        ``unbounded_points``."""
        unb = pdata["pm"].unbounded
        if not dr.any(unb):
            return
        u = counters["unbounded_points"]
        for name, n in unbounded_names(self.materials, pts.si, unb).items():
            u[name] = u.get(name, 0) + n
        idx = dr.compress(unb & limited)
        if not dr.width(idx):
            return
        L, r = exact_sum(self.scene, [t.lights for t in self.trees.values()], pts.take(idx),
                         self.MAX_LANES, self.ray_clock)
        scatter(radiance, L, idx)
        scatter(bound, 0.0, idx)
        scatter(rays, dr.gather(mi.UInt32, rays, idx) + r, idx)
        dr.eval(radiance, bound, rays)
        counters["exact_points"] += dr.width(idx)


def unbounded_names(table, si: "mi.SurfaceInteraction3f", mask: "mi.Bool") -> dict:
    """Points of ``mask`` per name of their (unbounded) BSDF lobe in the material table."""
    ids = np.asarray(dr.reinterpret_array(mi.UInt32, si.bsdf()), np.int64)
    lut = np.asarray(table.lut, np.int64)
    row = np.where(ids < lut.size, lut[np.minimum(ids, lut.size - 1)], 1) * 2 \
        + (np.asarray(si.wi.z) < 0)
    row = row[np.asarray(mask, bool)]
    return {table.lobes[r].name: int(n) for r, n in zip(*np.unique(row, return_counts=True))}


def accumulator_width(n: int) -> int:
    """Width of per-point accumulators for n points: the next power of two, at least 4096.

    Dr.Jit's LLVM ``scatter_reduce`` (expanded per thread) bakes the target's width into
    the kernel, so accumulators as wide as the batch would give every batch size (the
    number of clusters, the last batch) its own kernels, recompiled in every render;
    padded widths leave a handful of kernels that the cache keeps."""
    return max(1 << 12, 1 << max(int(n) - 1, 0).bit_length())


def unpad(n: int, *accumulators) -> tuple:
    """The first n lanes of padded accumulators (:func:`accumulator_width`), evaluated;
    double-precision sums come back in single precision."""
    first = dr.arange(mi.UInt32, n)
    single = {mi.Float64: mi.Float, mi.Color3d: mi.Color3f}   # double-precision sums
    out = tuple(single.get(type(a), type(a))(dr.gather(type(a), a, first)) for a in accumulators)
    dr.eval(*out)
    return out


def _bound_sum(frozen: dict, width: int) -> "mi.Float64":
    """Per point, the sum of the bounds of its cut (the frozen entries not refined since,
    err >= 0), in double precision."""
    out = dr.zeros(mi.Float64, width)
    for parts in frozen.values():
        for e in parts:
            scatter_add(out, e.err, e.point, e.err >= 0)
    return out


def _concat_many(parts: list):
    """One Entries from a list of them (None if empty)."""
    parts = [p for p in parts if p.count]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    cat = lambda f: concat([getattr(p, f) for p in parts])  # noqa: E731
    out = Entries(cat("point"), cat("node"), cat("mgv"), cat("est"), cat("err"), cat("vis"),
                  {k: concat([p.state[k] for p in parts]) for k in parts[0].state})
    dr.eval(*out.arrays())
    return out


def over_cut(search: "CutSearch", pts: ShadingPoints, start: dict, total: "mi.Float"):
    """Per point, the start-cut nodes that the point's own search would not have reached:
    nodes whose parent's bound at the point is already within the threshold of the
    point's final ``total`` (mean RGB). Returns a UInt32 count per point."""
    pdata = search.point_data(pts)
    count = dr.zeros(mi.UInt32, accumulator_width(pts.count))
    eps = dr.opaque(mi.Float, search.error_threshold)
    for kind, (point, node) in start.items():
        tree = search.trees[kind]
        parent = dr.gather(mi.UInt32, tree.parent, node)
        has_parent = node != tree.root
        err = search.bound(tree, pdata, point, parent)
        over = has_parent & (err <= eps * dr.gather(mi.Float, total, point))
        scatter_add(count, 1, point, over)
    return unpad(pts.count, count)[0]


NCLASS = 32

#: lanes of a SIMD packet, for the loop engine's utilization counters (AVX-512 on the LLVM
#: backend: a packet iterates until its last lane is done)
LOOP_PACKET = 16
#: the loop engine's largest max_cut_size: each lane's heap is local memory, on the stack
#: of the LLVM backend's threads (20 bytes an entry per lane: 2.6 MB per AVX-512 packet)
LOOP_MAX_CUT = 8192
#: work units per thread of a loop's kernel (:func:`loop_work_units`)
LOOP_UNITS_PER_THREAD = 8
#: the most kept-cut entries (``max_cut_size + 2`` a point) of one loop: 16 bytes each
LOOP_KEEP_ENTRIES = 1 << 24
#: bounds above it are counted, not summed, in the loop engine's running sums
BIG_BOUND = 1e30


def _block_size_api():
    """Dr.Jit-core's getter and setter of the LLVM backend's work unit (lanes a thread
    takes at a time), or None where the library does not export them."""
    try:
        lib = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
        get, put = lib["_Z19jit_llvm_block_sizev"], lib["_Z23jit_llvm_set_block_sizej"]
    except (OSError, AttributeError):
        return None
    get.restype, put.argtypes = ctypes.c_uint32, [ctypes.c_uint32]
    return get, put


_BLOCK_API = []   # [(get, put) or None], once


@contextmanager
def loop_work_units(lanes: int) -> Iterator[None]:
    """Kernels launched inside it (on the LLVM backend) split their lanes into work units
    of about ``lanes / (LOOP_UNITS_PER_THREAD x threads)`` (a power of two), between 256
    and the default.
    Dr.Jit's default unit is 16,384 lanes, one thread's at a time: a loop over the 6K
    representatives of a frame then runs on one core, and the end of a 64K-point batch
    waits on the last unit's slowest packets. A loop's lanes cost far more than a
    unit's start, so small units balance the threads at no cost."""
    if not _BLOCK_API:
        _BLOCK_API.append(_block_size_api() if dr.backend_v(mi.Float) == dr.JitBackend.LLVM
                          else None)
    api = _BLOCK_API[0]
    if api is None:
        yield
        return
    get, put = api
    old = get()
    want = lanes // (LOOP_UNITS_PER_THREAD * max(dr.thread_count(), 1))
    put(int(min(1 << max(8, max(want, 1).bit_length() - 1), old)))   # (a power of two)
    try:
        yield
    finally:
        put(old)


def _interleaved(n: int, packet: int = LOOP_PACKET, groups: int = 64) -> np.ndarray:
    """A permutation of ``range(n)`` by packets of ``packet`` consecutive points: packet q
    of the points goes to the lanes of class ``q % groups``, the classes one after the
    other (a partial last packet last), so any contiguous half (quarter, ...) of the lanes
    holds packets from all over the batch."""
    npk = -(-n // packet)
    q = np.arange(npk)
    key = (q % groups) * npk + q // groups
    if n % packet:
        key[-1] = groups * npk
    lanes = (np.argsort(key, kind="stable")[:, None] * packet + np.arange(packet)).ravel()
    return lanes[lanes < n]


def _bound_add(acc: tuple, err, add: bool) -> tuple:
    """A bound added to (or taken from) a cut's running sum ``acc = (bsum, nbig, drift)``:
    bounds up to :data:`BIG_BOUND` in ``bsum`` (Float64), larger ones (inf included)
    counted in ``nbig`` (inf - inf is NaN); ``drift`` bounds the sum's rounding error (a
    large bound added and taken away leaves its own behind)."""
    bsum, nbig, drift = acc
    big = err > BIG_BOUND
    n = mi.UInt32(big)
    fin = dr.select(big, 0.0, mi.Float64(err))
    bsum, nbig = (bsum + fin, nbig + n) if add else (bsum - fin, nbig - n)
    return bsum, nbig, drift + (fin + dr.abs(bsum)) * 2.3e-16


# The loop engine's priority queue: one max-heap per lane in local memory (a tuple of
# ``dr.alloc_local`` buffers, the first the key, and the lanes' entry counts), for use
# inside ``dr.while_loop``; Walter's queue of the largest bound first.

def heap_sum(heap: tuple, count, active=True) -> "mi.Float64":
    """The sum of the bounds of the lanes' heaps (Float64; 0 where not ``active``)."""
    active = mi.Bool(active)

    def body(i, acc):
        return i + 1, acc + mi.Float64(heap[0].read(i, i < count))
    return dr.while_loop((dr.zeros(mi.UInt32, dr.width(count)),
                          dr.zeros(mi.Float64, dr.width(count))),
                         lambda i, acc: active & (i < count), body, label="heap_sum")[1]


def heap_push(heap: tuple, count, entry: tuple, active) -> tuple:
    """Insert ``entry`` (a value per buffer, the first the key) into the lanes' max-heaps
    (local buffers, ``count`` entries) where ``active``; returns the new count and heap."""
    err = entry[0]
    active = mi.Bool(active)
    i = dr.select(active, count, 0)

    def cond(i, heap):
        up = active & (i > 0)
        return up & (heap[0].read((i - 1) >> 1, up) < err)

    def body(i, heap):
        # (a loop's body runs on a whole packet: the lanes out of the loop must not touch
        # local memory, which the loop's mask does not cover)
        par, up = (i - 1) >> 1, cond(i, heap)
        for b in heap:
            b.write(b.read(par, up), i, up)
        return dr.select(up, par, i), heap

    i, heap = dr.while_loop((i, heap), cond, body, label="heap_push")
    for b, v in zip(heap, entry):
        b.write(v, i, active)
    return count + mi.UInt32(active), heap


def heap_replace_top(heap: tuple, count, entry: tuple, insert, active=True) -> tuple:
    """Remove the largest entries of the ``active`` lanes' heaps (count >= 1), inserting
    ``entry`` in their place where ``insert``; returns the new count and heap."""
    insert, active = mi.Bool(insert), mi.Bool(active)
    last = count - 1
    x = [dr.select(insert, v, b.read(last, active & ~insert)) for b, v in zip(heap, entry)]
    count = dr.select(active & ~insert, last, count)

    def larger_child(i, heap):
        l = 2 * i + 1
        has_l, has_r = l < count, l + 1 < count
        el, er = heap[0].read(l, has_l), heap[0].read(l + 1, has_r)
        right = has_r & (er > el)
        return dr.select(right, l + 1, l), active & has_l & (dr.select(right, er, el) > x[0])

    def cond(i, heap):
        return larger_child(i, heap)[1]

    def body(i, heap):
        c, down = larger_child(i, heap)
        for b in heap:
            b.write(b.read(c, down), i, down)
        return dr.select(down, c, i), heap

    i, heap = dr.while_loop((dr.zeros(mi.UInt32, dr.width(count)), heap), cond, body,
                            label="heap_sift")
    for b, v in zip(heap, x):
        b.write(v, i, active & (count > 0))
    return count, heap


def _bound_class(err, max_err) -> "mi.UInt32":
    """floor(log2(max_err / err)) in 0..31: 0 for the largest bounds (inf included)."""
    ratio = dr.select(dr.isinf(max_err), dr.select(dr.isinf(err), 1.0, dr.inf), max_err / err)
    return mi.UInt32(dr.clip(dr.floor(dr.log2(dr.maximum(ratio, 1.0))), 0, NCLASS - 1))
