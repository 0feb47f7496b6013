"""The loop engine of the cut search: Walter's search as one Dr.Jit loop over the points,
each lane holding its point's cut in local memory (``dr.alloc_local``): *slots*, one per
cut node (its node and kind, the representative's ``M G V``), and a max-heap by error
bound of (bound, slot) choosing the next node to refine (:func:`heap_push`,
:func:`heap_replace_top`). One refinement step (:func:`split_top`, :func:`put_children`)
and the stopping rule (:func:`~.rule.lane_rule`) are written once, for this engine and
for the path loop's camera-vertex cuts (:mod:`lightcuts_mi.pathloop`). The kept cuts are
written out sorted depth-first (:func:`_depth_first`).
"""
from __future__ import annotations

import ctypes
import os
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import concat, index_range, mean_rgb, scatter_add, u32
from ..shading import ShadingPoints, light_terms, light_terms_lanes, occluded
from .cut import NO_MERGE, CutResult, Entries, SharedStart, concat_entries, fold, new_counters
from .rule import lane_rule


def loop_search(cs, pts: ShadingPoints, pdata: dict | None = None,
                start: dict | SharedStart | None = None,
                keep_cuts: bool | int = False, policy=None) -> CutResult:
    """Walter's search as one Dr.Jit loop over the points (``engine="loop"``): the same
    rules as :meth:`search` without a policy, and no (point, node) arrays in memory
    but the start cut's and the kept cuts'.

    Each lane holds its point's cut in local memory: *slots*, one per cut node (its
    node and kind's index, the representative's ``M G V``), and a max-heap by error
    bound of (bound, slot) over the nodes whose bound is above 0 (the leaves are in
    the cut's total and size but not in the heap). The lane first loads its start cut
    (``start``: kind -> (point, node) arrays, the entries of a point contiguous and the
    points in ascending order, as :meth:`start_entries` gives them; or a
    :class:`~.cut.SharedStart`, the common cuts of spatial clusters read in place and
    coarsened as they are loaded; default the roots) and evaluates each entry, in the
    loop's kernel. An
    iteration then pops the largest bound and, while it is above the cutoff
    (``error_bound="node"``; with ``"total"``: while the heap's bounds sum to more
    than ``eps`` times the total and the largest is above ``MIN_SCALE`` times that)
    and the cut is below ``max_cut_size``, replaces it by its children: the left child
    takes its parent's slot, the right one the next free one; the child with the
    parent's representative reuses its ``M G V``, the other costs one BSDF evaluation
    and one shadow ray. The children's tree data are read per tree on the lanes of that
    tree's kind; their bounds, the BSDF term and the shadow ray are evaluated once for
    all lanes, whatever their kinds (:func:`split_top`). ``keep_cuts``
    (True, or a count n: the cuts of the first n points only): the lanes write their
    slots and bounds out at the end of the same kernel (``max_cut_size + 2`` entries per
    point, in chunks of at most :data:`LOOP_KEEP_ENTRIES`), sorted by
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
    is iterations over slots.

    ``policy``: a :class:`~.search.SearchPolicy` with ``loop_start`` (reconstruction
    cuts): each start entry, with its state (:meth:`~.search.SearchPolicy.start_state`),
    is first offered to :meth:`~.search.SearchPolicy.settle_lanes`; a settled entry is
    a final cut node with the policy's estimate, no ray and no bound, the others are
    evaluated; below the start cut the lightcut rule alone (no state in the slots)."""
    P = pts.count
    if P == 0:   # (Dr.Jit refuses gathers with empty index arrays)
        return CutResult.empty(new_counters())
    trees = list(cs.trees.values())
    if len(trees) > 4 or max(dr.width(t.rep) for t in trees) > (1 << 28) or \
            cs.max_cut_size > LOOP_MAX_CUT:
        raise ValueError(f"search_loop: at most 4 light kinds of 2^28 nodes each and "
                         f"max_cut_size <= {LOOP_MAX_CUT}")
    pdata = cs.point_data(pts) if pdata is None else pdata
    keep = P if keep_cuts is True else min(int(keep_cuts), P)
    chunk = max(LOOP_KEEP_ENTRIES // (cs.max_cut_size + 2), LOOP_PACKET)
    if keep <= chunk:
        return _loop(cs, pts, pdata, start, keep, policy)
    if policy is not None:
        raise ValueError("search_loop: a policy's search keeps no cuts")
    # kept cuts take max_cut_size + 2 entries a point: chunks of the points kept (the
    # others in one more)
    parts, counters = [], new_counters()
    shared = isinstance(start, SharedStart)
    bounds = {} if shared else \
        {k: np.asarray(p_, np.int64) for k, (p_, _) in (start or {}).items()}
    ranges = [(a, min(chunk, keep - a), min(chunk, keep - a)) for a in range(0, keep, chunk)]
    if keep < P:
        ranges.append((keep, P - keep, 0))
    for a, n, n_keep in ranges:
        idx = index_range(a, n)
        sub = start.take(idx) if shared else None
        if start is not None and not shared:
            sub = {}
            for k, (p_, nd) in start.items():
                lo, hi = np.searchsorted(bounds[k], [a, a + n])
                at = index_range(int(lo), int(hi - lo))
                sub[k] = (dr.gather(mi.UInt32, p_, at) - dr.opaque(mi.UInt32, a),
                          dr.gather(mi.UInt32, nd, at))
        res = _loop(cs, pts.take(idx), {f: dr.gather(type(v), v, idx)
                                         for f, v in pdata.items()}, sub, n_keep)
        for e in res.cuts.values():
            e.point = e.point + dr.opaque(mi.UInt32, a)
        parts.append(res)
        fold(counters, res.counters)
    cat = lambda f: concat([getattr(r, f) for r in parts])  # noqa: E731
    cuts = {k: concat_entries([r.cuts[k] for r in parts if k in r.cuts]) for k in cs.trees}
    return CutResult(cat("radiance"), cat("bound"), cat("cut_size"), cat("rays"),
                     cat("nodes"), {k: e for k, e in cuts.items() if e is not None},
                     counters, depth_first=True, limited=cat("limited"))

def _loop(cs, pts: ShadingPoints, pdata: dict, start: dict | SharedStart | None,
          keep: int, policy=None) -> CutResult:
    """:func:`loop_search` of one batch; the cuts of its first ``keep`` points kept."""
    P = pts.count
    counters = new_counters()
    dr.eval(pdata)
    trees = list(cs.trees.values())
    start = cs.start_entries(P) if start is None else start
    # lanes run in the order of interleaved packets of neighbouring points: the
    # kernel's blocks (one per core for a batch of up to 32K points a core) get
    # every part of the image, a packet its neighbours (similar cuts)
    lane_point = _interleaved(P)
    point = u32(lane_point)
    eps = dr.opaque(mi.Float, cs.error_threshold)
    max_cut = dr.opaque(mi.UInt32, cs.max_cut_size)
    total_rule = cs.error_bound == "total"
    K = cs.max_cut_size + 2   # (a heap's children are read past its end, masked)
    # the heap orders (bound, slot) pairs; a slot holds its node's id and M G V (a sift
    # moves 8 bytes an entry)
    # (zero-initialized: uninitialized, a kernel run after one with smaller buffers
    # crashed in a gather, from its stack's leftovers; the cost is 3-4% of the loop)
    z = lambda T: dr.alloc_local(T, K, dr.zeros(T))  # noqa: E731
    heap = (z(mi.Float), z(mi.UInt32))
    slots = (z(mi.UInt32), z(mi.Color3f))

    # the start cut: each lane loads its point's entries (contiguous, in order) into its
    # slots and heap and evaluates them there, in the loop's kernel (no entry array)
    # (a shared start: each point's row of the common cuts, read in place)
    shared = isinstance(start, SharedStart)
    loads, n_start = [], dr.zeros(mi.UInt32, P)
    for ki, (kind, tree) in enumerate(cs.trees.items()):
        merge = None
        if shared:
            if kind not in start.cuts:
                continue
            rows, sn, merge = start.cuts[kind]
            off = dr.gather(mi.UInt32, rows, start.row)
            cnt = dr.gather(mi.UInt32, rows, start.row + 1) - off
        else:
            sp, sn = start.get(kind, (dr.zeros(mi.UInt32, 0), None))
            if not dr.width(sp):
                continue
            cnt = dr.zeros(mi.UInt32, P)
            scatter_add(cnt, mi.UInt32(1), sp)
            off = dr.prefix_sum(cnt)   # (exclusive)
        n_start += cnt
        dr.eval(off, cnt)
        st0 = None
        if policy is not None:   # (each start entry's state, read by its lane)
            if shared:
                raise ValueError("search_loop: a policy starts from (point, node) entries")
            st0 = policy.start_state(kind, sp, sn)
            dr.eval(st0)
        loads.append((ki, kind, tree, sn, off, cnt, merge if shared and start.expect is not None
                      else None, st0))
    expect = eps * dr.gather(mi.Float, start.expect, point) \
        if shared and start.expect is not None else None
    if int(dr.max(n_start)[0]) > cs.max_cut_size:
        raise ValueError(f"search_loop: a start cut of {int(dr.max(n_start)[0])} nodes "
                         f"is larger than max_cut_size={cs.max_cut_size}")
    total = dr.zeros(mi.Color3d, P)
    acc = (dr.zeros(mi.Float64, P), dr.zeros(mi.UInt32, P), dr.zeros(mi.Float64, P))
    count = dr.zeros(mi.UInt32, P)
    size = dr.zeros(mi.UInt32, P)
    rays = dr.zeros(mi.UInt32, P)
    merged = dr.zeros(mi.UInt32, P)
    # per lane, what the policy counts (its settled entries)
    names = tuple(policy.counts) if policy is not None else ()
    pcount = tuple(dr.zeros(mi.UInt32, P) for _ in names)
    for ki, kind, tree, sn, off, cnt, merge, st0 in loads:
        first = dr.gather(mi.UInt32, off, point)
        n = dr.gather(mi.UInt32, cnt, point)

        def lbody(i, total, acc, count, size, rays, merged, pcount, heap, slots,
                  ki=ki, kind=kind, tree=tree, sn=sn, first=first, n=n, merge=merge,
                  st0=st0):
            m = i < n
            node = dr.gather(mi.UInt32, sn, first + i, m)
            err = dr.select(m, cs.bound(tree, pdata, point, node), 0.0)
            fin = mi.Bool(False)
            terms = None
            if st0 is not None:   # offered to the policy first (its material term is the
                # entry's light term's: one BSDF evaluation)
                state = {f: dr.gather(type(v), v, first + i, m) for f, v in st0.items()}
                terms = light_terms(pts, point, tree.lights,
                                    dr.gather(mi.UInt32, tree.rep, node, m), m, True)
                fin, est_s, masks = policy.settle_lanes(
                    kind, pts, pdata, point, node, state, mi.Float(mean_rgb(total)),
                    True, err, terms)
                fin &= m
                pcount = tuple(c + mi.UInt32(m & masks[f]) for c, f in zip(pcount, names))
            step = mi.UInt32(1)
            if merge is not None:   # a sibling pair whose parent is within the threshold
                par = dr.gather(mi.UInt32, merge, first + i, m)   # of the expected total
                pair = m & (par != NO_MERGE)
                err_p = cs.bound(tree, pdata, point, dr.select(pair, par, node))
                join = pair & (err_p <= expect)
                node, err = dr.select(join, par, node), dr.select(join, err_p, err)
                step = dr.select(join, 2, step)
                merged += mi.UInt32(join)
            # the entry as CutSearch.evaluate makes it: the representative's M G V and
            # its shadow ray, the node's bound
            if terms is None:
                terms = light_terms(pts, point, tree.lights,
                                    dr.gather(mi.UInt32, tree.rep, node, m), m)
            mg, ray, act = terms[0], terms[1], terms[2] & ~fin
            if cs.visibility:
                rays += mi.UInt32(act)
                act &= ~occluded(cs.scene, ray, act)
            mgv = dr.select(act, mg, 0.0)
            err = dr.select(fin, 0.0, err)   # (a settled entry is final: no bound)
            slots[0].write((node << 2) | ki, size, m)
            slots[1].write(mgv, size, m)
            count, heap = heap_push(heap, count, (err, mi.UInt32(size)), m & (err > 0))
            acc = _bound_add(acc, err, True)
            est = mgv * dr.gather(mi.Color3f, tree.intensity, node, m)
            if st0 is not None:
                est = dr.select(fin, est_s, est)
            return (i + step, total + mi.Color3d(est), acc, count, size + 1, rays, merged,
                    pcount, heap, slots)

        state = dr.while_loop((dr.zeros(mi.UInt32, P), total, acc, count, size, rays,
                               merged, pcount, heap, slots), lambda i, *_, n=n: i < n, lbody,
                              label="cut_load")
        total, acc, count, size, rays, merged, pcount, heap, slots = state[1:]
    nodes = mi.UInt32(size)
    iters = dr.zeros(mi.UInt32, P)

    def over(total, acc, count, size, heap):
        """Whether the cut is refined further, and whether it stopped short of the rule
        (limited) if it is not."""
        top = heap[0].read(0, count > 0)
        return lane_rule(top, count, size, max_cut, total, eps, acc if total_rule else None)

    def cond(total, acc, count, size, nodes, rays, iters, heap, slots):
        return over(total, acc, count, size, heap)[0]

    lights = [t.lights for t in trees]

    def terms(kind, j, m):
        si = dr.gather(mi.SurfaceInteraction3f, pts.si, point, m)
        return light_terms_lanes(si, dr.gather(mi.BSDFPtr, pts.bsdf, point, m), lights,
                                 kind, j, m)

    def node_bound(kind, node):
        return cs.bound_lanes(trees, cs.entry_data(pdata, point), kind, node)

    def body(total, acc, count, size, nodes, rays, iters, heap, slots):
        go = over(total, acc, count, size, heap)[0]
        sp = split_top(trees, heap, slots, go, terms, node_bound)
        act = sp.act
        if cs.visibility:
            rays += mi.UInt32(act)
            act &= ~occluded(cs.scene, sp.ray, act)
        mgv, est = sp.children_terms(dr.select(act, sp.mg, 0.0))
        total += mi.Color3d(est[0] + est[1] - sp.mgv_p * sp.i_p)
        if total_rule:
            acc = _bound_add(acc, sp.err_p, False)
            for s in range(2):
                acc = _bound_add(acc, sp.err[s], True)
        count, heap, size = put_children(heap, count, slots, size, sp, mgv, go)
        nodes += 2
        iters += 1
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
    if keep:   # the kept lanes' slots and bounds, at point * K (one kernel with the loop)
        kept = (dr.zeros(mi.UInt32, keep * K), dr.zeros(mi.Color3f, keep * K),
                dr.zeros(mi.Float, keep * K))
        mine = point < dr.opaque(mi.UInt32, keep)

        def xbody(i):
            m = mine & (i < size)
            for out, buf in zip(kept, slots):
                dr.scatter(out, buf.read(i, m), point * K + i, m)
            h = mine & (i < count)   # (the heap holds the bounds above 0, leaves are 0)
            dr.scatter(kept[2], heap[0].read(i, h), point * K + heap[1].read(i, h), h)
            return (i + 1,)
        dr.while_loop((dr.zeros(mi.UInt32, P),), lambda i: mine & (i < size), xbody,
                      label="cut_out")
    with loop_work_units(P):
        dr.eval(radiance, bound, size, rays, nodes, iters, limited, merged, pcount,
                *kept)   # (one kernel)
    for f, c in zip(names, pcount):
        policy.counts[f] += mi.UInt32(int(dr.sum(c)[0]))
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
    if shared and start.expect is not None:
        counters["start_coarsened"] = int(dr.sum(merged)[0])
    kept_size = dr.gather(mi.UInt32, size, dr.arange(mi.UInt32, keep)) if keep else None
    cuts = _kept_cuts(cs, kept_size, K, *_depth_first(cs, kept_size, K, *kept)) \
        if keep else {}
    if cs.visibility:
        cs._exact_unbounded(pts, pdata, limited, radiance, bound, rays, counters)
    counters["shadow_rays"] = int(dr.sum(rays)[0])
    return CutResult(radiance, bound, size, rays, nodes, cuts, counters, depth_first=True,
                     limited=limited)

def _depth_first(cs, size, K: int, ids, mgv, err) -> tuple:
    """The loop's written-out slots (``K`` per point, the first ``size`` of each in
    use) sorted per point by kind and depth-first position: a heap sort per point in
    local memory, a kernel of its own (in the loop's, it made LLVM's build 4x
    slower)."""
    P = dr.width(size)
    trees = list(cs.trees.values())
    z = lambda T: dr.alloc_local(T, K, dr.zeros(T))  # noqa: E731
    order = (z(mi.UInt32), z(mi.UInt32))   # a max-heap of (kind, preorder), slot
    base = dr.arange(mi.UInt32, P) * K
    out = (dr.zeros(mi.UInt32, P * K), dr.zeros(mi.Color3f, P * K), dr.zeros(mi.Float, P * K))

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
        dr.scatter(out[2], dr.gather(mi.Float, err, at, m), to, m)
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

def _kept_cuts(cs, size, K: int, ids, mgv, err) -> dict:
    """The loop's written-out slots and bounds (``K`` per point, the first ``size`` of
    each in use) as Entries per kind, points in order."""
    e = dr.arange(mi.UInt32, dr.width(ids))
    pt = e // K
    idx = dr.compress(e - pt * K < dr.gather(mi.UInt32, size, pt))
    pt, ids, mgv, err = (idx // K, dr.gather(mi.UInt32, ids, idx),
                         dr.gather(mi.Color3f, mgv, idx), dr.gather(mi.Float, err, idx))
    dr.eval(pt, ids, mgv, err)
    cuts = {}
    for ki, (kind, tree) in enumerate(cs.trees.items()):
        sel = dr.compress((ids & 3) == ki)
        if not dr.width(sel):
            continue
        p_, node = dr.gather(mi.UInt32, pt, sel), dr.gather(mi.UInt32, ids, sel) >> 2
        m = dr.gather(mi.Color3f, mgv, sel)
        vis = (m.x != 0) | (m.y != 0) | (m.z != 0)
        cuts[kind] = Entries(p_, node, m, m * dr.gather(mi.Color3f, tree.intensity, node),
                             dr.gather(mi.Float, err, sel), vis)
        dr.eval(*cuts[kind].arrays())
    return cuts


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

@dataclass
class Split:
    """The first half of one refinement step on a lane's cut (:func:`split_top`): the
    heap's top node (its bound, slot and ``M G V``, its kind and intensity) and its two
    children (node, bound, intensity), which child reuses the parent's representative,
    and the other one's unshadowed ``M G``, shadow ray and whether it has one."""

    err_p: "mi.Float"
    slot_p: "mi.UInt32"
    mgv_p: "mi.Color3f"
    kind: "mi.UInt32"
    i_p: "mi.Color3f"
    child: list
    err: list
    inten: list
    left_reuses: "mi.Bool"
    mg: "mi.Color3f"
    ray: "mi.Ray3f"
    act: "mi.Bool"

    def children_terms(self, fresh) -> tuple:
        """The children's ``M G V`` and estimates: the parent's for the child with its
        representative, ``fresh`` (the other's, shadowed or not) for the other."""
        mgv = [dr.select(self.left_reuses, self.mgv_p, fresh),
               dr.select(self.left_reuses, fresh, self.mgv_p)]
        return mgv, [mgv[0] * self.inten[0], mgv[1] * self.inten[1]]


def split_top(trees: list, heap: tuple, slots: tuple, go, terms, bound) -> Split:
    """Pop the top of the lanes' heaps (``go``) and find its children, per tree on its
    kind's lanes; then, on all lanes at once (each lane's tree ``trees[kind]``),
    ``terms(kind, j, m)`` the unshadowed ``(M G, ray, active)`` of light ``j`` at the
    lanes' points (:func:`~lightcuts_mi.shading.light_terms_lanes`) and the children's
    bounds there, ``bound(kind, node)`` (:meth:`~.search.CutSearch.bound_lanes`): one
    BSDF evaluation and one material bound a child, however many kinds. (Local memory
    accesses are not masked by a loop: a packet's finished lanes would follow their
    garbage out of bounds, so every access is masked by ``go``.)"""
    n = dr.width(go)
    err_p = heap[0].read(0, go)
    slot_p = heap[1].read(0, go)
    id_p = slots[0].read(slot_p, go)
    mgv_p = slots[1].read(slot_p, go)
    kind, node = id_p & 3, id_p >> 2
    child = [dr.zeros(mi.UInt32, n), dr.zeros(mi.UInt32, n)]
    inten = [dr.zeros(mi.Color3f, n), dr.zeros(mi.Color3f, n)]
    i_p = dr.zeros(mi.Color3f, n)
    left_reuses = dr.zeros(mi.Bool, n)
    light = dr.zeros(mi.UInt32, n)
    for ki, tree in enumerate(trees):
        m = go & (kind == ki)
        c = [dr.gather(mi.UInt32, tree.left, node, m), dr.gather(mi.UInt32, tree.right, node, m)]
        lr = dr.gather(mi.UInt32, tree.rep, c[0], m) == dr.gather(mi.UInt32, tree.rep, node, m)
        light = dr.select(m, dr.gather(mi.UInt32, tree.rep, dr.select(lr, c[1], c[0]), m),
                          light)
        for s in range(2):
            child[s] = dr.select(m, c[s], child[s])
            inten[s] = dr.select(m, dr.gather(mi.Color3f, tree.intensity, c[s], m), inten[s])
        i_p = dr.select(m, dr.gather(mi.Color3f, tree.intensity, node, m), i_p)
        left_reuses |= m & lr
    mg, ray, act = terms(kind, light, go)
    act &= go
    err = [dr.select(go, bound(kind, child[s]), 0.0) for s in range(2)]
    return Split(err_p, slot_p, mgv_p, kind, i_p, child, err, inten, left_reuses, mg, ray, act)


def put_children(heap: tuple, count, slots: tuple, size, sp: Split, mgv: list, go) -> tuple:
    """The second half of the step: the left child in its parent's slot, the right one in
    the next free one (with their ``M G V``), the heap's top replaced by the left child and
    the right one pushed (leaves, bound 0, stay out of the heap). Returns (count, heap,
    size)."""
    slot = [sp.slot_p, mi.UInt32(size)]
    for s in range(2):
        slots[0].write((sp.child[s] << 2) | sp.kind, slot[s], go)
        slots[1].write(mgv[s], slot[s], go)
    count, heap = heap_replace_top(heap, count, (sp.err[0], slot[0]), sp.err[0] > 0, go)
    count, heap = heap_push(heap, count, (sp.err[1], slot[1]), go & (sp.err[1] > 0))
    return count, heap, dr.select(go, size + 1, size)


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
