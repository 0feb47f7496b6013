"""The many-emitter night street (scenes/bulbs.xml: every bulb its own sphere emitter, in
the generated fragment generated/bulbs_lights.xml; scenes/bulbs_mesh.xml: all bulbs in one
mesh emitter), written by lightcuts_scenes.bulbs: deterministic, what the XML files reference,
the emitter counts, the same power in both variants, and renders with path and lightcuts."""
import re
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import lightcuts_scenes
from lightcuts_scenes import bulbs
from lightcuts_mi.scene_io import load_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"
NAMES = ("bulbs", "bulbs_mesh")
N_BULBS = len(bulbs.street_bulbs()["center"])


@pytest.fixture(scope="module")
def loaded():
    """Both scenes, their files ensured in scenes/generated/, loaded at 16 x 12."""
    out = {}
    for name in NAMES:
        path = SCENES / f"{name}.xml"
        lightcuts_scenes.ensure_for(path)
        out[name] = load_scene(str(path), res=(16, 12))
    return out


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir()) if p.is_file()}


def test_generation_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    pa = lightcuts_scenes.ensure(list(NAMES), out_dir=a)
    pb = lightcuts_scenes.ensure(list(NAMES), out_dir=b)
    assert [p.name for p in pa] == [p.name for p in pb]
    fa, fb = _files(a), _files(b)
    assert "bulbs_lights.xml" in fa and "bulbs_mesh_lamps.ply" in fa
    assert fa.keys() == fb.keys()
    for f in fa:
        assert fa[f] == fb[f], f
    # the mesh variant's street is byte for byte bulbs.xml's
    street = [g for g in lightcuts_scenes.scene_meshes("bulbs")]
    for g in street:
        assert fa[f"bulbs_mesh_{g}.ply"] == fa[f"bulbs_{g}.ply"], g
    assert set(lightcuts_scenes.scene_meshes("bulbs_mesh")) == set(street) | {"lamps"}


def test_damaged_fragment_is_rewritten(tmp_path):
    lightcuts_scenes.ensure("bulbs", out_dir=tmp_path)
    frag = tmp_path / "bulbs_lights.xml"
    good = frag.read_bytes()
    frag.write_bytes(good[: len(good) // 2])
    lightcuts_scenes.ensure("bulbs", out_dir=tmp_path)
    assert frag.read_bytes() == good
    frag.unlink()
    lightcuts_scenes.ensure("bulbs", out_dir=tmp_path)
    assert frag.read_bytes() == good


def test_committed_xml_is_what_the_generator_writes():
    for name in NAMES:
        assert (SCENES / f"{name}.xml").read_text() == bulbs.bulbs_xml(name), \
            f"{name}.xml is stale: run python scenes/make_scenes.py --xml"


@pytest.mark.parametrize("name", NAMES)
def test_xml_references_exactly_the_generated_meshes(name):
    text = (SCENES / f"{name}.xml").read_text()
    assert "--" not in text.split("-->")[0][4:]          # a well-formed XML comment
    refs = set(re.findall(r'value="generated/([^"]+\.ply)"', text))
    assert refs == {f"{name}_{g}.ply" for g in lightcuts_scenes.scene_meshes(name)}
    includes = re.findall(r'<include filename="([^"]+)"', text)
    assert includes == (["generated/bulbs_lights.xml"] if name == "bulbs" else [])


@pytest.mark.parametrize("name", NAMES)
def test_meshes_are_modest_and_oriented(name):
    meshes = lightcuts_scenes.scene_meshes(name)
    total = sum(m.triangles for m in meshes.values())
    assert 20_000 < total < 300_000, total
    for g, m in meshes.items():
        assert m.f.min() >= 0 and m.f.max() < len(m.v), g
        assert np.isfinite(m.v).all() and np.allclose(np.linalg.norm(m.n, axis=1), 1, atol=1e-6), g
        a, b, c = (m.v[m.f[:, i]] for i in range(3))
        assert (np.einsum("ij,ij->i", np.cross(b - a, c - a), m.n[m.f].sum(1)) > 0).all(), g


def test_bulbs_layout():
    b = bulbs.street_bulbs()
    c, L = b["center"], b["radiance"]
    assert len(c) >= 2000 and L.shape == c.shape and (L > 0).all()
    # no two bulbs overlap; they hang over the street, below the rooftops
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 2.5 * bulbs.BULB_RADIUS
    assert (np.abs(c[:, 0]) < bulbs.STREET_FACADE).all() and (c[:, 1] > 3.0).all()
    # varied: warm white and coloured bulbs
    chroma = L.max(1) / L.min(1)
    assert (chroma < 3).mean() > 0.6 and (chroma > 10).sum() > 100


def test_emitter_counts(loaded):
    em = loaded["bulbs"].emitters()
    assert len(em) == N_BULBS >= 2000
    assert all(e.get_shape().class_name() == "Sphere" for e in em[:50])
    assert len(loaded["bulbs_mesh"].emitters()) == 1
    lamps = [s for s in loaded["bulbs_mesh"].shapes() if s.emitter() is not None]
    assert len(lamps) == 1 and isinstance(lamps[0], mi.Mesh)
    assert lamps[0].face_count() == bulbs.bulb_mesh().triangles


def test_variants_emit_the_same_power(loaded):
    power = {}
    for name, av in (("bulbs", 8), ("bulbs_mesh", 8 * N_BULBS)):
        vpls = mi.load_dict({"type": "vpl", "area_vpls": av, "indirect_vpls": 0}).vpls(loaded[name])
        assert vpls.by_kind()["oriented"] == 8 * N_BULBS
        I = vpls.lights["oriented"].numpy()["intensity"].astype(np.float64)
        power[name] = np.pi * I.sum(0)          # an oriented VPL of intensity I emits pi I
    L = bulbs.street_bulbs()["radiance"]
    expected = np.pi * 4 * np.pi * bulbs.BULB_RADIUS ** 2 * L.sum(0)
    for name, p in power.items():
        np.testing.assert_allclose(p, expected, rtol=2e-3, err_msg=name)


# ~45% of the shading points reach the default max_cut_size (1000) here: many bulbs of
# similar importance; the warning says so, and is not what this test checks
@pytest.mark.filterwarnings("ignore:lightcuts:UserWarning")
@pytest.mark.parametrize("name", NAMES)
def test_renders_with_path_and_lightcuts(loaded, name):
    scene = loaded[name]
    img = np.array(mi.render(scene, spp=4))
    assert img.shape == (12, 16, 3) and np.isfinite(img).all() and img.mean() > 0.05
    av = 8 if name == "bulbs" else 8 * N_BULBS
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": av})
    img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1))
    assert img.shape == (12, 16, 3) and np.isfinite(img).all() and img.mean() > 0.05
    assert integ.stats["vpls_by_source"]["area"] == 8 * N_BULBS


