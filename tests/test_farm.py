"""lightcuts_mi.farm: a frame is a function of the scene, ``spp`` and the seed alone: its
tasks on a Dask cluster give the image of one process, bit for bit, however the frame is
split (passes per task, tiles, the passes traced together; a worker lost mid-render), and
its failures are one line.

Tiny frames (24x16 .. 48x32, 64-256 VPLs): a local cluster of 2 workers is started once for
the module (a few seconds); each worker pays its JIT kernels once.
"""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES, assert_usage_error, cli
from lightcuts_mi.farm import Farm, FarmError, plan, worker_package
from lightcuts_mi.imageio import read_image
from lightcuts_mi.integrators.base import ManyLightIntegrator
from lightcuts_mi.scene_io import load_scene

SCENE = os.path.join(SCENES, "cbox_area.xml")
RES = (24, 16)
VPLS = {"area_vpls": 64, "indirect_vpls": 256, "vpl_seed": 7}
MODES = {
    "none": {},
    "spatial": {"coherence": "spatial"},
    # emitter leaves and fresh indirect VPLs per pass
    "stochastic": {"coherence": "spatial", "estimator": "stochastic", "indirect": "vpls"},
    # emitter leaves only: pass-independent lights (a camera pass's samples shaded
    # together; a worker that starts at a later task primes pass 0's lights)
    "stochastic-leaves": {"estimator": "stochastic", "indirect": "vpls", "indirect_vpls": 0},
    # the stochastic default: path-traced indirect light
    "stochastic-paths": {"estimator": "stochastic", "indirect_vpls": 0},
}


def integ(mode):
    return {"type": "lightcuts", **VPLS, **MODES[mode]}


@pytest.fixture(scope="module")
def cluster():
    with Farm(2) as farm:
        yield farm


@pytest.fixture(scope="module")
def local():
    return Farm(0)


def test_workers_import_this_copy(cluster):
    import lightcuts_mi

    files = worker_package(cluster)
    assert len(files) == 2 and set(files.values()) == {lightcuts_mi.__file__}


def test_plan_depends_on_the_frame_only():
    tasks = plan(10, (30, 20), seed=5, passes_per_task=4, tiles=(2, 1))
    assert [t.passes for t in tasks] == [(0, 4)] * 2 + [(4, 8)] * 2 + [(8, 10)] * 2
    assert [t.tile for t in tasks[:2]] == [(0, 0, 15, 20), (15, 0, 15, 20)]
    assert {t.seed for t in tasks} == {5}     # (the samples are keyed by the frame's pixel)
    with pytest.raises(ValueError, match="tiles"):
        plan(4, (3, 2), tiles=(4, 1))


@pytest.mark.parametrize("mode,tiles", [("none", (1, 1)), ("spatial", (1, 1)),
                                        ("stochastic", (1, 1)), ("stochastic-leaves", (1, 1)),
                                        ("stochastic-paths", (1, 1)),
                                        ("none", (2, 2)), ("stochastic-leaves", (2, 1)),
                                        ("stochastic-paths", (2, 2))])
def test_two_workers_same_bits_as_one_process(cluster, local, mode, tiles):
    kw = dict(seed=3, res=RES, integrator=integ(mode), passes_per_task=2, tiles=tiles)
    a = local.render(SCENE, 4, **kw)
    b = cluster.render(SCENE, 4, **kw)
    assert b.stats["tasks"] == 2 * tiles[0] * tiles[1]
    assert os.getpid() not in {t["pid"] for t in b.tasks}
    assert np.array_equal(a.image, b.image), f"{mode} {tiles}: the images differ"
    assert np.array_equal(a.weights, b.weights)
    assert np.isfinite(a.image).all() and a.image[..., :3].mean() > 0


def _plain(mode, spp, seed, res=RES, path=SCENE):
    """The one-process render: ``integrator.render`` of the loaded scene."""
    scene = load_scene(path, res=res, integrator=integ(mode))
    return np.array(scene.integrator().render(scene, seed=seed, spp=spp))


@pytest.mark.parametrize("mode", list(MODES))
def test_any_passes_per_task_give_the_one_process_render(local, mode, monkeypatch):
    """Every camera sample is drawn from (seed, pass, pixel): the frame is the plain
    render's whatever passes a task holds and however many passes a camera pass traces
    (every mode: spatial shades each pass alone, ``none`` may shade a camera pass's
    passes together)."""
    plain = _plain(mode, 5, 3)
    for ppt in (1, 2, 5):
        farm = local.render(SCENE, 5, seed=3, res=RES, integrator=integ(mode),
                            passes_per_task=ppt)
        assert np.array_equal(plain, farm.image), f"{mode}, {ppt} passes per task"
    # camera passes of 2 passes each (a large frame's grouping) instead of all 5
    monkeypatch.setattr(ManyLightIntegrator, "CAMERA_SAMPLES", 2 * RES[0] * RES[1])
    assert np.array_equal(plain, _plain(mode, 5, 3)), f"{mode}: camera passes of 2"
    assert not np.array_equal(plain, _plain(mode, 5, 4))   # (another seed: other samples)


