"""Spatial coherence: grid, clusters, common cuts, and the same accuracy as ``none``."""
import os

import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES, lit_rel_error as _lit_rel, render_lightcuts as _render
import lightcuts_scenes
from lightcuts_mi.coherence import (Grid, SpatialOptions, cluster_points, footprints,
                                   material_ids)
from lightcuts_mi.scene_io import load_scene
from lightcuts_mi.shading import camera_pass

RES = (48, 48)


def test_grid_cells_are_cubes_following_the_box_ratios():
    g = Grid.over([0, 0, 0], [4, 2, 1], k=8)
    assert g.cell == pytest.approx(0.5)
    assert list(g.dims) == [8, 4, 2]
    p = np.array([[0.1, 0.1, 0.1], [3.9, 1.9, 0.9], [2.0, 1.0, 0.5]])
    idx = g.cell_index(p)
    lo, hi = g.cell_bounds(idx)
    assert np.all(lo <= p) and np.all(p <= hi)
    assert len(set(idx)) == 3
    # default k grows with the square root of the covered pixels
    assert Grid.default_k(64 * 64, 8.0) == 8 and Grid.default_k(128 * 128, 8.0) == 16


def _points(name="cbox_area.xml", res=RES):
    scene = load_scene(os.path.join(SCENES, name), res=res)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 0)
    return scene, cam.points[0]


def test_clusters_share_cell_material_and_normal_cone():
    scene, pts = _points()
    bbox = scene.bbox()
    grid = Grid.over([bbox.min[i] for i in range(3)], [bbox.max[i] for i in range(3)], 6)
    opts = SpatialOptions(normal_cone_deg=20.0)
    cl = cluster_points(pts, grid, opts)
    p = np.stack([np.asarray(pts.si.p[i]) for i in range(3)], 1)
    n = np.stack([np.asarray(pts.si.sh_frame.n[i]) for i in range(3)], 1)
    m = material_ids(pts.si)
    rep = cl.rep[cl.cluster]
    assert np.all(grid.cell_index(p) == grid.cell_index(p[rep]))
    assert np.all(m == m[rep])
    assert np.all((n * n[rep]).sum(1) >= np.cos(np.radians(20.0)) - 1e-5)
    assert cl.size.sum() == pts.count and np.all(cl.cluster[cl.rep] == np.arange(cl.rep.size))
    assert cl.size.max() > 5  # real clustering happens


VPLS = dict(area_vpls=2048, indirect_vpls=4096)


@pytest.mark.parametrize("name", ["cbox_area.xml", "glossy_delta.xml", "courtyard.xml"])
def test_spatial_matches_brute_force_like_none_with_fewer_nodes(name):
    scene = load_scene(os.path.join(SCENES, name), res=RES)
    params = dict(VPLS, env_vpls=1024)
    bf = np.array(mi.load_dict({"type": "vpl", **params}).render(scene, seed=0, spp=1))
    none, i_none = _render(scene, "none", **params)
    spat, i_spat = _render(scene, "spatial", **params)
    r_none, r_spat = _lit_rel(none, bf), _lit_rel(spat, bf)
    # the same error gate as coherence "none" (tests/test_lightcuts.py), or none's own share
    # within 4% where none is below it (glossy_delta: 94.5% for both, since the indirect
    # VPLs of its glossy surfaces carry their albedo)
    within = min(0.95, np.mean(r_none <= 0.04) - 0.01)
    assert r_spat.mean() < 0.022 and np.mean(r_spat <= 0.04) >= within, \
        (r_spat.mean(), r_none.mean(), np.mean(r_spat <= 0.04), np.mean(r_none <= 0.04))
    assert r_spat.mean() < 1.25 * r_none.mean() + 0.002
    s = i_spat.stats
    assert s["nodes_evaluated"] < i_none.stats["nodes_evaluated"], (
        s["nodes_evaluated"], i_none.stats["nodes_evaluated"])
    sp = s["spatial"]
    assert sp["clusters"] > 0 and sp["points_per_cluster"] > 2
    assert sp["rep_nodes"] + sp["singleton_nodes"] + sp["member_nodes"] == s["nodes_evaluated"]
    assert sp["rep_rays"] + sp["singleton_rays"] + sp["member_rays"] == s["shadow_rays"]
    assert sp["nodes_saved"] > 0


