"""MIS with BSDF samples and path-traced indirect light (``indirect="paths"``).

The BSDF side's weight of an emitter leaf uses the probability that the point's cut draws
that leaf (``leaf_probability``); the light side's uses the probability its descent drew
it with. The weights sum to 1 only if the two are the same number: checked directly, and
through the images (unbiased against Mitsuba's ``path``)."""
import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import lightcuts_scenes
from conftest import SCENES, mean_and_error
from lightcuts_mi.metrics import compare
from lightcuts_mi.reference import emitter_pixels, render_reference
from lightcuts_mi.scene_io import load_scene

RES = (32, 24)


def test_mis_weights_of_both_sides_sum_to_one():
    from lightcuts_mi.stochastic import mis_weight
    rng = np.random.default_rng(1)
    a = mi.Float(rng.exponential(size=1000) * rng.choice([1e-4, 1, 1e4], 1000))
    b = mi.Float(rng.exponential(size=1000))
    for h in ("balance", "power"):
        s = np.array(mis_weight(a, b, h) + mis_weight(b, a, h))
        assert np.allclose(s, 1, atol=1e-6), h
    assert np.array(mis_weight(mi.Float(0), mi.Float(0)))[0] == 0


def _bulbs_light_sampler(cut_size=8):
    lightcuts_scenes.ensure_for(os.path.join(SCENES, "bulbs.xml"))   # (meshes on demand)
    scene = load_scene(os.path.join(SCENES, "bulbs.xml"), res=(24, 18))
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "cut_size": cut_size,
                          "area_vpls": 16})
    integ.render(scene, spp=1)
    from lightcuts_mi.shading import camera_pass
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 6, False)
    pts = cam.points[0]
    integ.begin_shading(scene, integ.vpls(scene), cam)
    res = integ.search.search(pts, keep_cuts=True)
    sampler = integ.strategy.light_sampler
    return integ, sampler, pts, res


def test_leaf_probability_is_the_descents_probability():
    """For every light the descent draws below a cut node, ``leaf_probability`` of the
    point's cut gives the same probability (so the light side's and the BSDF side's MIS
    weights of one direction sum to 1); over all the leaves of one point they sum to its
    cut size (each cut node draws one light)."""
    integ, sampler, pts, res = _bulbs_light_sampler()
    assert sampler.bsdf_mis and "oriented" in sampler.leaf_of_emitter
    e = res.cuts["oriented"]
    tree = integ.search.trees["oriented"]
    pdata = integ.search.point_data(pts)
    seed = dr.gather(mi.UInt32, pts.pixel, e.point) * 0x9E3779B1 + e.node
    light, pdf = sampler.descend(tree, pdata, e.point, e.node, seed, mi.UInt32(12345))
    # the point's query: the light its first entry drew
    first = np.full(pts.count, -1, np.int64)
    ep, lt = np.asarray(e.point), np.asarray(light)
    first[ep[::-1]] = np.arange(ep.size)[::-1]
    has = first >= 0
    leaf = np.where(has, lt[np.maximum(first, 0)], 0).astype(np.uint32)
    p = sampler.leaf_probability("oriented", pdata, (e.point, e.node), mi.UInt32(leaf),
                                 mi.Bool(has), pts.count)
    got = np.asarray(p)[has]
    want = np.asarray(pdf)[first[has]]
    assert np.allclose(got, want, rtol=1e-6), np.abs(got / want - 1).max()
    # the sum over all leaves of point 0 is its cut size
    n = tree.n_lights
    pt0 = int(ep[0])
    sel = np.flatnonzero(ep == pt0)
    p0 = pts.take(mi.UInt32(np.full(n, pt0, np.uint32)))
    pd0 = integ.search.point_data(p0)
    # every leaf as its own query point (the same shading point n times)
    sub = (mi.UInt32(np.repeat(np.arange(n), sel.size)),
           mi.UInt32(np.tile(np.asarray(e.node)[sel], n)))
    tot = sampler.leaf_probability("oriented", pd0, sub, mi.UInt32(np.arange(n)),
                                   mi.Bool(np.ones(n, bool)), n)
    assert abs(float(np.sum(np.asarray(tot))) - sel.size) < 1e-3 * sel.size