@pytest.mark.parametrize("mode", ["none", "stochastic-leaves", "stochastic-paths"])
def test_any_tiles_give_the_one_process_render(local, mode):
    """A tile's samples and random numbers are keyed by the frame's pixels: for a mode
    whose estimate is pointwise (``none``) tiles of any grid give the plain render."""
    plain = _plain(mode, 3, 1)
    for tiles in ((2, 2), (3, 1), (1, 4)):
        farm = local.render(SCENE, 3, seed=1, res=RES, integrator=integ(mode),
                            passes_per_task=2, tiles=tiles)
        assert np.array_equal(plain, farm.image), f"{mode}, tiles {tiles}"


@pytest.mark.parametrize("mode", ["spatial", "stochastic"])
def test_tiles_of_a_clustering_mode_are_refused(local, mode):
    """``spatial`` shares work between the points of a pass: a tile would end its clusters
    at its edges (another image), so tiles are refused, by the farm before any task and
    by ``render_part``, naming the coherence and what splits the frame instead; a tile
    that is the whole frame is the frame."""
    with pytest.raises(ValueError, match="tiles: coherence 'spatial'.*passes_per_task"):
        local.render(SCENE, 2, seed=1, res=RES, integrator=integ(mode), tiles=(2, 1))
    scene = load_scene(SCENE, res=RES, integrator=integ(mode))
    with pytest.raises(ValueError, match="coherence 'spatial'"):
        scene.integrator().render_part(scene, seed=1, spp=1, tile=(0, 0, 12, 16))
    whole = scene.integrator().render_part(scene, seed=1, spp=1, tile=(0, 0, *RES))
    plain = scene.integrator().render_part(scene, seed=1, spp=1)
    b = whole.border         # (a tile's sums have a border: nothing splats there here)
    inner = np.array(whole.image).reshape(RES[1] + 2 * b, RES[0] + 2 * b, 3)[b:-b, b:-b]
    assert np.array_equal(inner.ravel(), np.array(plain.image))


def test_tiles_are_filtered_as_one_frame(local, tmp_path):
    """With a Gaussian filter (radius 2) a tile's splats reach 2 pixels into its
    neighbours: the filter weights at the seams are those of the interior."""
    xml = open(SCENE).read().replace('<rfilter type="box"/>', '<rfilter type="gaussian"/>')
    assert "gaussian" in xml
    path = tmp_path / "cbox_gauss.xml"
    path.write_text(xml)
    kw = dict(seed=1, res=(32, 32), integrator=integ("none"), passes_per_task=8)
    whole = local.render(str(path), 8, **kw)
    tiled = local.render(str(path), 8, tiles=(2, 2), **kw)
    # (without the border the seam columns lose ~16% of their weight)
    seam = tiled.weights[4:28, 15:17].mean() / tiled.weights[4:28, 6:10].mean()
    assert abs(seam - 1) < 0.06, seam
    # the same samples splatted with the same weights: the same image (the float64 sums
    # differ only in the order of their terms: in their last bits, below float32's)
    assert np.allclose(tiled.weights, whole.weights, rtol=1e-12, atol=0)
    assert np.array_equal(tiled.image, whole.image)


def test_bad_scene_on_the_workers_is_one_line(cluster, tmp_path):
    """A mesh missing on the workers (the client reads only the XML and the film)."""
    xml = open(SCENE).read().replace(
        '<shape type="cube">', '<shape type="ply"><string name="filename" '
        'value="meshes/missing_table.ply"/></shape>\n    <shape type="cube">', 1)
    bad = tmp_path / "bad.xml"
    bad.write_text(xml)
    with pytest.raises(FarmError) as e:
        cluster.render(str(bad), 2, res=RES, integrator=integ("none"), passes_per_task=1)
    msg = str(e.value)
    assert "\n" not in msg and "missing_table.ply" in msg, msg
    assert msg.startswith("task ") and "on worker tcp://" in msg, msg
    out = tmp_path / "out.exr"
    p = cli("render", bad, "-o", out, "--res", "16x16", "--spp", "2", "--workers", "0",
            "--passes-per-task", "1")
    assert_usage_error(p, "task 0 (pass 0) failed in this process", "missing_table.ply")
    p = cli("render", bad, "-o", out, "--res", "16x16", "--spp", "2", "--workers", "2",
            "--passes-per-task", "1", timeout=180)
    assert_usage_error(p, "(pass ", "failed on worker tcp://", "missing_table.ply")
    assert not out.exists() and not out.with_suffix(".png").exists()


