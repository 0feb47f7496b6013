"""Lightcuts against the brute-force sum over the same VPLs."""
import os

import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENE_VPLS, SCENES, cbox
from lightcuts_mi.cutsearch import CutSearch
from lightcuts_mi.scene_io import load_scene
from lightcuts_mi.shading import camera_pass

RES = (32, 32)


def _same_points(path, threshold=0.02, max_cut=1000, res=RES, **vpl_params):
    """Lightcut and brute-force radiance at the same shading points with the same VPLs."""
    scene = load_scene(path, res=res)
    lc = mi.load_dict({"type": "lightcuts", "error_threshold": threshold,
                       "max_cut_size": max_cut, **vpl_params})
    bf = mi.load_dict({"type": "vpl", **vpl_params})
    vpls = lc.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 6)
    search = CutSearch(scene, lc.trees, lc.materials, threshold, max_cut)
    out = []
    bf.begin_shading(scene, vpls, cam)
    for pts in cam.points:
        res_lc = search.search(pts)
        L_bf = bf.shade_points(scene, vpls, pts)
        out.append((np.array(res_lc.radiance).mean(0), np.array(L_bf).mean(0),
                    np.array(res_lc.bound), np.array(res_lc.cut_size)))
    cat = lambda i: np.concatenate([o[i] for o in out])  # noqa: E731
    return cat(0), cat(1), cat(2), cat(3), vpls


@pytest.mark.parametrize("name", sorted(SCENE_VPLS))
def test_lightcut_error_within_threshold_and_bound(name):
    lc, bf, bound, size, vpls = _same_points(os.path.join(SCENES, name), **SCENE_VPLS[name])
    lit = bf > 1e-3 * bf.mean()
    rel = np.abs(lc - bf)[lit] / bf[lit]
    # the error never exceeds the cut's summed error bound (conservative bounds)
    assert np.all(np.abs(lc - bf) <= bound * (1 + 1e-3) + 1e-5 * bf.max()), \
        np.max(np.abs(lc - bf) - bound)
    # Measured (32x32, 2% threshold): 95% of the lit points are within 2x the threshold on
    # every scene (0.975-0.999), the mean error is 1.0-1.9%; within 1x: 55-88% (each node's
    # bound is 2% of the total, so a cut's error exceeds 2% where nodes err the same way,
    # typically partially occluded clusters). Gated just below what was measured.
    assert rel.mean() < 0.022, rel.mean()
    assert np.mean(rel <= 0.04) >= 0.95, np.mean(rel <= 0.04)
    assert np.mean(rel <= 0.02) >= 0.5, np.mean(rel <= 0.02)
    assert size.max() <= 1000
    assert size.mean() < 0.5 * vpls.total  # it is a cut, not the brute-force sum


def test_zero_threshold_is_the_brute_force_sum():
    lc, bf, bound, size, vpls = _same_points(os.path.join(SCENES, "glossy_delta.xml"),
                                             threshold=0.0, max_cut=100000, res=(16, 16),
                                             area_vpls=256, indirect_vpls=256)
    np.testing.assert_allclose(lc, bf, rtol=1e-4, atol=1e-6 * bf.max())


def test_max_cut_size_is_respected():
    _, _, _, size, _ = _same_points(os.path.join(SCENES, "cbox_area.xml"), max_cut=40,
                                    res=(16, 16), area_vpls=1024, indirect_vpls=1024)
    assert size.max() <= 40 and size.max() >= 30


def test_render_statistics_and_aovs():
    scene = load_scene(cbox(), res=(24, 24))
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": 512, "indirect_vpls": 1024,
                          "aovs": True})
    img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1))
    s = integ.stats
    assert img.shape == (24, 24, 6) and np.isfinite(img).all() and img.mean() > 0  # RGB + 3 AOVs
    for k in ("tree_build_s", "avg_cut_size", "max_cut_size_seen", "nodes_evaluated",
              "shadow_rays", "shadow_rays_reused", "vpls_total", "time_total_s",
              "time_shading_s", "time_vpls_s", "time_camera_s"):
        assert k in s, k
    assert 1 <= s["avg_cut_size"] <= s["max_cut_size_seen"] <= 1000
    assert s["shadow_rays"] + s["shadow_rays_reused"] <= s["nodes_evaluated"]
    assert s["shadow_rays_reused"] > 0
    cut = integ.aov_images["cut_size"]
    assert cut.shape == (24, 24) and cut.max() <= 1000 and cut.mean() > 1


@pytest.mark.parametrize("params, match", [
    ({"coherence": "bogus"}, "coherence.*none"),
    ({"error_threshold": -0.1}, "error_threshold"),
    ({"max_cut_size": 0}, "max_cut_size"),
])
def test_bad_parameters_are_named(params, match):
    with pytest.raises(Exception, match=match):
        mi.load_dict({"type": "lightcuts", **params})


