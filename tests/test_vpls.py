"""Lights -> VPLs: the VPLs of each emitter carry the emitter's power (within Monte Carlo
error), seeds reproduce, and bad input is refused by name."""
import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from lightcuts_mi.vpls import (SceneEmitters, VPLOptions, generate_vpls, geometry,
                               light_rays, stratified_2d)

RGB = [1.0, 2.0, 3.0]


def _scene(**emitters):
    d = {"type": "scene",
         "floor": {"type": "rectangle",
                   "to_world": mi.ScalarTransform4f().translate([0, 0, -3]).scale(10)}}
    d.update(emitters)
    return mi.load_dict(d)


def _emitted_power(scene, n=1 << 18):
    """Mitsuba's own estimate of the emitted flux: the mean weight of sample_emitter_ray."""
    s = mi.load_dict({"type": "independent"})
    s.seed(7, n)
    _, w, _ = scene.sample_emitter_ray(0.0, s.next_1d(), s.next_2d(), s.next_2d(), True)
    w = np.array(mi.Color3f(w)).reshape(3, -1)
    w = np.broadcast_to(w, (3, n)) if w.shape[1] == 1 else w
    return w.mean(1), w.std(1) / np.sqrt(n)


def _area_integral(scene, n=1 << 18):
    """pi * integral of L_e over the emitter's area, by independent uniform samples (for
    textures that Mitsuba's sample_ray cannot sample)."""
    s = mi.load_dict({"type": "independent"})
    s.seed(5, n)
    e = scene.emitters()[0]
    ps = e.get_shape().sample_position(0.0, s.next_2d())
    si = mi.SurfaceInteraction3f(ps, dr.zeros(mi.Color0f))
    si.wi = mi.Vector3f(0, 0, 1)
    L = np.array(mi.Color3f(e.eval(si))).reshape(3, -1) / np.array(ps.pdf)
    return np.pi * L.mean(1), np.pi * L.std(1) / np.sqrt(n)


def _vpl_power(vpls, kind):
    I = vpls.lights[kind].numpy()["intensity"].astype(np.float64)
    return I.sum(0)


def _rad(value=RGB):
    return {"type": "area", "radiance": {"type": "rgb", "value": value}}


AREA_SHAPES = {
    "rectangle": {"type": "rectangle", "emitter": _rad()},
    "disk": {"type": "disk", "emitter": _rad()},
    "sphere": {"type": "sphere", "radius": 0.5, "emitter": _rad()},
    "cylinder": {"type": "cylinder", "radius": 0.3, "emitter": _rad()},
    "mesh": {"type": "cube", "emitter": _rad()},
    "textured": {"type": "rectangle", "emitter": {
        "type": "area", "radiance": {"type": "checkerboard",
                                     "color0": {"type": "rgb", "value": [0.2, 0.4, 0.6]},
                                     "color1": {"type": "rgb", "value": [1.0, 0.5, 0.25]}}}},
}


@pytest.mark.parametrize("name", sorted(AREA_SHAPES))
def test_area_vpl_power_matches_emitter(name):
    scene = _scene(light=AREA_SHAPES[name])
    vpls = generate_vpls(scene, VPLOptions(area_vpls=4096))
    assert vpls.by_kind() == {"omni": 0, "oriented": 4096, "directional": 0}
    # an oriented (Lambertian) point light of intensity I emits pi * I
    power = np.pi * _vpl_power(vpls, "oriented")
    ref, err = _emitted_power(scene) if name != "textured" else _area_integral(scene)
    # stratified VPLs vs Monte Carlo: 4 sigma of the reference plus 1.5% for the VPL set
    np.testing.assert_allclose(power, ref, rtol=0.015, atol=4 * err.max())
    lights = vpls.lights["oriented"]
    n = np.array(lights.n).reshape(3, -1)
    np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0, atol=1e-4)


def test_point_vpl_power():
    scene = _scene(light={"type": "point", "position": [0, 0, 1],
                          "intensity": {"type": "rgb", "value": RGB}})
    vpls = generate_vpls(scene, VPLOptions())
    assert vpls.by_kind()["omni"] == 1
    np.testing.assert_allclose(4 * np.pi * _vpl_power(vpls, "omni"), _emitted_power(scene)[0],
                               rtol=1e-3)


