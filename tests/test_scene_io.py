"""Tests of lightcuts_mi.scene_io (scene loading with overrides) and of imageio's atomic
writes and round trips; also that every project scene loads and renders."""
import glob
import os
import pathlib
import subprocess
import sys

import mitsuba as mi
import numpy as np
import pytest

if mi.variant() is None:
    mi.set_variant("llvm_ad_rgb")

from lightcuts_mi import imageio, scene_io  # noqa: E402
from lightcuts_mi.scene_io import SceneError, load_scene  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
CBOX_AREA = str(SCENES / "cbox_area.xml")
SHARED_CBOX = ROOT.parent / "shared" / "scenes" / "mitsuba-data" / "cbox" / "cbox-rgb.xml"

SENSOR_ONLY = """<scene version="3.0.0">
  <sensor type="perspective">
    <transform name="to_world"><lookat origin="0,0,-4" target="0,0,0" up="0,1,0"/></transform>
  </sensor>
  <shape type="sphere"/>
  <emitter type="constant"/>
</scene>"""


def _film_size(scene):
    return tuple(int(x) for x in scene.sensors()[0].film().size())


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_res_and_spp_overrides_take_effect():
    s = load_scene(CBOX_AREA)
    assert _film_size(s) == (128, 128)
    assert s.sensors()[0].sampler().sample_count() == 16
    s = load_scene(CBOX_AREA, res=(40, 24), spp=3)
    assert _film_size(s) == (40, 24)
    assert s.sensors()[0].sampler().sample_count() == 3
    img = mi.render(s)
    assert img.shape[:2] == (24, 40)


def test_default_params_are_passed_to_mitsuba():
    s = load_scene(CBOX_AREA, params={"res_x": 20, "res_y": "10", "spp": 2})
    assert _film_size(s) == (20, 10)
    assert s.sensors()[0].sampler().sample_count() == 2
    # res overrides win over params
    assert _film_size(load_scene(CBOX_AREA, res=(8, 6), params={"res_x": 20})) == (8, 6)
    with pytest.raises(SceneError, match="nope"):
        load_scene(CBOX_AREA, params={"nope": 1})


def test_integrator_is_replaced():
    s = load_scene(CBOX_AREA, integrator={"type": "direct", "emitter_samples": "3",
                                          "bsdf_samples": 0})
    integ = s.integrator()
    assert "DirectIntegrator" in str(integ) and "emitter_samples = 3" in str(integ)
    s = load_scene(CBOX_AREA, integrator={"type": "path", "max_depth": 5, "hide_emitters": True})
    assert "max_depth = 5" in str(s.integrator())
    with pytest.raises(ValueError, match="type"):
        load_scene(CBOX_AREA, integrator={"max_depth": 2})


def test_missing_integrator_sampler_and_film_are_inserted(tmp_path):
    p = _write(tmp_path, "bare.xml", SENSOR_ONLY)
    s = load_scene(p, res=(12, 7), spp=5, integrator={"type": "direct"})
    assert _film_size(s) == (12, 7)
    assert s.sensors()[0].sampler().sample_count() == 5
    assert "DirectIntegrator" in str(s.integrator())


def test_scene_without_sensor_cannot_take_res(tmp_path):
    p = _write(tmp_path, "nosensor.xml",
               '<scene version="3.0.0"><shape type="sphere"/></scene>')
    assert isinstance(load_scene(p), mi.Scene)
    with pytest.raises(SceneError, match="no <sensor>"):
        load_scene(p, res=(8, 8))


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="scene file not found: .*nothere.xml"):
        load_scene(str(tmp_path / "nothere.xml"))


def test_malformed_xml_names_the_line(tmp_path):
    p = _write(tmp_path, "bad.xml", '<scene version="3.0.0">\n  <shape type="sphere">\n'
                                    '</scene>\n')
    with pytest.raises(SceneError, match=r"bad\.xml.*line \d+"):
        load_scene(p)


def test_unknown_plugin_and_bad_parameter(tmp_path):
    p = _write(tmp_path, "unk.xml", '<scene version="3.0.0"><shape type="spherez"/></scene>')
    with pytest.raises(SceneError, match=r'"spherez".*not found'):
        load_scene(p)
    with pytest.raises(SceneError, match=r"lightcutz"):
        load_scene(CBOX_AREA, integrator={"type": "lightcutz"})
    p = _write(tmp_path, "badp.xml", '<scene version="3.0.0"><shape type="sphere">'
                                     '<float name="radiusss" value="1"/></shape></scene>')
    with pytest.raises(SceneError, match=r"radiusss"):
        load_scene(p)
    # the message is one line
    try:
        load_scene(p)
    except SceneError as e:
        assert "\n" not in str(e)


def test_a_generated_scene_without_its_meshes_says_how_to_write_them(tmp_path):
    """room.xml on a fresh clone has no meshes yet: load_scene names the missing file and
    how to write them (lightcuts_scenes), not only Mitsuba's 'file not found'."""
    import shutil
    shutil.copy(SCENES / "room.xml", tmp_path / "room.xml")
    with pytest.raises(SceneError, match=r"room_\w+\.ply.*not found.*ensure_for.*make_scenes"):
        load_scene(str(tmp_path / "room.xml"), res=(8, 6))