def _mean_bias(name, params, max_depth, spp, ref_spp=2048, res=RES, tmp_path=None):
    path = os.path.join(SCENES, name)
    lightcuts_scenes.ensure_for(path)     # (generated scenes' meshes, on demand)
    scene = load_scene(path, res=res)
    # the reference in two halves of other seeds: its own noise is in the standard error
    # (over six seeds the mean of a 2,048 spp reference of the bulbs spreads by 0.3%,
    # against the lightcuts images' standard error of 0.5% at 32 spp)
    refs = [render_reference(path, max_depth=max_depth, spp=ref_spp // 2, res=res,
                             spp_per_pass=ref_spp // 2, cache_dir=str(tmp_path),
                             hide_emitters=True, seed=s)[0] for s in (0, 1)]
    ref = 0.5 * (refs[0] + refs[1])
    keep = ~emitter_pixels(scene)
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "hide_emitters": True,
                          "max_depth": max_depth, **params})
    imgs = [np.array(integ.render(scene, seed=s, spp=spp)) for s in range(2)]
    outs = [compare(i, ref, mask=keep, with_flip=False) for i in imgs]
    both = compare(0.5 * (imgs[0] + imgs[1]), ref, mask=keep, with_flip=False)
    m, se = mean_and_error(*(np.asarray(i)[..., :3][keep] for i in imgs))
    m_ref, se_ref = mean_and_error(*(r[..., :3][keep] for r in refs))
    both["mean_se"] = np.hypot(se / max(m, 1e-12), se_ref / max(m_ref, 1e-12))  # (relative)
    return outs, both, integ


@pytest.mark.parametrize("name, params, depth", [
    ("cbox_area.xml", dict(area_vpls=256), 3),           # indirect light, a big area light
    ("cbox_area.xml", dict(area_vpls=256), -1),          # every bounce (Russian roulette)
    ("glossy_delta.xml", dict(area_vpls=256), 3),        # glossy lobes, glass and mirrors
    ("env_spheres.xml", dict(env_vpls=64), 3),           # an environment map, one leaf
    ("bulbs.xml", dict(area_vpls=16, cut_size=32), 3),   # 2,194 emitter leaves with MIS,
                                                         # chrome and glossy lobes (the
                                                         # tolerance at cut_size 32's noise)
])
def test_paths_converge_to_the_path_tracer(name, params, depth, tmp_path):
    """``indirect="paths"``: the image mean within 1% of ``path``'s of the same
    ``max_depth`` (within its noise), and the per-pixel error of two seeds' mean about half of one seed's
    (error falling like 1/sqrt(N), where the reference's own noise allows)."""
    outs, both, integ = _mean_bias(name, dict(params, indirect="paths", max_depth=depth),
                                   depth, 32, tmp_path=tmp_path)
    # the two seeds' mean within 1%, or within 4 of its standard errors where the image
    # is noisier (measured: glossy_delta 1-1.6% per seed at 32 spp; the bulbs' chrome and
    # glossy lobes -2.2% to +3.1% per seed, both engines). The standard error is the
    # pixels' own (conftest.mean_and_error), the image's and the reference's combined
    # (without the reference's, the bulbs sat at -1.98% against a gate of 2.07%, and a
    # heap that breaks ties otherwise put them outside it); the film's filter spreads a sample over
    # neighbouring pixels, so it is ~1.5x below the seeds' spread (measured on the bulbs
    # over 8 seeds: 0.5-0.74% against 0.92-1.09%): 4 of it are ~2.6 true errors
    b = [o["mean_bias"] for o in outs]
    se = both["mean_se"]
    assert abs(both["mean_bias"]) < max(0.01, 4 * se), (name, depth, b, se)
    one = np.mean([o["relmse"] for o in outs])
    assert both["relmse"] < 0.7 * one, (both["relmse"], one)
    assert integ.stats["indirect"] == "paths" and integ.stats["max_depth"] == depth


def test_mis_direct_light_converges_on_glossy_many_lights(tmp_path):
    """Direct light (``max_depth`` 2) with MIS, balance and power heuristics, on the bulb
    street (chrome, glossy and diffuse surfaces): the image mean of two seeds within 1% of
    ``path``'s (hidden bulbs seen through, as ``path`` sees them: rendered black they put
    the mean 1.26% low), and within 0.5% of light sampling alone (MIS adds no bias)."""
    # (cut_size 32: the 1% was set at its noise; the default 1 is noisier per sample)
    _, alone, _ = _mean_bias("bulbs.xml", dict(area_vpls=16, mis=False, cut_size=32), 2, 32,
                             tmp_path=tmp_path)
    for h in ("balance", "power"):
        _, both, integ = _mean_bias("bulbs.xml", dict(area_vpls=16, mis_heuristic=h,
                                                      cut_size=32), 2, 32, tmp_path=tmp_path)
        assert integ.strategy.light_sampler.bsdf_mis
        assert abs(both["mean_bias"]) < 0.01, (h, both["mean_bias"])
        assert abs(both["mean_bias"] - alone["mean_bias"]) < 0.005, \
            (h, both["mean_bias"], alone["mean_bias"])


@pytest.mark.parametrize("params, what", [
    ({"max_depth": 0}, "max_depth"), ({"max_depth": -2}, "max_depth"),
    ({"indirect": "paths", "estimator": "bounded"}, "estimator"),
    ({"indirect": "paths", "estimator": "stochastic", "indirect_vpls": 64}, "indirect_vpls"),
    ({"indirect": "photons"}, "indirect"), ({"mis_heuristic": "max"}, "mis_heuristic"),
])
def test_bad_parameters_name_themselves(params, what):
    with pytest.raises(Exception) as e:
        mi.load_dict({"type": "lightcuts", **params})
    assert what in str(e.value)
