"""Near mirrors (``near_mirror_alpha``): a ``roughconductor`` of ``alpha`` 0.001 reflecting an
environment is followed from the camera like a delta mirror, in both estimators, and renders
``path``'s image; lit by the environment's directional VPLs instead it is a starfield."""
import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES, VARIANT, mean_and_error


def mirror_scene(alpha: float = 0.001, res: int = 32):
    """A rough mirror floor under a diffuse ball, lit by the project's sky map."""
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 50,
                   "to_world": T().look_at(origin=[0, 1.2, 3.0], target=[0, 0.2, 0],
                                           up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res,
                            "rfilter": {"type": "box"}}},
        "env": {"type": "envmap", "filename": os.path.join(SCENES, "assets", "sky_64x32.exr")},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3),
                  "bsdf": {"type": "roughconductor", "alpha": alpha, "material": "Al"}},
        "ball": {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5,
                 "bsdf": {"type": "diffuse",
                          "reflectance": {"type": "rgb", "value": [0.7, 0.3, 0.2]}}},
    })


def median_rel_error(img, ref) -> float:
    """The median over the pixels of |img - ref| / ref (RGB summed)."""
    return float(np.median(np.abs(img - ref).sum(-1) / (ref.sum(-1) + 1e-3)))


def test_material_table_finds_the_near_mirrors():
    """Only sides made of untextured microfacet lobes have a finite roughness to compare."""
    mi.set_variant(VARIANT)
    from lightcuts_mi.bounds import build_material_table
    scene = mirror_scene()
    table = build_material_table(scene)
    by_name = {}
    for i, name in enumerate(table.names):
        by_name.setdefault(name, []).append(table.lobes[2 * i].mirror_alpha)
    assert by_name["RoughConductor"] == [pytest.approx(0.001)]
    assert by_name["SmoothDiffuse"] == [np.inf]


@pytest.fixture(scope="module")
def mirror_renders():
    mi.set_variant(VARIANT)
    import lightcuts_mi  # noqa: F401
    scene = mirror_scene()
    ref = np.array(mi.render(scene, integrator=mi.load_dict({"type": "path", "max_depth": 3}),
                             spp=512, seed=9), np.float64)
    out = {}
    for est in ("bounded", "stochastic"):
        for alpha in (0.0, 0.05):
            imgs = []
            for seed in (1, 2):
                integ = mi.load_dict({"type": "lightcuts", "max_depth": 3, "estimator": est,
                                      "near_mirror_alpha": alpha})
                imgs.append(np.array(mi.render(scene, integrator=integ, spp=2, seed=seed),
                                     np.float64))
            out[est, alpha] = imgs
    return ref, out


@pytest.mark.parametrize("estimator", ["bounded", "stochastic"])
def test_near_mirror_renders_paths_image(mirror_renders, estimator):
    """Followed, the mirror's image mean is path's within noise (the bounded estimator:
    and its bias, the cuts' error rule and the environment as 1,024 directions, measured
    +1.4-2.3%); in the bounded estimator the VPL-lit mirror (``near_mirror_alpha=0``) is
    far from it (measured over 3 seeds: the median pixel's relative error 0.999 and the
    image mean -55 to -60%, against 0.003 and +2.0-2.2% followed)."""
    ref, out = mirror_renders
    m, e = mean_and_error(*out[estimator, 0.05])
    bias = 0.03 if estimator == "bounded" else 0.01
    assert abs(m - ref.mean()) <= 5 * e + bias * ref.mean(), (estimator, m, e, ref.mean())
    followed = median_rel_error(out[estimator, 0.05][0], ref)
    lit = median_rel_error(out[estimator, 0.0][0], ref)
    print(estimator, "median relative error: followed", followed, "lit", lit)
    assert followed < 0.05
    if estimator == "bounded":   # (its VPLs miss the mirror's lobe: the floor is black)
        assert lit > 0.5


def test_near_mirror_alpha_is_checked():
    mi.set_variant(VARIANT)
    import lightcuts_mi  # noqa: F401
    with pytest.raises(Exception, match="near_mirror_alpha"):
        mi.load_dict({"type": "lightcuts", "near_mirror_alpha": -1.0})
