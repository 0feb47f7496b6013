"""lightcuts_mi.bench and ``lightcuts-mi bench``: rows files, settings, the sweeps' jobs on
the scene paths given, and tiny sweeps run as a user would (subprocess), checked for the
columns and finite errors. (benchmarks/lab.py, the project's presets: test_notebooks.py.)"""
import json
import math
import os

import numpy as np
import pytest

from conftest import ROOT, assert_usage_error, cli
from lightcuts_mi import bench

COURTYARD = os.path.join(ROOT, "scenes", "courtyard.xml")
LIGHTS = {s: os.path.join(ROOT, "scenes", f"lights_{s}.xml") for s in ("disk", "sphere")}
#: columns every row has (issue 6: scene, resolution, mode, repeats, time and phases,
#: speedup, nodes and rays per pixel, errors vs brute force and path tracer, spatial's)
COLUMNS = ("sweep", "scene", "resolution", "mode", "repeats", "time", "time_camera_s",
           "time_shading_s", "time_total_s", "time_vpls_s", "time_prepare_s", "speedup",
           "nodes_per_px", "rays_per_px", "err_bf_mean", "err_bf_p95", "err_ref_mean",
           "bias_ref", "clusters", "over_cut", "image", "err_image", "cut_image", "ref_image")
TINY = ["--quick", "--scene", COURTYARD, "--res", "32x24", "--modes", "none", "spatial",
        "--area-vpls", "64", "--env-vpls", "64", "--indirect-vpls", "256", "--ref-spp", "4",
        "--bf-points", "256"]


# ----------------------------------------------------------------------------- rows files

ROWS = [{"sweep": "resolution", "scene": "s", "resolution": "4x3", "mode": "none", "time": 1.5,
         "speedup": 1.0, "clusters": None, "err_bf_mean": float("nan"), "image": ""},
        {"sweep": "resolution", "scene": "s", "resolution": "4x3", "mode": "spatial",
         "time": 0.75, "speedup": 2.0, "clusters": 12, "err_bf_mean": 0.01, "image": "",
         "time_common_cuts_s": 0.25}]


@pytest.mark.parametrize("ext", [".csv", ".json"])
def test_rows_round_trip(tmp_path, ext):
    path = bench.write_rows(str(tmp_path / f"rows{ext}"), ROWS)
    back = bench.read_rows(path)
    assert [r["mode"] for r in back] == ["none", "spatial"]
    assert back[1]["clusters"] == 12 and back[0]["clusters"] is None
    assert back[1]["speedup"] == 2.0 and back[1]["time_common_cuts_s"] == 0.25
    assert math.isnan(back[0]["err_bf_mean"])
    if ext == ".csv":   # the union of the rows' keys; a key a row lacks is blank
        assert back[0]["time_common_cuts_s"] is None
    with pytest.raises(ValueError, match=r"\.csv or \.json"):
        bench.write_rows(str(tmp_path / "rows.txt"), ROWS)


def test_format_table_chunks_line_up():
    a = bench.format_table(ROWS[:1], ["scene", "mode", "time"], widths={"mode": 14})
    b = bench.format_table(ROWS[1:], ["scene", "mode", "time"], header=False, widths={"mode": 14})
    lines = a.splitlines() + b.splitlines()
    assert len({len(x) for x in lines}) == 1, lines
    assert lines[1].split() == ["s", "none", "1.5"] and "-" in bench.format_table(ROWS, ["clusters"])


def test_config_validation_and_presets():
    with pytest.raises(ValueError, match="unknown coherence mode"):
        bench.preset("quick", modes=("none", "bogus")).validate()
    with pytest.raises(ValueError, match="repeats"):
        bench.preset("quick", repeats=0).validate()
    with pytest.raises(ValueError, match="unknown preset 'huge'; accepted: full, quick"):
        bench.preset("huge")
    q = bench.preset("quick", repeats=None)          # None: keep the preset's value
    assert q.repeats == 1 and q.resolutions == ((160, 120), (80, 60))
    assert q.scene is None and q.light_scenes == ()   # the presets name no scene
    mine = bench.preset("mine", presets={"mine": {"repeats": 7}}, warmup=0)
    assert (mine.repeats, mine.warmup) == (7, 0)
    assert bench.BenchConfig().resolutions[0] == (1024, 768)
    assert bench.BenchConfig().modes == ("none", "reconstruction", "sharing", "spatial")