def test_vpls_of_thousands_of_emitters_in_a_few_kernels(loaded):
    """VPL generation samples all the emitters of a kind in one call over an array of
    emitters, not one call per emitter: a pass of the 2,194 bulbs (direct and indirect
    VPLs) launches a few dozen kernels at most, with the same VPLs per seed; and a render
    of pass-independent lights (emitter leaves) generates its VPLs once, not per pass."""
    import drjit as dr

    from lightcuts_mi import vpls as V
    from lightcuts_mi.integrators import base

    opts = V.VPLOptions(area_vpls=8, indirect_vpls=512, indirect_depth=2)

    def kernels(scene):
        em = V.SceneEmitters.of(scene)
        V.generate_vpls(scene, opts, em)
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()                   # (clears it)
            vpls = V.generate_vpls(scene, opts, em)
            return vpls, len(dr.kernel_history())
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)

    scene = loaded["bulbs"]
    a, launched = kernels(scene)
    _, launched_one = kernels(loaded["bulbs_mesh"])   # the same street, one emitter
    assert a.counts["area"] == 8 * N_BULBS and a.counts["indirect"] > 0
    assert launched <= launched_one + 10, (launched, launched_one)
    b = V.generate_vpls(scene, opts)              # (the emitters read anew)
    for kind in a.lights:
        ha, hb = a.lights[kind].numpy(), b.lights[kind].numpy()
        assert all(np.array_equal(ha[k], hb[k]) for k in ha)

    calls = []
    gen = base.generate_vpls
    base.generate_vpls = lambda *args: calls.append(1) or gen(*args)
    try:
        integ = mi.load_dict({"type": "lightcuts", "estimator": "stochastic", "area_vpls": 8})
        integ.render(scene, seed=0, spp=3)
    finally:
        base.generate_vpls = gen
    assert integ.pass_independent and len(calls) == 1


def test_panels_scene_mixes_sizes_and_faces_the_street():
    """bulbs_panels.xml: the bulbs and the big panels, each panel's emitting side facing
    the street, the VPLs' power the bulbs' and the panels' (pi L A)."""
    path = SCENES / "bulbs_panels.xml"
    lightcuts_scenes.ensure_for(path)
    scene = load_scene(str(path), res=(16, 12))
    rects = [s for s in scene.shapes() if s.class_name() == "Rectangle"]
    assert len(scene.emitters()) == N_BULBS + len(bulbs.STREET_PANELS) == N_BULBS + len(rects)
    street = mi.Point3f(0.0, 2.0, -20.0)
    for s in rects:
        ps = s.sample_position(0.0, mi.Point2f(0.5, 0.5))
        assert dr.dot(ps.n, street - ps.p)[0] > 0, s.id()
        area = s.surface_area()[0]
        assert area > 2.0 and area > 300 * 4 * np.pi * bulbs.BULB_RADIUS ** 2
    vpls = mi.load_dict({"type": "vpl", "area_vpls": 8, "indirect_vpls": 0}).vpls(scene)
    I = vpls.lights["oriented"].numpy()["intensity"].astype(np.float64)
    L = bulbs.street_bulbs()["radiance"]
    expected = np.pi * 4 * np.pi * bulbs.BULB_RADIUS ** 2 * L.sum(0) + bulbs.panels_power()
    np.testing.assert_allclose(np.pi * I.sum(0), expected, rtol=2e-3)
