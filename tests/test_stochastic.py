"""The stochastic estimator: unbiased against the exact VPL sum, converging to the path
tracer over passes with fresh VPLs, and spatial clusters sharing one cut."""
import os

import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES
from lightcuts_mi.metrics import compare
from lightcuts_mi.reference import emitter_pixels, render_reference
from lightcuts_mi.scene_io import load_scene

RES = (32, 24)


@pytest.mark.parametrize("name, params", [
    ("cbox_area.xml", dict(area_vpls=512, indirect_vpls=1024)),   # with indirect VPLs
    ("glossy_delta.xml", dict(area_vpls=512)),                   # glossy lobes
])
@pytest.mark.parametrize("coherence", ["none", "spatial", "sharing"])
def test_stochastic_is_unbiased_against_the_vpl_sum(name, params, coherence):
    """The mean of N seeds against vpl on the same VPLs (fresh VPLs off) and the same camera
    samples (the same seeds): the image mean within 1%, the per-pixel error falling like
    1/sqrt(N) (the relMSE of the mean ~1/N of one frame's). Emitter leaves off: with them
    the estimate is of the emitters' own integral, not of the VPL sum."""
    scene = load_scene(os.path.join(SCENES, name), res=RES)
    # (direct light; the cbox's indirect VPLs: one bounce)
    common = dict(fresh_vpls=False, hide_emitters=True,
                  max_depth=3 if params.get("indirect_vpls") else 2, **params)
    vpl = mi.load_dict({"type": "vpl", **common})
    st = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                       "coherence": coherence,
                       "cut_size": 8, "emitter_leaves": False, **common})
    N = 12
    ref = np.array([np.array(vpl.render(scene, seed=s, spp=1)) for s in range(N)])
    est = np.array([np.array(st.render(scene, seed=s, spp=1)) for s in range(N)])
    d = est - ref
    assert abs(d.mean() / ref.mean()) < 0.01
    den = ref.mean(0) ** 2 + 1e-2 * ref.mean() ** 2
    one = np.mean([np.mean(d[s] ** 2 / den) for s in range(N)])
    many = np.mean(d.mean(0) ** 2 / den)
    assert one > 0 and many < 2.5 * one / N, (one, many)


