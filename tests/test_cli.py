"""The command line, driven as a user would: ``python -m lightcuts_mi ...`` in a subprocess.

Every subprocess pays ~1-4 s of import + JIT, so scenes are tiny (8x8 .. 32x32, 64 VPLs).
"""
import glob
import json
import os
import pty
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, assert_usage_error, cli
from lightcuts_mi.imageio import read_image, write_exr

CBOX_AREA = os.path.join(ROOT, "scenes", "cbox_area.xml")
STAT_KEYS = ("vpls_total", "shadow_rays", "time_total_s")


@pytest.fixture
def scene_copy(tmp_path):
    """cbox_area.xml copied into tmp_path (it has no assets), so caches stay in tmp_path."""
    dst = tmp_path / "cbox_area.xml"
    shutil.copy(CBOX_AREA, dst)
    return dst


# ----------------------------------------------------------------------------- render

@pytest.mark.parametrize("integrator", ["vpl", "lightcuts"])
def test_render_happy_path(tmp_path, integrator):
    out = tmp_path / "out" / "img.exr"          # the folder is created after the render
    stats_json = tmp_path / "stats" / "s.json"
    args = ["render", CBOX_AREA, "-o", out, "--res", "32x32", "--spp", "2",
            "-D", "area_vpls=64", "-D", "indirect_vpls=0", "--stats-json", stats_json]
    if integrator == "vpl":
        args += ["--integrator", "vpl"]          # lightcuts: the default for a 'path' scene
    p = cli(*args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    img = read_image(out)
    assert img.shape == (32, 32, 3)
    assert np.isfinite(img).all() and img.mean() > 0.01
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stats = json.loads(stats_json.read_text())
    for k in STAT_KEYS:
        assert k in stats and k in p.stdout
    assert stats["integrator"] == integrator
    assert stats["vpls_total"] == 64              # -D went to the integrator
    assert stats["spp"] == 2                      # --spp honoured
    # one shading point per camera sample that hits a non-emitting surface (most do)
    assert 0.5 * 32 * 32 * 2 < stats["shading_points"] <= 32 * 32 * 2
    assert stats["shadow_rays"] > 0
    assert stats["width"] == 32 and stats["height"] == 32
    assert stats["preview"] == str(png)
    umask = os.umask(0o022)
    os.umask(umask)
    for f in (out, png, stats_json):              # as any new file, not owner-only 0600
        assert f.stat().st_mode & 0o777 == 0o666 & ~umask, oct(f.stat().st_mode)
    assert not list(out.parent.glob(".*tmp*"))   # no temporary files left behind
    assert "\r" not in p.stderr and "[#" not in p.stderr  # no progress bar when piped


def test_render_progress_bar_on_a_terminal(tmp_path):
    """On a terminal (a pty as stderr) the phases are drawn as progress bars."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "lightcuts_mi", "render", CBOX_AREA,
                             "-o", tmp_path / "t.exr", "--res", "8x8", "--spp", "1",
                             "-D", "area_vpls=16"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    proc.stdout.read()
    assert proc.wait(timeout=120) == 0
    err = b"".join(chunks).decode()
    for phase in ("VPLs and light trees", "camera pass", "cuts and shading"):
        assert f"lightcuts-mi: {phase}" in err, err
    assert "100.0%" in err and "\r" in err


def test_render_heatmaps(tmp_path):
    out = tmp_path / "hm.exr"
    p = cli("render", CBOX_AREA, "-o", out, "--res", "24x24", "-D", "area_vpls=64",
            "--heatmaps", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    for key in ("cut_size", "shadow_rays"):
        png = tmp_path / f"hm_{key}.png"
        assert png.exists() and read_image(str(png)).std() > 0  # a real colour map
    q = cli("render", CBOX_AREA, "-o", tmp_path / "v.exr", "--res", "8x8", "--integrator", "vpl",
            "--heatmaps", cwd=tmp_path)
    assert_usage_error(q, "--heatmaps", "lightcuts")
    assert not (tmp_path / "v.exr").exists()


def test_render_estimator_shorthand(tmp_path):
    """--estimator is -D estimator=...: it reaches the lightcuts integrator."""
    estimator = "stochastic"
    js = tmp_path / "s.json"
    p = cli("render", CBOX_AREA, "-o", tmp_path / "e.exr", "--res", "8x8", "--spp", "1",
            "-D", "area_vpls=16", "--estimator", estimator, "--stats-json", js, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(js.read_text())["estimator"] == estimator
    assert read_image(tmp_path / "e.exr").shape == (8, 8, 3)


def _option_help(help_text: str, option: str) -> str:
    """The help of ``option`` in ``render --help`` (up to the next option), on one line."""
    after = help_text.split(f"\n  {option} ", 1)[1]
    return " ".join(after.split("\n  -", 1)[0].split())


def test_render_help_lists_the_schema_values(capsys):
    """The shorthands' help names every value the integrator's schema accepts (the
    values are checked by the schema itself, not by argparse: see test_errors)."""
    from lightcuts_mi.cli import build_parser
    from lightcuts_mi.integrators.lightcuts import LightcutsIntegrator

    with pytest.raises(SystemExit):
        build_parser().parse_args(["render", "--help"])
    text = capsys.readouterr().out
    assert "--estimator stochastic" in text.split("example")[-1]     # an example uses it
    for option, param in (("--estimator", "estimator"), ("--coherence", "coherence")):
        choices = LightcutsIntegrator.SCHEMA[param].choices
        assert choices, param
        line = _option_help(text, option)
        for value in choices:
            assert value in line, (option, value, line)
    assert LightcutsIntegrator.SCHEMA["estimator"].default in _option_help(text, "--estimator")


def test_render_scene_integrator_defaults_and_merge(tmp_path):
    """The scene's own vpl integrator is the default and its parameters are merged under
    -D; a -D naming a <default> of an included defaults-only fragment goes to the scene."""
    text = open(CBOX_AREA).read()
    start, end = text.index('<integrator type="path">'), text.index("</integrator>") + 13
    text = (text[:start] + '<include filename="frag.xml"/>'
            '<integrator type="vpl"><integer name="area_vpls" value="32"/>'
            '<integer name="indirect_vpls" value="0"/>'
            '<integer name="vpl_seed" value="3"/></integrator>' + text[end:])
    text = text.replace('value="0.63, 0.065, 0.05"', 'value="$red_r, 0.065, 0.05"')
    (tmp_path / "own.xml").write_text(text)
    (tmp_path / "frag.xml").write_text(
        '<scene version="3.0.0"><default name="red_r" value="0.63"/></scene>')
    js = tmp_path / "s.json"
    p = cli("render", "own.xml", "-o", "o.exr", "--res", "8x8", "--spp", "1",
            "-D", "red_r=0.9", "-D", "area_vpls=48", "--stats-json", js, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    stats = json.loads(js.read_text())
    assert stats["integrator"] == "vpl"
    assert stats["vpls_total"] == 48 and stats["spp"] == 1
    assert read_image(tmp_path / "o.exr").shape == (8, 8, 3)


@pytest.mark.parametrize("scene", ["room.xml", "sky_dome.xml"])
def test_render_generated_scene_writes_its_meshes(tmp_path, scene):
    """A generated scene on a fresh clone has no meshes yet: render writes them first
    (once), also for a scene that loads another one's meshes (sky_dome.xml: the Room's)."""
    shutil.copy(os.path.join(ROOT, "scenes", scene), tmp_path / scene)
    p = cli("render", scene, "-o", "out.exr", "--res", "8x6", "--spp", "1",
            "-D", "area_vpls=2", cwd=tmp_path, timeout=600)   # (cold kernels: minutes)
    assert p.returncode == 0, p.stderr
    assert f"writing the meshes of {scene}" in p.stderr
    assert (tmp_path / "generated" / "room.json").is_file()
    assert len(list((tmp_path / "generated").glob("room_*.ply"))) > 5
    assert read_image(tmp_path / "out.exr").shape == (6, 8, 3)


# ----------------------------------------------------------------------------- reference

def test_reference(tmp_path, scene_copy):
    out = tmp_path / "ref.exr"
    args = ["reference", scene_copy, "-o", out, "--res", "16x16", "--spp", "16",
            "--cache-dir", tmp_path / "cache", "--stats-json", tmp_path / "r.json"]
    p = cli(*args, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    img = read_image(out)
    assert img.shape == (16, 16, 3)
    assert np.isfinite(img).all() and img.mean() > 0.01
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"   # preview, as render
    cached = list((tmp_path / "cache").glob("cbox_area-d2-s16-*.exr"))
    assert len(cached) == 1
    np.testing.assert_array_equal(read_image(cached[0]), img)
    stats = json.loads((tmp_path / "r.json").read_text())
    assert stats["spp"] == 16 and stats["max_depth"] == 2 and stats["cache_hit"] is False
    q = cli(*args, cwd=tmp_path)                  # the same settings: served from the cache
    assert q.returncode == 0, q.stderr
    assert "from the cache" in q.stdout
    assert json.loads((tmp_path / "r.json").read_text())["cache_hit"] is True


# ----------------------------------------------------------------------------- compare

def test_compare(tmp_path):
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.2, 1.0, (8, 12, 3)).astype(np.float32)
    write_exr(tmp_path / "ref.exr", ref)
    write_exr(tmp_path / "test.exr", ref * 1.1)
    js = tmp_path / "m.json"
    p = cli("compare", "test.exr", "ref.exr", "--json", js, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "rmse" in p.stdout and "mean_bias" in p.stdout
    m = json.loads(js.read_text())
    assert m["mean_bias"] == pytest.approx(0.1, abs=1e-4)
    assert m["rmse"] == pytest.approx(float(np.sqrt(np.mean((0.1 * ref) ** 2))), rel=1e-3)
    assert m["mean_rel_err"] == pytest.approx(0.1, abs=1e-4)
    heat = tmp_path / "test_error.png"            # the error heat map, beside TEST by default
    assert m["heatmap"] == str(heat) and str(heat) in p.stdout
    assert read_image(heat).std() > 0             # colour bar and labels on a uniform map
    q = cli("compare", "test.exr", "ref.exr", "--heatmap", "maps/err.png", "--stats-json",
            "m2.json", cwd=tmp_path)
    assert q.returncode == 0, q.stderr
    assert (tmp_path / "maps" / "err.png").is_file()
    assert json.loads((tmp_path / "m2.json").read_text())["rmse"] == pytest.approx(m["rmse"])
    heat.unlink()
    r = cli("compare", "test.exr", "ref.exr", "--no-heatmap", cwd=tmp_path)
    assert r.returncode == 0 and not heat.exists()


@pytest.mark.parametrize("command", ["render", "reference", "compare", "bench", None])
def test_help_shows_an_example(command):
    p = cli(*([command] if command else []), "--help")
    assert p.returncode == 0 and p.stderr == ""
    assert "example" in p.stdout
    assert f"lightcuts-mi {command or 'render'} " in p.stdout.split("example")[-1]


def test_entry_points(tmp_path):
    """``python -m lightcuts_mi`` and the installed ``lightcuts-mi`` script agree."""
    p = cli("--help")
    assert p.returncode == 0 and "render" in p.stdout and "reference" in p.stdout
    exe = shutil.which("lightcuts-mi")
    if exe is None:
        pytest.skip("the lightcuts-mi console script is not on PATH")
    q = subprocess.run([exe, "compare", "a.exr", "b.exr"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=60)
    assert_usage_error(q, "a.exr")


# ----------------------------------------------------------------------------- errors

def _bad_xml(tmp_path):
    (tmp_path / "bad.xml").write_text('<scene version="3.0.0"><shape type="sphere">\n</scene>')
    return "bad.xml"


ERROR_CASES = {
    # id: (args after the subcommand's scene, words the message must contain)
    "missing_scene": (["render", "nope.xml", "-o", "x.exr"], ["nope.xml", "not found"]),
    "malformed_xml": (["render", "@bad", "-o", "x.exr"], ["bad.xml"]),
    "bad_coherence": (["render", "@cbox", "-o", "x.exr", "--coherence", "bogus"],
                      ["coherence", "bogus"]),
    "negative_vpls": (["render", "@cbox", "-o", "x.exr", "-D", "area_vpls=-3"],
                      ["area_vpls", "-3"]),
    "unknown_param": (["render", "@cbox", "-o", "x.exr", "-D", "bogus_param=1"],
                      ["bogus_param"]),
    "unknown_param_suggestion": (["render", "@cbox", "-o", "x.exr", "-D", "area_vpl=8"],
                                 ["'area_vpl'", "did you mean 'area_vpls'", "res_x"]),
    "coherence_with_vpl": (["render", "@cbox", "-o", "x.exr", "--integrator", "vpl",
                            "--coherence", "spatial"], ["--coherence", "lightcuts"]),
    "bad_estimator": (["render", "@cbox", "-o", "x.exr", "--estimator", "bogus"],
                      ["'estimator'", "bogus", "accepted: auto, bounded, stochastic"]),
    "estimator_with_vpl": (["render", "@cbox", "-o", "x.exr", "--integrator", "vpl",
                            "--estimator", "stochastic"], ["--estimator", "lightcuts"]),
    "unknown_variant": (["render", "@cbox", "-o", "x.exr", "--variant", "foo_rgb"],
                        ["foo_rgb", "llvm_ad_rgb"]),
    "mono_variant": (["render", "@cbox", "-o", "x.exr", "--variant", "llvm_ad_mono"],
                     ["llvm_ad_mono", "RGB", "--variant llvm_ad_rgb"]),
    "scalar_variant": (["reference", "@cbox", "-o", "x.exr", "--variant", "scalar_rgb"],
                       ["scalar_rgb", "JIT", "llvm_ad_rgb"]),
    "output_in_proc": (["render", "@cbox", "-o", "/proc/lightcuts-mi-test/x.exr"],
                       ["/proc", "not writable"]),
    "output_under_file": (["render", "@cbox", "-o", "blocker/sub/x.exr"], ["blocker"]),
    "stats_under_file": (["render", "@cbox", "-o", "x.exr", "--stats-json", "blocker/s.json"],
                         ["blocker", "stats"]),
    "output_not_exr": (["render", "@cbox", "-o", "x.png"], ["x.png", ".exr"]),
    "bad_res": (["render", "@cbox", "-o", "x.exr", "--res", "32"], ["--res", "32"]),
    "reference_unknown_define": (["reference", "@cbox", "-o", "x.exr", "-D", "nope=1"],
                                 ["nope"]),
    "reference_output_under_file": (["reference", "@cbox", "-o", "blocker/x.exr"],
                                    ["blocker"]),
    "compare_missing": (["compare", "t.exr", "missing.exr"], ["missing.exr"]),
    "compare_not_an_image": (["compare", "t.exr", "blocker"], ["blocker", "cannot read"]),
    "compare_sizes_differ": (["compare", "t.exr", "t3.exr"], ["2x2", "3x3", "--res"]),
    "compare_heatmap_not_png": (["compare", "t.exr", "t.exr", "--heatmap", "e.exr"],
                                ["e.exr", ".png"]),
    "compare_json_under_file": (["compare", "t.exr", "t.exr", "--json", "blocker/m.json"],
                                ["blocker"]),
}


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_errors(tmp_path, scene_copy, case):
    args, mentions = ERROR_CASES[case]
    (tmp_path / "blocker").write_text("a file, not a folder")
    write_exr(tmp_path / "t.exr", np.ones((2, 2, 3), np.float32))
    write_exr(tmp_path / "t3.exr", np.ones((3, 3, 3), np.float32))
    subst = {"@cbox": scene_copy.name, "@bad": _bad_xml(tmp_path)}
    if case == "output_in_proc" and not os.path.isdir("/proc"):
        pytest.skip("no /proc")
    before = sorted(os.listdir(tmp_path))
    cmd = [subst.get(a, a) for a in args]
    if cmd[0] != "compare":  # small, fast renders should a case unexpectedly get that far
        cmd[1:1] = ["--res", "8x8", "--spp", "1"]
    p = cli(*cmd, cwd=tmp_path)
    assert_usage_error(p, *mentions)
    assert sorted(os.listdir(tmp_path)) == before   # nothing created, not even a temp file
    for wrapper in MITSUBA_WRAPPER:                 # only what is wrong, in our words
        assert wrapper not in p.stderr, p.stderr


#: Mitsuba's words around a plugin's own error (see lightcuts_mi.cli.common.error_line)
MITSUBA_WRAPPER = ("failed to instantiate", "unknown plugin", "dictionary node", ".cpp:",
                   "Traceback")


@pytest.mark.parametrize("args, param", [
    (["-D", "area_vpls=-3"], "area_vpls"),
    (["--error-threshold", "-1"], "error_threshold"),
    (["--estimator", "mc"], "estimator"),
    (["--estimator", "stochastic", "--coherence", "reconstruction"], "coherence"),
])
def test_parameter_error_is_only_our_message(tmp_path, scene_copy, args, param):
    """A bad integrator value: one line, the integrator and the parameter named, none of
    Mitsuba's 'failed to instantiate unknown plugin of type ...' around it."""
    p = cli("render", scene_copy.name, "-o", "x.exr", "--res", "8x8", "--spp", "1", *args,
            cwd=tmp_path)
    assert_usage_error(p, f"lightcuts-mi: error: integrator 'lightcuts': parameter '{param}'")
    for wrapper in MITSUBA_WRAPPER:
        assert wrapper not in p.stderr, p.stderr
    assert not (tmp_path / "x.exr").exists()


