"""lightcuts_mi.bench and ``lightcuts-mi bench``: rows files, settings, and a tiny sweep run
as a user would (subprocess), checked for the columns and finite errors."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from lightcuts_mi import bench

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COURTYARD = os.path.join(ROOT, "scenes", "courtyard.xml")
#: columns every row has (issue 6: scene, resolution, mode, repeats, time and phases,
#: speedup, nodes and rays per pixel, errors vs brute force and path tracer, spatial's)
COLUMNS = ("sweep", "scene", "resolution", "mode", "repeats", "time", "time_camera_s",
           "time_shading_s", "time_total_s", "time_vpls_s", "time_prepare_s", "speedup",
           "nodes_per_px", "rays_per_px", "err_bf_mean", "err_bf_p95", "err_ref_mean",
           "bias_ref", "clusters", "over_cut", "image", "err_image", "cut_image", "ref_image")
TINY = ["--quick", "--scene", COURTYARD, "--res", "32x24", "--modes", "none", "spatial",
        "--area-vpls", "64", "--env-vpls", "64", "--indirect-vpls", "256", "--ref-spp", "4",
        "--bf-points", "256"]


def cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "lightcuts_mi", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def assert_usage_error(p, *mentions):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lightcuts-mi: error: "), p.stderr
    for m in mentions:
        assert m in lines[0], (m, lines[0])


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
        bench.preset("tiny", modes=("none", "bogus")).validate()
    with pytest.raises(ValueError, match="repeats"):
        bench.preset("tiny", repeats=0).validate()
    with pytest.raises(ValueError, match="unknown preset"):
        bench.preset("huge")
    q = bench.preset("quick", repeats=None)          # None: keep the preset's value
    assert q.repeats == 1 and q.resolutions == ((160, 120), (80, 60))
    assert bench.BenchConfig().resolutions[0] == (1024, 768)
    assert bench.BenchConfig().modes == ("none", "reconstruction", "sharing", "spatial")


def test_plan_skips_missing_light_scenes(tmp_path):
    msgs = []
    cfg = bench.preset("tiny", scenes_dir=str(tmp_path))
    assert bench.plan(cfg, ("lights",), log=msgs.append) == []
    assert len(msgs) == 1 and "lights_disk.xml" in msgs[0] and "skipping" in msgs[0]
    jobs = bench.plan(cfg, ("resolution",), log=msgs.append)
    assert [j.res for j in jobs] == [(48, 36), (32, 24)]
    assert all(j.modes[0] == "none" for j in jobs)
    assert jobs[0].vpl["area_vpls"] == 64             # the preset's override wins


def test_scene_vpl_defaults():
    assert bench.sweep_vpl_params(COURTYARD) == bench.DEFAULT_VPLS
    room = os.path.join(ROOT, "scenes", "room.xml")
    if os.path.isfile(room):
        assert bench.sweep_vpl_params(room)["indirect_vpls"] == 32000
        assert bench.sweep_vpl_params(room, {"indirect_vpls": 10})["indirect_vpls"] == 10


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


@pytest.mark.parametrize("args, mention", [
    (["-o", "rows.txt"], ".csv or .json"),
    (["--modes", "none", "bogus"], "bogus"),
    (["--res", "32"], "WIDTHxHEIGHT"),
    (["--scene", "missing.xml"], "missing.xml"),
    (["--sweep", "diagonal"], "--sweep"),
])
def test_bench_usage_errors(tmp_path, args, mention):
    p = cli("bench", *args, cwd=tmp_path)
    assert_usage_error(p, mention)
    assert not list(tmp_path.iterdir())                # nothing written


def test_bench_help_has_an_example():
    p = cli("bench", "--help")
    assert p.returncode == 0 and "lightcuts-mi bench --quick" in p.stdout