def test_unexpected_task_error_is_one_line(local, monkeypatch):
    """An exception that is not bad input (retried on a cluster) names the task, where it
    ran and the cause."""
    def boom(self, *args, **kw):
        raise RuntimeError("out of\nmemory")

    monkeypatch.setattr(ManyLightIntegrator, "render_part", boom)
    with pytest.raises(FarmError) as e:
        local.render(SCENE, 2, res=RES, integrator=integ("none"), passes_per_task=1)
    msg = str(e.value)
    assert msg.startswith("task 0 (pass 0) failed in this process (pid ") and \
        "RuntimeError: out of" in msg and "\n" not in msg, msg


def test_cli_workers_2_same_exr_as_workers_0(tmp_path):
    args = [SCENE, "--res", "24x16", "--spp", "4", "-D", "area_vpls=64", "-D",
            "indirect_vpls=0", "--estimator", "stochastic", "--passes-per-task", "2"]
    p0 = cli("render", *args, "-o", tmp_path / "w0.exr", "--workers", "0",
             "--stats-json", tmp_path / "w0.json")
    assert p0.returncode == 0, p0.stderr
    p2 = cli("render", *args, "-o", tmp_path / "w2.exr", "--workers", "2", timeout=180)
    assert p2.returncode == 0, p2.stderr
    assert "setup_share_of_task" in p2.stdout
    a, b = read_image(str(tmp_path / "w0.exr")), read_image(str(tmp_path / "w2.exr"))
    assert a.shape == (16, 24, 3) and np.array_equal(a, b)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cli_scheduler_and_farm_worker(tmp_path):
    """``dask scheduler`` + ``lightcuts-mi farm-worker`` + ``render --scheduler``."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.path.dirname(SCENES)}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--port",
                               str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=env)]
    try:
        for _ in range(100):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        procs.append(subprocess.Popen([sys.executable, "-m", "lightcuts_mi", "farm-worker",
                                       addr, "--nworkers", "1"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, env=env))
        args = [SCENE, "--res", "24x16", "--spp", "2", "-D", "area_vpls=64", "-D",
                "indirect_vpls=256", "--passes-per-task", "1"]
        p = cli("render", *args, "-o", tmp_path / "s.exr", "--scheduler", addr, timeout=180)
        assert p.returncode == 0, p.stderr
        p0 = cli("render", *args, "-o", tmp_path / "w0.exr", "--workers", "0")
        assert p0.returncode == 0, p0.stderr
        assert np.array_equal(read_image(str(tmp_path / "s.exr")),
                              read_image(str(tmp_path / "w0.exr")))
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGTERM)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.mark.parametrize("args,mentions", [
    (["--workers", "-1"], ["--workers must be >= 0", "-1"]),
    (["--workers", "two"], ["--workers expects an integer"]),
    (["--scheduler", "tcp://127.0.0.1:1"], ["cannot reach the Dask scheduler",
                                            "tcp://127.0.0.1:1", "refused"]),
    (["--scheduler", "nowhere"], ["--scheduler 'nowhere'", "tcp://HOST:PORT"]),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], ["--workers and --scheduler"]),
    (["--workers", "0", "--heatmaps"], ["--heatmaps", "--workers"]),
    (["--tiles", "2y2", "--workers", "0"], ["--tiles expects COLUMNSxROWS"]),
    (["--tiles", "2x1", "--workers", "0", "--coherence", "spatial"],
     ["tiles: coherence 'spatial'", "passes_per_task"]),
])
def test_cli_farm_option_errors(tmp_path, args, mentions):
    out = tmp_path / "o.exr"
    p = cli("render", SCENE, "-o", out, "--res", "8x8", "--spp", "1", *args)
    assert_usage_error(p, *mentions)
    assert not out.exists()


def test_worker_killed_mid_render_same_image(local):
    """One of two workers is killed (SIGKILL, by its pid) while it holds tasks: they run
    again elsewhere, and the image is the same bit for bit."""
    kw = dict(seed=2, res=(48, 32), integrator=integ("stochastic"), passes_per_task=1)
    ref = local.render(SCENE, 8, **kw)
    killed = {}
    with Farm(2) as farm:
        pids = farm.worker_pids()

        def progress(done, total):
            if done == 1 and not killed:
                busy = [a for a, keys in farm.client.processing().items() if keys]
                addr = busy[0] if busy else next(iter(pids))
                killed["pid"], killed["held"] = pids[addr], len(farm.client.processing()[addr])
                os.kill(pids[addr], signal.SIGKILL)

        res = farm.render(SCENE, 8, progress=progress, **kw)
    assert killed and killed["held"] >= 1
    assert res.stats["tasks"] == 8
    assert np.array_equal(ref.image, res.image)
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