def test_members_use_their_representatives_cut():
    """spatial + stochastic: the search runs once per cluster (representatives only), and
    every clustered point's cut size is its representative's."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(48, 48))
    st = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                       "coherence": "spatial",
                       "area_vpls": 512, "aovs": True, "fresh_vpls": False})
    st.render(scene, seed=0, spp=1)
    sp = st.stats["spatial"]
    assert sp["member_nodes"] == 0 and sp["member_rays"] == 0 and sp["rep_nodes"] > 0
    # the search's nodes are the representatives' (one per cluster) only
    assert st.stats["nodes_evaluated"] == sp["rep_nodes"]
    assert sp["shared_cut_entries"] >= st.stats["shading_points"]
    none = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                         "area_vpls": 512,
                         "fresh_vpls": False})
    none.render(scene, seed=0, spp=1)
    assert st.stats["nodes_evaluated"] < 0.5 * none.stats["nodes_evaluated"]


def test_clustered_points_get_the_common_cut_entries():
    from lightcuts_mi.coherence import SpatialCoherence
    from lightcuts_mi.shading import camera_pass

    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(24, 24))
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                          "coherence": "spatial", "area_vpls": 256})
    vpls = integ.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, 0)
    integ.begin_render(24, 24, 1)
    integ.begin_shading(scene, vpls, cam)
    sc = integ.strategy
    assert isinstance(sc, SpatialCoherence) and sc.light_sampler is not None
    pts = sc.order(cam.points[0])
    cuts = sc.common_cut_of
    assert cuts.size == pts.count and np.all(cuts >= 0)   # (every point shares a cut)
    start, _ = sc.start_cuts(cuts, pts, coarsen=False)
    for kind, (rank, node) in start.items():
        rank, node = np.array(rank), np.array(node)
        off, nodes = sc.common_cuts[kind]
        nodes = np.array(nodes)
        for k in range(0, pts.count, 37):         # a sample of the points
            c = cuts[k]
            assert np.array_equal(node[rank == k], nodes[off[c]:off[c + 1]])


@pytest.mark.parametrize("name, vpls, tol, fixed_worse", [("cbox_area.xml", 64, 0.01, False),
                                                          ("lights_sphere.xml", 4, 0.025, True)])
def test_passes_with_fresh_vpls_converge_to_the_path_tracer(name, vpls, tol, fixed_worse,
                                                            tmp_path):
    """Direct light, 32 passes of 1 spp: with fresh VPLs (the default) the image mean is
    that of path (max_depth 2) within noise, and (with 4 VPLs per lamp, where one set's
    own error shows) the error is well below that of one fixed VPL set reused by every
    pass. VPL leaves (emitter leaves off: with them direct light does not depend on the
    VPLs). Pixels that see an emitter are left out (``emitter_pixels``). ``cut_size`` 32:
    a set's error shows through the light samples' noise at 32 per point, not at the
    default 1.)"""
    path = os.path.join(SCENES, name)
    scene = load_scene(path, res=RES)
    ref, _ = render_reference(path, max_depth=2, spp=1024, res=RES, cache_dir=str(tmp_path),
                              hide_emitters=True)
    keep = ~emitter_pixels(scene)
    out = {}
    for fresh in (True, False):
        integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                              "coherence": "spatial", "area_vpls": vpls, "fresh_vpls": fresh,
                              "emitter_leaves": False, "hide_emitters": True,
                              "cut_size": 32})
        out[fresh] = compare(np.array(integ.render(scene, seed=0, spp=32)), ref, mask=keep,
                             with_flip=False)
    assert abs(out[True]["mean_bias"]) < tol, out[True]
    if fixed_worse:
        assert out[True]["relmse"] < 0.6 * out[False]["relmse"], out


@pytest.mark.parametrize("name, tol", [("lights_sphere.xml", 0.01),
                                       # the bulbs: -1.1%, -0.9%, -0.4% over seeds 0-2
                                       # (heavy-tailed; 20 spheres over a glossy plane: 0.1%)
                                       ("bulbs.xml", 0.015)])
def test_emitter_leaves_converge_to_the_path_tracer(name, tol, tmp_path):
    """A leaf that stands for its (small) emitter, sampled by the emitter: 32 passes
    of direct light have the image mean of path (max_depth 2) within ``tol``, and a lower
    relMSE than VPL leaves at the same spp. 8 VPLs per emitter: the VPLs only place the
    leaves' representatives. (``cut_size`` 32: ``tol`` was set at its noise; at the
    default 1 a camera sample is noisier, and unbiased: the bulbs at ``max_depth`` 3 gave
    +0.23% +- 1.04% over 8 seeds, 32 spp, against 8,192-spp ``path``.)"""
    path = os.path.join(SCENES, name)
    scene = load_scene(path, res=(48, 36))
    # (one pass: path pays Mitsuba's tracing of the 2,194 bulbs' calls once per call)
    ref, _ = render_reference(path, max_depth=2, spp=1024, res=(48, 36), spp_per_pass=1024,
                              cache_dir=str(tmp_path), hide_emitters=True)
    keep = ~emitter_pixels(scene)
    out = {}
    for leaves in (True, False):
        integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                              "coherence": "spatial", "area_vpls": 8, "emitter_leaves": leaves,
                              "hide_emitters": True, "cut_size": 32})
        out[leaves] = compare(np.array(integ.render(scene, seed=0, spp=32)), ref, mask=keep,
                              with_flip=False)
        # emitter leaves: one leaf per (small) emitter in place of its VPLs
        n = integ.trees["oriented"].n_lights
        assert (n == len(scene.emitters())) if leaves else (n == 8 * len(scene.emitters()))
    assert abs(out[True]["mean_bias"]) < tol, out[True]
    assert out[True]["relmse"] < 0.9 * out[False]["relmse"], out


def test_emitter_leaves_bound_their_emitter():
    """The widened leaves and their refitted ancestors contain the emitter's box and have
    whole-sphere cones; the other nodes keep theirs."""
    from lightcuts_mi.lighttree import build_light_tree, widen_leaves

    rng = np.random.default_rng(1)
    N = 64
    p = rng.uniform(-1, 1, (N, 3))
    n = rng.normal(size=(N, 3))
    t = build_light_tree("oriented", p, n, rng.uniform(0.1, 1, (N, 3)))
    leaves = np.arange(0, N, 3)
    lo, hi = p[leaves] - 0.2, p[leaves] + 0.1
    before = t.bmin.copy(), t.cos_half.copy()
    w = widen_leaves(t, leaves, lo, hi)
    assert np.all(w.bmin[leaves] <= lo + 1e-6) and np.all(w.bmax[leaves] >= hi - 1e-6)
    for leaf in leaves:                      # every ancestor holds the box, whole sphere
        a = leaf
        while a != t.root:
            a = t.parent[a]
            assert np.all(w.bmin[a] <= lo[leaves == leaf][0] + 1e-6)
            assert np.all(w.bmax[a] >= hi[leaves == leaf][0] - 1e-6)
            assert w.cos_half[a] == -1.0
    other = np.setdiff1d(np.arange(N), leaves)
    assert np.array_equal(w.cos_half[other], t.cos_half[other])
    assert np.array_equal(t.bmin, before[0]) and np.array_equal(t.cos_half, before[1])


def test_unknown_estimator_lists_the_accepted_values():
    with pytest.raises(Exception, match="estimator.*bounded, stochastic"):
        mi.load_dict({"type": "lightcuts", "estimator": "random"})
    with pytest.raises(Exception, match="coherence.*stochastic"):
        mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                      "coherence": "reconstruction"})


def _per_pass(d: dict):
    """A lightcuts integrator that shades every pass alone, as if its lights depended on
    the pass: its lights are never :attr:`pass_independent`."""
    from lightcuts_mi.integrators.lightcuts import LightcutsIntegrator

    class PerPass(LightcutsIntegrator):
        pass_independent = property(lambda self: False, lambda self, value: None)

    mi.register_integrator("lightcuts_per_pass", lambda props: PerPass(props))
    return mi.load_dict({**d, "type": "lightcuts_per_pass"})


@pytest.mark.parametrize("coherence", ["none", "spatial"])
def test_pass_independent_lights_shade_a_camera_group_together(coherence):
    """Emitter leaves only (the sphere lamps: every emitter small): the lights are the same
    in every pass, so a render shades its passes' points together, with the random numbers
    each pass would draw alone: with ``none`` (cuts per point) the image is the per-pass
    render's bit for bit (fixed VPLs: the same trees in both); with ``spatial`` (clusters
    of several passes' points) the image mean is the same within noise."""
    scene = load_scene(os.path.join(SCENES, "lights_sphere.xml"), res=RES)
    d = {"type": "lightcuts", "estimator": "stochastic", "max_depth": 2, "coherence": coherence,
         "area_vpls": 8, "hide_emitters": True, "fresh_vpls": False}
    together = mi.load_dict(d)
    a = np.array(together.render(scene, seed=5, spp=8))
    assert together.pass_independent
    alone = _per_pass(d)
    b = np.array(alone.render(scene, seed=5, spp=8))
    assert not alone.pass_independent
    if coherence == "none":
        assert np.array_equal(a, b)
        assert together.stats["shadow_rays"] == alone.stats["shadow_rays"]
    else:
        assert abs(a.mean() / b.mean() - 1) < 0.02, (a.mean(), b.mean())


