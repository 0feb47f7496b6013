"""``lightcuts-mi render --workers K | --scheduler ADDRESS`` (a frame's tasks on a Dask
cluster, :mod:`lightcuts_mi.farm`) and ``lightcuts-mi farm-worker ADDRESS`` (workers of an
existing cluster on this machine)."""
from __future__ import annotations

import argparse
import os
import sys

from .common import PROG, CLIError, positive_int, progress_bar

EPILOG_FARM_WORKER = """Starts Dask workers on this machine for a scheduler started elsewhere ('dask scheduler'
prints its address, tcp://HOST:8786): one process per --nworkers, one Dr.Jit thread each,
importing this copy of lightcuts_mi. Every scene file (and its meshes) must be at the same
path on every machine. Then, on any machine that reaches the scheduler:

  lightcuts-mi render scenes/room.xml -o out/room.exr --spp 256 --scheduler tcp://HOST:8786"""


def _count(name: str, zero: str = ""):
    """An argparse type: an integer >= 0 (``zero``: what 0 means, in the error)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} expects an integer (got {text!r})")
        if v < 0:
            raise argparse.ArgumentTypeError(f"{name} must be >= 0{zero} (got {v})")
        return v
    return parse


_workers = _count("--workers", " (0: the same tasks in this process)")


def _tiles(text: str) -> tuple[int, int]:
    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--tiles expects COLUMNSxROWS, e.g. 2x2 (got {text!r})")
    if c < 1 or r < 1:
        raise argparse.ArgumentTypeError(f"--tiles must be positive (got {text!r})")
    return c, r


def add_render_options(r) -> None:
    """The farm options of ``render``."""
    g = r.add_argument_group("rendering on a Dask cluster (lightcuts_mi.farm)")
    g.add_argument("--workers", type=_workers, default=None, metavar="K",
                   help="split the frame into tasks and render them on a local cluster of K "
                        "worker processes of one thread each (0: the same tasks in this "
                        "process, the same image bit for bit)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="render the tasks on an existing Dask cluster (tcp://HOST:8786; see "
                        f"'{PROG} farm-worker --help')")
    g.add_argument("--passes-per-task", type=positive_int("--passes-per-task"), default=None,
                   metavar="N", help="passes (samples per pixel) per task (default 8)")
    g.add_argument("--tiles", type=_tiles, default=(1, 1), metavar="CxR",
                   help="also split the frame into C x R tiles (default 1x1; coherence none only: "
                        "the clustering modes split by passes)")
    g.add_argument("--retries", type=_count("--retries"), default=1, metavar="N",
                   help="re-runs of a task that raised unexpectedly (default 1)")


def add_worker_parser(sub) -> None:
    w = sub.add_parser("farm-worker", help="start Dask workers here for an existing scheduler",
                       description="Start Dask workers for lightcuts-mi render --scheduler.",
                       epilog=EPILOG_FARM_WORKER,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    w.add_argument("address", metavar="ADDRESS", help="the scheduler, tcp://HOST:8786")
    w.add_argument("--nworkers", type=positive_int("--nworkers"), default=os.cpu_count() or 1,
                   help="worker processes (default: one per core)")


def worker_env() -> dict:
    """The environment of worker processes: this copy of lightcuts_mi first on the path."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != root]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([root, *rest])}


def cmd_farm_worker(args) -> None:
    """``dask worker ADDRESS --nworkers N --nthreads 1`` with :func:`worker_env` (in place
    of this process: a signal to it reaches the workers' nanny)."""
    from ..farm import FarmError, check_reachable

    try:
        check_reachable(args.address, 10)
    except FarmError as e:
        raise CLIError(str(e)) from None
    cmd = [sys.executable, "-m", "distributed.cli.dask_worker", args.address,
           "--nworkers", str(args.nworkers), "--nthreads", "1"]
    print(f"{PROG}: {' '.join(cmd[2:])}", file=sys.stderr, flush=True)
    os.execve(sys.executable, cmd, worker_env())   # (this process becomes the worker)


def render_on_farm(args, scene_path: str, scene_params: dict, integrator: dict):
    """The frame of ``args`` rendered as :func:`lightcuts_mi.farm.plan`'s tasks; returns
    (image, statistics). FarmError and the farm's ValueErrors become one-line CLIErrors."""
    from ..farm import DEFAULT_PASSES_PER_TASK, Farm, FarmError

    if args.heatmaps:
        raise CLIError("option --heatmaps is not available with --workers/--scheduler (the "
                       "tasks return the film's sums only); render in one process")
    if args.workers is not None and args.scheduler is not None:
        raise CLIError("options --workers and --scheduler exclude each other: --workers K "
                       "starts a local cluster, --scheduler joins an existing one")
    spp = args.spp
    if spp is None:
        raise CLIError("option --spp is needed with --workers/--scheduler (the passes to "
                       "split into tasks)")
    bar = progress_bar(sys.stderr) if sys.stderr.isatty() else None
    try:
        with Farm(args.workers or 0, args.scheduler) as farm:
            res = farm.render(scene_path, spp, seed=args.seed, res=args.res,
                              params=scene_params, integrator=integrator,
                              variant=args.variant, tiles=args.tiles,
                              passes_per_task=args.passes_per_task or DEFAULT_PASSES_PER_TASK,
                              retries=args.retries,
                              progress=(lambda d, t: bar("tasks", d, t)) if bar else None)
    except FarmError as e:
        raise CLIError(str(e)) from None
    return res.image, {**res.stats, "task_times": res.tasks}
