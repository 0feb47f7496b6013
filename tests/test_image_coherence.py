"""Image-space coherence baselines (reconstruction cuts, cut sharing) against brute force."""
import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES, lit_rel_error as _lit_rel, render_lightcuts
from lightcuts_mi.coherence.image_blocks import ImageCoherenceOptions
from lightcuts_mi.coherence.sharing import CutSharingCoherence
from lightcuts_mi.coherence.reconstruction import ReconstructionCoherence
from lightcuts_mi.scene_io import load_scene

VPLS = dict(area_vpls=2048, indirect_vpls=4096, env_vpls=1024)


def _render(scene, coherence, **kw):
    return render_lightcuts(scene, coherence, **VPLS, **kw)


@pytest.fixture(scope="module")
def renders():
    """Brute force, none, reconstruction and sharing on both scenes at 48x48."""
    out = {}
    for name in ("cbox_area.xml", "courtyard.xml"):
        scene = load_scene(os.path.join(SCENES, name), res=(48, 48))
        bf = np.array(mi.load_dict({"type": "vpl", **VPLS}).render(scene, seed=0, spp=1))
        out[name] = {"bf": bf, "scene": scene}
        for mode in ("none", "reconstruction", "sharing"):
            out[name][mode] = _render(scene, mode)
    return out


@pytest.mark.parametrize("name", ["cbox_area.xml", "courtyard.xml"])
def test_sharing_matches_brute_force_like_none(renders, name):
    r = renders[name]
    img, integ = r["sharing"]
    rel, rel_none = _lit_rel(img, r["bf"]), _lit_rel(r["none"][0], r["bf"])
    # the gate of coherence "none" (tests/test_lightcuts.py): sharing keeps every pixel's own
    # lightcut stopping rule, it only starts from a shared cut (95% of the pixels within 4%,
    # or as many as none's less one point: the jitter of the pixels' samples moves it)
    share = min(0.95, np.mean(rel_none <= 0.04) - 0.01)
    assert rel.mean() < 0.022 and np.mean(rel <= 0.04) >= share, (rel.mean(), rel_none.mean())
    st = integ.stats["sharing"]
    assert st["blocks"] > 0 and st["corner_samples"] > 0 and st["interior_points"] > 0
    assert st["shared_cut_nodes"] > st["interior_points"]  # real shared cuts, not roots


@pytest.mark.parametrize("name", ["cbox_area.xml", "courtyard.xml"])
def test_reconstruction_matches_brute_force(renders, name):
    r = renders[name]
    img, integ = r["reconstruction"]
    rel, rel_none = _lit_rel(img, r["bf"]), _lit_rel(r["none"][0], r["bf"])
    # Measured (48x48, 2% threshold): mean 0.020 (cbox) / 0.012 (courtyard) against 0.015 /
    # 0.011 for "none"; 88% / 95.5% within 0.04 (none: 97.5%); at 128x128 on cbox 94.5%
    # (with the VPLs before issue 23's light-path changes, another draw: 93% on cbox).
    # Looser than "none" in the share within 2x the threshold because interpolated nodes
    # err by up to the threshold each (spread of the corners' values vs the pixel total),
    # on top of the lightcut nodes' own error; gated just below what was measured.
    assert rel.mean() < 0.022 and np.mean(rel <= 0.04) >= 0.85, (rel.mean(), rel_none.mean())
    assert rel.mean() < 1.5 * rel_none.mean() + 0.002
    st = integ.stats["reconstruction"]
    assert st["interpolated_nodes"] + st["dropped_nodes"] > 0
    assert st["shadow_rays_saved"] > 0
    assert st["blocks"] > st["fallback_blocks"] >= 0


def _random_cut(tree, rng, splits: int) -> np.ndarray:
    """A cut of ``tree`` refined from the root at ``splits`` random inner nodes."""
    cut = [tree.root]
    for _ in range(splits):
        inner = [i for i, c in enumerate(cut) if tree.left[c] >= 0]
        if not inner:
            break
        i = inner[rng.integers(len(inner))]
        c = cut.pop(i)
        cut += [int(tree.left[c]), int(tree.right[c])]
    return np.array(cut, np.int64)