def test_a_failed_load_kept_in_a_traceback_does_not_crash_the_next_render(tmp_path):
    """A scene whose mesh is missing fails to load; while its SceneError is kept (a
    notebook's last traceback, pytest's report of a failed test), another scene still
    renders. The error once held the half-instantiated emitters, which stayed registered
    with Dr.Jit: the next render's emitter sampling traced them and segfaulted (in a
    subprocess here, since a crash would take the test runner with it)."""
    bad = _write(tmp_path, "bad.xml", '<scene version="3.0.0"><shape type="rectangle">'
                 '<emitter type="area"/></shape><shape type="ply">'
                 '<string name="filename" value="missing.ply"/><emitter type="area"/>'
                 '</shape></scene>')
    code = f"""
import lightcuts_mi, mitsuba as mi
mi.set_variant({mi.variant()!r})
from lightcuts_mi.scene_io import SceneError, load_scene
try:
    load_scene({bad!r})
except SceneError as e:
    kept = e
assert "missing.ply" in str(kept)
scene = load_scene({CBOX_AREA!r}, res=(8, 8))
mi.load_dict({{"type": "lightcuts", "area_vpls": 16, "indirect_vpls": 0}}).render(scene, spp=1)
print("rendered")
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0 and "rendered" in p.stdout, (p.returncode, p.stderr[-2000:])


@pytest.mark.skipif(not SHARED_CBOX.exists(), reason="shared scenes not present")
def test_relative_paths_resolve_from_another_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = [str(p) for p in scene_io.file_resolver()]
    s = load_scene(str(SHARED_CBOX), res=(16, 12), spp=2)   # film+sampler live in an include
    assert _film_size(s) == (16, 12)
    assert s.sensors()[0].sampler().sample_count() == 2
    assert len(s.shapes()) >= 1 and len(s.emitters()) == 1
    assert [str(p) for p in scene_io.file_resolver()] == before   # resolver restored
    files = scene_io.scene_files(str(SHARED_CBOX))
    assert any(f.endswith("base.xml") for f in files) and len(files) == 4


def test_scene_bbox_diag():
    s = load_scene(CBOX_AREA)
    assert scene_io.scene_bbox_diag(s) == pytest.approx(2 * np.sqrt(3), rel=1e-4)


@pytest.mark.parametrize("path", sorted(glob.glob(str(SCENES / "*.xml"))),
                         ids=lambda p: os.path.basename(p))
def test_project_scenes_load_and_render(path):
    import lightcuts_scenes
    if os.path.basename(path) == "hall.xml" and not os.environ.get("LIGHTCUTS_SLOW_TESTS"):
        pytest.skip("3M triangles, ~10 s to load: tests/test_scenes.py checks it; "
                    "LIGHTCUTS_SLOW_TESTS=1 loads it here too")
    lightcuts_scenes.ensure_for(path)   # the generated meshes of room.xml / hall.xml
    s = load_scene(path, res=(16, 16), spp=4)
    img = np.array(mi.render(s))
    assert img.shape == (16, 16, 3)
    assert np.all(np.isfinite(img))
    assert img.mean() > 0.02                  # the lights light the scene


# ---------------------------------------------------------------------------- imageio

def test_exr_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    img = (rng.random((9, 13, 3)) * 10).astype(np.float32)
    p = imageio.write_exr(str(tmp_path / "a.exr"), img)
    np.testing.assert_array_equal(imageio.read_image(p), img)
    g = imageio.write_exr(str(tmp_path / "g.exr"), img[:, :, 0])
    np.testing.assert_array_equal(imageio.read_image(g)[:, :, 1], img[:, :, 0])
    png = imageio.write_png_preview(str(tmp_path / "a.png"), img / 10)
    back = imageio.read_image(png)
    assert back.shape == img.shape and np.abs(back - img / 10).max() < 0.01
    hm = imageio.write_heatmap_png(str(tmp_path / "h.png"), img[:, :, 0], "err", log=True)
    assert imageio.read_image(hm).shape[0] > 9


def test_write_to_missing_folder_raises_and_leaves_nothing(tmp_path):
    img = np.ones((4, 4, 3), np.float32)
    target = tmp_path / "missing" / "x.exr"
    with pytest.raises(OSError, match="missing"):
        imageio.write_exr(str(target), img)
    assert not target.exists() and not (tmp_path / "missing").exists()
    with pytest.raises(OSError, match="missing"):
        imageio.write_png_preview(str(target.with_suffix(".png")), img)


def test_failed_write_keeps_existing_file(tmp_path, monkeypatch):
    p = str(tmp_path / "keep.exr")
    old = np.full((4, 5, 3), 2.0, np.float32)
    imageio.write_exr(p, old)
    before = open(p, "rb").read()

    def broken(tmp, arr):                      # writes garbage, then fails
        with open(tmp, "wb") as f:
            f.write(b"garbage")
        raise RuntimeError("disk full")
    monkeypatch.setattr(imageio, "encode_exr", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        imageio.write_exr(p, np.zeros((4, 5, 3), np.float32))
    assert open(p, "rb").read() == before
    assert sorted(os.listdir(tmp_path)) == ["keep.exr"]      # no temporary left behind
    with pytest.raises(ValueError, match="shape"):
        imageio.write_exr(p, np.zeros((5,), np.float32))
    assert open(p, "rb").read() == before


def test_integrator_params_and_scene_defaults(tmp_path):
    assert scene_io.integrator_params(CBOX_AREA) == {"type": "path", "max_depth": 2}
    assert scene_io.integrator_params(_write(tmp_path, "bare.xml", SENSOR_ONLY)) == {}
    assert scene_io.scene_defaults(CBOX_AREA) == {"res_x": "128", "res_y": "128", "spp": "16"}
    if SHARED_CBOX.exists():                   # defaults declared in an included fragment
        assert scene_io.scene_defaults(str(SHARED_CBOX))["res"] == "256"
        assert scene_io.integrator_params(str(SHARED_CBOX), {"max_depth": 3})["max_depth"] == 3
