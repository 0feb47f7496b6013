"""The path loop (``stochastic_engine="loop"``, the default stochastic render with coherence
``none``): the wavefront's image mean within noise on the project's scenes, its engine
reported, the wavefront kept where the loop does not apply, and one set of kernels for
every spp (the loop is one kernel per camera pass)."""
import os

import mitsuba as mi
import numpy as np
import pytest

import lightcuts_scenes
from conftest import SCENES, VARIANT, compiled_kernels, mean_and_error
from lightcuts_mi.scene_io import load_scene

#: scene -> parameters (the bulbs: emitters hidden, their direct light and one bounce)
#: (the box's one light a leaf by default, a flat cut; ``:vpls``: it keeps its VPLs)
CASES = {"cbox_area": {}, "cbox_area:vpls": {"emitter_leaf_size": 0.125},
         "env_spheres": {}, "glossy_delta": {"max_depth": 3},
         "bulbs": {"hide_emitters": True, "max_depth": 3}, "room": {"max_depth": 3}}


@pytest.mark.parametrize("case", sorted(CASES))
def test_loop_and_wavefront_give_one_image_mean(case):
    """Both engines are unbiased estimates of the same image (the loop follows one BSDF
    direction per vertex where the wavefront splits delta and smooth lobes): their image
    means agree within 5 standard errors (plus 0.3%), the same seeds on each side. (The
    pixels' standard error, conftest.mean_and_error, is ~1.5x below the seeds' spread: the
    film's filter correlates neighbouring pixels; 5 of it are ~3.3 true errors.)"""
    name = case.split(":")[0]
    path = os.path.join(SCENES, name + ".xml")
    lightcuts_scenes.ensure_for(path)
    scene = load_scene(path, res=(32, 24))
    stats = {}
    for engine in ("loop", "wavefront"):
        integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic",
                              "stochastic_engine": engine, **CASES[case]})
        images = [np.array(integ.render(scene, seed=s, spp=16))[..., :3] for s in (0, 1)]
        assert integ.stats["stochastic_engine"] == engine
        stats[engine] = mean_and_error(*images)
    (ml, el), (mw, ew) = stats["loop"], stats["wavefront"]
    print(name, stats)
    assert abs(ml - mw) <= 5 * np.hypot(el, ew) + 0.003 * mw, (name, stats)


def test_the_loop_reports_its_estimate():
    """The loop's statistics: the camera vertices are the shading points, their cuts within
    ``cut_size``, every vertex's rays counted (at least one per camera vertex)."""
    scene = load_scene(os.path.join(SCENES, "cbox_area.xml"), res=(24, 24))
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "cut_size": 8})
    integ.render(scene, seed=0, spp=2)
    s = integ.stats
    assert s["stochastic_engine"] == "loop"
    assert 0 < s["shading_points"] <= 24 * 24 * 2
    assert 1 <= s["avg_cut_size"] <= 8 and s["max_cut_size_seen"] <= 8
    assert s["shadow_rays"] >= s["shading_points"]


@pytest.mark.parametrize("params", [{"coherence": "spatial"}, {"error_bound": "total"},
                                    {"aovs": True}, {"time_rays": True}])
def test_the_wavefront_runs_where_the_loop_does_not_apply(params):
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", **params})
    assert integ.stochastic_engine == "wavefront"


def test_bad_engine_names_the_parameter():
    with pytest.raises(Exception, match="stochastic_engine"):
        mi.load_dict({"type": "lightcuts", "estimator": "stochastic",
                      "stochastic_engine": "megakernel"})


@pytest.mark.skipif(not VARIANT.startswith("llvm"), reason="checked on the LLVM backend")
def test_loop_kernels_are_compiled_once_for_every_spp():
    """After the first renders, renders at other spp and seeds compile no kernel (a spp
    or a pass that reached a kernel as a literal would compile the loop again)."""
    scene = load_scene(os.path.join(SCENES, "env_spheres.xml"), res=(24, 18))
    integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic"})
    for seed in range(2):
        compiled_kernels(integ, scene, seed)
    later = [compiled_kernels(integ, scene, seed, spp) for seed, spp in ((5, 2), (9, 3))]
    assert integ.stats["stochastic_engine"] == "loop"
    assert all(not c for c in later), later   # (measured: none)
