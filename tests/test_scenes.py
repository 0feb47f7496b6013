"""The generated benchmark scenes (lightcuts_scenes; scenes/room.xml, hall.xml,
lights_*.xml): the generator is deterministic and writes what the XML files reference,
the triangle counts are of the sketch's scale, the light-complexity variants emit the same
power, and the Room renders with lightcuts.

The Hall (3M triangles) is only generated here, not loaded: Mitsuba's Embree build takes
~10 s on a 2-core machine. LIGHTCUTS_SLOW_TESTS=1 adds a load-and-render test of it."""
import hashlib
import os
import re
from pathlib import Path

import mitsuba as mi
import numpy as np
import pytest

import lightcuts_scenes
from lightcuts_scenes import files, hall, lights, room
from lightcuts_mi.scene_io import load_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
SLOW = bool(os.environ.get("LIGHTCUTS_SLOW_TESTS"))

#: triangle counts the benchmark scenes must keep (the sketch: Room 514K, Hall 3.01M)
TRIANGLES = {"room": (450_000, 600_000), "hall": (2_700_000, 3_300_000),
             "bulbs": (60_000, 80_000), "bulbs_mesh": (220_000, 300_000)}


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Both scenes written once by ensure() into a temporary folder: {name: [paths]}."""
    out = tmp_path_factory.mktemp("generated")
    return out, {name: lightcuts_scenes.ensure([name], out_dir=out)
                 for name in lightcuts_scenes.SCENES}


@pytest.fixture(scope="module")
def meshes():
    """Both scenes generated a second time, in memory: {name: {group: Mesh}}."""
    return {name: lightcuts_scenes.scene_meshes(name) for name in lightcuts_scenes.SCENES}


def _sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.mark.parametrize("name", sorted(lightcuts_scenes.SCENES))
def test_generator_is_deterministic(generated, meshes, name):
    out, paths = generated
    again = {f"{name}_{g}.ply": hashlib.sha256(files.ply_bytes(m)).hexdigest()
             for g, m in meshes[name].items()}
    assert {p.name: _sha(p) for p in paths[name]} == again


@pytest.mark.parametrize("name", sorted(lightcuts_scenes.SCENES))
def test_triangle_counts_and_orientation(generated, meshes, name):
    out, paths = generated
    faces = sum(files.read_ply_counts(p)[1] for p in paths[name])
    lo, hi = TRIANGLES[name]
    assert lo <= faces <= hi, f"{name}: {faces:,} triangles"
    for g, m in meshes[name].items():
        assert m.f.min() >= 0 and m.f.max() < len(m.v), g
        assert np.isfinite(m.v).all() and np.allclose(np.linalg.norm(m.n, axis=1), 1, atol=1e-6), g
        a, b, c = (m.v[m.f[:, i]] for i in range(3))
        geo = np.cross(b - a, c - a)
        # one-sided BSDFs: every triangle's winding agrees with its vertex normals
        assert (np.einsum("ij,ij->i", geo, m.n[m.f].sum(1)) > 0).all(), g


def test_ensure_skips_up_to_date_and_force_rewrites(generated, tmp_path):
    paths = lightcuts_scenes.ensure(["room"], out_dir=tmp_path)
    mtimes = [p.stat().st_mtime_ns for p in paths]
    assert lightcuts_scenes.ensure("room", out_dir=tmp_path) == paths
    assert [p.stat().st_mtime_ns for p in paths] == mtimes           # nothing rewritten
    paths[0].write_bytes(b"ply\n")                                    # damaged file
    assert lightcuts_scenes.ensure("room", out_dir=tmp_path) == paths
    assert files.read_ply_counts(paths[0])[1] > 0
    with pytest.raises(ValueError, match="unknown generated scene"):
        lightcuts_scenes.ensure(["nope"], out_dir=tmp_path)


@pytest.mark.parametrize("name", sorted(lightcuts_scenes.SCENES))
def test_xml_references_exactly_the_generated_meshes(generated, name):
    out, paths = generated
    text = (SCENES / f"{name}.xml").read_text()
    refs = set(re.findall(r'value="generated/([^"]+\.ply)"', text))
    assert refs == {p.name for p in paths[name]}


def test_committed_light_xml_is_what_the_generator_writes():
    for shape in lights.LIGHT_SHAPES:
        assert (SCENES / f"lights_{shape}.xml").read_text() == lights.lights_xml(shape), \
            f"lights_{shape}.xml is stale: run python scenes/make_scenes.py --xml"


def test_light_variants_emit_the_same_power():
    powers = {}
    for shape in lights.LIGHT_SHAPES:
        scene = load_scene(str(SCENES / f"lights_{shape}.xml"), res=(8, 6))
        integ = mi.load_dict({"type": "vpl", "area_vpls": 256, "indirect_vpls": 0})
        vpls = integ.vpls(scene)
        assert vpls.by_kind()["oriented"] == 256 * len(lights.LAMP_CENTRES)
        I = vpls.lights["oriented"].numpy()["intensity"].astype(np.float64)
        powers[shape] = np.pi * I.sum(0)          # an oriented VPL of intensity I emits pi I
    expected = len(lights.LAMP_CENTRES) * lights.LAMP_POWER * np.array(lights.LAMP_COLOR)
    for shape, p in powers.items():
        np.testing.assert_allclose(p, expected, rtol=0.01, err_msg=shape)


def test_room_renders_with_lightcuts():
    lightcuts_scenes.ensure_for(SCENES / "room.xml")
    scene = load_scene(str(SCENES / "room.xml"), res=(32, 24))
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": 16, "indirect_vpls": 256})
    img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1))
    assert img.shape == (24, 32, 3)
    assert np.isfinite(img).all()
    assert img.mean() > 0.05 and (img.mean(2) > 0.01).mean() > 0.9   # lit, not black
    assert integ.stats["vpls_by_source"]["area"] == 3 * 16


@pytest.mark.skipif(not SLOW, reason="the Hall takes ~10 s to load; LIGHTCUTS_SLOW_TESTS=1")
def test_hall_loads_and_renders():
    lightcuts_scenes.ensure_for(SCENES / "hall.xml")
    scene = load_scene(str(SCENES / "hall.xml"), res=(32, 24), spp=4)
    assert sum(s.face_count() for s in scene.shapes() if isinstance(s, mi.Mesh)) \
        == sum(lightcuts_scenes.triangle_counts("hall").values())
    img = np.array(mi.render(scene))
    assert np.isfinite(img).all() and img.mean() > 0.05
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": 8, "env_vpls": 64,
                          "indirect_vpls": 256})
    img = np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1))
    assert np.isfinite(img).all() and img.mean() > 0.05


def test_xml_lights_match_the_generator():
    """The emitters of room.xml / hall.xml sit where lightcuts_scenes.room / .hall put their
    housings / rods."""
    import xml.etree.ElementTree as ET

    def floats(el, *names):
        return [float(el.get(n, "0")) for n in names]

    room_xml = ET.parse(SCENES / "room.xml").getroot()
    rects = []
    for sh in room_xml.iter("shape"):
        if sh.get("type") == "rectangle" and sh.find("emitter") is not None:
            tr = sh.find("transform")
            sx, sy = floats(tr.find("scale"), "x", "y")
            x, y, z = floats(tr.find("translate"), "x", "y", "z")
            rects.append((x, z, sx, sy))
    assert sorted(rects) == sorted(room.ROOM_LIGHTS)
    hall_xml = ET.parse(SCENES / "hall.xml").getroot()
    spheres = [(tuple(floats(sh.find("point"), "x", "y", "z")),
                float(sh.find("float").get("value")))
               for sh in hall_xml.iter("shape") if sh.get("type") == "sphere"]
    assert sorted(c for c, _ in spheres) == sorted(hall.HALL_LAMPS)
    assert {r for _, r in spheres} == {hall.HALL_LAMP_RADIUS}
