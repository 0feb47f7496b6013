"""Rendering through the sensor's film: its reconstruction filter, crop window and AOV
channels, as Mitsuba's own integrators do."""
import mitsuba as mi
import numpy as np


def _scene(rfilter: dict, crop: dict | None = None):
    film = {"type": "hdrfilm", "width": 40, "height": 30, "rfilter": rfilter, **(crop or {})}
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 45, "film": film,
                   "to_world": T().look_at(origin=[0, 1.2, 3.5], target=[0, 0.3, 0], up=[0, 1, 0])},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "checkerboard",
                                                              "to_uv": mi.ScalarTransform4f().scale(8)}}},
        "ball": {"type": "sphere", "center": [0.3, 0.5, 0], "radius": 0.5,
                 "bsdf": {"type": "roughplastic", "alpha": 0.2}},
        "lamp": {"type": "rectangle", "to_world": T().translate([0, 2.5, 0]).rotate([1, 0, 0], 90).scale(0.4),
                 "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [8, 7, 6]}}},
    })


def _render(scene, integrator: dict, spp: int = 8, seed: int = 3) -> np.ndarray:
    return np.array(mi.render(scene, integrator=mi.load_dict(integrator), spp=spp, seed=seed))


EXACT = {"type": "lightcuts", "estimator": "bounded", "error_threshold": 0.0, "area_vpls": 64,
         "max_depth": 2}


def test_gaussian_filter_is_honoured_and_matches_vpl():
    """Under a gaussian filter, lightcuts with the exact rule equals vpl (same VPLs, same
    camera samples); the image is smoother than the box image of the same samples (the
    checkerboard's edges are blurred) and differs from it."""
    g, box = _scene({"type": "gaussian"}), _scene({"type": "box"})
    lc = _render(g, EXACT)
    vpl = _render(g, {"type": "vpl", "area_vpls": 64, "max_depth": 2})
    assert np.allclose(lc, vpl, rtol=1e-3, atol=1e-5)
    lb = _render(box, EXACT)
    rel = np.abs(lc - lb).mean() / lb.mean()
    assert rel > 0.02, rel
    # the gaussian image is a blurred box image: smaller differences between neighbours
    tv = lambda a: np.abs(np.diff(a, axis=1)).mean() + np.abs(np.diff(a, axis=0)).mean()  # noqa: E731
    assert tv(lc) < 0.9 * tv(lb), (tv(lc), tv(lb))   # (measured 0.83: stddev 0.5 px)
    # and the image mean is kept (a normalised filter): within noise of the box one
    assert abs(lc.mean() / lb.mean() - 1) < 0.03


def test_gaussian_filter_agrees_with_path():
    """The filtered direct light matches Mitsuba's path (max_depth 2) under the same filter,
    pixel by pixel within noise."""
    g = _scene({"type": "gaussian"})
    lc = _render(g, dict(EXACT, area_vpls=256), spp=64)
    ref = _render(g, {"type": "path", "max_depth": 2}, spp=1024)
    err = np.abs(lc - ref).mean() / ref.mean()
    assert err < 0.04, err
    assert abs(lc.mean() / ref.mean() - 1) < 0.02


def test_crop_window_is_the_window_of_the_full_image():
    """The sensor maps [0, 1]^2 to the crop window (before, the image of a crop was the
    wrong part of the view)."""
    full = _render(_scene({"type": "box"}), EXACT, spp=16)
    crop = _render(_scene({"type": "box"}, {"crop_offset_x": 12, "crop_offset_y": 9,
                                            "crop_width": 16, "crop_height": 10}), EXACT, spp=16)
    assert crop.shape == (10, 16, 3)
    win = full[9:19, 12:28]
    assert abs(crop.mean() / win.mean() - 1) < 0.03
    assert np.abs(crop - win).mean() / win.mean() < 0.15   # (other camera samples)


def test_aov_channels_come_back_from_mi_render():
    scene = _scene({"type": "box"})
    integ = mi.load_dict({"type": "lightcuts", "estimator": "bounded", "aovs": True,
                          "area_vpls": 64})
    assert integ.aov_names() == ["cut_size", "shadow_rays", "nodes"]
    img = np.array(mi.render(scene, integrator=integ, spp=2, seed=1))
    assert img.shape == (30, 40, 6)
    for i, k in enumerate(integ.aov_names()):
        assert np.allclose(img[..., 3 + i], integ.aov_images[k], rtol=1e-5), k
    lit = img[..., :3].sum(2) > 0
    assert np.all(img[..., 3][lit] >= 1) and np.all(img[..., 5] >= img[..., 3] - 1e-4)
    plain = _render(scene, {"type": "lightcuts", "estimator": "bounded", "area_vpls": 64},
                    spp=2, seed=1)
    assert np.allclose(img[..., :3], plain, rtol=1e-5, atol=1e-7)


def test_luminance_film_develops_the_rgb_samples():
    """A ``pixel_format="luminance"`` film gets the same samples and develops them to one
    channel, the luminance of the RGB image (the film converts, as for Mitsuba's path)."""
    rgb = _render(_scene({"type": "box"}), EXACT, spp=2)
    lum = _render(_scene({"type": "box"}, {"pixel_format": "luminance"}), EXACT, spp=2)
    assert lum.shape == (30, 40, 1)
    y = rgb @ np.array([0.212671, 0.715160, 0.072169])
    assert np.allclose(lum[..., 0], y, rtol=1e-3, atol=1e-6)


def test_rgba_alpha_is_the_coverage_as_in_path():
    """An rgba film's alpha is the share of a pixel's (filtered) samples whose camera ray
    hit the scene: 0 where the camera sees the sky, 1 on the floor, as Mitsuba's path."""
    film = {"type": "hdrfilm", "width": 40, "height": 30, "pixel_format": "rgba",
            "rfilter": {"type": "box"}}
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 45, "film": film,
                   "to_world": T().look_at(origin=[0, 1.2, 3.5], target=[0, 0.3, 0], up=[0, 1, 0])},
        "floor": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], -90).scale(3)},
        "lamp": {"type": "point", "position": [0, 2, 0], "intensity": {"type": "rgb", "value": 5}},
    })
    lc = _render(scene, EXACT)
    path = _render(scene, {"type": "path", "max_depth": 2}, spp=64)
    assert lc.shape[2] == 4 and path.shape[2] == 4
    a, ap = lc[..., 3], path[..., 3]
    assert (a == 0).mean() > 0.1 and (a == 1).mean() > 0.3      # sky and floor both seen
    assert np.abs(a - ap).mean() < 0.01, np.abs(a - ap).mean()