def test_plan_takes_scene_paths(tmp_path):
    cfg = bench.preset("quick", scene=COURTYARD, light_scenes=list(LIGHTS.values()),
                       modes=("spatial", "none"), vpls={"area_vpls": 64})
    jobs = bench.plan(cfg, ("resolution", "lights"))
    res = [j for j in jobs if j.sweep == "resolution"]
    assert [(j.scene, j.res) for j in res] == [(COURTYARD, (160, 120)), (COURTYARD, (80, 60))]
    assert all(j.modes == ("none", "spatial") and j.light == "" for j in res)  # baseline first
    assert res[0].vpl["area_vpls"] == 64              # the override wins over DEFAULT_VPLS
    lights = [j for j in jobs if j.sweep == "lights"]
    # 'light': the stems less their common prefix; each lamp in cfg.light_vpls VPLs
    assert [(j.light, j.scene, j.res) for j in lights] == [
        (s, p, (160, 120)) for s, p in LIGHTS.items()]
    assert all(j.vpl["area_vpls"] == 256 and j.modes == ("none", "spatial") for j in lights)
    one = bench.plan(bench.preset("quick", light_scenes=[LIGHTS["disk"]]), ("lights",))
    assert one[0].light == "lights_disk"              # a single scene: its whole stem
    with pytest.raises(ValueError, match="resolution sweep: no scene"):
        bench.plan(bench.preset("quick"), ("resolution",))
    with pytest.raises(ValueError, match="light-complexity sweep: no scenes"):
        bench.plan(bench.BenchConfig(scene=COURTYARD), ("lights",))
    missing = str(tmp_path / "lights_cone.xml")
    with pytest.raises(FileNotFoundError, match="lights_cone.xml"):
        bench.plan(bench.preset("quick", light_scenes=[LIGHTS["disk"], missing]), ("lights",))
    with pytest.raises(ValueError, match="unknown sweep 'diagonal'"):
        bench.plan(cfg, ("diagonal",))


def test_scene_vpl_defaults(tmp_path):
    """DEFAULT_VPLS < the scene's own lightcuts integrator values < the overrides; no
    scene is known by its name (room.xml gets the defaults too)."""
    assert bench.sweep_vpl_params(COURTYARD) == bench.DEFAULT_VPLS
    assert bench.sweep_vpl_params(os.path.join(ROOT, "scenes", "room.xml")) == bench.DEFAULT_VPLS
    own = tmp_path / "own.xml"
    own.write_text('<scene version="3.0.0"><integrator type="lightcuts">'
                   '<integer name="indirect_vpls" value="77"/>'
                   '<integer name="max_cut_size" value="9"/></integrator></scene>')
    assert bench.sweep_vpl_params(str(own)) == {**bench.DEFAULT_VPLS, "indirect_vpls": 77}
    assert bench.sweep_vpl_params(str(own), {"indirect_vpls": 10, "env_vpls": None}) == \
        {**bench.DEFAULT_VPLS, "indirect_vpls": 10}


# ----------------------------------------------------------------------------- the CLI

def test_bench_quick_tiny(tmp_path):
    """The whole path at a tiny size: rows file with the columns, finite errors, images."""
    out = tmp_path / "res" / "rows.csv"
    p = cli("bench", *TINY, "-o", out, "--cache-dir", tmp_path / "ref", cwd=tmp_path, timeout=180)
    assert p.returncode == 0, p.stderr
    rows = bench.read_rows(str(out))
    assert [r["mode"] for r in rows] == ["none", "spatial"]
    for c in COLUMNS:
        assert c in rows[0], c
    for r in rows:
        assert r["resolution"] == "32x24" and r["repeats"] == 1 and r["sweep"] == "resolution"
        for k in ("err_bf_mean", "err_bf_p95", "err_ref_mean", "bias_ref", "time", "speedup"):
            assert np.isfinite(r[k]), (k, r[k])
        assert 0 <= r["err_bf_mean"] < 0.05          # lightcuts' 2% bound, on average
        assert r["time_total_s"] == pytest.approx(r["time"])
        assert r["rays_per_px"] > 0 and r["nodes_per_px"] > 0
        for k in ("image", "err_image", "cut_image", "ref_image"):
            assert os.path.isfile(r[k]) and r[k].startswith(str(tmp_path / "res" / "rows_images"))
    none, spatial = rows
    assert none["speedup"] == 1.0 and none["clusters"] is None
    assert spatial["clusters"] > 0 and 0 <= spatial["over_cut"] < 1
    assert spatial["speedup"] == pytest.approx(none["time"] / spatial["time"])
    assert "err_bf_mean" in p.stdout and "spatial" in p.stdout   # the table
    assert "speedup of spatial over none" in p.stdout