def test_spot_falloff_honoured_and_power():
    scene = _scene(light={"type": "spot", "cutoff_angle": 30.0, "beam_width": 20.0,
                          "to_world": mi.ScalarTransform4f().look_at([0, 0, 1], [0, 0, 0], [0, 1, 0]),
                          "intensity": {"type": "rgb", "value": RGB}})
    vpls = generate_vpls(scene, VPLOptions())
    lights = vpls.lights["omni"]
    # integrate the omni VPL's emission over the sphere of directions at distance 1
    n = 1 << 18
    u = mi.Point2f(*[mi.Float(a) for a in stratified_2d(n, np.random.default_rng(3)).T])
    d = mi.warp.square_to_uniform_sphere(u)
    x = mi.Point3f(0, 0, 1) + d
    _, dist, G = geometry(lights, dr.zeros(mi.UInt32, n), x)
    power = 4 * np.pi * np.mean(np.array(G * dr.square(dist))) * _vpl_power(vpls, "omni")
    ref, _ = _emitted_power(scene)
    np.testing.assert_allclose(power, ref, rtol=0.02)
    # outside the cone the light is dark, on the axis it is at full intensity
    _, _, g_out = geometry(lights, mi.UInt32(0), mi.Point3f(1, 0, 1))
    _, _, g_in = geometry(lights, mi.UInt32(0), mi.Point3f(0, 0, 0))
    assert float(g_out[0]) == 0.0 and abs(float(g_in[0]) - 1.0) < 1e-4


def _uniform_sphere_integral(emitter, n=1 << 20):
    u = stratified_2d(n, np.random.default_rng(11))
    d = mi.warp.square_to_uniform_sphere(mi.Point2f(mi.Float(u[:, 0]), mi.Float(u[:, 1])))
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = -d
    L = np.array(mi.Color3f(emitter.eval(si))).reshape(3, -1)
    return 4 * np.pi * L.mean(1)


@pytest.mark.parametrize("env", ["constant", "envmap"])
def test_environment_vpls_integrate_radiance(env, tmp_path):
    if env == "constant":
        em = {"type": "constant", "radiance": {"type": "rgb", "value": RGB}}
    else:  # a procedural 64x32 map with a bright spot: importance sampling must find it
        img = np.full((32, 64, 3), 0.2, np.float32)
        img[6:12, 40:46] = [50.0, 40.0, 30.0]
        path = str(tmp_path / "env.exr")
        mi.Bitmap(img).write(path)
        em = {"type": "envmap", "filename": path}
    scene = _scene(env=em)
    vpls = generate_vpls(scene, VPLOptions(env_vpls=4096))
    assert vpls.by_kind()["directional"] == 4096
    # sum_j L(w_j) / (N p(w_j)) estimates the integral of L over the sphere
    ref = _uniform_sphere_integral(scene.emitters()[0])
    np.testing.assert_allclose(_vpl_power(vpls, "directional"), ref, rtol=0.02)
    d = np.array(vpls.lights["directional"].p).reshape(3, -1)
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0, atol=1e-4)


@pytest.mark.parametrize("turn", [0.0, 60.0, 90.0])
def test_light_paths_of_a_rotated_envmap_carry_its_irradiance(turn, tmp_path):
    """The light paths' flux through a plane equals its irradiance by ``sample_direction``,
    for an ``envmap`` turned by ``to_world``: Mitsuba's own ``sample_ray`` (3.9.1) puts its
    ray disk in the map's local frame and gives 1.8x on the living room's sky."""
    img = np.full((32, 64, 3), 0.2, np.float32)
    img[10:14, 20:26] = [60.0, 40.0, 20.0]             # a sun 20-30 degrees above the horizon
    path = str(tmp_path / "sky.exr")
    mi.Bitmap(img).write(path)
    env = {"type": "envmap", "filename": path,
           "to_world": mi.ScalarTransform4f().rotate([0, 0, 1], turn).rotate([1, 0, 0], 90)}
    scene = mi.load_dict({"type": "scene", "env": env, "plane": {"type": "rectangle"}})
    n = 1 << 21
    s = mi.load_dict({"type": "independent"})
    s.seed(3, n)
    ray, flux = light_rays(scene, SceneEmitters.of(scene), dr.zeros(mi.UInt32, n),
                           s.next_1d(), s.next_2d(), s.next_2d())
    hit = np.array(scene.ray_intersect(ray).is_valid() & (ray.d.z < 0))
    E_paths = (np.array(flux) * hit).sum(1) / n / 4.0   # the plane's upper face: area 4
    m = 1 << 18
    s.seed(4, m)
    it = dr.zeros(mi.SurfaceInteraction3f, m)
    it.p = mi.Point3f(0, 0, 1e-3)
    ds, w = scene.emitters()[0].sample_direction(it, s.next_2d())
    E_nee = (np.array(mi.Color3f(w)) * np.maximum(np.array(ds.d.z), 0)).sum(1) / m
    assert E_nee.min() > 1.0
    np.testing.assert_allclose(E_paths, E_nee, rtol=0.03)


