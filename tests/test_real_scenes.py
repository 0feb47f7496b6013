"""The real scenes beside the project (``../shared/scenes``): every integrator renders them.

Scenes nobody here wrote (Mitsuba's Cornell box, material preview and Veach's MIS scene,
the furnished living room with mask, glass, mirrors, textures and an envmap): ``vpl``,
``lightcuts`` in every coherence mode and error bound, and Mitsuba's ``path``, on a tiny
film, without error, with finite images; lightcuts near the ``vpl`` sum of the same VPLs.
"""
import os

import mitsuba as mi
import numpy as np
import pytest

from conftest import SHARED
from lightcuts_mi.real_scenes import REAL_SCENES, real_scene_path
from lightcuts_mi.scene_io import load_scene

PARAMS = dict(area_vpls=128, env_vpls=128, indirect_vpls=512, vpl_seed=7)
MODES = [("none", "node"), ("spatial", "node"), ("sharing", "node"),
         ("reconstruction", "node"), ("none", "total"), ("spatial", "total")]


@pytest.fixture(scope="module", params=sorted(REAL_SCENES))
def real(request):
    if not os.path.exists(os.path.join(SHARED, REAL_SCENES[request.param])):
        pytest.skip(f"shared scenes not available at {SHARED}")
    scene = load_scene(real_scene_path(request.param), res=(24, 16))
    bf = np.array(mi.load_dict({"type": "vpl", **PARAMS}).render(scene, seed=0, spp=1))
    assert np.isfinite(bf).all() and bf.mean() > 0
    return request.param, scene, bf


@pytest.mark.parametrize("coherence, error_bound", MODES)
def test_lightcuts_renders_real_scene(real, coherence, error_bound):
    name, scene, bf = real
    integ = mi.load_dict({"type": "lightcuts", "coherence": coherence,
                          "error_bound": error_bound, **PARAMS})
    img = np.array(integ.render(scene, seed=0, spp=1))
    assert img.shape == bf.shape and np.isfinite(img).all()
    lit = bf.mean(2) > 1e-3 * bf.mean()
    rel = np.abs(img.mean(2) - bf.mean(2))[lit] / bf.mean(2)[lit]
    # the image mean within a few percent of the exact sum (reconstruction interpolates)
    assert abs(img.mean() / bf.mean() - 1) < (0.05 if coherence == "reconstruction" else 0.02)
    assert np.median(rel) < 0.03, (name, np.median(rel))


def test_path_renders_real_scene(real):
    _, scene, _ = real
    img = np.array(mi.render(scene, integrator=mi.load_dict({"type": "path", "max_depth": 3}),
                             spp=2))
    assert np.isfinite(img).all() and img.mean() > 0