def test_bench_json_no_images(tmp_path):
    out = tmp_path / "rows.json"
    p = cli("bench", *TINY, "--modes", "none", "--no-images", "-o", out,
            "--cache-dir", tmp_path / "ref", cwd=tmp_path, timeout=180)
    assert p.returncode == 0, p.stderr
    rows = json.loads(out.read_text())
    assert len(rows) == 1 and rows[0]["mode"] == "none" and rows[0]["image"] == ""
    assert not (tmp_path / "rows_images").exists()


def test_bench_lights_sweep_takes_scene_paths(tmp_path):
    """--sweep lights on the scene files given: a row per file and mode, labelled by shape."""
    out = tmp_path / "lights.json"
    p = cli("bench", "--sweep", "lights", "--light-scenes", *LIGHTS.values(), "--quick",
            "--res", "24x18", "--modes", "none", "spatial", "--ref-spp", "4", "--bf-points",
            "64", "--no-images", "-o", out, "--cache-dir", tmp_path / "ref", cwd=tmp_path,
            timeout=300)
    assert p.returncode == 0, p.stderr
    rows = json.loads(out.read_text())
    assert [(r["light"], r["scene"], r["mode"]) for r in rows] == [
        (s, f"lights_{s}", m) for s in LIGHTS for m in ("none", "spatial")]
    assert all(r["sweep"] == "lights" and r["resolution"] == "24x18" for r in rows)
    assert all(0 <= r["err_bf_mean"] < 0.1 for r in rows)   # (sphere lamps at 24x18: ~5%)
    assert [r["clusters"] is None for r in rows] == [True, False, True, False]  # spatial's
    assert all(r["vpls"] == 16 * 256 for r in rows)   # 16 lamps of 256 VPLs each
    assert "speedup of spatial over none: disk " in p.stdout and ", sphere " in p.stdout


@pytest.mark.parametrize("args, mention", [
    (["-o", "rows.txt", "--scene", COURTYARD], ".csv or .json"),
    (["--modes", "none", "bogus", "--scene", COURTYARD], "bogus"),
    (["--res", "32"], "WIDTHxHEIGHT"),
    (["--scene", "missing.xml"], "missing.xml"),
    (["--sweep", "diagonal"], "--sweep"),
    ([], "needs --scene PATH"),                                   # the default sweep
    (["--sweep", "equal-time"], "needs --scene PATH"),
    (["--sweep", "lights"], "needs --light-scenes A.xml"),
    (["--sweep", "both", "--scene", COURTYARD], "needs --light-scenes"),
    (["--sweep", "lights", "--light-scenes", LIGHTS["disk"], "missing_lamp.xml"],
     "missing_lamp.xml"),
    (["--scene", COURTYARD, "--light-scenes", LIGHTS["disk"]], "takes no --light-scenes"),
    (["--sweep", "lights", "--scene", COURTYARD, "--light-scenes", LIGHTS["disk"]],
     "takes no --scene"),
])
def test_bench_usage_errors(tmp_path, args, mention):
    p = cli("bench", *args, cwd=tmp_path)
    assert_usage_error(p, mention)
    assert not list(tmp_path.iterdir())                # nothing written


def test_bench_help_has_an_example():
    p = cli("bench", "--help")
    assert p.returncode == 0 and "lightcuts-mi bench --quick --scene " in p.stdout
    assert "--light-scenes" in p.stdout