@pytest.mark.parametrize("mode", ["spatial", "sharing"])
def test_members_stop_at_the_size_cap_only_with_their_own_cut(mode):
    """A point whose cut would reach ``max_cut_size`` from a shared cut (a cluster's common
    cut, an image block's shared cut) gets the cut its own search from the roots finds (as
    in ``none``), not the shared cut's owner's: behind the Room's hidden lamps
    (``hide_emitters``) the points of a cluster are lit through different nodes, and
    members that started from a common cut at the cap came out up to 100x too dark (0.27
    of ``none`` here, 13 pixels over 5% off, before the fix; ``sharing`` limited 7 more
    points than ``none`` at 160x120). The same points are limited in every mode, and no
    lit pixel is far from ``none``'s."""
    path = os.path.join(SCENES, "room.xml")
    lightcuts_scenes.ensure_for(path)   # a fresh clone has no meshes yet
    scene = load_scene(path, res=(96, 72) if mode == "spatial" else (160, 120))
    params = dict(area_vpls=1024, indirect_vpls=32000, vpl_seed=0, estimator="bounded",
                  hide_emitters=True)
    none, i_none = _render(scene, "none", **params)
    spat, i_spat = _render(scene, mode, **params)
    n, s = none.mean(2), spat.mean(2)
    lit = n > 0.05 * n.mean()
    ratio = s[lit] / n[lit]
    assert ratio.min() > 0.8 and np.mean(np.abs(ratio - 1) > 0.05) < 1e-3, \
        (ratio.min(), int((np.abs(ratio - 1) > 0.05).sum()))
    assert abs(s.mean() / n.mean() - 1) < 1e-3
    assert i_spat.stats["cut_limited_points"] == i_none.stats["cut_limited_points"] > 0
    sp = i_spat.stats[mode]
    if mode == "spatial":
        assert sp["limited_clusters"] > 0 and sp["members_from_roots"] > 0, sp


def test_members_near_the_cap_search_from_the_roots(monkeypatch):
    """The members of a cluster whose common cut holds ``NEAR_CAP`` of ``max_cut_size``
    search from the roots (most would reach the cap from it and search again). With the
    share at 0 every cluster is near the cap: every point then gets its own search from
    the roots, so the image, the rays and the nodes are ``none``'s; at 1 only the clusters
    at the cap are."""
    from lightcuts_mi.coherence import spatial

    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(32, 32))
    params = dict(area_vpls=256, indirect_vpls=0, vpl_seed=0, estimator="bounded",
                  max_cut_size=64)
    none, i_none = _render(scene, "none", **params)
    monkeypatch.setattr(spatial, "NEAR_CAP", 0.0)
    spat, i_spat = _render(scene, "spatial", **params)
    sp = i_spat.stats["spatial"]
    assert sp["limited_clusters"] == sp["clusters"] > 0
    assert sp["members_from_roots"] > 0 and sp["members_searched_again"] == 0
    np.testing.assert_array_equal(spat, none)
    for k in ("shadow_rays", "nodes_evaluated", "cut_limited_points"):
        assert i_spat.stats[k] == i_none.stats[k], (k, sp)
    monkeypatch.setattr(spatial, "NEAR_CAP", 1.0)
    _, i_cap = _render(scene, "spatial", **params)
    assert 0 < i_cap.stats["spatial"]["limited_clusters"] < sp["clusters"]


def test_adjustments_lower_over_cut_events():
    """Each adjustment coarsens the common cut: fewer over-cut events than without it
    (counted on the members' coarsened start cuts; without the members' coarsening the
    visibility adjustment gave 5% more events here: its probes' extra lights make the
    representative refine nodes it would leave alone as shadowed)."""
    scene = load_scene(os.path.join(SCENES, "courtyard.xml"), res=RES)
    params = dict(VPLS, env_vpls=1024, coarsen_start_cuts=True)
    ev = {}
    for vis, geo in [(False, False), (True, False), (False, True)]:
        _, integ = _render(scene, "spatial", adjust_visibility=vis, adjust_geometry=geo, **params)
        ev[(vis, geo)] = integ.stats["spatial"]["over_cut_events"]
    assert ev[(False, True)] < ev[(False, False)], ev
    assert ev[(True, False)] <= ev[(False, False)], ev