def test_error_line_strips_mitsubas_wrapper():
    """What ``mi.load_dict`` raises for a bad parameter (Mitsuba wraps the plugin's
    ValueError in a RuntimeError: its text after a prefix and a traceback), and the line
    the command line makes of it; an XML element keeps its location."""
    import mitsuba as mi
    from lightcuts_mi.scene_io import error_line

    def raised(load):
        with pytest.raises(RuntimeError) as info:
            load()
        return info.value

    e = raised(lambda: mi.load_dict({"type": "lightcuts", "area_vpls": -3}))
    assert "failed to instantiate" in str(e)          # Mitsuba's wrapper, in Python too
    assert str(e).rstrip().endswith("ValueError: parameter 'area_vpls' must be >= 0 (got -3)")
    assert error_line(e) == "integrator 'lightcuts': parameter 'area_vpls' must be >= 0 (got -3)"
    e = raised(lambda: mi.load_dict({"type": "lightcuts", "area_vpl": 4096}))
    assert error_line(e) == ("Found 1 unreferenced property in integrator 'lightcuts': "
                             'integer "area_vpl": 4096')
    e = raised(lambda: mi.load_string('<integrator version="3.0.0" type="lightcuts">'
                                      '<string name="estimator" value="mc"/></integrator>'))
    assert error_line(e) == ("At string (line 1, col 2): integrator 'lightcuts': parameter "
                             "'estimator': unknown value 'mc'; accepted: auto, bounded, stochastic")
    e = raised(lambda: mi.load_dict({"type": "path", "max_depth": "x"}))   # a C++ plugin
    assert error_line(e) == ('integrator \'path\': The property "max_depth" has the wrong '
                             "type (expected integer, got string)")