def test_meet_cut_is_the_coarsest_cut_of_the_corners():
    """A block's meet cut (where a traversal that refines every node above all four corner
    cuts first stops; sharing's shared cut) covers every light once, is made of the
    corners' cut nodes, holds each of them and lies at or above each corner's cut where it
    is that corner's (the finest cut at or above all of them); a block without corners has
    none; and each entry's traversal state names the corner's record of it (at or above
    the corner's cut) or of the corner's cut node that holds it (below)."""
    from lightcuts_mi.coherence.reconstruction import meet_states, _Records
    from lightcuts_mi.coherence.image_blocks import meet_cuts, upper_trees
    from lightcuts_mi.lighttree import build_light_tree

    rng = np.random.default_rng(5)
    n = 300
    tree = build_light_tree("omni", rng.random((n, 3)), None, rng.random((n, 3)) + 0.1)
    pre, span = tree.preorder().astype(np.int64), tree.subtree_sizes().astype(np.int64)
    cuts = [_random_cut(tree, rng, int(rng.integers(0, 60))) for _ in range(6)]
    cp = np.concatenate([np.full(c.size, i) for i, c in enumerate(cuts)])
    nd = np.concatenate(cuts)
    blocks = np.array([[0, 1, 2, 3], [2, 3, 4, 5], [1, 1, 1, 1], [5, 0, 3, 4]])
    blk, node = meet_cuts(tree, cp, nd, blocks)
    b2, n2 = meet_cuts(tree, cp, nd, np.array([[-1, -1, -1, -1], [-1, 2, -1, 2]]))
    assert np.all(b2 == 1) and sorted(n2) == sorted(cuts[2])
    keys, _, M = upper_trees(tree, cp, nd)
    rec = _Records(*([None] * 8), keys=keys, M=M)
    r, below = meet_states(tree, rec, cp, nd, blocks[blk], node)
    for b, corners in enumerate(blocks):
        meet = node[blk == b]
        covered = np.zeros(2 * n, np.int64)   # (depth-first positions of the leaves)
        for m in meet:
            covered[pre[m]:pre[m] + span[m]] += 1
        leaves = pre[np.arange(n)]
        assert np.all(covered[leaves] == 1), b
        union = np.concatenate([cuts[c] for c in corners])
        assert np.all(np.isin(meet, union)), b
        for c in union:   # every corner cut node lies at or below a meet node
            assert np.any((pre[meet] <= pre[c]) & (pre[c] < pre[meet] + span[meet])), (b, c)
        for m in meet:    # and no corner cut node lies strictly above a meet node
            assert not np.any((pre[union] < pre[m]) & (pre[m] < pre[union] + span[union]))
        for i in np.flatnonzero(blk == b):
            for k, c in enumerate(corners):
                m = node[i]
                holder = [x for x in cuts[c] if pre[x] <= pre[m] < pre[x] + span[x]]
                above = not holder or pre[holder[0]] >= pre[m]   # (at or above c's cut)
                assert below[i, k] == (not above), (b, i, k)
                want = c * M + (m if above else holder[0])
                assert keys[r[i, k]] == want, (b, i, k)


