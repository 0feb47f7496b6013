"""A frame on a local Dask cluster against one process: throughput, set-up share, scaling.

    flock /tmp/bench.lock python benchmarks/bench_farm.py [--scene scenes/room.xml] \
        [--res 320x240] [--spp 64] [--passes-per-task 8] [--workers 1 2] [--repeats 3] \
        [-o notebooks/results/farm_room_320x240.json]

Every configuration renders the same frame (the Room's VPLs of
``lab.SCENE_VPLS``; seed 0) with one Dr.Jit thread per process:

* ``one process``: a child process loads the scene and renders all passes with
  ``integrator.render`` (timed: load + render, the work a worker's set-up and tasks do);
* ``K workers``: a local cluster of K single-thread workers is started (not timed), then
  :meth:`lightcuts_mi.farm.Farm.render` is timed from submit to the developed image: each
  worker's set-up (scene load, pass 0's lights) on its first task, the tasks, the transfers
  of their sums, the client's sums and develop.

One untimed round first (a short render in each configuration: Dr.Jit's kernels reach the
disk cache); then ``--repeats`` rounds, the configurations alternating. The machine is
shared: each measurement waits (at most 4 minutes) until its CPUs are idle, and records
the CPU seconds other processes took during it (``others_cpu_s``: the machine's busy CPU
seconds from /proc/stat less the measurement's own). Throughput is
passes per second; ``speedup`` is one process's time over the farm's (medians). The set-up
share is a worker's set-up over its first task (set-up + task), and the projection of N
single-thread machines is ``T(N) = setup + ceil(tasks / N) * task + client``, from the
median set-up, task and client times measured with the fewest workers (one per machine) (``client``: the farm's time less the
busiest worker's set-up and tasks). Results as JSON (``-o``) and a table on stdout.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

_ONE_PROCESS = r"""
import json, sys, time
import lightcuts_mi, drjit as dr, mitsuba as mi
mi.set_variant(sys.argv[1]); dr.set_thread_count(1)
from lightcuts_mi.scene_io import load_scene
scene_path, res, spp, integ = sys.argv[2], json.loads(sys.argv[3]), int(sys.argv[4]), json.loads(sys.argv[5])
t0 = time.perf_counter()
scene = load_scene(scene_path, res=tuple(res), integrator=integ)
t1 = time.perf_counter()
scene.integrator().render(scene, seed=0, spp=spp)
dr.sync_thread()
t2 = time.perf_counter()
print(json.dumps({"file": lightcuts_mi.__file__, "load_s": t1 - t0, "render_s": t2 - t1,
                  "own_cpu_s": time.process_time(),
                  "time_s": t2 - t0, "stats": {k: v for k, v in scene.integrator().stats.items()
                                                if k.startswith("time_")}}))