@pytest.mark.parametrize("params, match", [
    ({"grid_k": -1}, "grid_k"),
    ({"normal_cone_deg": 0.0}, "normal_cone_deg"),
    ({"grid_density": 0.0}, "grid_density"),
])
def test_bad_spatial_parameters(params, match):
    with pytest.raises(Exception, match=match):
        mi.load_dict({"type": "lightcuts", "coherence": "spatial", **params})


@pytest.mark.parametrize("mode", ["spatial", "none", "sharing", "reconstruction"])
@pytest.mark.parametrize("n_points", [0, 1, 2, 3])
def test_tiny_delta_depth_batches(mode, n_points):
    """A delta depth can hold a handful of points (a camera pass on a real scene gave depths
    of 12, 5, 3 points, and a member batch of 1): batches of 0-3 points, all on one wall (one
    cluster: a representative and 0-2 members), shade like the same points in a full pass."""
    from lightcuts_mi.shading import CameraPass

    scene, pts = _points(res=(16, 16))
    n = np.stack([np.asarray(pts.si.sh_frame.n[i]) for i in range(3)], 1)
    wall = np.flatnonzero(np.abs(n[:, 2]) > 0.99)[:n_points]   # the back wall
    from lightcuts_mi.arrays import u32

    sub = pts.take(u32(wall))
    integ = mi.load_dict({"type": "lightcuts", "coherence": mode, "area_vpls": 256,
                          "indirect_vpls": 256})
    vpls = integ.vpls(scene)
    integ.begin_render(16, 16, 1)
    integ.begin_shading(scene, vpls, CameraPass([sub], None, 16, 16, 1))
    shaded = integ.prepare_points(sub)
    rad = integ.shade_points(scene, vpls, shaded)
    got = np.array(rad).reshape(3, -1).T if n_points else np.zeros((0, 3))
    assert got.shape == (n_points, 3)
    integ.end_pass()
    integ.end_shading()
    if n_points:
        ref = mi.load_dict({"type": "lightcuts", "coherence": "none", "area_vpls": 256,
                            "indirect_vpls": 256, "error_threshold": 0.0})
        rv = ref.vpls(scene)
        ref.begin_render(16, 16, 1)
        ref.begin_shading(scene, rv, CameraPass([shaded], None, 16, 16, 1))
        exact = np.array(ref.shade_points(scene, rv, ref.prepare_points(shaded))).reshape(3, -1).T
        rel = np.abs(got.mean(1) - exact.mean(1)) / exact.mean(1)
        assert np.isfinite(got).all() and rel.max() < 0.05


@pytest.mark.parametrize("local", [[0, 1, 2], [1, 0], [2, 1, 1, 0, 1], [1, 1], [0]])
def test_common_cut_expansion_per_member(local):
    """Every member gets its cluster's entries, in order, members without entries too."""
    from lightcuts_mi.arrays import u32
    from lightcuts_mi.coherence.spatial import expand_csr

    off, vals = np.array([0, 2, 2, 5]), np.array([10, 11, 20, 21, 22])
    local = np.array(local)
    rank, value, first = expand_csr(off, u32(vals), local)
    want = [(k, v) for k, c in enumerate(local) for v in vals[off[c]:off[c + 1]]]
    assert list(zip(np.array(rank).tolist(), np.array(value).tolist())) == want
    assert first.tolist() == (np.cumsum(off[local + 1] - off[local]) - (off[local + 1] - off[local])).tolist()