def test_reconstruction_without_interpolation_or_drops_is_a_lightcut():
    """With both shortcuts off and the traversal started at the roots it is the plain
    lightcut: the same cuts, nodes, rays and image as ``none`` on the same engine."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(32, 32))
    none, i_none = _render(scene, "none", cut_engine="wavefront")
    R = ReconstructionCoherence
    old = R.allow_drop, R.allow_interpolation, R.start_at_meet
    try:
        R.allow_drop = R.allow_interpolation = R.start_at_meet = False
        rec, integ = _render(scene, "reconstruction", cut_engine="wavefront")
    finally:
        R.allow_drop, R.allow_interpolation, R.start_at_meet = old
    st = integ.stats["reconstruction"]
    assert st["interpolated_nodes"] == 0 and st["dropped_nodes"] == 0
    # (the same sums, added in another order in double precision: last-bit differences)
    assert np.allclose(rec, none, rtol=1e-5, atol=1e-7), np.abs(rec - none).max()
    for k in ("nodes_evaluated", "shadow_rays", "avg_cut_size"):
        assert integ.stats[k] == i_none.stats[k], k


def test_fewer_rays_than_none_on_coherent_pixels():
    """Against ``none`` on the wavefront, the engine the modes share (the loop engine's
    priority queue refines about 1% fewer nodes than the wavefront's steps)."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(128, 128))
    _, i_none = _render(scene, "none", cut_engine="wavefront")
    _, i_rec = _render(scene, "reconstruction")
    _, i_sh = _render(scene, "sharing")
    n, r, s = (i.stats for i in (i_none, i_rec, i_sh))
    # reconstruction: dropped (all corners occluded) and interpolated nodes cost no ray
    assert r["shadow_rays"] < 0.97 * n["shadow_rays"], (r["shadow_rays"], n["shadow_rays"])
    # sharing saves the traversal down to the shared cut (nodes), not rays: every shared
    # cut node is evaluated with the pixel's own ray, and a search from the roots traces
    # one ray per final cut node too (children re-use their parent's representative)
    assert s["nodes_evaluated"] < 0.8 * n["nodes_evaluated"]
    assert s["shadow_rays"] <= 1.02 * n["shadow_rays"]
    assert s["sharing"]["nodes_saved"] > 0


def _strategy(cls, name="cbox_area.xml", res=(40, 32), **opts):
    from lightcuts_mi.cutsearch import CutSearch
    from lightcuts_mi.shading import camera_pass

    scene = load_scene(os.path.join(SCENES, name), res=res)
    lc = mi.load_dict({"type": "lightcuts", **VPLS})
    lc.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 0)
    search = CutSearch(scene, lc.trees, lc.materials, 0.02, 1000)
    st = cls(search, scene, ImageCoherenceOptions(**opts), res[0], res[1], 4096)
    ordered = st.order(cam.points[0])
    return st, ordered, search, cam


def test_blocks_partition_the_image_and_respect_the_tests():
    st, ordered, _, cam = _strategy(ReconstructionCoherence)
    lv = st.leaves
    W, H = 40, 32
    py, px = np.divmod(np.arange(W * H), W)
    leaf = lv.pixel_leaf
    assert np.all(leaf >= 0)
    # every pixel lies in its leaf, and the leaves' areas add up to the image
    assert np.all((lv.x0[leaf] <= px) & (px < lv.x0[leaf] + lv.size[leaf]))
    assert np.all((lv.y0[leaf] <= py) & (py < lv.y0[leaf] + lv.size[leaf]))
    area = (np.minimum(lv.x0 + lv.size, W) - lv.x0) * (np.minimum(lv.y0 + lv.size, H) - lv.y0)
    assert area.sum() == W * H
    assert set(np.unique(lv.size)) <= {8, 4, 2} and lv.ok.any() and (~lv.ok).any()
    # accepted blocks: same material, normals within 30 degrees, every corner hit
    pts = cam.points[0]
    pix = np.asarray(pts.pixel)
    pix2pt = np.full(W * H, -1)
    pix2pt[pix] = np.arange(pix.size)
    mat = np.asarray(dr.reinterpret_array(mi.UInt32, pts.si.bsdf()))
    n = np.stack([np.asarray(pts.si.sh_frame.n[i]) for i in range(3)], 1)
    c = pix2pt[lv.corners[lv.ok]]
    assert np.all(c >= 0)
    assert np.all(mat[c] == mat[c[:, :1]])
    assert np.all(np.einsum("bik,bjk->bij", n[c], n[c]) >= np.cos(np.radians(30)) - 1e-5)
    # a point list is reordered, not changed
    assert sorted(np.asarray(ordered.pixel)) == sorted(pix)


def test_shared_cuts_are_cuts_at_or_above_every_corner():
    st, _, search, _ = _strategy(CutSharingCoherence)
    lv = st.leaves
    cid = st.pixel_corner[lv.corners]
    blocks = np.flatnonzero((cid >= 0).all(1))[:12]
    assert blocks.size
    for kind, tree in search.trees.items():
        host = tree.host
        off, nodes = st.shared_cuts[kind]
        cp, nd = st.corner_cuts(kind)[:2]
        parent = np.where(host.parent < 0, host.root, host.parent)
        for b in blocks:
            cut = nodes[off[b]:off[b + 1]]
            inset = np.zeros(host.n_nodes, bool)
            inset[cut] = True
            # every light is under exactly one shared-cut node (the root is its own parent)
            cur = np.arange(host.n_lights)
            hits = inset[cur].astype(int)
            for _ in range(int(host.depth.max())):
                nxt = parent[cur]
                hits += inset[nxt] & (nxt != cur)
                cur = nxt
            assert np.all(hits == 1), np.unique(hits)
            # every corner's cut node has an ancestor-or-self in the shared cut
            for c in np.unique(cid[b]):
                m = nd[cp == c]
                cur, found = m.copy(), inset[m].copy()
                for _ in range(int(host.depth.max())):
                    cur = parent[cur]
                    found |= inset[cur]
                assert found.all()


