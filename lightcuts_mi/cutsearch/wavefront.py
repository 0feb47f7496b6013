"""The wavefront engine of the cut search: the search as Dr.Jit kernels over flat lists of
(shading point, light-tree node) entries per light kind, a *frontier* refined step by step.

The working set is a flat list of entries per light kind (point, node, ``M G V`` of the
node's representative, estimate, error bound). One step is a few kernels over the
frontier (the entries created by the last step; the others are frozen, with per-point
running totals and cut sizes): the refinement mask, compress, and the evaluation of the
children; the frozen entries are checked against the final totals at the end of a round.
A child that shares its parent's representative re-uses the parent's ``M G V`` (no BSDF
evaluation, no shadow ray). Refining all over-threshold entries of a point in one step
leaves the stopping rule (:mod:`.rule`, and so the error guarantee) unchanged; when that
would exceed ``max_cut_size``, only the entries with the largest bounds are refined (the
largest power-of-two classes of bounds that fit), as a priority queue would.

It is the engine of the searches with a :class:`~.search.SearchPolicy` (what the
coherence modes change: start cuts, entries accepted without evaluation, adjusted
bounds and visibility, a scaled threshold, no final check) and of timed shadow rays.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import drjit as dr
import mitsuba as mi

from ..arrays import mean_rgb, scatter, scatter_add, scatter_add3
from ..shading import ShadingPoints
from .cut import CutResult, accumulator_width, concat_entries, new_counters, unpad
from .rule import cutoff, lowered_scale

if TYPE_CHECKING:
    from .search import SearchPolicy

#: classes of bounds (powers of two below a point's largest) of the over-budget choice
NCLASS = 32


def wavefront_search(cs, pts: ShadingPoints, start: dict | None = None,
                     keep_cuts: bool | int = False, policy: SearchPolicy | None = None,
                     threshold_scale: float = 1.0, final_check: bool = True,
                     pdata: dict | None = None) -> CutResult:
    """Walter's search of :class:`~.search.CutSearch` ``cs`` as a wavefront: refine cuts for
    every point of ``pts``. ``start``: kind -> (point, node) arrays of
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
    P = pts.count
    counters = new_counters()
    if P == 0:   # (Dr.Jit refuses some operations on empty arrays)
        return CutResult.empty(counters)
    pdata = cs.point_data(pts) if pdata is None else pdata   # (or the caller's)
    start = start if start is not None else cs.start_entries(P)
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
            start = debit is None
            if debit is not None:   # (settle reads the totals without the parent)
                scatter_add3(total, -debit, point)
                scatter_add(size, one, point, left)
                debit = None
            final, est = policy.settle(kind, pts, pdata, point, node, state,
                                       mi.Float(mean_rgb(total)), start)
            scatter_add3(total, est, point)
            keep = dr.compress(~final)
            if dr.width(keep) == 0:
                return None
            if dr.width(keep) < dr.width(point):
                g = lambda v: None if v is None else dr.gather(type(v), v, keep)  # noqa: E731
                point, node, mgv_in, reuse, vis_in = map(g, (point, node, mgv_in, reuse, vis_in))
                state = {k: g(v) for k, v in state.items()}
        e, traced = cs.evaluate(cs.trees[kind], pts, pdata, point, node, mgv_in, reuse,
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
    eps = dr.opaque(mi.Float, cs.error_threshold * threshold_scale)
    max_cut = dr.opaque(mi.UInt32, cs.max_cut_size)
    steps = 0
    while True:
        while any(e.count for e in front.values()):
            cut = cutoff(eps, total, scale)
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
                tree = cs.trees[k]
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
            new = concat_entries(fresh[k])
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
        if cs.error_bound == "total":   # (the sum of the bounds above eps * total)
            scale, limited, over = lowered_scale(scale, eps, tot,
                                                 mi.Float(_bound_sum(frozen, Pw)),
                                                 limited, size, max_cut)
            fell |= over
        cut = cutoff(eps, total, scale)
        # (total: a point still over with no node above its lowered cutoff lowers it
        # again in the next round, down to MIN_SCALE)
        again = cs.error_bound == "total" and bool(dr.any(over))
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
                front[k] = concat_entries(back)
        checked = tot
        if not again:
            break
    counters["steps"] = steps
    counters["shadow_rays_reused"] = int(dr.sum(reused)[0])
    counters["limited_points"] = int(dr.count(limited)[0])
    bound = _bound_sum(frozen, Pw)
    cuts = {}
    for k, parts in frozen.items():
        if keep_cuts and parts:   # (a count n: the first n points' cuts)
            live = concat_entries(parts)
            mine = live.err >= 0
            if keep_cuts is not True:
                mine &= live.point < dr.opaque(mi.UInt32, int(keep_cuts))
            idx = dr.compress(mine)
            if dr.width(idx):   # (Dr.Jit refuses gathers with empty index arrays)
                cuts[k] = live.take(idx)
    radiance, bound, size, rays, nodes, limited = unpad(P, total, bound, size, rays, nodes,
                                                        limited)
    if final_check and cs.visibility:   # (without: the stochastic estimator's cuts)
        cs._exact_unbounded(pts, pdata, limited, radiance, bound, rays, counters)
    counters["shadow_rays"] = int(dr.sum(rays)[0])
    return CutResult(radiance, bound, size, rays, nodes, cuts, counters, limited=limited)


def _bound_sum(frozen: dict, width: int) -> "mi.Float64":
    """Per point, the sum of the bounds of its cut (the frozen entries not refined since,
    err >= 0), in double precision."""
    out = dr.zeros(mi.Float64, width)
    for parts in frozen.values():
        for e in parts:
            scatter_add(out, e.err, e.point, e.err >= 0)
    return out


def _bound_class(err, max_err) -> "mi.UInt32":
    """floor(log2(max_err / err)) in 0..31: 0 for the largest bounds (inf included)."""
    ratio = dr.select(dr.isinf(max_err), dr.select(dr.isinf(err), 1.0, dr.inf), max_err / err)
    return mi.UInt32(dr.clip(dr.floor(dr.log2(dr.maximum(ratio, 1.0))), 0, NCLASS - 1))
