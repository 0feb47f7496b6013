"""``lightcuts-mi render``: a scene with a many-light integrator (or any of Mitsuba's)."""
from __future__ import annotations

import os
import sys

from .. import INTEGRATORS
from .common import (check_output, CLIError, default_output, format_stats,
                     make_folder, _preview_path, _make_integrator, PROG, progress_bar, _scene_file,
                     _setup_variant, _split_defines, write_json)


def cmd_render(args) -> int:
    mi = _setup_variant(args.variant)
    import numpy as np

    from ..scene_io import integrator_params, load_scene

    # every output is checked before the (possibly long) render
    out = check_output(args.output or default_output(args.scene), "output", ".exr")
    png = check_output(_preview_path(out), "preview")
    stem = os.path.splitext(out)[0]
    heatmaps = {key: check_output(f"{stem}_{key}.png", "heat map")
                for key in ("cut_size", "shadow_rays")} if args.heatmaps else {}
    stats_path = check_output(args.stats_json, "--stats-json") if args.stats_json else None

    scene_path = _scene_file(args.scene)
    scene_params, integ, declared = _split_defines(scene_path, args.defines)
    if args.coherence is not None:
        integ["coherence"] = args.coherence
    if args.error_threshold is not None:
        integ["error_threshold"] = args.error_threshold
    if args.estimator is not None:
        integ["estimator"] = args.estimator
    if args.heatmaps:
        integ["aovs"] = True
    own = integrator_params(scene_path, scene_params)
    own_name = own.get("type")
    name = args.integrator or (own_name if own_name in INTEGRATORS else "lightcuts")
    if args.heatmaps and name != "lightcuts":
        raise CLIError("option --heatmaps needs the lightcuts integrator (cut sizes and shadow "
                       f"rays per pixel); got '{name}'")
    for opt, key in (("--coherence", "coherence"), ("--error-threshold", "error_threshold"),
                     ("--estimator", "estimator")):
        if name != "lightcuts" and getattr(args, key) is not None:
            raise CLIError(f"option {opt} is a parameter of the lightcuts integrator, not of "
                           f"'{name}'; drop it or use --integrator lightcuts")
    base = {k: v for k, v in own.items() if k != "type"} if name == own_name else {}
    params = {**base, **integ}
    _make_integrator(mi, name, params, declared)  # validates the parameters with a clear message
    if args.workers is not None or args.scheduler is not None:
        from .farm import render_on_farm

        img, farm_stats = render_on_farm(args, scene_path, scene_params, {"type": name, **params})
        return _write_outputs(args, name, out, png, np.asarray(img)[..., :3], farm_stats,
                              stats_path)
    scene = load_scene(scene_path, res=args.res, spp=args.spp, params=scene_params,
                       integrator={"type": name, **params})
    integrator = scene.integrator()
    if sys.stderr.isatty():  # a progress bar on a terminal, nothing when piped
        bar = progress_bar(sys.stderr)
        label = {"shading": "cuts and shading"} if name == "lightcuts" else {}
        integrator.progress = lambda phase, done, total: bar(label.get(phase, phase), done, total)
    img = integrator.render(scene, scene.sensors()[0], seed=args.seed, spp=args.spp or 0)
    arr = np.array(img, dtype=np.float32)[..., :3]   # (AOV channels: the heat maps below)

    stats = dict(getattr(integrator, "stats", {}) or {})
    images = {}
    if heatmaps:
        for key, path in heatmaps.items():
            images[path] = (integrator.aov_images[key], key.replace("_", " "))
            stats[f"heatmap_{key}"] = path
    return _write_outputs(args, name, out, png, arr, stats, stats_path, images)


def _write_outputs(args, name: str, out: str, png: str, arr, stats: dict, stats_path,
                   heatmaps: dict | None = None) -> int:
    """The render succeeded: now (and only now) write, each file atomically; print."""
    from ..imageio import write_exr, write_heatmap_png, write_png_preview

    make_folder(out, "output")
    write_exr(out, arr)
    write_png_preview(png, arr)
    stats = {**stats, "output": out, "preview": png}
    for path, (values, label) in (heatmaps or {}).items():
        write_heatmap_png(path, values, label)
    if stats_path:
        make_folder(stats_path, "--stats-json")
        write_json(stats_path, stats)
    print(f"{PROG}: rendered {args.scene} with '{name}' -> {out} (+ {os.path.basename(png)})")
    print(format_stats({k: v for k, v in stats.items() if k != "task_times"}))
    return 0