@pytest.mark.parametrize("params, match", [
    ({"coherence": "bogus"}, "reconstruction.*sharing"),
    ({"coherence": "reconstruction", "block_size": 6, "min_block": 4}, "block_size"),
    ({"coherence": "sharing", "min_block": 0}, "min_block"),
    ({"coherence": "reconstruction", "normal_deg": 0.0}, "normal_deg"),
    ({"coherence": "sharing", "block_size": "x"}, "block_size"),
])
def test_bad_parameters_are_named(params, match):
    with pytest.raises(Exception, match=match):
        mi.load_dict({"type": "lightcuts", **params})


def test_options_validate():
    ImageCoherenceOptions(block_size=16, min_block=4).validate()
    with pytest.raises(ValueError, match="block_size"):
        ImageCoherenceOptions(block_size=12, min_block=8).validate()
    assert ImageCoherenceOptions(block_size=8, min_block=2).sizes() == [8, 4, 2]


@pytest.mark.parametrize("mode", ["reconstruction", "sharing"])
def test_several_passes_share_the_pixel_centres_corners(mode):
    """With several passes the corners are the pixel centres' samples: their cuts are
    searched once per render (not once per pass), every sample of every pass is
    reconstructed (or a fallback) from them while the lights are the same (no fresh
    VPLs), the image stays within the none image's
    error, and the passes split into parts sum to the whole render's sums (a pass is the
    same whatever passes are rendered with it)."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(32, 32))
    spp = 3
    same = dict(VPLS, fresh_vpls=False)   # (the same lights in every pass)
    integ = mi.load_dict({"type": "lightcuts", "coherence": mode, **same})
    one = mi.load_dict({"type": "lightcuts", "coherence": mode, **same})
    none = np.array(mi.load_dict({"type": "lightcuts", "estimator": "bounded", **same}).render(
        scene, seed=2, spp=spp))
    img = np.array(integ.render(scene, seed=2, spp=spp))
    one.render(scene, seed=2, spp=1)
    st, st1 = integ.stats[mode], one.stats[mode]
    assert st["corner_samples"] > 0
    # the centres' corners once: about one pass's worth of corner samples, not spp's
    assert st["corner_samples"] <= 1.2 * st1["corner_samples"], (st, st1)
    assert st["interior_points"] > (spp - 0.5) * st1["interior_points"]
    a, b = none.mean(2), img.mean(2)
    lit = a > 1e-3 * a.mean()
    assert np.mean(np.abs(a - b)[lit] / a[lit]) < 0.03
    whole = integ.render_part(scene, seed=2, spp=spp)
    parts = [integ.render_part(scene, seed=2, spp=spp, passes=p) for p in ((0, 1), (1, 3))]
    for f in ("image", "weights", "alpha"):
        total = np.array(getattr(parts[0], f)) + np.array(getattr(parts[1], f))
        np.testing.assert_allclose(total, np.array(getattr(whole, f)), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("side", ["left", "right"])
def test_sorted_search_is_searchsorted(side):
    """The host records' lookups: queries sorted first, answers in the queries' order, as
    ``np.searchsorted`` gives them (duplicates, queries outside the range, none)."""
    from lightcuts_mi.coherence.image_blocks import sorted_search
    rng = np.random.default_rng(7)
    a = np.sort(rng.integers(0, 1000, 5000))
    q = rng.integers(-10, 1010, 20000)
    assert np.array_equal(sorted_search(a, q, side), np.searchsorted(a, q, side))
    assert sorted_search(a, q[:0], side).size == 0


def test_a_point_off_its_corners_surface_gets_a_full_cut():
    """``_usable``: a point is reconstructed only from corners of its own material whose
    normals are within ``normal_deg`` of its own (with several samples per pixel a sample
    between the pixel centres can lie on a thin object: it gets a full cut)."""
    st, _, _, cam = _strategy(ReconstructionCoherence)
    lv, pts = st.leaves, cam.points[0]
    pix = np.asarray(pts.pixel)
    leaf = lv.pixel_leaf[pix]
    mat = st._surface(pts)[0]
    own = st._usable(pts, leaf)
    assert np.all(lv.ok[leaf[own]]) and own.any()
    # a block's corner samples are usable in their own accepted block
    pix2pt = np.full(lv.pixel_leaf.size, -1)
    pix2pt[pix] = np.arange(pix.size)
    ok = np.flatnonzero(lv.ok)
    c = pix2pt[lv.corners[ok]]
    assert np.all(st._usable(pts.take(mi.UInt32(c.ravel())), np.repeat(ok, 4)))
    # the same points in an accepted block of another material: never usable
    other = np.array([ok[np.flatnonzero(st._corner_mat[ok, 0] != m)[0]] for m in mat])
    assert not st._usable(pts, other).any()
    # and with their normals turned away by more than normal_deg (here 30): never usable
    flipped = pts.take(mi.UInt32(np.arange(pix.size)))
    t = mi.Frame3f(pts.si.sh_frame.n).s
    tilt = np.radians(st.opts.normal_deg + 5)
    flipped.si.sh_frame = mi.Frame3f(dr.normalize(float(np.cos(tilt)) * pts.si.sh_frame.n
                                                  + float(np.sin(tilt)) * t))
    assert not st._usable(flipped, leaf).any()


def test_settled_nodes_err_at_most_as_lightcut_nodes(monkeypatch):
    """Every interpolated or dropped node errs at most as a lightcut node would: the
    pixel's own bound of it (``M_up G_up I``; a leaf's: its unshadowed ``M G I``) is within
    the threshold of the running total, and an interpolated estimate is at most that bound
    (the corners' ``G`` can exceed the pixel's: beside the Cornell box's light)."""
    from lightcuts_mi.arrays import mean_rgb
    from lightcuts_mi.coherence.reconstruction import ReconstructionPolicy
    from lightcuts_mi.shading import light_terms

    seen = []
    orig = ReconstructionPolicy.settle_lanes

    def spy(self, kind, pts, pdata, point, node, state, total, *a, **kw):
        final, est, masks = orig(self, kind, pts, pdata, point, node, state, total, *a, **kw)
        tree = self.search.trees[kind]
        I = dr.gather(mi.Color3f, tree.intensity, node)
        j = dr.gather(mi.UInt32, tree.rep, node)
        mgi = mean_rgb(light_terms(pts, point, tree.lights, j)[0] * I)
        bound = dr.select(node < tree.n_lights, mgi, self.search.bound(tree, pdata, point, node))
        tot = total if self.expect is None else dr.maximum(
            total, dr.gather(mi.Float, self.expect, point))
        seen.append({k: np.array(v) for k, v in (
            ("interp", masks["interpolated_nodes"]), ("drop", masks["dropped_nodes"]),
            ("est", mean_rgb(est)), ("bound", bound), ("tot", tot),
            ("leaf", node < tree.n_lights))})
        return final, est, masks

    monkeypatch.setattr(ReconstructionPolicy, "settle_lanes", spy)
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(48, 48))
    _render(scene, "reconstruction", cut_engine="wavefront")
    s = {k: np.concatenate([d[k] for d in seen]) for k in seen[0]}
    settled = s["interp"] | s["drop"]
    assert s["interp"].sum() > 100 and s["drop"].sum() > 100
    # leaves too: a leaf's bound is 0 (exact with its ray), so without the ray its own
    # is its unshadowed M G I; a test against 0 would never interpolate one
    assert (s["interp"] & s["leaf"]).sum() > 10 and (s["drop"] & s["leaf"]).any()
    tol = 1e-5 * s["tot"] + 1e-9
    assert np.all(s["bound"][settled] <= 0.02 * s["tot"][settled] + tol[settled])
    i = s["interp"]
    assert np.all(s["est"][i] <= s["bound"][i] * (1 + 1e-5) + 1e-9)
