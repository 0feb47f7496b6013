"""One frame rendered on a Dask cluster: passes and tiles as tasks, summed as in one process.

A frame of ``spp`` passes is split into tasks (:func:`plan`): ranges of ``passes_per_task``
passes, each over every tile of a ``tiles = (columns, rows)`` grid of the film's crop
window. A worker renders a task with
:meth:`~lightcuts_mi.integrators.base.ManyLightIntegrator.render_part` and returns its
float64 sums (:class:`~lightcuts_mi.integrators.base.FilmSums`, not a developed image). The
scene and its integrator are loaded once per worker process and kept (one scene per worker,
keyed by :class:`SceneSpec`: the file, its modification time, the parameters, the variant):
a task carries that key, never the scene. The client adds the tasks' sums into the frame's
in task order, in float64, and develops the film once.

A frame is a function of the scene, ``spp`` and the seed only: every camera sample, and
every random number of the estimate, is drawn from (seed, pass, pixel of the frame)
(:class:`~lightcuts_mi.shading.CameraRandom`), the tasks never depend on the cluster, each
task's sums are the same in every process (:mod:`tests.test_determinism`) and the client
adds them in task order. So the image of any number of workers, ``workers=0`` (the same
tasks one after the other in this process) included, and of any ``passes_per_task`` and
``tiles`` is a one-process ``integrator.render``'s of the same ``spp`` and seed, bit for
bit. Tiles need a pointwise estimate (coherence ``none``): a mode that shares work between
the points of a pass (``spatial``, ``sharing``, ``reconstruction``) would end its clusters
at a tile's edges, so :meth:`Farm.render` refuses tiles for it
(:meth:`~lightcuts_mi.integrators.base.ManyLightIntegrator.check_tiles`); passes split it
without changing a bit. Each tile's splats reach the filter's radius into its neighbours
(:meth:`~lightcuts_mi.shading.Splat.reach`): the frame is filtered as a whole one is.

Faults: a worker that dies is replaced by its nanny and the scheduler re-runs the tasks it
held elsewhere (``distributed.scheduler.allowed-failures``); an unexpected exception is
retried ``retries`` times (Dask's ``retries``); bad input (a missing scene or mesh on a
worker, a bad parameter) fails the render at once as :class:`FarmError`, one line naming
the task, the worker and the cause.
"""
from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

#: passes per task when not told: the tasks depend on the frame alone (never on the
#: workers), and a task of the Room's passes is long against a worker's set-up
DEFAULT_PASSES_PER_TASK = 8
#: seconds to wait for a scheduler (and for a local cluster's workers) to answer
CONNECT_TIMEOUT_S = 30


class FarmError(RuntimeError):
    """A render on the cluster failed: one line naming what failed, where and why."""


class TaskFailed(RuntimeError):
    """A task raised unexpectedly (retried by Dask): where and why, in one line."""


# ----------------------------------------------------------------------------- tasks

@dataclass(frozen=True)
class SceneSpec:
    """What a worker loads (and caches) a scene by: the file and everything that changes
    what :func:`~lightcuts_mi.scene_io.load_scene` gives."""

    path: str
    res: tuple | None = None
    params: tuple = ()            #: the scene's ``<default>`` values, (name, value) sorted
    integrator: tuple = ()        #: ("type", name) and the integrator's parameters, sorted
    variant: str = "llvm_ad_rgb"
    threads: int = 0              #: Dr.Jit threads of the worker (0: leave as it is)
    mtime: float = 0.0            #: of the scene file: an edited scene is loaded again

    @classmethod
    def of(cls, path: str, *, res=None, params: dict | None = None,
           integrator: dict | None = None, variant: str = "llvm_ad_rgb",
           threads: int = 0) -> "SceneSpec":
        path = os.path.abspath(path)
        try:
            mtime = os.path.getmtime(path)
        except OSError:
            mtime = 0.0            # (the workers report the missing file)
        return cls(path, None if res is None else (int(res[0]), int(res[1])),
                   tuple(sorted((str(k), str(v)) for k, v in (params or {}).items())),
                   tuple(sorted((integrator or {"type": "lightcuts"}).items())),
                   variant, int(threads), mtime)


