"""Defaults that render what ``path`` renders: ``max_depth`` and ``hide_emitters`` with
``path``'s meaning in both integrators, indirect light on by default (indirect VPLs chosen
from the image size, or path tracing with the stochastic estimator)."""
import os

import mitsuba as mi
import numpy as np
import pytest

import lightcuts_scenes
from conftest import SCENES, shared_scene
from lightcuts_mi.metrics import compare
from lightcuts_mi.reference import emitter_pixels, render_reference
from lightcuts_mi.scene_io import load_scene
from lightcuts_mi.vpls import VPLOptions

RES = (32, 24)


#: scene -> (resolution, the bound on the bounded default's mean bias against ``path``,
#: the stochastic estimator's spp: the sun patches make the living room noisy, the Room's
#: small lamps its 16-spp means spread by 1.5% from seed to seed)
MEAN_BIAS = {"room.xml": (RES, 0.02, 64), "cbox_area.xml": (RES, 0.02, 16),
             "lights_sphere.xml": (RES, 0.02, 16), "living-room": ((48, 27), 0.04, 128)}


@pytest.mark.parametrize("name", sorted(MEAN_BIAS))
@pytest.mark.parametrize("depth", [3, 5])
def test_default_image_mean_is_paths(name, depth, tmp_path):
    """The default ``lightcuts`` (bounded, indirect VPLs chosen for the image) and the
    stochastic estimator (path-traced indirect light) with only ``max_depth`` given: the
    image mean within 2% of ``path``'s of the same ``max_depth`` (measured at 48x36: -0.1%
    to -1.7% bounded, the indirect clamp's bias; -0.5% to +0.2% stochastic). The living
    room (lit through its windows, the light of its sun patches bounced) within its
    indirect clamp's bias, which docs/results.md measures: 4% (the stochastic estimator is held
    to 2% there too)."""
    res, bound, stochastic_spp = MEAN_BIAS[name]
    if name == "living-room":
        path = shared_scene("living-room", "scene_mi3.xml")
    else:
        path = os.path.join(SCENES, name)
        lightcuts_scenes.ensure_for(path)     # (the Room's meshes are generated on demand)
    scene = load_scene(path, res=res)
    ref, _ = render_reference(path, max_depth=depth, spp=2048, res=res, spp_per_pass=2048,
                              cache_dir=str(tmp_path), hide_emitters=True)
    keep = ~emitter_pixels(scene)
    for params, spp in (({"estimator": "bounded"}, 4),
                        ({"estimator": "stochastic"}, stochastic_spp)):
        integ = mi.load_dict({"type": "lightcuts", "max_depth": depth, "hide_emitters": True,
                              **params})
        out = compare(np.array(integ.render(scene, seed=1, spp=spp)), ref, mask=keep,
                      with_flip=False)
        print(name, depth, params, round(out["mean_bias"], 4))
        stochastic = params["estimator"] == "stochastic"
        assert abs(out["mean_bias"]) < (0.02 if stochastic else bound), \
            (name, depth, params, out["mean_bias"])
        s = integ.stats
        assert s["max_depth"] == depth and s["indirect_vpls_auto"]
        if stochastic:
            assert s["indirect"] == "paths" and s["indirect_vpls"] == 0
        else:
            assert s["indirect_vpls"] == VPLOptions.auto_indirect_vpls(res[0] * res[1])
            assert s["indirect_depth"] == depth - 2