"""


def one_process(variant, scene, res, spp, integ) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", _ONE_PROCESS, variant, scene, json.dumps(res),
                        str(spp), json.dumps(integ)], capture_output=True, text=True, env=env)
    if r.returncode:
        raise RuntimeError(f"one-process render failed: {r.stderr.strip()[-2000:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["file"].startswith(ROOT), out["file"]
    return out


def farm_render(farm, scene, res, spp, integ, ppt) -> tuple:
    t0, c0 = time.perf_counter(), time.process_time()
    res_ = farm.render(scene, spp, seed=0, res=res, integrator=integ, passes_per_task=ppt)
    wall = time.perf_counter() - t0
    busy = {}
    for row in res_.tasks:
        busy[row["pid"]] = busy.get(row["pid"], 0.0) + row["setup_s"] + row["time_s"]
    return res_, {"time_s": wall, "client_s": wall - max(busy.values()),
                  # the workers' process CPU while they rendered (their set-up, tasks), and
                  # this process's (the client)
                  "own_cpu_s": sum(row.get("time_cpu_s", 0.0) for row in res_.tasks)
                  + sum(r["setup_s"] for r in res_.tasks) + (time.process_time() - c0),
                  "setup_s": [row["setup_s"] for row in res_.tasks if row["setup_s"] > 0],
                  "task_s": [row["time_s"] for row in res_.tasks],
                  "task_cpu_s": [row.get("time_cpu_s", 0.0) for row in res_.tasks],
                  "workers_used": len(busy), **{k: res_.stats[k] for k in
                                                ("tasks", "setup_share_of_task",
                                                 "setup_share_of_work")}}


def _cpu_jiffies() -> tuple:
    """(busy, total) CPU jiffies of the whole machine so far (/proc/stat)."""
    with open("/proc/stat") as fh:
        v = [int(x) for x in fh.readline().split()[1:]]
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return sum(v) - idle, sum(v)


def wait_quiet(limit_s: float = 240.0, busy: float = 0.15) -> float:
    """Wait (at most ``limit_s``) until the machine's CPUs are busy less than ``busy`` of the
    time over 2 s: a measurement then starts on an idle machine. Returns that share."""
    t0 = time.perf_counter()
    while True:
        a = _cpu_jiffies()
        time.sleep(2.0)
        b = _cpu_jiffies()
        share = (b[0] - a[0]) / max(b[1] - a[1], 1)
        if share < busy or time.perf_counter() - t0 > limit_s:
            return share


class MachineCPU:
    """CPU seconds the whole machine spent during a measurement (all processes): less ours,
    what other processes took from it."""

    def __enter__(self):
        self.a = _cpu_jiffies()
        return self

    def __exit__(self, *exc):
        b = _cpu_jiffies()
        self.busy_s = (b[0] - self.a[0]) / os.sysconf("SC_CLK_TCK")


def measure(kind, fn) -> dict:
    """``fn()``'s row, measured on a quiet machine, with the other processes' CPU seconds
    during it (``others_cpu_s``: the machine's CPU seconds less this measurement's own)."""
    quiet = wait_quiet()
    with MachineCPU() as cpu:
        row = fn()
    row["busy_share_before"] = quiet
    row["others_cpu_s"] = max(0.0, cpu.busy_s - row["own_cpu_s"])
    print(f"  {kind}: {row['time_s']:.1f} s (machine busy {quiet:.0%} before; other "
          f"processes {row['others_cpu_s']:.0f} CPU s during it)", flush=True)
    return row


def project(setup: float, task: float, client: float, tasks: int, n: int) -> float:
    """Seconds of a frame of ``tasks`` tasks on ``n`` single-thread machines."""
    return setup + math.ceil(tasks / n) * task + client


def summarise(out: dict, workers, machines) -> dict:
    """Medians over the rounds of ``out``, and the projection to ``machines``."""
    med = statistics.median
    spp = out["spp"]
    rounds = out["rounds"]
    base = med(row["one_process"]["time_s"] for row in rounds)
    base_cpu = med(row["one_process"]["stats"]["time_cpu_s"] for row in rounds)
    summary = {"one_process": {"time_s": base, "passes_per_s": spp / base, "cpu_s": base_cpu,
                               "others_cpu_s": med(row["one_process"].get("others_cpu_s", math.nan)
                                                   for row in rounds)}}
    for k in workers:
        rows = [row[f"workers_{k}"] for row in rounds if f"workers_{k}" in row]
        t = med(r["time_s"] for r in rows)
        setup = med(s for r in rows for s in r["setup_s"])
        task = med(s for r in rows for s in r["task_s"])
        summary[f"workers_{k}"] = {
            "time_s": t, "passes_per_s": spp / t, "speedup": base / t,
            "setup_s": setup, "task_s": task,
            "task_cpu_s": med(s for r in rows for s in r["task_cpu_s"]),
            "client_s": med(r["client_s"] for r in rows),
            "setup_share_of_task": setup / (setup + task),
            "setup_share_of_work": med(r["setup_share_of_work"] for r in rows),
            "others_cpu_s": med(r.get("others_cpu_s", math.nan) for r in rows),
            # the tasks' CPU seconds against one process's render: the farm's own cost
            "cpu_overhead": med(sum(r["task_cpu_s"]) for r in rows) / base_cpu - 1}
    # one worker per machine: the single-worker run's set-up, task and client times
    big = summary[f"workers_{min(workers)}"]
    tasks = next(row[f"workers_{min(workers)}"]["tasks"] for row in rounds)
    summary["projection"] = {
        "model": "T(N) = setup + ceil(tasks / N) * task + client, from the run with the "
                 "fewest workers; 'cpu': task = a task's CPU seconds (an idle core per "
                 "worker), against one process's CPU seconds",
        "tasks": tasks,
        "rows": [{"machines": n,
                  "time_s": project(big["setup_s"], big["task_s"], big["client_s"], tasks, n),
                  "speedup": base / project(big["setup_s"], big["task_s"], big["client_s"],
                                            tasks, n),
                  "speedup_cpu": base_cpu / project(big["setup_s"], big["task_cpu_s"],
                                                    big["client_s"], tasks, n)}
                 for n in machines]}
    return summary


def print_table(out: dict) -> None:
    summary = out["summary"]
    n = len(out["rounds"])
    print(f"\n{out['scene']} {out['res'][0]}x{out['res'][1]}, {out['spp']} passes, "
          f"{out['passes_per_task']} per task, one thread per process, medians of {n}:")
    print(f"  {'configuration':<14} {'time':>8} {'passes/s':>9} {'speedup':>8} "
          f"{'set-up':>7} {'task':>7} {'set-up share':>12} {'others CPU':>10}")
    one = summary["one_process"]
    print(f"  {'one process':<14} {one['time_s']:7.1f}s {one['passes_per_s']:9.3f} {1:8.2f} "
          f"{'':>7} {'':>7} {'':>12} {one['others_cpu_s']:9.0f}s")
    for key, s in summary.items():
        if key.startswith("workers_"):
            print(f"  {key[8:] + ' worker(s)':<14} {s['time_s']:7.1f}s {s['passes_per_s']:9.3f} "
                  f"{s['speedup']:8.2f} {s['setup_s']:6.2f}s {s['task_s']:6.1f}s "
                  f"{s['setup_share_of_task']:11.1%} {s['others_cpu_s']:9.0f}s")
    rows = summary["projection"]["rows"]
    print("  projected speedup on N machines (wall-time tasks / CPU-time tasks): " + ", ".join(
        f"{r['machines']}: {r['speedup']:.2f}x/{r['speedup_cpu']:.2f}x" for r in rows))
    if "identical_images" in summary:
        print(f"  images identical across worker counts: {summary['identical_images']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "room.xml"))
    ap.add_argument("--res", default="320x240")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--passes-per-task", type=int, default=None)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--project", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("-o", "--output", default=None)
    ap.add_argument("--from-json", default=None, metavar="FILE",
                    help="no render: summarise the rounds saved in FILE (a run cut short)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            out = json.load(fh)
        workers = sorted(int(k[8:]) for k in out["rounds"][0] if k.startswith("workers_"))
        out["summary"] = {**out.get("summary", {}), **summarise(out, workers, args.project)}
        print_table(out)
        if args.output:
            with open(args.output, "w") as fh:
                json.dump(out, fh, indent=2, default=str)
        return 0

    import logging

    import lightcuts_mi  # noqa: F401
    import mitsuba as mi

    logging.getLogger("distributed").setLevel(logging.ERROR)

    mi.set_variant(args.variant)
    import numpy as np

    from lab import SCENE_VPLS, ensure_scene
    from lightcuts_mi.farm import DEFAULT_PASSES_PER_TASK, Farm

    ensure_scene(args.scene)
    res = [int(v) for v in args.res.lower().split("x")]
    stem = os.path.splitext(os.path.basename(args.scene))[0]
    integ = {"type": "lightcuts", **SCENE_VPLS.get(stem, {})}
    ppt = args.passes_per_task or DEFAULT_PASSES_PER_TASK
    out = {"scene": os.path.relpath(args.scene, ROOT), "res": res, "spp": args.spp,
           "passes_per_task": ppt, "integrator": integ, "threads_per_process": 1,
           "cpu_count": os.cpu_count(), "repeats": args.repeats, "rounds": []}

    def save():
        if args.output:
            from lightcuts_mi.imageio import atomic_write

            text = json.dumps(out, indent=2, default=str)
            atomic_write(args.output, lambda tmp: open(tmp, "w").write(text + "\n"))

    # untimed: every configuration's kernels into Dr.Jit's disk cache
    one_process(args.variant, args.scene, res, min(2, args.spp), integ)
    for k in args.workers:
        with Farm(k) as farm:
            farm_render(farm, args.scene, res, min(2 * k, args.spp), integ, 1)
    images = {}
    for r in range(args.repeats):
        print(f"round {r}:", flush=True)
        row = {"one_process": measure("one process", lambda: one_process(
            args.variant, args.scene, res, args.spp, integ))}
        for k in (args.workers if r % 2 == 0 else args.workers[::-1]):
            # a cluster per measurement (started before, closed after it: no idle workers
            # beside another measurement); each worker pays its set-up
            with Farm(k) as farm:
                def run():
                    img, out_row = farm_render(farm, args.scene, res, args.spp, integ, ppt)
                    images.setdefault(k, img.image)
                    return out_row
                row[f"workers_{k}"] = measure(f"{k} worker(s)", run)
        out["rounds"].append(row)
        save()

    out["summary"] = summarise(out, args.workers, args.project)
    if len(images) > 1:
        first = next(iter(images.values()))
        out["summary"]["identical_images"] = all(np.array_equal(first, v)
                                                 for v in images.values())
    save()
    print_table(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
