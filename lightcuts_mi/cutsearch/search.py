"""The cut search (:class:`CutSearch`): the pieces every search shares (the points' data,
a node's error bound ``M_up G_up I``, the evaluation of entries, the start cut), and the
search itself on the engine chosen when the search is made
(:mod:`.wavefront` or :mod:`.loop`); what a coherence mode changes, as a
:class:`SearchPolicy`."""
from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import index_range, concat, mean_rgb, scatter, scatter_add
from ..bounds import g_upper, has_glossy, m_upper, point_material
from ..shading import RayClock, ShadingPoints, exact_sum, light_terms, occluded
from .cut import (CutResult, DeviceTree, Entries, SharedStart, accumulator_width, concat_entries,
                  unpad)
from .loop import LOOP_MAX_CUT, loop_search
from .rule import ERROR_BOUNDS
from .wavefront import wavefront_search


class SearchPolicy:
    """What a coherence mode changes in :meth:`CutSearch.search`; the defaults are Walter's
    lightcuts. The search calls a hook only where its flag is set, so a policy pays for
    nothing it does not change.

    * ``stateful``: entries carry arrays of their own (:meth:`start_state` for the start
      cut, :meth:`child_state` for children), gathered and kept with the entries;
    * ``settles``: :meth:`settle` accepts new entries without evaluating them (no
      representative, no ray: reconstruction's interpolated and dropped nodes): they are
      final cut nodes with the given estimate and no bound;
    * ``loop_start``: the loop engine runs it, settling the start cut's entries only
      (:meth:`settle_lanes`; below them the lightcut rule, no state);
    * ``adjusts_bound``: :meth:`g_upper` lowers the geometric bound (a common cut's
      geometry-based adjustment);
    * ``adjusts_visibility``: :meth:`visible` may see a light that the point does not (a
      common cut's visibility-based adjustment).
    """

    stateful = settles = loop_start = adjusts_bound = adjusts_visibility = False

    def start_state(self, kind: str, point, node) -> dict:
        return {}

    def child_state(self, kind: str, state: dict, node, left) -> dict:
        """The state of the children of entries with ``state`` at ``node`` (``left``: the
        left child's lanes)."""
        return {}

    def settle(self, kind: str, pts: ShadingPoints, pdata: dict, point, node, state: dict,
               total: "mi.Float", start: bool = False) -> tuple:
        """Per new entry, whether it is accepted as is, and its estimate (Color3f);
        ``total``: the points' running totals (mean RGB); ``start``: the entries are the
        start cut's."""
        raise NotImplementedError

    def settle_lanes(self, kind: str, pts: ShadingPoints, pdata: dict, point, node,
                     state: dict, total, start: bool = False, err=None, terms=None) -> tuple:
        """:meth:`settle` on a loop's lanes (``loop_start``): ``total`` per lane, ``err``
        the entries' bounds, ``terms`` their :func:`~lightcuts_mi.shading.light_terms`
        with ``material`` (the loop's, shared with the entry's estimate); returns
        (settled, estimate, masks of what it counts)."""
        raise NotImplementedError

    def g_upper(self, kind: str, point, x, bmin, bmax, g_up) -> "mi.Float":
        return g_up

    def visible(self, tree: "DeviceTree", point, j, unseen) -> tuple:
        """Lanes of ``unseen`` (the representative j occluded at the point) that count as
        visible, and the shadow rays that took (UInt32 per lane)."""
        raise NotImplementedError