def test_progress_reports_every_phase():
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(16, 16))
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": 64})
    seen = []
    integ.progress = lambda phase, done, total: seen.append((phase, done, total))
    integ.render(scene, seed=0, spp=1)
    phases = [p for p, _, _ in seen]
    assert phases[0] == "VPLs and light trees" and "camera pass" in phases
    last = [s for s in seen if s[0] == "shading"][-1]
    assert last[1] == last[2] == integ.stats["shading_points"]


@pytest.mark.parametrize("coherence", ["none", "spatial"])
def test_points_at_max_cut_size_are_counted_and_warned_about(coherence):
    """A cut stopped by max_cut_size does not meet the error threshold: say so."""
    import warnings

    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(16, 16))
    params = dict(type="lightcuts", coherence=coherence, area_vpls=1024, indirect_vpls=1024)
    with pytest.warns(UserWarning, match="max_cut_size=8"):
        small = mi.load_dict({**params, "max_cut_size": 8})
        small.render(scene, seed=0, spp=1)
    assert small.stats["cut_limited_points"] > 0.5 * 16 * 16
    assert small.stats["max_cut_size_seen"] <= 8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        full = mi.load_dict(params)
        full.render(scene, seed=0, spp=1)
    # points on the light's own plane reach any max_cut_size (their bound is infinite)
    assert full.stats["cut_limited_points"] < 0.1 * 16 * 16


@pytest.mark.parametrize("name", ["cbox_area.xml", "glossy_delta.xml", "courtyard.xml"])
def test_total_error_bound_holds_per_point_and_per_pixel(name):
    """error_bound="total": every point whose cut did not stop at max_cut_size has its
    cut's bounds summing to at most error_threshold times its total, and the pixels are
    within the threshold of the brute-force sum (the node rule gives no such guarantee)."""
    from lightcuts_mi.shading import camera_pass

    scene = load_scene(os.path.join(SCENES, name), res=(24, 18))
    params = dict(area_vpls=512, env_vpls=256, indirect_vpls=1024, max_cut_size=4000)
    integ = mi.load_dict({"type": "lightcuts", "error_bound": "total", **params})
    vpls = integ.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 6)
    integ.begin_shading(scene, vpls, cam)
    pts = cam.points[0]
    res = integ.search.search(pts)
    bound, total = np.array(res.bound), np.array(res.radiance_mean())
    assert res.counters["limited_points"] == 0
    assert np.all(bound <= 0.02 * total * (1 + 1e-4) + 1e-12)
    ref = mi.load_dict({"type": "lightcuts", "error_threshold": 0.0, "max_cut_size": 100000,
                        **{k: v for k, v in params.items() if k != "max_cut_size"}})
    rv = ref.vpls(scene)
    ref.begin_shading(scene, rv, cam)
    exact = np.array(ref.search.search(pts).radiance).reshape(3, -1).mean(0)
    lit = exact > 1e-6 * exact.max()
    rel = np.abs(total - exact)[lit] / exact[lit]
    assert rel.max() <= 0.02 * (1 + 1e-3)
    # the node rule on the same points: cheaper, no per-point guarantee
    node = mi.load_dict({"type": "lightcuts", **params})
    node.vpls(scene)
    node.begin_shading(scene, vpls, cam)
    rn = node.search.search(pts)
    assert np.array(rn.cut_size).mean() < np.array(res.cut_size).mean()


def test_unknown_error_bound_lists_the_accepted_values():
    with pytest.raises(Exception, match="error_bound.*node, total"):
        mi.load_dict({"type": "lightcuts", "error_bound": "pixel"})
    with pytest.raises(Exception, match="error_bound.*reconstruction"):
        mi.load_dict({"type": "lightcuts", "error_bound": "total", "coherence": "reconstruction"})


def test_time_rays_measures_the_rays_alone_and_changes_nothing():
    """``time_rays``: the shadow rays' own time is a part of the shading time, and the image
    and counters are those of the render without the clock (the wavefront's: the loop
    engine's rays cannot be clocked alone, a clocked render uses the wavefront)."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(24, 18))
    a = mi.load_dict({"type": "lightcuts", "area_vpls": 256, "cut_engine": "wavefront"})
    b = mi.load_dict({"type": "lightcuts", "area_vpls": 256, "time_rays": True})
    ia, ib = (np.array(mi.render(scene, integrator=i, spp=1, seed=0)) for i in (a, b))
    assert np.array_equal(ia, ib)
    assert a.stats["shadow_rays"] == b.stats["shadow_rays"] > 0
    assert "time_rays_s" not in a.stats
    assert 0 < b.stats["time_rays_s"] < b.stats["time_shading_s"]