def test_coarsened_start_cuts_trace_fewer_rays_same_accuracy():
    """Members merging sibling pairs of their start cut (their own bound within the
    threshold of the representative's total) trace fewer rays, and the image stays within
    the bound of the brute-force sum like none's."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=RES)
    params = dict(VPLS, env_vpls=0)
    bf = np.array(mi.load_dict({"type": "vpl", **params}).render(scene, seed=0, spp=1))
    on, i_on = _render(scene, "spatial", coarsen_start_cuts=True, **params)
    off, i_off = _render(scene, "spatial", **params)   # (the default)
    assert i_on.stats["spatial"]["coarsened_nodes"] > 0
    assert i_off.stats["spatial"]["coarsened_nodes"] == 0
    assert i_on.stats["shadow_rays"] < i_off.stats["shadow_rays"]
    e_on, e_off = _lit_rel(on, bf), _lit_rel(off, bf)
    assert np.percentile(e_on, 95) <= np.percentile(e_off, 95) + 0.005


@pytest.mark.parametrize("mode", ["none", "spatial", "sharing", "reconstruction"])
def test_one_light_of_each_kind(mode):
    """Trees of a single node (one point light, one directional light, one area VPL)."""
    scene = mi.load_dict({
        "type": "scene",
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(4),
                  "bsdf": {"type": "diffuse"}},
        "box": {"type": "cube", "to_world": mi.ScalarTransform4f().translate([0, 0, 1])
                .scale(0.5), "bsdf": {"type": "diffuse"}},
        "lamp": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, 3])
                 .scale(0.2) @ mi.ScalarTransform4f().rotate([1, 0, 0], 180),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 5.0}}},
        "bulb": {"type": "point", "position": [1.5, 1.5, 2.0], "intensity": 3.0},
        "sun": {"type": "directional", "direction": [0.3, 0.2, -1.0], "irradiance": 1.0},
        "sensor": {"type": "perspective", "fov": 60,
                   "to_world": mi.ScalarTransform4f().look_at([0, -6, 5], [0, 0, 0], [0, 0, 1]),
                   "film": {"type": "hdrfilm", "width": 24, "height": 16}},
    })
    params = {"area_vpls": 1, "indirect_vpls": 0}
    bf = np.array(mi.load_dict({"type": "vpl", **params}).render(scene, seed=0, spp=1))
    img, integ = _render(scene, mode, **params)
    assert integ.stats["vpls_by_kind"] == {"omni": 1, "oriented": 1, "directional": 1}
    if mode == "reconstruction":   # interpolates visibility between block corners
        assert np.isfinite(img).all() and abs(img.mean() / bf.mean() - 1) < 0.02
    else:                          # leaves are exact
        np.testing.assert_allclose(img, bf, rtol=1e-4, atol=1e-6)


def test_the_batching_contract_is_checked():
    """A strategy shades consecutive slices of what its order() returned, exactly once."""
    from lightcuts_mi.shading import CameraPass

    scene, pts = _points(res=(16, 16))
    integ = mi.load_dict({"type": "lightcuts", "coherence": "spatial", "area_vpls": 64})
    vpls = integ.vpls(scene)
    integ.begin_render(16, 16, 1)
    integ.begin_shading(scene, vpls, CameraPass([pts], None, 16, 16, 1))
    with pytest.raises(RuntimeError, match="only 0 of the last order"):
        integ.shade_points(scene, vpls, pts)          # no order() first
    ordered = integ.prepare_points(pts)
    integ.shade_points(scene, vpls, ordered.slice(0, 10))
    with pytest.raises(RuntimeError, match="were not shaded"):
        integ.prepare_points(pts)                     # the rest not shaded yet
    with pytest.raises(RuntimeError, match="only"):
        integ.shade_points(scene, vpls, ordered)      # more than is left


def test_grid_follows_the_shading_points_inside_a_sky_sphere():
    """A model inside an emissive sky sphere 20x its size (``scenes/sky_dome.xml``, issue 21):
    the grid spans the shading points, not the scene's box, and the cells of the model's
    points follow their pixel footprints, so spatial's shadow rays stay near none's on the
    same engine (measured at 96x54: 1.049x on the wavefront, where the grid over the
    scene's box gave 1.098x; 1.091x on the loop, whose cuts for none are 5% leaner: the
    members keep their representative's finer cut, docs/results.md, "Spatial on the loop
    engine"); measured with the members' coarsening of their start cuts, which undoes
    part of that: without it, the default, 1.105x on the wavefront and 1.115x on the loop)."""
    path = os.path.join(SCENES, "sky_dome.xml")
    lightcuts_scenes.ensure_for(path)
    scene = load_scene(path, res=(96, 54))
    bbox = scene.bbox()
    assert min(bbox.max[i] - bbox.min[i] for i in range(3)) > 150   # the sky sphere's box
    for engine, most in (("wavefront", 1.08), ("loop", 1.12)):
        _, i_none = _render(scene, "none", max_depth=2, cut_engine=engine)
        _, i_spat = _render(scene, "spatial", max_depth=2, cut_engine=engine,
                            coarsen_start_cuts=True)
        sp = i_spat.stats["spatial"]
        assert max(sp["grid_dims"]) == sp["grid_k"]
        assert sp["clusters"] > 100 and sp["points_per_cluster"] > 3
        assert i_spat.stats["shadow_rays"] <= most * i_none.stats["shadow_rays"], \
            (engine, i_spat.stats["shadow_rays"], i_none.stats["shadow_rays"])


def test_footprint_cells_are_finer_where_the_pixels_are_small():
    """:func:`footprints` is the distance to the neighbouring pixel's point, and a point's
    cell level follows it (powers of two, never coarser than the grid's)."""
    width = 4
    p = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.03, 0, 0],
                  [0, 8, 0], [8, 8, 0], [16, 8, 0], [24, 8, 0]], np.float64)
    fp = footprints(p, np.arange(8), width)
    assert fp[:3] == pytest.approx([0.01] * 3) and fp[4] == pytest.approx(8.0)
    g = Grid.over([0, 0, 0], [32, 32, 32], k=4)           # cells of 8
    lv = np.minimum(g.levels(fp), 0)
    assert lv[0] == -8                      # 0.01 ~ 8 / 2^10: the finest level, -8
    assert lv[4] == 0
    idx = g.cell_index(p, lv)
    lo, hi = g.cell_bounds(idx)
    assert np.all(lo <= p + 1e-9) and np.all(p <= hi + 1e-9)
    assert np.allclose(hi - lo, (8.0 * np.exp2(lv))[:, None])