@pytest.mark.parametrize("params", [{"estimator": "bounded"}, {"estimator": "stochastic"}])
def test_max_depth_2_is_the_direct_only_render(params):
    """``max_depth=2`` gives the image of ``indirect_vpls=0`` (direct light only), bit for
    bit; the default (-1) gives more light."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=RES)
    direct = dict(params, indirect="vpls") if params["estimator"] == "stochastic" else params
    imgs = {}
    for label, p in (("depth2", dict(params, max_depth=2)),
                     ("direct", dict(direct, indirect_vpls=0)), ("default", dict(params))):
        integ = mi.load_dict({"type": "lightcuts", "area_vpls": 64, **p})
        imgs[label] = np.array(integ.render(scene, seed=2, spp=2))
    assert np.array_equal(imgs["depth2"], imgs["direct"])
    assert imgs["default"].mean() > 1.1 * imgs["direct"].mean()


@pytest.mark.parametrize("params, spp, ran", [
    ({}, 1, "bounded"), ({}, 2, "stochastic"), ({"indirect": "paths"}, 1, "stochastic"),
    ({"coherence": "spatial"}, 2, "bounded"), ({"error_bound": "total"}, 2, "bounded"),
    ({"estimator": "bounded"}, 2, "bounded")])
def test_auto_estimator_is_stochastic_with_several_samples(params, spp, ran):
    """``estimator="auto"`` (the default) renders one sample per pixel with the bounded
    estimate and several (coherence ``none``) with the stochastic one: the very image of
    ``estimator="stochastic"`` with the same parameters, its statistics and AOVs."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(16, 12))
    base = {"type": "lightcuts", "area_vpls": 64, "aovs": True}
    auto = mi.load_dict({**base, **params})
    img = np.array(auto.render(scene, seed=3, spp=spp))
    assert auto.stats["estimator"] == ran and auto.stats["spp"] == spp
    assert img.shape[2] == 3 + len(auto.AOVS) and set(auto.aov_images) == set(auto.AOVS)
    assert auto.last_vpls is not None and auto.last_vpls.total == auto.stats["vpls_total"]
    same = mi.load_dict({**base, **params, "estimator": ran})
    assert np.array_equal(img, np.array(same.render(scene, seed=3, spp=spp)))
    if ran == "stochastic" and not params:
        assert auto.stats["indirect"] == "paths"   # (the stochastic estimator's default)


@pytest.mark.parametrize("integrator", ["lightcuts", "vpl"])
@pytest.mark.parametrize("value", [0, -2])
def test_bad_max_depth_is_one_clear_error(integrator, value):
    with pytest.raises(Exception) as e:
        mi.load_dict({"type": integrator, "max_depth": value})
    msg = str(e.value)
    assert "max_depth" in msg and "-1" in msg and str(value) in msg


def test_explicit_indirect_vpls_with_direct_only_depth_is_an_error():
    with pytest.raises(Exception) as e:
        mi.load_dict({"type": "vpl", "indirect_vpls": 1024, "max_depth": 2})
    assert "indirect_depth" in str(e.value) and "max_depth" in str(e.value)


def test_hidden_emitters_are_seen_through_as_paths():
    """``hide_emitters``: a camera ray goes on through the area emitters it meets (as
    Mitsuba 3.9's ``path``), so the bulb street's points behind its 2,000 bulbs are lit
    surfaces, not black ones: no camera point is on an emitter, and the rays that met a
    bulb give points behind it."""
    from lightcuts_mi.shading import camera_pass

    path = os.path.join(SCENES, "bulbs.xml")
    lightcuts_scenes.ensure_for(path)
    scene = load_scene(path, res=RES)
    shown, hidden = (camera_pass(scene, scene.sensors()[0], 1, 1, 0, emitters)
                     for emitters in (True, False))
    on_emitter = lambda cam: sum(int(np.count_nonzero(np.array(p.si.shape.is_emitter())))  # noqa: E731
                                 for p in cam.points)
    count = lambda cam: sum(p.count for p in cam.points)  # noqa: E731
    assert on_emitter(shown) >= 8 and on_emitter(hidden) == 0    # (16 bulbs' points)
    assert count(hidden) > count(shown) - on_emitter(shown)       # (the wall behind them)


def test_hidden_emitters_image_mean_is_paths_with_every_pixel(tmp_path):
    """The bulb street with ``hide_emitters`` (bulbs seen in 16 of its 32x24 pixels, the
    wall right behind them bright), direct light, every pixel counted: the stochastic estimator's mean within 2.5% of ``path``'s
    (measured +0.3% and +2.4% for two seeds at 64 spp: the wall right behind a bulb is
    noisy), where rendering the hidden bulbs as black surfaces measured -7.8%."""
    path = os.path.join(SCENES, "bulbs.xml")
    lightcuts_scenes.ensure_for(path)
    scene = load_scene(path, res=RES)
    ref, _ = render_reference(path, max_depth=2, spp=4096, res=RES, spp_per_pass=4096,
                              cache_dir=str(tmp_path), hide_emitters=True)
    integ = mi.load_dict({"type": "lightcuts", "max_depth": 2, "hide_emitters": True,
                          "area_vpls": 16, "estimator": "stochastic"})
    img = np.mean([np.array(integ.render(scene, seed=s, spp=64)) for s in range(2)], axis=0)
    bias = compare(img, ref, with_flip=False)["mean_bias"]
    assert abs(bias) < 0.025, bias