def test_which_lights_are_pass_independent():
    """Pass-independent: emitter leaves and point/spot/directional emitters, or any lights
    with fresh VPLs off; not VPLs drawn per pass (indirect VPLs, the VPLs of large or
    environment emitters, the bounded estimator's direct VPLs with fresh VPLs)."""
    def flag(name, **p):
        scene = load_scene(os.path.join(SCENES, name), res=(8, 6))
        integ = mi.load_dict({"type": "lightcuts", "area_vpls": 8, **p})
        integ.render(scene, spp=1)
        return integ.pass_independent
    assert flag("lights_sphere.xml", estimator="stochastic")
    assert not flag("lights_sphere.xml", estimator="stochastic", indirect_vpls=256)
    assert not flag("lights_sphere.xml")                          # bounded: VPL leaves
    assert flag("lights_sphere.xml", fresh_vpls=False)
    # two points and a spot, direct light: no VPL drawn
    assert flag("point_spot.xml", max_depth=2)
    assert not flag("env_constant.xml", estimator="stochastic", env_leaves=False)  # its VPLs
    assert flag("env_constant.xml", estimator="stochastic")       # the environment: a leaf


@pytest.mark.parametrize("mis, leaves", [(True, 1), (False, 16)])
@pytest.mark.parametrize("name", ["env_spheres.xml", "courtyard.xml"])
def test_environment_leaves_converge_to_the_path_tracer(name, mis, leaves, tmp_path):
    """``env_leaves``: the environment is one leaf (with MIS; without, 16 leaves, each for
    1/16 of it), drawn by its own importance map: 64 passes have the image mean of path
    (max_depth 2) within 1% (measured -0.14% and -0.17% at 48x36 with 16 leaves), and the
    lights are pass-independent."""
    path = os.path.join(SCENES, name)
    scene = load_scene(path, res=RES)
    ref, _ = render_reference(path, max_depth=2, spp=2048, res=RES, spp_per_pass=2048,
                              cache_dir=str(tmp_path), hide_emitters=True)
    keep = ~emitter_pixels(scene)
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "max_depth": 2,
                          "coherence": "spatial",
                          "area_vpls": 64, "env_vpls": 256, "env_leaves": True,
                          "mis": mis, "hide_emitters": True})
    out = compare(np.array(integ.render(scene, seed=0, spp=64)), ref, mask=keep, with_flip=False)
    assert integ.trees["directional"].n_lights == leaves and integ.pass_independent
    assert abs(out["mean_bias"]) < 0.01, out
