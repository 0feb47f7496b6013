"""``lightcuts-mi bench``: the benchmark sweeps, on the scene files given (lightcuts_mi.bench)."""
from __future__ import annotations

import os
import sys

from .common import (check_output, CLIError, make_folder, PROG, progress_bar, _scene_file,
                     _setup_variant)

#: the scene options: {attribute of args: (option, what it accepts)}
_SCENE_OPTIONS = {
    "scene": ("--scene", "PATH, the scene .xml file (e.g. --scene scenes/courtyard.xml)"),
    "light_scenes": ("--light-scenes", "A.xml [B.xml ...], a scene file per lamp shape (e.g. "
                     "--light-scenes scenes/lights_disk.xml scenes/lights_sphere.xml)"),
}
_SWEEP_SCENES = {"resolution": ("scene",), "equal-time": ("scene",), "lights": ("light_scenes",),
                 "both": ("scene", "light_scenes")}


def _scenes(args) -> None:
    """Check the sweep's scene options (one clear line for a missing or unused one) and
    replace each path by its absolute path, the meshes of a generated scene written."""
    need = _SWEEP_SCENES[args.sweep]
    for name, (option, accepted) in _SCENE_OPTIONS.items():
        given = getattr(args, name)
        if name in need and not given:
            raise CLIError(f"bench --sweep {args.sweep} needs {option} {accepted}")
        if name not in need and given:
            raise CLIError(f"bench --sweep {args.sweep} takes no {option} (that is for --sweep "
                           + ", ".join(s for s, n in _SWEEP_SCENES.items() if name in n) + ")")
    if args.scene:
        args.scene = _scene_file(args.scene)
    if args.light_scenes:
        args.light_scenes = [_scene_file(p) for p in args.light_scenes]


def _bench_equal_time(args, bench, out: str | None) -> int:
    vpl = {k: getattr(args, k) for k in ("area_vpls", "env_vpls", "indirect_vpls")
           if getattr(args, k) is not None}
    rows = []
    for res in args.res or [(240, 180)]:
        new = bench.equal_time_rows(
            args.scene, tuple(res), budgets=args.budgets, vpl=vpl, ref_spp=args.ref_spp or 4096,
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

    out = check_output(args.output, "output") if args.output else None
    if out and os.path.splitext(out)[1].lower() not in (".csv", ".json"):
        raise CLIError(f"output {out}: the file name must end in .csv or .json")
    _scenes(args)
    if args.sweep == "equal-time":
        return _bench_equal_time(args, bench, out)

    images = None if args.no_images else (
        args.images or (os.path.splitext(out)[0] + "_images" if out else None))
    if images:
        images = os.path.dirname(check_output(os.path.join(images, "x.exr"), "--images"))
    cfg = bench.preset(
        "quick" if args.quick else "full", scene=args.scene, light_scenes=args.light_scenes,
        resolutions=args.res, lights_resolutions=args.res, modes=args.modes,
        lights_modes=args.modes, repeats=args.repeats, warmup=args.warmup, ref_spp=args.ref_spp,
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

    bench.run_sweeps(cfg, sweeps, progress=progress if tty else None, on_rows=on_rows)
    for m in dict.fromkeys(r["mode"] for r in rows if r["mode"] != "none"):
        sp = ", ".join(f"{r['light'] or r['resolution']} {r['speedup']:.2f}"
                       for r in rows if r["mode"] == m)
        print(f"{PROG}: speedup of {m} over none: {sp}")
    if out:
        print(f"{PROG}: {len(rows)} rows -> {out}" + (f" (images in {images})" if images else ""))
    return 0