@dataclass(frozen=True)
class Task:
    """One part of a frame: passes ``[p0, p1)`` of the tile ``(x, y, width, height)`` of
    the film's crop window (None: all of it), rendered with ``seed``."""

    index: int
    passes: tuple
    tile: tuple | None
    seed: int

    def describe(self) -> str:
        where = "" if self.tile is None else \
            f", tile {self.tile[2]}x{self.tile[3]} at ({self.tile[0]}, {self.tile[1]})"
        p0, p1 = self.passes
        which = f"pass {p0}" if p1 == p0 + 1 else f"passes {p0}-{p1 - 1}"
        return f"task {self.index} ({which}{where})"


def tile_grid(size: Sequence[int], tiles: Sequence[int]) -> list:
    """The ``(x, y, width, height)`` windows of a ``columns x rows`` grid over ``size``
    (rows first), or ``[None]`` for one tile."""
    (w, h), (nx, ny) = (int(size[0]), int(size[1])), (int(tiles[0]), int(tiles[1]))
    if nx < 1 or ny < 1 or nx > w or ny > h:
        raise ValueError(f"tiles must be between 1x1 and the frame's {w}x{h}, got {nx}x{ny}")
    if nx * ny == 1:
        return [None]
    xs = [w * i // nx for i in range(nx + 1)]
    ys = [h * j // ny for j in range(ny + 1)]
    return [(xs[i], ys[j], xs[i + 1] - xs[i], ys[j + 1] - ys[j])
            for j in range(ny) for i in range(nx)]


def plan(spp: int, size: Sequence[int], seed: int = 0, passes_per_task: int | None = None,
         tiles: Sequence[int] = (1, 1)) -> list:
    """The tasks of a frame of ``spp`` passes over a crop window of ``size`` pixels: pass
    ranges of ``passes_per_task`` (default :data:`DEFAULT_PASSES_PER_TASK`), each over every
    tile; a function of these arguments only, so every cluster renders the same tasks."""
    ppt = DEFAULT_PASSES_PER_TASK if passes_per_task is None else int(passes_per_task)
    if int(spp) < 1 or ppt < 1:
        raise ValueError(f"spp and passes_per_task must be >= 1, got {spp} and {ppt}")
    grid = tile_grid(size, tiles)
    tasks = []
    for p0 in range(0, int(spp), ppt):
        for tile in grid:
            tasks.append(Task(len(tasks), (p0, min(p0 + ppt, int(spp))), tile, int(seed)))
    return tasks


# ----------------------------------------------------------------------------- workers

@dataclass
class TaskResult:
    """A task's sums (numpy float64, the tile's pixels plus its border) and its timings."""

    index: int
    image: np.ndarray = None      #: (H + 2b, W + 2b, 3)
    weights: np.ndarray = None    #: (H + 2b, W + 2b)
    alpha: np.ndarray = None
    border: int = 0
    worker: str = ""
    pid: int = 0
    setup_s: float = 0.0          #: scene load and pass 0's lights, when this task paid it
    time_s: float = 0.0           #: the render of the task's passes
    stats: dict = field(default_factory=dict)
    error: str | None = None      #: bad input: the one-line cause (the task is not retried)


_SCENES: dict = {}                #: this process's scene: {SceneSpec: (scene, integrator)}
_LOCK = threading.Lock()          #: one task at a time per process (one scene, one Dr.Jit)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return ""                 # (not on a worker: this process)


def _load(spec: SceneSpec):
    """The scene and integrator of ``spec``, loaded (and primed with pass 0's lights) on
    the first task that needs them; returns (scene, integrator, set-up seconds or 0)."""
    hit = _SCENES.get(spec)
    if hit is not None:
        return (*hit, 0.0)
    import lightcuts_mi  # noqa: F401  (configures libLLVM, registers the integrators)
    import drjit as dr
    import mitsuba as mi

    from .scene_io import load_scene

    t0 = time.perf_counter()
    if mi.variant() != spec.variant:
        mi.set_variant(spec.variant)
    if spec.threads:
        dr.set_thread_count(spec.threads)
    _SCENES.clear()               # one scene per worker
    scene = load_scene(spec.path, res=spec.res, params=dict(spec.params),
                       integrator=dict(spec.integrator))
    integrator = scene.integrator()
    integrator.prime_lights(scene, scene.sensors()[0])
    dr.sync_thread()
    _SCENES[spec] = (scene, integrator)
    return scene, integrator, time.perf_counter() - t0


def run_task(spec: SceneSpec, spp: int, task: Task) -> TaskResult:
    """Render ``task`` of a frame of ``spp`` passes of the scene ``spec`` (on a worker, or
    in this process): its sums and timings. Bad input (ValueError, OSError: a missing
    file, a bad parameter) comes back as ``error``, not raised, so that it is not retried."""
    with _LOCK:
        res = TaskResult(task.index, worker=_worker_name(), pid=os.getpid())
        try:
            scene, integrator, res.setup_s = _load(spec)
            import drjit as dr
            import mitsuba as mi

            if mi.variant() != spec.variant:
                mi.set_variant(spec.variant)
            t0 = time.perf_counter()
            sums = integrator.render_part(scene, scene.sensors()[0], task.seed, spp,
                                          task.passes, task.tile)
            dr.sync_thread()
            res.time_s = time.perf_counter() - t0
        except (ValueError, OSError) as e:
            from .scene_io import error_line

            res.error = error_line(e)
            return res
        except Exception as e:  # noqa: BLE001  (raised again, naming the worker: retried)
            from .scene_io import error_line

            where = f"on worker {res.worker}" if res.worker else "in this process"
            raise TaskFailed(f"{where} (pid {res.pid}): {type(e).__name__}: "
                             f"{error_line(e)}") from None
        b = sums.border
        shape = (sums.height + 2 * b, sums.width + 2 * b)
        res.image = np.array(sums.image, dtype=np.float64).reshape(*shape, 3)
        res.weights = np.array(sums.weights, dtype=np.float64).reshape(shape)
        res.alpha = np.array(sums.alpha, dtype=np.float64).reshape(shape)
        res.border = b
        res.stats = {k: v for k, v in integrator.stats.items()
                     if k.startswith("time_") or k in ("shading_points", "vpls_total")}
        return res


# ----------------------------------------------------------------------------- client

@dataclass
class FarmResult:
    """A frame rendered by :meth:`Farm.render`: the developed image, the frame's float64
    sums, one row of timings per task and a summary (:attr:`stats`)."""

    image: np.ndarray             #: (H, W, channels) float32, as ``mi.render`` gives
    weights: np.ndarray           #: (H, W) float64: the filter weights' sums
    tasks: list                   #: per task: index, passes, tile, worker, pid, times
    stats: dict


class Farm:
    """A Dask client to render frames with: ``workers=K`` starts a local cluster of ``K``
    worker processes (one Dr.Jit thread each unless ``threads`` says otherwise),
    ``scheduler=ADDRESS`` joins an existing cluster, ``workers=0`` renders the same tasks
    in this process (no Dask). Use as a context manager (:meth:`close`)."""

    def __init__(self, workers: int = 0, scheduler: str | None = None, threads: int = 1,
                 timeout: float = CONNECT_TIMEOUT_S):
        if scheduler is None and (not isinstance(workers, int) or workers < 0):
            raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
        if threads < 0:
            raise ValueError(f"threads must be >= 0 (0: Dr.Jit's default), got {threads}")
        self.workers, self.scheduler, self.timeout = workers, scheduler, timeout
        self.threads = threads
        self.client = self.cluster = None
        if scheduler is not None:
            self.client = _connect(scheduler, timeout)
        elif workers > 0:
            self.cluster, self.client = _local_cluster(workers, timeout)

    def __enter__(self) -> "Farm":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the client (and the local cluster, if this farm started it)."""
        for obj in (self.client, self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001  (a cluster already gone: nothing to free)
                    pass
        self.client = self.cluster = None

    def worker_pids(self) -> dict:
        """{worker address: process id} of the cluster's workers now ({} without one)."""
        return dict(self.client.run(os.getpid)) if self.client is not None else {}

    def render(self, scene: str, spp: int, *, seed: int = 0, res=None,
               params: dict | None = None, integrator: dict | None = None,
               variant: str = "llvm_ad_rgb", passes_per_task: int | None = None,
               tiles: Sequence[int] = (1, 1), retries: int = 1,
               progress: Callable[[int, int], None] | None = None) -> FarmResult:
        """Render ``spp`` passes of the scene file ``scene`` (``res``, ``params`` and
        ``integrator`` as for :func:`~lightcuts_mi.scene_io.load_scene`; the file must be
        at the same path on every worker) as the tasks of :func:`plan`; ``progress(done,
        total)`` is told of each finished task. Raises :class:`FarmError` naming the
        task, the worker and the cause when a task fails."""
        from .scene_io import load_film

        integrator = dict(integrator or {"type": "lightcuts"})
        if integrator.get("aovs"):
            raise ValueError("parameter 'aovs' (per-pixel heat maps) is not available on a "
                             "farm: its tasks return the film's sums only")
        t0 = time.perf_counter()
        film = load_film(scene, res=res, params=params)  # (the client only develops)
        size = tuple(int(v) for v in film.crop_size())
        tasks = plan(spp, size, seed, passes_per_task, tiles)
        if tuple(tiles) != (1, 1):
            import mitsuba as mi

            mi.load_dict(integrator).check_tiles()   # (before any task is sent)
        spec = SceneSpec.of(scene, res=res, params=params, integrator=integrator,
                            variant=variant, threads=self.threads if self.client else 0)
        frame = _Frame(size)
        rows = []
        report = progress or (lambda done, total: None)
        report(0, len(tasks))
        for done, r in enumerate(self._results(spec, int(spp), tasks, retries), 1):
            if r.error is not None:
                where = f"on worker {r.worker}" if r.worker else "in this process"
                raise FarmError(f"{tasks[r.index].describe()} failed {where} (pid {r.pid}): "
                                f"{r.error}")
            frame.add(tasks[r.index], r)
            rows.append({"index": r.index, "passes": list(tasks[r.index].passes),
                         "tile": tasks[r.index].tile, "worker": r.worker, "pid": r.pid,
                         "setup_s": r.setup_s, "time_s": r.time_s, **r.stats})
            report(done, len(tasks))
        image, weights = frame.develop(film, integrator)
        rows.sort(key=lambda row: row["index"])
        wall = time.perf_counter() - t0
        setup = [row["setup_s"] for row in rows if row["setup_s"] > 0]
        work = [row["time_s"] for row in rows]
        stats = {"tasks": len(tasks), "workers": len({row["pid"] for row in rows}),
                 "passes_per_task": tasks[0].passes[1] - tasks[0].passes[0],
                 "tiles": list(tiles), "spp": int(spp), "time_wall_s": wall,
                 "setup_median_s": float(np.median(setup)) if setup else 0.0,
                 "task_median_s": float(np.median(work)),
                 # a worker's first task pays its set-up: its share of that task
                 "setup_share_of_task": (float(np.median(setup)) /
                                         (float(np.median(setup)) + float(np.median(work))))
                 if setup else 0.0,
                 "setup_share_of_work": sum(setup) / max(sum(setup) + sum(work), 1e-12)}
        return FarmResult(image, weights, rows, stats)

    def _results(self, spec: SceneSpec, spp: int, tasks: list, retries: int):
        """The tasks' results as they finish (in this process: in task order)."""
        if self.client is None:
            for task in tasks:
                try:
                    yield run_task(spec, spp, task)
                except TaskFailed as e:
                    raise FarmError(f"{task.describe()} failed {e}") from None
            return
        from distributed import as_completed

        futures = [self.client.submit(run_task, spec, spp, t, retries=retries, pure=False)
                   for t in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as e:  # noqa: BLE001  (any task's failure ends the render)
                    raise FarmError(_task_failure(tasks[index[future.key]], e)) from None
        finally:
            for f in futures:
                f.cancel()


class _Frame:
    """The frame's float64 sums, the tasks' added in task order (a task's sums are kept
    until those before it are in), then developed once."""

    def __init__(self, size):
        w, h = size
        self.image = np.zeros((h, w, 3))
        self.weights = np.zeros((h, w))
        self.alpha = np.zeros((h, w))
        self.pending: dict = {}
        self.next = 0

    def add(self, task: Task, r: TaskResult) -> None:
        self.pending[task.index] = (task, r)
        while self.next in self.pending:
            t, res = self.pending.pop(self.next)
            self._add(t, res)
            self.next += 1

    def _add(self, task: Task, r: TaskResult) -> None:
        h, w = self.weights.shape
        x, y = (0, 0) if task.tile is None else task.tile[:2]
        b = r.border
        # the tile's window with its border, clipped to the frame
        x0, y0 = max(x - b, 0), max(y - b, 0)
        x1, y1 = min(x - b + r.weights.shape[1], w), min(y - b + r.weights.shape[0], h)
        src = (slice(y0 - (y - b), y1 - (y - b)), slice(x0 - (x - b), x1 - (x - b)))
        dst = (slice(y0, y1), slice(x0, x1))
        self.image[dst] += r.image[src]
        self.weights[dst] += r.weights[src]
        self.alpha[dst] += r.alpha[src]

    def develop(self, film, integrator: dict):
        """The developed film (the integrator's own develop) and the weights."""
        import mitsuba as mi

        from .integrators.base import FilmSums

        integ = mi.load_dict(integrator)
        h, w = self.weights.shape
        integ.begin_render(w, h, 1)   # (a render's state, as its develop expects)
        img = integ.develop(film, FilmSums(mi.Float64(self.image.ravel()),
                                           mi.Float64(self.weights.ravel()),
                                           mi.Float64(self.alpha.ravel()), w, h))
        return np.array(img, dtype=np.float32), self.weights


# ----------------------------------------------------------------------------- clusters

def _task_failure(task: Task, e: BaseException) -> str:
    """One line for a task that raised (or whose workers kept dying)."""
    from .scene_io import error_line

    name = type(e).__name__
    if isinstance(e, TaskFailed):
        return f"{task.describe()} failed {e}"
    if name == "KilledWorker":
        return (f"{task.describe()} failed: the workers running it died ({error_line(e)}); "
                "check their memory and logs")
    return f"{task.describe()} failed: {name}: {error_line(e)}"


def check_reachable(address: str, timeout: float) -> None:
    """A ``tcp://host:port`` address that refuses or does not answer: a FarmError at once
    (Dask would retry until its timeout)."""
    rest = address.split("://", 1)[-1] if "://" in address else address
    host, _, port = rest.rpartition(":")
    if not address.startswith(("tcp://",)) and "://" in address:
        return                      # (other protocols: Dask's own connect says why)
    try:
        port_n = int(port)
    except ValueError:
        raise FarmError(f"--scheduler {address!r}: expected tcp://HOST:PORT (e.g. "
                        "tcp://10.0.0.1:8786, what 'dask scheduler' prints)") from None
    try:
        socket.create_connection((host.strip("[]") or "127.0.0.1", port_n),
                                 timeout=min(timeout, 10)).close()
    except OSError as e:
        raise FarmError(f"cannot reach the Dask scheduler at {address}: "
                        f"{e.strerror or type(e).__name__} (is 'dask scheduler' running "
                        "there, and the port open?)") from None


def _connect(address: str, timeout: float):
    from distributed import Client

    check_reachable(address, timeout)
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as e:
        raise FarmError(f"cannot connect to the Dask scheduler at {address}: "
                        f"{e}".splitlines()[0]) from None


def _local_cluster(workers: int, timeout: float):
    """A local cluster of ``workers`` processes of one thread each, which import this copy
    of lightcuts_mi (its folder first on their PYTHONPATH)."""
    import logging

    from distributed import Client, LocalCluster

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.pathsep.join([root] + [p for p in os.environ.get("PYTHONPATH", "").split(
        os.pathsep) if p and p != root])
    # (the farm reports a task's failure itself; Dask's own error lines, e.g. a worker's
    # heartbeat racing the scheduler's shutdown, would break its one-line errors)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL,
                           env={"PYTHONPATH": path}, timeout=timeout)
    return cluster, Client(cluster, timeout=timeout)


def worker_package(farm: Farm) -> dict:
    """{worker address: the lightcuts_mi package file its process imports}."""
    def where():
        import lightcuts_mi
        return lightcuts_mi.__file__
    return dict(farm.client.run(where)) if farm.client is not None else {}