def test_failed_render_keeps_existing_output(tmp_path, scene_copy):
    """A failed run neither clobbers an existing output nor creates the output's folder."""
    old = np.full((4, 4, 3), 0.5, np.float32)
    write_exr(tmp_path / "keep.exr", old)
    (tmp_path / "keep.json").write_text('{"old": true}')
    before = sorted(os.listdir(tmp_path))
    p = cli("render", scene_copy.name, "-o", "keep.exr", "--stats-json", "keep.json",
            "--res", "8x8", "--spp", "1", "--coherence", "bogus", cwd=tmp_path)
    assert_usage_error(p, "bogus")
    np.testing.assert_array_equal(read_image(tmp_path / "keep.exr"), old)
    assert (tmp_path / "keep.json").read_text() == '{"old": true}'
    p = cli("render", scene_copy.name, "-o", "new/dir/x.exr", "--res", "8x8",
            "-D", "area_vpls=-3", cwd=tmp_path)
    assert_usage_error(p, "area_vpls")
    assert sorted(os.listdir(tmp_path)) == before


def test_unwritable_output_folder_fails_before_rendering(tmp_path, scene_copy):
    if os.geteuid() == 0:
        pytest.skip("root may write into a read-only folder (the /proc case covers root)")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        p = cli("render", scene_copy.name, "-o", "ro/sub/x.exr", "--res", "8x8", cwd=tmp_path)
        assert_usage_error(p, "ro", "not writable")
        assert os.listdir(ro) == []
    finally:
        ro.chmod(0o755)


