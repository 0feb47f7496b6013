"""The brute-force ``vpl`` integrator against Mitsuba's own path tracer.

"Within noise" is made concrete by rendering a path-traced image at the *same* spp as the
VPL image: both then share the pixel-sampling (edge) noise, and the VPL image must be at
least as close to a high-spp reference as that path-traced image is. The image means must
agree (no bias) within a tolerance set by measurement.
"""
import os

import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES, cbox
from lightcuts_mi.metrics import compare
from lightcuts_mi.reference import path_max_depth, render_reference
from lightcuts_mi.scene_io import load_scene

RES = (40, 40)
SPP = 8


def _render(scene, **params):
    integ = mi.load_dict({"type": "vpl", **params})
    img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=SPP))
    return img, integ


def _delta_mask(scene):
    """Pixels whose primary hit is a delta-only BSDF (mirror, glass): a max_depth=2 path
    reference cannot see what the camera pass finds through them."""
    w, h = RES
    y, x = np.mgrid[0:h, 0:w]
    pos = mi.Point2f(mi.Float((x.ravel() + 0.5) / w), mi.Float((y.ravel() + 0.5) / h))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    flags = si.bsdf(ray).flags()
    delta_only = si.is_valid() & ~mi.has_flag(flags, mi.BSDFFlags.Smooth)
    return np.array(delta_only).reshape(h, w)


CASES = {  # scene -> VPL parameters; "mixed delta": mask the delta-only pixels
    "cbox_area.xml": dict(area_vpls=2048),
    "env_spheres.xml": dict(env_vpls=2048),
    "env_constant.xml": dict(env_vpls=1024),
    "point_spot.xml": dict(),
    "glossy_delta.xml": dict(area_vpls=2048),
}


@pytest.fixture(scope="module")
def refcache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("refcache"))


@pytest.mark.parametrize("name", sorted(CASES))
def test_direct_lighting_matches_path_tracer(name, refcache):
    path = os.path.join(SCENES, name)
    scene = load_scene(path, res=RES)
    # emitters hidden on both sides: at 8 spp the pixels on a seen emitter's edge would
    # dominate the mean (its bias moves by +-3% from one camera seed to the next)
    img, integ = _render(scene, hide_emitters=True, max_depth=2, **CASES[name])
    ref, _ = render_reference(path, max_depth=2, spp=1024, res=RES, cache_dir=refcache,
                              hide_emitters=True)
    same_spp, _ = render_reference(path, max_depth=2, spp=SPP, spp_per_pass=SPP, res=RES,
                                   seed=7, cache_dir=refcache, hide_emitters=True)
    mask = ~_delta_mask(scene)
    m_vpl = compare(img, ref, mask=mask, with_flip=False)
    m_pt = compare(same_spp, ref, mask=mask, with_flip=False)
    assert abs(m_vpl["mean_bias"]) < 0.02, m_vpl
    assert m_vpl["mean_rel_err"] <= 1.1 * m_pt["mean_rel_err"] + 0.01, (m_vpl, m_pt)
    s = integ.stats
    assert s["vpls_total"] == sum(s["vpls_by_kind"].values()) > 0
    assert s["shadow_rays"] > 0 and s["time_total_s"] > 0
    for k in ("time_vpls_s", "time_camera_s", "time_shading_s"):
        assert s[k] >= 0


def test_shared_cbox_with_indirect_vpls_matches_one_bounce_path_tracing(refcache):
    """Indirect VPLs: unclamped they match path tracing with one more bounce (max_depth 3)
    within noise; the clamp only darkens (its bias is the reported difference). Directly
    seen emitters are hidden on both sides: at 8 spp their edge pixels dominate the mean."""
    scene = load_scene(cbox(), res=RES)
    ref, _ = render_reference(cbox(), max_depth=path_max_depth(1), spp=1024, res=RES,
                              cache_dir=refcache, hide_emitters=True)
    common = dict(area_vpls=1024, hide_emitters=True)
    direct, _ = _render(scene, max_depth=2, **common)
    free, _ = _render(scene, indirect_vpls=20000, indirect_clamp=0.0, max_depth=3, **common)
    clamped, integ = _render(scene, indirect_vpls=20000, indirect_clamp=0.05, max_depth=3,
                             **common)
    mean = lambda a: float(a.mean())  # noqa: E731
    assert mean(direct) < 0.8 * mean(ref)  # indirect light matters in the Cornell box
    assert abs(mean(free) / mean(ref) - 1) < 0.02
    assert mean(clamped) <= mean(free) * 1.001
    assert abs(mean(clamped) / mean(ref) - 1) < 0.08
    assert integ.stats["vpls_by_source"]["indirect"] > 15000
    assert np.isfinite(integ.stats["indirect_clamp_g"])


def test_same_seed_same_image():
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(24, 24))
    a, _ = _render(scene, area_vpls=256, indirect_vpls=256, vpl_seed=5)
    b, _ = _render(scene, area_vpls=256, indirect_vpls=256, vpl_seed=5)
    c, _ = _render(scene, area_vpls=256, indirect_vpls=256, vpl_seed=6)
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
    assert not np.allclose(a, c, rtol=1e-6, atol=1e-7)


def test_spp_jitters_pixels():
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(24, 24))
    integ = mi.load_dict({"type": "vpl", "area_vpls": 64})
    one = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1))
    four = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=4))
    assert integ.stats["spp"] == 4 and integ.stats["shading_points"] > 3 * 24 * 24
    assert not np.allclose(one, four)


@pytest.mark.parametrize("params, match", [
    ({"area_vpls": -1}, "area_vpls"),
    ({"indirect_vpls": -5}, "indirect_vpls"),
    ({"indirect_clamp": -0.1}, "indirect_clamp"),
    ({"max_delta_depth": -1}, "max_delta_depth"),
])
def test_bad_parameters_are_named(params, match):
    with pytest.raises(Exception, match=match):
        mi.load_dict({"type": "vpl", **params})


def test_unknown_parameter_is_refused():
    with pytest.raises(Exception, match="area_vlps"):
        mi.load_dict({"type": "vpl", "area_vlps": 16})


def test_scene_without_emitters_is_refused():
    scene = mi.load_dict({"type": "scene", "s": {"type": "sphere"},
                          "cam": {"type": "perspective", "film": {"type": "hdrfilm", "width": 8,
                                                                  "height": 8}}})
    integ = mi.load_dict({"type": "vpl"})
    with pytest.raises(ValueError, match="no emitters"):
        integ.render(scene, scene.sensors()[0])
