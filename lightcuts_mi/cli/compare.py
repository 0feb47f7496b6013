"""``lightcuts-mi compare``: error metrics and heat map of an image against a reference."""
from __future__ import annotations

import os

from .common import (check_output, CLIError, error_line, make_folder, PROG, write_json)


def _read(path: str, what: str):
    from ..imageio import read_image

    if not os.path.isfile(path):
        raise CLIError(f"{what} image not found: {path}")
    try:
        return read_image(path)
    except (OSError, ValueError, RuntimeError) as e:
        why = error_line(e).replace(f"cannot read image {path}: ", "")
        raise CLIError(f"cannot read the {what} image {path}: {why} "
                       "(is it an EXR, HDR, PFM or PNG file?)") from None


def cmd_compare(args) -> int:
    import numpy as np

    from ..metrics import compare, error_heatmap, format_metrics, lit_mask

    if args.heatmap and args.no_heatmap:
        raise CLIError("--heatmap and --no-heatmap exclude each other")
    if args.heatmap_max is not None and not args.heatmap_max > 0:
        raise CLIError(f"--heatmap-max must be > 0 (got {args.heatmap_max})")
    test, ref = _read(args.test, "test"), _read(args.ref, "reference")
    if test.shape != ref.shape:
        raise CLIError(f"{args.test} is {test.shape[1]}x{test.shape[0]} but {args.ref} is "
                       f"{ref.shape[1]}x{ref.shape[0]}: render both with the same --res")
    heat = None
    if args.heatmap:
        heat = check_output(args.heatmap, "heat map", ".png")
    elif not args.no_heatmap:
        try:
            heat = check_output(os.path.splitext(args.test)[0] + "_error.png", "heat map")
        except CLIError as e:
            raise CLIError(f"{e}, or pass --heatmap FILE.png or --no-heatmap") from None
    json_path = check_output(args.json, "--stats-json") if args.json else None
    m = compare(test, ref)
    print(f"{PROG}: {args.test} against {args.ref} ({test.shape[1]}x{test.shape[0]})")
    print(format_metrics(m))
    if heat:
        from ..imageio import write_heatmap_png

        err = error_heatmap(test, ref).astype(np.float64)
        err[~lit_mask(ref)] = np.nan               # as the metrics: lit pixels only
        finite = err[np.isfinite(err)]
        top = args.heatmap_max
        if top is None:
            top = float(np.percentile(finite, 99)) if finite.size else 1.0
        label = "rel. error" + (" (clipped at p99)" if args.heatmap_max is None else "")
        if top > 0:
            err = np.minimum(err, top)
        make_folder(heat, "heat map")
        write_heatmap_png(heat, err, label)
        m["heatmap"] = heat
        print(f"{PROG}: error heat map -> {heat}")
    if json_path:
        make_folder(json_path, "--stats-json")
        write_json(json_path, {"test": os.path.abspath(args.test),
                                "ref": os.path.abspath(args.ref), **m})
    return 0
