"""The loop engine (``CutSearch.search_loop``, ``cut_engine="loop"``) against the wavefront
and the brute-force sum over the same VPLs."""
import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENE_VPLS, SCENES, VARIANT, cbox, compiled_kernels
from lightcuts_mi.cutsearch import CutSearch, over_cut
from lightcuts_mi.scene_io import load_scene
from lightcuts_mi.shading import camera_pass

RES = (24, 24)


def _searches(name, threshold=0.02, max_cut=1000, error_bound="node", res=RES, **vpls):
    """The scene's shading points (first delta depth), its VPLs' integrator and a search."""
    scene = load_scene(os.path.join(SCENES, name), res=res)
    lc = mi.load_dict({"type": "lightcuts", **(vpls or SCENE_VPLS[name])})
    v = lc.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 6)
    search = CutSearch(scene, lc.trees, lc.materials, threshold, max_cut, error_bound)
    return scene, lc, v, cam, search


@pytest.mark.parametrize("name", sorted(SCENE_VPLS))
def test_loop_refines_as_the_wavefront_and_meets_the_rule(name):
    """The same rule: the loop's node count is the wavefront's less the nodes the wavefront
    refined needlessly (it refines every node over the threshold of the step's running
    total; the loop pops the largest bound first and checks it against the current
    total, as Walter's priority queue), within 2%; the radiance within the threshold."""
    _, _, _, cam, search = _searches(name)
    pts = cam.points[0]
    wave = search.search(pts, keep_cuts=True)
    loop = search.search_loop(pts)
    nw, nl = wave.counters["nodes_evaluated"], loop.counters["nodes_evaluated"]
    # nodes of the wavefront's cuts whose parent meets the threshold of the final total
    needless = int(np.array(over_cut(search, pts, {k: (e.point, e.node)
                                                   for k, e in wave.cuts.items()},
                                     wave.radiance_mean())).sum())
    assert nl <= nw * 1.02 and abs(nl - (nw - needless)) <= 0.02 * nw, (nw, nl, needless)
    assert loop.counters["shadow_rays"] + loop.counters["shadow_rays_reused"] <= nl
    assert np.array(loop.cut_size).max() <= 1000
    a, b = np.array(wave.radiance).mean(0), np.array(loop.radiance).mean(0)
    lit = a > 1e-3 * a.mean()
    assert np.median(np.abs(a - b)[lit] / a[lit]) < 0.02
    # the bound holds: every unlimited point's loop cut bounds its error (vs. the wavefront's
    # estimate within both cuts' bounds)
    assert np.all(np.abs(a - b) <= np.array(wave.bound) + np.array(loop.bound) + 1e-5 * a.max())


@pytest.mark.parametrize("name", sorted(SCENE_VPLS))
def test_loop_error_within_threshold_of_the_brute_force_sum(name):
    """The accuracy gates of test_lightcuts on the loop's radiance."""
    scene, lc, vpls, cam, search = _searches(name, res=(32, 32))
    bf = mi.load_dict({"type": "vpl", **SCENE_VPLS[name]})
    bf.begin_shading(scene, vpls, cam)
    lcs, bfs, bounds = [], [], []
    for pts in cam.points:
        r = search.search_loop(pts)
        lcs.append(np.array(r.radiance).mean(0))
        bfs.append(np.array(bf.shade_points(scene, vpls, pts)).mean(0))
        bounds.append(np.array(r.bound))
    L, B, bound = map(np.concatenate, (lcs, bfs, bounds))
    lit = B > 1e-3 * B.mean()
    rel = np.abs(L - B)[lit] / B[lit]
    assert np.all(np.abs(L - B) <= bound * (1 + 1e-3) + 1e-5 * B.max())
    assert rel.mean() < 0.022, rel.mean()
    assert np.mean(rel <= 0.04) >= 0.95
    assert np.mean(rel <= 0.02) >= 0.5


