"""``lightcuts-mi bench``: the benchmark sweeps."""
from __future__ import annotations

import os
import sys

from .common import (check_output, CLIError, make_folder, PROG, progress_bar,
                     _setup_variant)


def _bench_equal_time(args, bench) -> int:
    out = check_output(args.output, "output") if args.output else None
    scene = args.scene or os.path.join(bench.SCENES_DIR, "bulbs.xml")
    if not os.path.isfile(scene):
        raise CLIError(f"scene not found: {scene}")
    vpl = {k: getattr(args, k) for k in ("area_vpls", "env_vpls", "indirect_vpls")
           if getattr(args, k) is not None}
    rows = []
    for res in args.res or [(240, 180)]:
        new = bench.equal_time_rows(
            scene, tuple(res), budgets=args.budgets, vpl=vpl, ref_spp=args.ref_spp or 4096,
            cache_dir=os.path.abspath(args.cache_dir) if args.cache_dir else None,
            tick=lambda p: print(f"{PROG}: {p}", file=sys.stderr, flush=True))
        rows += new
        bench.print_rows(new, header=len(rows) == len(new),
                         cols=("scene", "resolution", "budget", "mode", "spp", "time", "relmse",
                               "relmse_vs_path", "mean_rel_err", "bias"))
        if out:
            make_folder(out, "output")
            bench.write_rows(out, rows)
    return 0


def cmd_bench(args) -> int:
    _setup_variant(args.variant)
    from .. import bench

    if args.sweep == "equal-time":
        return _bench_equal_time(args, bench)

    out = check_output(args.output, "output") if args.output else None
    if out and os.path.splitext(out)[1].lower() not in (".csv", ".json"):
        raise CLIError(f"output {out}: the file name must end in .csv or .json")
    if args.scene is not None and not os.path.isfile(args.scene):
        raise CLIError(f"scene not found: {args.scene}")
    images = None if args.no_images else (
        args.images or (os.path.splitext(out)[0] + "_images" if out else None))
    if images:
        images = os.path.dirname(check_output(os.path.join(images, "x.exr"), "--images"))
    cfg = bench.preset(
        "quick" if args.quick else "full", scene=args.scene, resolutions=args.res,
        lights_resolutions=args.res, modes=args.modes, lights_modes=args.modes,
        repeats=args.repeats, warmup=args.warmup, ref_spp=args.ref_spp,
        threshold=args.threshold, bf_points=args.bf_points, images_dir=images,
        cache_dir=os.path.abspath(args.cache_dir) if args.cache_dir else None)
    cfg.vpls = {**cfg.vpls, **{k: getattr(args, k) for k in ("area_vpls", "env_vpls", "indirect_vpls")
                               if getattr(args, k) is not None}}
    cfg.validate()
    sweeps = ("resolution", "lights") if args.sweep == "both" else (args.sweep,)
    tty = sys.stderr.isatty()
    rows: list = []

    def on_rows(new):
        rows.extend(new)
        if tty:
            sys.stderr.write("\r\033[K")  # clear the progress bar's line
            sys.stderr.flush()
        bench.print_rows(new, header=len(rows) == len(new), cols=bench.TABLE_COLUMNS,
                         widths=bench.TABLE_WIDTHS)
        if out:
            make_folder(out, "output")
            bench.write_rows(out, rows)

    bar = progress_bar(sys.stderr)

    def progress(phase, done, total):   # fixed-width phases: each redraw covers the last
        bar(f"{phase[:44]:<44}", done, total)

    bench.run_sweeps(cfg, sweeps, progress=progress if tty else None, on_rows=on_rows,
                     log=lambda msg: print(f"{PROG}: {msg}", file=sys.stderr))
    if not rows:
        raise CLIError(f"bench --sweep {args.sweep}: nothing to run (see the message above)")
    for m in dict.fromkeys(r["mode"] for r in rows if r["mode"] != "none"):
        sp = ", ".join(f"{r['light'] or r['resolution']} {r['speedup']:.2f}"
                       for r in rows if r["mode"] == m)
        print(f"{PROG}: speedup of {m} over none: {sp}")
    if out:
        print(f"{PROG}: {len(rows)} rows -> {out}" + (f" (images in {images})" if images else ""))
    return 0