class CutSearch:
    """Lightcut search over a set of light trees (one per kind) for batches of points, on
    one engine: ``"wavefront"`` (:mod:`.wavefront`: kernels over (point, node) entries)
    or ``"loop"`` (:mod:`.loop`: one Dr.Jit loop over the points, each lane's cut in a
    heap in local memory). The integrator chooses it; the loop's rays are inside its
    kernel and cannot be timed alone, so it takes no ``ray_clock``, and its heap holds at
    most :data:`~.loop.LOOP_MAX_CUT` nodes."""

    MAX_LANES = 1 << 22  #: entries evaluated by one kernel at most

    ERROR_BOUNDS = ERROR_BOUNDS
    ENGINES = ("wavefront", "loop")   #: :attr:`engine`

    def __init__(self, scene: "mi.Scene", trees: dict, materials, error_threshold: float,
                 max_cut_size: int, error_bound: str = "node", visibility: bool = True,
                 engine: str = "wavefront", ray_clock: RayClock | None = None):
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
        if engine not in self.ENGINES:
            raise ValueError(f"parameter 'cut_engine': unknown value {engine!r}; accepted: "
                             f"{', '.join(self.ENGINES)}")
        if engine == "loop" and (ray_clock is not None or self.max_cut_size > LOOP_MAX_CUT):
            raise ValueError(f"cut_engine 'loop': no timed shadow rays (time_rays) and "
                             f"max_cut_size <= {LOOP_MAX_CUT}; use the wavefront")
        #: the engine of the searches without a policy (:meth:`search`)
        self.engine = engine
        #: if set, every shadow ray of the searches is timed into it (:class:`RayClock`)
        self.ray_clock = ray_clock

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
        return self.bound_lanes([tree], pd, 0, node, adjust)

    def bound_lanes(self, trees: list, pd: dict, kind, node, adjust=None) -> "mi.Float":
        """:meth:`bound_at` of lanes whose node is in tree ``trees[kind]`` (``kind`` per
        lane, or one int): each tree's node data and geometric bound on its lanes,
        selected, then one material bound for all of them (the costly part, once however
        many kinds the lanes have)."""
        x = mi.Point3f(pd["x"])
        rmin = rmax = g_up = I = leaf = None
        for ki, tree in enumerate(trees):
            m = kind == ki
            _, bmin, bmax, axis, cos_half, clamp = self.node_data(tree, pd, node, m)
            g = g_upper(tree.kind, x, bmin, bmax, axis, cos_half, clamp)
            if adjust is not None:
                g = adjust(x, bmin, bmax, g)
            lo, hi = self.rel_box(tree.kind, x, bmin, bmax)
            i_k = dr.gather(mi.Color3f, tree.intensity, node, m)
            leaf_k = node < tree.n_lights
            if g_up is None:
                rmin, rmax, g_up, I, leaf = lo, hi, g, i_k, leaf_k
            else:
                rmin, rmax, g_up = dr.select(m, lo, rmin), dr.select(m, hi, rmax), \
                    dr.select(m, g, g_up)
                I, leaf = dr.select(m, i_k, I), dr.select(m, leaf_k, leaf)
        m_up = mi.Color3f(m_upper(pd["pm"], pd["n"], pd["wo"], rmin, rmax, self.glossy))
        err = dr.select(leaf | ~(mean_rgb(I) > 0), 0.0, mean_rgb(m_up * I) * g_up)
        return dr.select(dr.isnan(err), dr.inf, err)

    @staticmethod
    def rel_box(kind: str, x, bmin, bmax) -> tuple:
        """A node's box of directions from the points ``x``: its own box for directional
        lights (their positions are directions), else the box relative to ``x``."""
        if kind == "directional":
            return bmin, bmax
        return bmin - mi.Vector3f(x), bmax - mi.Vector3f(x)

    @staticmethod
    def node_data(tree: DeviceTree, pd: dict, node, active=True) -> tuple:
        """The point's position and the node's box, cone and clamp, per entry (``pd``: the
        entries' own point data, :meth:`entry_data` or :meth:`point_data_at`)."""
        g = lambda T, v: dr.gather(T, v, node, active)  # noqa: E731
        return (mi.Point3f(pd["x"]), g(mi.Vector3f, tree.bmin), g(mi.Vector3f, tree.bmax),
                g(mi.Vector3f, tree.axis), g(mi.Float, tree.cos_half), g(mi.Float, tree.clamp))

    def m_up(self, tree: DeviceTree, pd: dict, x, bmin, bmax) -> "mi.Color3f":
        """``M_up``: the material bound over the node's box of directions at the entries'
        points (``pd``: their own point data)."""
        rmin, rmax = self.rel_box(tree.kind, x, bmin, bmax)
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
            return concat_entries(parts), concat(traced)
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

    # ---------------------------------------------------------------- search
    def search_loop(self, pts: ShadingPoints, pdata: dict | None = None,
                    start: dict | SharedStart | None = None,
                    keep_cuts: bool | int = False) -> CutResult:
        """:meth:`search` on the loop engine, whatever :attr:`engine`
        (:func:`~.loop.loop_search`)."""
        return loop_search(self, pts, pdata, start, keep_cuts)

    def search(self, pts: ShadingPoints, start: dict | SharedStart | None = None,
               keep_cuts: bool | int = False,
               policy: SearchPolicy | None = None, threshold_scale: float = 1.0,
               final_check: bool = True, pdata: dict | None = None) -> CutResult:
        """Refine cuts for every point of ``pts`` under Walter's rule (:mod:`.rule`), on
        :attr:`engine`. ``start``: kind -> (point, node) arrays of a starting cut (every
        light of the kind covered once per point; the entries of a point contiguous, the
        points in ascending order), default the roots; on the loop engine also a
        :class:`~.cut.SharedStart`. ``keep_cuts``: the final cuts in
        :attr:`CutResult.cuts` (a count n: of the first n points only). ``pdata``: the
        points' :meth:`point_data`, if the caller
        has it. A search with a ``policy`` (what a coherence mode changes:
        :class:`SearchPolicy`; but one that settles only start entries,
        ``loop_start``), a ``threshold_scale`` other than 1 or without the
        ``final_check`` of the frozen entries runs on the wavefront, the one engine that
        has them (:func:`~.wavefront.wavefront_search`); the counters of every search come
        back in its :class:`CutResult`."""
        if self.engine == "loop" and (policy is None or policy.loop_start) and \
                threshold_scale == 1.0 and final_check:
            return loop_search(self, pts, pdata, start, keep_cuts, policy)
        if isinstance(start, SharedStart):
            raise ValueError("CutSearch.search: a SharedStart is read by the loop engine "
                             "only (engine='loop', no policy, threshold_scale 1, final check)")
        return wavefront_search(self, pts, start, keep_cuts, policy, threshold_scale,
                                final_check, pdata)

    def _exact_unbounded(self, pts, pdata, limited, radiance, bound, rays, counters) -> None:
        """Points whose BSDF has no bound (+inf) and whose cut stopped at ``max_cut_size``:
        their representatives' estimate has no guarantee at all (a glossy transmission
        lobe came out 26% dark), so they get the exact sum over all lights instead (their
        cut covers every light once): the ``vpl`` integrator's answer, at its cost, for
        these points only. Counted in ``exact_points`` and, per BSDF, in
        ``unbounded_points``; ``limited`` is cleared for them."""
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
        scatter(limited, False, idx)   # (exact: no longer limited)
        dr.eval(radiance, bound, rays, limited)
        counters["exact_points"] += dr.width(idx)


def unbounded_names(table, si: "mi.SurfaceInteraction3f", mask: "mi.Bool") -> dict:
    """Points of ``mask`` per name of their (unbounded) BSDF lobe in the material table."""
    ids = np.asarray(dr.reinterpret_array(mi.UInt32, si.bsdf()), np.int64)
    lut = np.asarray(table.lut, np.int64)
    row = np.where(ids < lut.size, lut[np.minimum(ids, lut.size - 1)], 1) * 2 \
        + (np.asarray(si.wi.z) < 0)
    row = row[np.asarray(mask, bool)]
    return {table.lobes[r].name: int(n) for r, n in zip(*np.unique(row, return_counts=True))}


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