def _covers_once(search, res) -> None:
    """Every point's kept cut covers every light of each tree once (no node above another,
    the leaves under its nodes all the tree's), has the point's cut size and sums to its
    radiance; the loop's are sorted by point and depth-first position."""
    size = np.zeros(len(np.array(res.cut_size)), np.int64)
    est = np.zeros((size.size, 3))
    for kind, e in res.cuts.items():
        tree = search.trees[kind]
        p, n = np.array(e.point, np.int64), np.array(e.node, np.int64)
        pre, span = tree.host.preorder()[n], tree.host.subtree_sizes()[n]
        o = np.lexsort((pre, p))
        if res.depth_first:   # (the loop's: in that order already)
            assert np.array_equal(o, np.arange(o.size)), kind
        p, pre, span = p[o], pre[o], span[o]
        same = p[1:] == p[:-1]
        assert np.all(pre[1:][same] >= (pre + span)[:-1][same]), kind
        leaves = np.bincount(p, (span + 1) // 2, minlength=size.size)
        assert np.all(leaves == tree.n_lights), kind
        size += np.bincount(p, minlength=size.size)
        np.add.at(est, np.array(e.point, np.int64), np.array(e.est).T)
    assert np.array_equal(size, np.array(res.cut_size))
    rad = np.array(res.radiance).T
    np.testing.assert_allclose(est, rad, rtol=1e-4, atol=1e-6 * rad.max())


@pytest.mark.parametrize("name", ["cbox_area.xml", "glossy_delta.xml"])
def test_loop_from_a_common_cut_keeps_its_cuts(name, monkeypatch):
    """Start cuts and kept cuts, as spatial coherence uses them: every point starts from
    one point's cut (a common cut). The loop refines as the wavefront from the same start
    (nodes within 2%, radiance within the threshold and both bounds); its kept cuts cover
    every light once and sum to its radiance; in chunks (a small LOOP_KEEP_ENTRIES) they
    are the same."""
    import lightcuts_mi.cutsearch.loop as cs
    from lightcuts_mi.arrays import u32

    _, _, _, cam, search = _searches(name)
    pts = cam.points[0]
    P = pts.count
    lum = np.array(search.search(pts).radiance_mean())
    rep = search.search(pts.take(u32([int(np.argsort(lum)[P // 2])])), keep_cuts=True)
    start = {k: (u32(np.repeat(np.arange(P), e.count)),
                 u32(np.tile(np.array(e.node), P))) for k, e in rep.cuts.items()}
    wave = search.search(pts, start=start)
    loop = search.search_loop(pts, start=start, keep_cuts=True)
    assert loop.counters["exact_points"] == 0
    nw, nl = wave.counters["nodes_evaluated"], loop.counters["nodes_evaluated"]
    assert 0.9 * nw <= nl <= 1.02 * nw, (nw, nl)
    a, b = np.array(wave.radiance).mean(0), np.array(loop.radiance).mean(0)
    lit = a > 1e-3 * a.mean()
    assert np.median(np.abs(a - b)[lit] / a[lit]) < 0.02
    assert np.all(np.abs(a - b) <= np.array(wave.bound) + np.array(loop.bound) + 1e-5 * a.max())
    assert loop.depth_first and not search.search(pts, keep_cuts=True).depth_first
    _covers_once(search, loop)
    _covers_once(search, search.search_loop(pts, keep_cuts=True))   # (from the roots)
    monkeypatch.setattr(cs, "LOOP_KEEP_ENTRIES", (search.max_cut_size + 2) * 100)
    chunked = search.search_loop(pts, start=start, keep_cuts=True)
    for f in ("cut_size", "rays", "nodes"):
        assert np.array_equal(np.array(getattr(chunked, f)), np.array(getattr(loop, f))), f
    for f in ("radiance", "bound"):   # (the last bit of a few: the kernels fuse otherwise)
        np.testing.assert_allclose(np.array(getattr(chunked, f)), np.array(getattr(loop, f)),
                                   rtol=1e-6, atol=0)
    for k, e in loop.cuts.items():
        c = chunked.cuts[k]
        key = lambda x: np.lexsort((np.array(x.node), np.array(x.point)))  # noqa: E731
        assert np.array_equal(np.array(c.point)[key(c)], np.array(e.point)[key(e)])
        assert np.array_equal(np.array(c.node)[key(c)], np.array(e.node)[key(e)])
    with pytest.raises(ValueError, match="max_cut_size"):
        search.max_cut_size = 1
        search.search_loop(pts, start=start)


def test_loop_zero_threshold_is_the_brute_force_sum():
    _, _, _, cam, search = _searches("glossy_delta.xml", threshold=0.0, max_cut=4096,
                                     res=(16, 16), area_vpls=256, indirect_vpls=256)
    pts = cam.points[0]
    a = np.array(search.search(pts).radiance)
    b = np.array(search.search_loop(pts).radiance)
    np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-6 * a.max())


def test_loop_total_error_bound_and_max_cut_size():
    """``error_bound="total"``: each unlimited point's bounds sum to at most the threshold
    times its total; a small ``max_cut_size`` caps every cut and counts the points."""
    _, _, _, cam, search = _searches("courtyard.xml", error_bound="total", max_cut=4000,
                                     res=(24, 18), area_vpls=512, env_vpls=256,
                                     indirect_vpls=1024)
    pts = cam.points[0]
    r = search.search_loop(pts)
    bound, total = np.array(r.bound), np.array(r.radiance_mean())
    assert r.counters["limited_points"] == 0
    assert np.all(bound <= 0.02 * total * (1 + 1e-4) + 1e-12)
    w = search.search(pts)
    nw, nl = w.counters["nodes_evaluated"], r.counters["nodes_evaluated"]
    assert 0.9 * nw <= nl <= 1.02 * nw, (nw, nl)
    search.max_cut_size = 8
    small = search.search_loop(pts)
    assert np.array(small.cut_size).max() == 8
    assert small.counters["limited_points"] > 0.5 * pts.count


def test_loop_is_deterministic_and_guards_empty_batches():
    _, _, _, cam, search = _searches("point_spot.xml")
    pts = cam.points[0]
    a, b = search.search_loop(pts), search.search_loop(pts)
    for f in ("radiance", "bound", "cut_size", "rays", "nodes"):
        assert np.array_equal(np.array(getattr(a, f)), np.array(getattr(b, f))), f
    empty = search.search_loop(pts.take(dr.zeros(mi.UInt32, 0)))
    assert dr.width(empty.radiance) == 0 and empty.counters["nodes_evaluated"] == 0


def test_cut_engine_parameter_renders_with_the_loop():
    """``cut_engine="loop"``: coherence none renders with the loop (its lane statistics);
    the image is the wavefront's within the threshold; every mode runs on it, a ray clock
    keeps the wavefront."""
    scene = load_scene(cbox(), res=(24, 24))
    params = {"type": "lightcuts", "area_vpls": 512, "indirect_vpls": 1024}
    wave = mi.load_dict({**params, "cut_engine": "wavefront"})
    loop = mi.load_dict({**params, "cut_engine": "loop"})
    iw, il = (np.array(i.render(scene, scene.sensors()[0], seed=0, spp=1)) for i in (wave, loop))
    assert loop.stats["cut_engine"] == "loop" and wave.stats["cut_engine"] == "wavefront"
    assert 0 < loop.stats["loop_packet_utilization"] <= 1
    assert loop.stats["loop_lane_utilization"] <= loop.stats["loop_packet_utilization"]
    assert abs(loop.stats["nodes_evaluated"] / wave.stats["nodes_evaluated"] - 1) < 0.05
    a, b = iw.mean(2), il.mean(2)
    lit = a > 1e-3 * a.mean()
    assert np.mean(np.abs(a - b)[lit] / a[lit]) < 0.02
    clocked = mi.load_dict({**params, "time_rays": True, "cut_engine": "loop"})
    clocked.render(scene, scene.sensors()[0], seed=0, spp=1)
    assert clocked.stats["cut_engine"] == "wavefront"
    sp = mi.load_dict({**params, "coherence": "spatial", "cut_engine": "loop"})
    isp = np.array(sp.render(scene, scene.sensors()[0], seed=0, spp=1)).mean(2)
    assert sp.stats["cut_engine"] == "loop" and sp.stats["loop_packet_utilization"] > 0
    assert np.mean(np.abs(isp - a)[lit] / a[lit]) < 0.02
    for mode in ("reconstruction", "sharing"):
        integ = mi.load_dict({**params, "coherence": mode, "cut_engine": "loop"})
        img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1)).mean(2)
        assert integ.stats["cut_engine"] == "loop", mode
        assert np.mean(np.abs(img - a)[lit] / a[lit]) < 0.02, mode
    assert mi.load_dict(params).cut_engine == "loop"   # (the default)
    with pytest.raises(Exception, match="cut_engine.*wavefront, loop"):
        mi.load_dict({**params, "cut_engine": "heap"})


@pytest.mark.skipif(not VARIANT.startswith("llvm"), reason="checked on the LLVM backend")
def test_loop_renders_after_the_first_compile_no_kernels():
    """The loop's numbers that change per batch or tree (the root, the threshold, the cap)
    reach its kernel as opaque values: later renders reuse the compiled kernels."""
    scene = load_scene(os.path.join(SCENES, "courtyard.xml"), res=(80, 60))
    integ = mi.load_dict({"type": "lightcuts", "cut_engine": "loop", "area_vpls": 256,
                          "env_vpls": 256, "indirect_vpls": 1024})
    for seed in range(2):
        compiled_kernels(integ, scene, seed)
    later = [compiled_kernels(integ, scene, seed) for seed in (5, 9)]
    assert all(len(c) <= 2 for c in later), later


def test_local_heap_pops_the_largest_bound_per_lane():
    """The lanes' heaps (local memory) against Python's: lanes that stop at different
    iterations, pops that insert a new entry in place of the top or not, pushes."""
    from lightcuts_mi.cutsearch import heap_push, heap_replace_top, heap_sum

    P, K, N = 37, 64, 120
    rng = np.random.default_rng(1)
    v1, v2 = (rng.random((N, P)).astype(np.float32) for _ in range(2))
    steps = rng.integers(N // 2, N, P)
    V1, V2, S = mi.Float(v1.ravel()), mi.Float(v2.ravel()), mi.UInt32(steps)
    lane = dr.arange(mi.UInt32, P)
    heap = (dr.alloc_local(mi.Float, K), dr.alloc_local(mi.UInt32, K))
    count, heap = heap_push(heap, dr.zeros(mi.UInt32, P), (mi.Float(2.0), lane), True)
    tops = dr.zeros(mi.Float, N * P)

    def body(t, count, heap):
        a = dr.gather(mi.Float, V1, t * P + lane)
        b = dr.gather(mi.Float, V2, t * P + lane)
        dr.scatter(tops, heap[0][0], t * P + lane)
        count, heap = heap_replace_top(heap, count, (a, lane), a > 0.3)
        count, heap = heap_push(heap, count, (b, lane), (b > 0.4) & (count < K - 2))
        return t + 1, count, heap

    _, count, heap = dr.while_loop((dr.zeros(mi.UInt32, P), count, heap),
                                   lambda t, c, h: (t < S) & (c > 0), body)
    total = np.array(heap_sum(heap, count))
    tops, count = np.array(tops).reshape(N, P), np.array(count)
    for p in range(P):
        h = [2.0]
        for t in range(steps[p]):
            if not h:
                break
            assert tops[t, p] == max(h), (p, t)
            h.remove(max(h))
            if v1[t, p] > 0.3:
                h.append(v1[t, p])
            if v2[t, p] > 0.4 and len(h) < K - 2:
                h.append(v2[t, p])
        assert count[p] == len(h) and abs(total[p] - sum(h)) < 1e-4


def test_bound_and_light_terms_of_mixed_kind_lanes_are_each_kinds_own():
    """``bound_lanes`` and ``light_terms_lanes`` (one material bound and one BSDF term for
    lanes of several light kinds) give each lane what its own tree's ``bound_at`` and
    ``light_terms`` give, bit for bit, on random (point, node) pairs of a two-kind scene."""
    from lightcuts_mi.shading import light_terms, light_terms_lanes

    _, _, _, cam, search = _searches("glossy_delta.xml")
    trees = list(search.trees.values())
    assert len(trees) == 2
    pts = cam.points[0]
    pdata = search.point_data(pts)
    rng = np.random.default_rng(3)
    n = 4096
    p = mi.UInt32(rng.integers(0, pts.count, n).astype(np.uint32))
    kind = rng.integers(0, 2, n)
    node = np.array([rng.integers(0, dr.width(trees[k].rep)) for k in kind], np.uint32)
    k_dr, n_dr = mi.UInt32(kind.astype(np.uint32)), mi.UInt32(node)
    pd = search.entry_data(pdata, p)
    mixed = np.array(search.bound_lanes(trees, pd, k_dr, n_dr))
    si = dr.gather(mi.SurfaceInteraction3f, pts.si, p)
    bsdf = dr.gather(mi.BSDFPtr, pts.bsdf, p)
    j = np.array([np.array(trees[k].rep)[v] for k, v in zip(kind, node)], np.uint32)
    mg, _, act = light_terms_lanes(si, bsdf, [t.lights for t in trees], k_dr, mi.UInt32(j))
    mg, act = np.array(mg), np.array(act)
    for k, tree in enumerate(trees):
        sel_nodes = mi.UInt32(np.where(kind == k, node, 0).astype(np.uint32))
        own = np.array(search.bound_at(tree, pd, sel_nodes))
        sel = kind == k
        assert np.array_equal(mixed[sel], own[sel]), k
        mg_k, _, act_k = light_terms(pts, p, tree.lights,
                                     mi.UInt32(np.where(sel, j, 0).astype(np.uint32)))
        assert np.array_equal(mg[:, sel], np.array(mg_k)[:, sel]), k
        assert np.array_equal(act[sel], np.array(act_k)[sel]), k
