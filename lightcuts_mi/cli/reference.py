"""``lightcuts-mi reference``: a path-traced reference, cached."""
from __future__ import annotations

import os

from .common import (check_output, CLIError, default_output, format_stats, make_folder,
                     _preview_path, PROG, _scene_file, _setup_variant, _split_defines,
                     write_json)


def cmd_reference(args) -> int:
    _setup_variant(args.variant)
    import time

    from .. import reference
    from ..imageio import write_exr, write_png_preview

    out = check_output(args.output or default_output(args.scene, "_ref"), "output", ".exr")
    png = check_output(_preview_path(out), "preview")
    stats_path = check_output(args.stats_json, "--stats-json") if args.stats_json else None
    scene_path = _scene_file(args.scene)
    scene_params, rest, declared = _split_defines(scene_path, args.defines)
    if rest:
        raise CLIError("reference: unknown scene parameter(s) " + ", ".join(rest)
                       + " (not declared as <default> in the scene; "
                       + (f"it declares {', '.join(sorted(declared))}" if declared
                          else "it declares none")
                       + "); the path tracer takes --indirect-depth, --spp and --hide-emitters")
    if args.cache_dir is not None:
        args.cache_dir = os.path.abspath(args.cache_dir)
    max_depth = reference.path_max_depth(args.indirect_depth)
    spp = args.spp or 256
    before = reference.render_count()
    t0 = time.perf_counter()
    img, cached = reference.render_reference(
        scene_path, max_depth=max_depth, spp=spp, spp_per_pass=args.spp_per_pass,
        res=args.res, params=scene_params, seed=args.seed, variant=args.variant,
        cache_dir=args.cache_dir, force=args.force, hide_emitters=args.hide_emitters)
    seconds = time.perf_counter() - t0
    hit = reference.render_count() == before
    make_folder(out, "output")
    write_exr(out, img)
    write_png_preview(png, img)
    stats = {"integrator": "path", "width": img.shape[1], "height": img.shape[0], "spp": spp,
             "max_depth": max_depth, "hide_emitters": args.hide_emitters,
             "time_total_s": seconds, "cache": cached, "cache_hit": hit,
             "output": out, "preview": png}
    if stats_path:
        make_folder(stats_path, "--stats-json")
        write_json(stats_path, stats)
    print(f"{PROG}: reference of {args.scene} (path, max_depth {max_depth}, {spp} spp"
          f"{', from the cache' if hit else ''}) -> {out} (+ {os.path.basename(png)})")
    print(format_stats(stats))
    return 0
