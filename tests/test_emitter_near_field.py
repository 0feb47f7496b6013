"""Emitter leaves at points centimetres from their emitter (a lamp's housing by the
light's edge): the estimate of one sample stays bounded, and stays unbiased."""
import mitsuba as mi
import numpy as np

RHO, LE = 0.8, 1.0


def housing_scene(res=(24, 24)):
    """A 1 x 1 m rectangle light facing down (y = 0) and a diffuse wall (albedo RHO)
    perpendicular to it along one edge (z = -0.5, y in [-1, 0]), as a lamp's housing; a
    camera sees the band of the wall 0-10 cm below the light. A far floor makes the light
    small (an emitter leaf: diagonal <= 1/8 of the scene's)."""
    T = mi.ScalarTransform4f
    diffuse = lambda r: {"type": "diffuse", "reflectance": {"type": "rgb", "value": r}}  # noqa: E731
    return mi.load_dict({
        "type": "scene",
        "light": {"type": "rectangle", "bsdf": diffuse(0.0),
                  "to_world": T().rotate([1, 0, 0], 90) @ T().scale([0.5, 0.5, 1]),
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": LE}}},
        "wall": {"type": "rectangle", "bsdf": diffuse(RHO),
                 "to_world": T().translate([0, -0.5, -0.5]) @ T().scale([0.5, 0.5, 1])},
        "floor": {"type": "rectangle", "bsdf": diffuse(0.5),
                  "to_world": T().translate([0, -4, 0]) @ T().rotate([1, 0, 0], -90)
                  @ T().scale([8, 8, 1])},
        "sensor": {"type": "perspective", "fov": 5,
                   "to_world": T().look_at(origin=[0, -0.05, 1.0], target=[0, -0.05, -0.5],
                                           up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res[0], "height": res[1],
                            "rfilter": {"type": "box"}, "pixel_format": "rgb"}},
    })


def _stochastic():
    return mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "coherence": "none",
                         "area_vpls": 16, "hide_emitters": True})


def test_emitter_leaf_samples_are_bounded_near_the_emitter():
    """1 spp, box filter: every pixel is one sample. No point can have a radiance above
    RHO * LE (its irradiance is at most pi LE); the emitter's area sampling alone gives
    samples of RHO LE A cos cos / (pi d^2) there (thousands at d = 2 cm); with the BSDF's
    share of the directions (one-sample MIS) they are at most RHO LE / c."""
    scene = housing_scene()
    img = np.array(mi.render(scene, integrator=_stochastic(), spp=1, seed=3))
    assert np.isfinite(img).all()
    assert img.mean() > 0.05 * RHO * LE            # the wall is lit
    assert img.max() <= 4 * RHO * LE, img.max()    # 2 RHO LE with c = 1/2


def test_emitter_leaf_near_the_emitter_is_unbiased():
    """The same view: 128 passes have the mean of path (max_depth 2, 512 spp) within 3%
    (measured: within 1% over seeds 0-5; the area sampling alone: -17% to +9% at 32 spp)."""
    scene = housing_scene((16, 16))
    img = np.array(mi.render(scene, integrator=_stochastic(), spp=128, seed=1))
    ref = np.array(mi.render(scene, integrator=mi.load_dict(
        {"type": "path", "max_depth": 2, "hide_emitters": True}), spp=512, seed=2))
    assert abs(img.mean() / ref.mean() - 1) < 0.03, (img.mean(), ref.mean())