def test_directional_emitter_is_one_light():
    scene = _scene(sun={"type": "directional", "direction": [0, 0, -1],
                        "irradiance": {"type": "rgb", "value": RGB}})
    vpls = generate_vpls(scene, VPLOptions())
    assert vpls.by_kind() == {"omni": 0, "oriented": 0, "directional": 1}
    np.testing.assert_allclose(_vpl_power(vpls, "directional"), RGB, rtol=1e-4)
    np.testing.assert_allclose(np.array(vpls.lights["directional"].p).ravel(), [0, 0, 1], atol=1e-5)


def _closed_box(albedo):
    """An emitting sphere inside a closed diffuse cube: every emitted photon hits a wall."""
    return mi.load_dict({
        "type": "scene",
        "box": {"type": "cube", "to_world": mi.ScalarTransform4f().scale(2.0),
                "bsdf": {"type": "twosided", "bsdf": {
                    "type": "diffuse", "reflectance": {"type": "rgb", "value": albedo}}}},
        "light": {"type": "sphere", "radius": 0.2, "emitter": _rad(),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}},
    })


def test_indirect_vpls_conserve_reflected_flux():
    albedo = [0.5, 0.25, 0.8]
    scene = _closed_box(albedo)
    vpls = generate_vpls(scene, VPLOptions(area_vpls=16, indirect_vpls=1 << 16, indirect_depth=1))
    lights = vpls.lights["oriented"]
    src = np.array(lights.source)
    I = lights.numpy()["intensity"][src == 1].astype(np.float64)
    assert vpls.counts["indirect"] == I.shape[0] > 0.99 * (1 << 16)
    ref, err = _emitted_power(scene)
    # first-bounce VPLs reflect albedo x the emitted flux; each emits pi * I
    np.testing.assert_allclose(np.pi * I.sum(0), np.array(albedo) * ref, rtol=0.02)
    clamp = np.array(lights.clamp)
    assert np.isinf(clamp[src == 0]).all()
    assert np.allclose(clamp[src == 1], vpls.clamp_g) and np.isfinite(vpls.clamp_g)


def test_indirect_depth_adds_bounces():
    scene = _closed_box([0.5, 0.5, 0.5])
    one = generate_vpls(scene, VPLOptions(indirect_vpls=1 << 14, indirect_depth=1)).counts["indirect"]
    three = generate_vpls(scene, VPLOptions(indirect_vpls=1 << 14, indirect_depth=3)).counts["indirect"]
    assert three > 1.3 * one


def test_same_seed_same_vpls():
    scene = _closed_box([0.5, 0.5, 0.5])
    opts = dict(area_vpls=64, indirect_vpls=512, indirect_depth=2)
    a = generate_vpls(scene, VPLOptions(vpl_seed=3, **opts)).lights["oriented"].numpy()
    b = generate_vpls(scene, VPLOptions(vpl_seed=3, **opts)).lights["oriented"].numpy()
    c = generate_vpls(scene, VPLOptions(vpl_seed=4, **opts)).lights["oriented"].numpy()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert a["p"].shape != c["p"].shape or not np.array_equal(a["p"], c["p"])


@pytest.mark.parametrize("name", ["area_vpls", "env_vpls", "indirect_vpls", "vpl_seed"])
def test_negative_counts_rejected(name):
    with pytest.raises(ValueError, match=name):
        generate_vpls(_closed_box([0.5] * 3), VPLOptions(**{name: -1}))


def test_scene_without_emitters_rejected():
    with pytest.raises(ValueError, match="no emitters"):
        generate_vpls(_scene(), VPLOptions())