def _has_cuda() -> bool:
    return bool(glob.glob("/dev/nvidia[0-9]*")) or shutil.which("nvidia-smi") is not None


@pytest.mark.skipif(_has_cuda(), reason="this machine has a GPU: cuda_ad_rgb may work")
def test_cuda_variant_without_a_gpu(tmp_path, scene_copy):
    write_exr(tmp_path / "keep.exr", np.full((2, 2, 3), 0.5, np.float32))
    p = cli("render", scene_copy.name, "-o", "keep.exr", "--res", "8x8",
            "--variant", "cuda_ad_rgb", cwd=tmp_path)
    assert_usage_error(p, "cuda_ad_rgb", "needs CUDA", "--variant llvm_ad_rgb")
    np.testing.assert_array_equal(read_image(tmp_path / "keep.exr"), 0.5)


# Dr.Jit refuses libLLVM < 15 itself (and prints one line of its own, at import); 15 and 16
# load and then abort on Mitsuba's kernels, which lightcuts_mi catches first
OLD_LLVM = sorted(p for p in glob.glob("/usr/lib/*/libLLVM-1[56].so*")
                  + glob.glob("/usr/lib/*/libLLVM.so.1[56]*") if os.path.isfile(p))
ANCIENT_LLVM = sorted(p for p in glob.glob("/usr/lib/*/libLLVM-1[0-4].so*") if os.path.isfile(p))