def test_shared_start_is_the_start_entries(monkeypatch):
    """On the loop engine the members read their common cuts in place and coarsen them as
    they load them (a SharedStart): the image, rays and nodes of the start entries made
    and coarsened beforehand (``start_cuts``)."""
    from lightcuts_mi.coherence.spatial import SpatialCoherence

    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=RES)
    params = dict(VPLS, env_vpls=0, cut_engine="loop", coarsen_start_cuts=True)
    shared, i_shared = _render(scene, "spatial", **params)
    monkeypatch.setattr(SpatialCoherence, "shared_start", SpatialCoherence.start_cuts)
    entries, i_entries = _render(scene, "spatial", **params)
    sp = i_shared.stats["spatial"]
    assert sp["coarsened_nodes"] > 0 and sp["member_nodes"] > 0
    for k in ("shadow_rays", "nodes_evaluated"):
        assert i_shared.stats[k] == i_entries.stats[k], k
    assert sp["coarsened_nodes"] == i_entries.stats["spatial"]["coarsened_nodes"]
    np.testing.assert_allclose(shared, entries, rtol=1e-5, atol=1e-6)


def test_members_in_parts_give_the_same_image(monkeypatch):
    """A batch's members searched in parts of a few start entries each (the memory cap of
    the wavefront's expanded common cuts) give the image, rays and nodes of one search
    over all of them."""
    from lightcuts_mi.coherence.spatial import SpatialCoherence

    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=RES)
    params = dict(VPLS, env_vpls=0, cut_engine="wavefront")
    whole, i_whole = _render(scene, "spatial", **params)
    monkeypatch.setattr(SpatialCoherence, "MEMBER_START_ENTRIES", 5000)
    split, i_split = _render(scene, "spatial", **params)
    # (one members' search per batch of members without the cap: more than 3 per batch)
    searches = i_whole.stats["spatial"]["member_searches"]
    assert searches >= 1 and i_split.stats["spatial"]["member_searches"] > 3 * searches
    for k in ("shadow_rays", "nodes_evaluated"):
        assert i_split.stats[k] == i_whole.stats[k], k
    np.testing.assert_allclose(split, whole, rtol=1e-5, atol=1e-6)
