"""The figure notebooks run top to bottom (nbclient) at the tiny size and draw their figures;
and ``benchmarks/lab.py``, what they (and the benchmarks) take the project's scenes,
presets and rows files from.

``LIGHTCUTS_NB_QUICK=1`` selects the tiny sweep (courtyard at 48x36 and 32x24, 64 VPLs per
light, 1 repeat); an empty ``LIGHTCUTS_NB_RESULTS`` makes the notebooks measure instead of
reading a rows file, and a rows file there makes them read it.
"""
import os
import sys

import pytest

from lightcuts_mi import bench

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = os.path.join(ROOT, "notebooks")
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))   # as the notebooks do
import lab  # noqa: E402


# ----------------------------------------------------------------------------- the lab

def test_lab_presets_name_the_project_scenes(tmp_path):
    tiny = lab.preset("tiny")
    assert tiny.scene == os.path.join(lab.SCENES_DIR, "courtyard.xml")
    assert tiny.light_scenes == tuple(p for p in lab.light_scene_paths().values()
                                      if os.path.isfile(p))
    assert tiny.vpls == {"area_vpls": 64, "env_vpls": 64, "indirect_vpls": 256}
    assert tiny.resolutions == ((48, 36), (32, 24)) and tiny.light_vpls == 64
    assert lab.preset("quick").resolutions == bench.PRESETS["quick"]["resolutions"]
    with pytest.raises(ValueError, match="accepted: full, quick, tiny"):
        lab.preset("huge")
    room = os.path.join(lab.SCENES_DIR, "room.xml")
    # the Room's VPLs (SCENE_VPLS) under the preset's and the overrides', through plan
    full = lab.preset("full", scene=room)
    assert bench.plan(full)[0].vpl == {**bench.DEFAULT_VPLS, **lab.SCENE_VPLS["room"]}
    quick = lab.preset("quick", scene=room, vpls={"indirect_vpls": 10})
    assert quick.vpls == {**lab.SCENE_VPLS["room"], "indirect_vpls": 10}
    assert lab.preset("tiny", scenes_dir=str(tmp_path)).light_scenes == ()


def test_lab_rows_for_notebook_reads_rows_files(tmp_path):
    """The newest rows file with the sweep's rows; images looked for in <stem>_images/."""
    results = tmp_path / "results"
    (results / "old_images").mkdir(parents=True)
    (results / "old_images" / "a.exr").write_bytes(b"")
    row = {"sweep": "lights", "light": "disk", "mode": "none", "image": "/elsewhere/a.exr",
           "err_image": "/elsewhere/b.exr", "cut_image": "", "ref_image": ""}
    bench.write_rows(str(results / "old.json"), [row])
    bench.write_rows(str(results / "other.csv"), [dict(row, sweep="resolution")])
    rows, source = lab.rows_for_notebook("lights", str(results))
    assert source == f"1 rows read from {results / 'old.json'}"
    assert rows[0]["image"] == str(results / "old_images" / "a.exr")   # found beside it
    assert rows[0]["err_image"] == ""                                   # not found: blank
    # no rows file and no light scenes: no rows, nothing rendered
    rows, source = lab.rows_for_notebook("lights", str(tmp_path / "none"), "tiny",
                                         scenes_dir=str(tmp_path))
    assert rows == [] and "no light scenes" in source


# ----------------------------------------------------------------------------- notebooks


def execute(name, tmp_path, monkeypatch, results):
    """Run notebook ``name`` in a kernel that inherits the LIGHTCUTS_NB_* settings."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("LIGHTCUTS_NB_QUICK", "1")
    monkeypatch.setenv("LIGHTCUTS_NB_RESULTS", str(results))
    monkeypatch.setenv("LIGHTCUTS_NB_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("LIGHTCUTS_NB_CACHE", str(tmp_path / "refcache"))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": NOTEBOOKS}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = sum(1 for o in outputs if "image/png" in o.get("data", {}))
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    tables = sum(1 for o in outputs if "text/markdown" in o.get("data", {}))
    return pngs, tables, text


def test_fig3_resolution_runs_the_sweep(tmp_path, monkeypatch):
    (tmp_path / "empty").mkdir()
    pngs, tables, text = execute("fig3_resolution.ipynb", tmp_path, monkeypatch, tmp_path / "empty")
    assert "measured now" in text
    assert pngs >= 2 and tables == 1          # Figure 3, the image grid; the error table
    # every mode's render, error and cut-size maps were written
    names = os.listdir(tmp_path / "out")
    for m in bench.RESOLUTION_MODES:
        for suffix in ("", "_err", "_cut"):
            assert f"courtyard_48x36_{m}{suffix}.exr" in names


def test_fig4_light_complexity_runs_the_sweep(tmp_path, monkeypatch):
    (tmp_path / "empty").mkdir()
    pngs, tables, text = execute("fig4_light_complexity.ipynb", tmp_path, monkeypatch,
                                 tmp_path / "empty")
    missing = [p for p in lab.light_scene_paths().values() if not os.path.isfile(p)]
    if missing:
        assert "no light-complexity rows" in text
        pytest.skip("light-complexity scenes not generated yet: " + ", ".join(missing))
    assert "measured now" in text
    assert pngs >= 2 and tables == 1
    assert "light shapes: disk, cylinder, sphere" in text   # the stems less "lights_"


def test_fig3_reads_a_rows_file(tmp_path, monkeypatch):
    """A rows file in the results folder is read (nothing is rendered); no images in it."""
    results = tmp_path / "results"
    results.mkdir()
    rows = []
    for (w, h) in ((64, 48), (32, 24)):
        for m, sp in (("none", 1.0), ("reconstruction", 0.3), ("sharing", 0.8), ("spatial", 1.2)):
            rows.append({"sweep": "resolution", "scene": "courtyard", "light": "",
                         "resolution": f"{w}x{h}", "width": w, "height": h, "pixels": w * h,
                         "mode": m, "repeats": 1, "vpls": 432, "time": 1.0 / sp, "speedup": sp,
                         "nodes_vs_none": 0.6 if m != "none" else 1.0, "nodes_per_px": 100.0,
                         "rays_per_px": 60.0, "cut": 90.0, "err_bf_mean": 0.01,
                         "err_bf_p95": 0.02, "err_ref_mean": 0.3, "bias_ref": -0.01,
                         "clusters": 10 if m == "spatial" else None,
                         "over_cut": 0.03 if m == "spatial" else None,
                         "image": "/nonexistent/a.exr", "err_image": "", "cut_image": "",
                         "ref_image": ""})
    bench.write_rows(str(results / "bench.csv"), rows)
    pngs, tables, text = execute("fig3_resolution.ipynb", tmp_path, monkeypatch, results)
    assert "rows read from" in text and "bench.csv" in text
    assert pngs == 1 and tables == 1          # the figure; no images in these rows
    assert "no images" in text
    assert not (tmp_path / "out").exists()


def test_fig5_equal_time_runs_the_sweep(tmp_path, monkeypatch):
    (tmp_path / "empty").mkdir()
    pngs, tables, text = execute("fig5_equal_time.ipynb", tmp_path, monkeypatch,
                                 tmp_path / "empty")
    assert "measured now" in text and "path" in text
    assert pngs >= 1 and tables == 1