@pytest.mark.skipif(not OLD_LLVM, reason="no libLLVM 15/16 installed to test against")
@pytest.mark.parametrize("command", ["render", "reference"])
def test_too_old_llvm(tmp_path, scene_copy, command):
    p = cli(command, scene_copy.name, "-o", "x.exr", "--res", "8x8", "--spp", "1",
            env={"DRJIT_LIBLLVM_PATH": OLD_LLVM[0]}, cwd=tmp_path)
    assert_usage_error(p, "libLLVM 1", "libllvm19", "DRJIT_LIBLLVM_PATH")
    assert not (tmp_path / "x.exr").exists()


@pytest.mark.skipif(not ANCIENT_LLVM, reason="no libLLVM < 15 installed to test against")
def test_llvm_refused_by_drjit(tmp_path, scene_copy):
    p = cli("render", scene_copy.name, "-o", "x.exr", "--res", "8x8",
            env={"DRJIT_LIBLLVM_PATH": ANCIENT_LLVM[0]}, cwd=tmp_path)
    assert_usage_error(p, ANCIENT_LLVM[0], "libllvm19", foreign_lines=1)
    assert "too old" in p.stderr.splitlines()[0]        # Dr.Jit's own line


def test_bench_equal_time_writes_rows(tmp_path):
    """--sweep equal-time: every mode and path at each budget, against a reference."""
    import json

    out = tmp_path / "et.json"
    p = cli("bench", "--sweep", "equal-time", "--scene", CBOX_AREA, "--res", "16x12",
            "--budgets", "1", "2", "--area-vpls", "64", "--ref-spp", "16",
            "--cache-dir", tmp_path / "ref", "-o", out, timeout=600)
    assert p.returncode == 0, p.stderr
    rows = json.loads(out.read_text())
    modes = {r["mode"] for r in rows}
    assert modes == {"bounded-none", "bounded-spatial", "stochastic-none",
                     "stochastic-spatial", "path"}
    assert {r["budget"] for r in rows} == {1, 2} and all(r["spp"] >= 1 for r in rows)
    assert all(r["relmse"] >= 0 for r in rows) and "relmse_vs_path" in p.stdout
