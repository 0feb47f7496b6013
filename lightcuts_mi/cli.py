"""The ``lightcuts-mi`` command line (also ``python -m lightcuts_mi``).

Subcommands::

    lightcuts-mi render SCENE.xml -o OUT.exr [--integrator lightcuts] [--res 640x480] [--spp 4]
                        [-D name=value ...] [--coherence none] [--error-threshold 0.02]
                        [--variant llvm_ad_rgb] [--stats-json STATS.json]
    lightcuts-mi reference SCENE.xml -o REF.exr [--indirect-depth 0] [--spp 256] [--res WxH]
    lightcuts-mi compare TEST.exr REF.exr [--json METRICS.json]
    lightcuts-mi bench [--sweep resolution|lights|both] [--scene S] [--res WxH ...]
                       [--modes ...] [--repeats N] [--ref-spp N] [--quick] [-o ROWS.csv|.json]

``-D name=value`` sets a scene ``<default>`` parameter when the scene (or a fragment it
includes) declares ``name``, else an integrator parameter; integrator parameters are merged
over the scene's own ``<integrator>`` parameters when it is the same plugin.

Outputs are written only after the render succeeded, each atomically (temporary file +
rename), so a failed run leaves no partial file and never clobbers an existing one.
Mistakes (a missing or malformed scene, an unknown parameter value or variant, an
unwritable output, a libLLVM that is too old) end with one line
``lightcuts-mi: error: ...`` on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys

PROG = "lightcuts-mi"
EXIT_USAGE = 2
INTEGRATORS = ("vpl", "lightcuts")

EPILOG_RENDER = """example:
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox.exr --res 256x256 --spp 1 \\
      -D area_vpls=4096 --stats-json out/cbox.json"""

EPILOG_BENCH = """Each scene and resolution is rendered in every mode with the same VPLs and light trees,
after an untimed warm-up round, the modes alternating for --repeats rounds; times are
medians, speedup = time of 'none' / time of the mode (lightcuts_mi.bench). One row per run:
time and phases, speedup, nodes and shadow rays per pixel, errors against the brute-force
VPL sum (mean, p95) and the path-traced reference (mean, bias), clusters and over-cut
(spatial). With -o the rows file is rewritten after each scene/resolution, and renders,
error and cut-size heat maps go to <output stem>_images/ (unless --no-images).

sweeps:
  resolution  none, reconstruction, sharing, spatial at 1024x768 ... 128x96 on --scene
              (default scenes/room.xml if present, else scenes/courtyard.xml)  [Figure 3]
  lights      none vs spatial on scenes/lights_{disk,cylinder,sphere}.xml, 256 VPLs per
              lamp, at 640x480 (skipped with a message while the files are missing) [Figure 4]

examples:
  lightcuts-mi bench --quick -o out/bench_quick.json          # a few minutes on 2 cores
  lightcuts-mi bench --sweep both --repeats 3 -o notebooks/results/bench.json
  lightcuts-mi bench --scene scenes/courtyard.xml --res 640x480 320x240 --modes none spatial"""


class CLIError(Exception):
    """A user mistake: reported as one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``lightcuts-mi: error: ...``) instead of usage dumps."""

    def error(self, message: str):  # noqa: D401  (argparse API)
        sub = self.prog[len(PROG):].strip()
        hint = f" (see '{PROG} {sub + ' ' if sub else ''}--help')"
        print(f"{PROG}: error: {message}{hint}", file=sys.stderr)
        sys.exit(EXIT_USAGE)


# ----------------------------------------------------------------------------- arguments

def _parse_res(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--res expects WIDTHxHEIGHT, e.g. 640x480 (got {text!r})")
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"--res must be positive (got {text!r})")
    return w, h


def _parse_define(text: str) -> tuple[str, str]:
    k, sep, v = text.partition("=")
    if not sep or not k.strip():
        raise argparse.ArgumentTypeError(f"-D expects NAME=VALUE (got {text!r})")
    return k.strip(), v.strip()


def _coerce(v: str):
    """Command-line value -> int, float, bool or str (for an integrator parameter)."""
    for t in (int, float):
        try:
            return t(v)
        except ValueError:
            pass
    if v.lower() in ("true", "false"):
        return v.lower() == "true"
    return v


def _positive_int(name: str):
    def f(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} expects an integer (got {text!r})")
        if v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0 (got {v})")
        return v
    return f


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lightcuts-mi`` (subcommands render, reference, compare, bench)."""
    p = _Parser(prog=PROG, description=(
        "Render Mitsuba 3 scenes lit by many lights with Lightcuts (lightcuts_mi)."))
    sub = p.add_subparsers(dest="command", required=True, metavar="{render,reference,compare,bench}")

    def common(sp):
        sp.add_argument("scene", help="Mitsuba 3 scene XML")
        sp.add_argument("-o", "--output", help="output EXR (default: out/<scene>.exr)")
        sp.add_argument("--res", type=_parse_res, help="film size WIDTHxHEIGHT")
        sp.add_argument("--spp", type=_positive_int("--spp"), help="samples per pixel")
        sp.add_argument("-D", dest="defines", action="append", type=_parse_define, default=[],
                        metavar="NAME=VALUE",
                        help="a scene <default> parameter, or else an integrator parameter")
        sp.add_argument("--variant", default="llvm_ad_rgb",
                        help="Mitsuba variant (llvm_ad_rgb, or cuda_ad_rgb on a GPU)")
        sp.add_argument("--seed", type=int, default=0, help="sampler seed")

    r = sub.add_parser("render", help="render a scene with a lightcuts_mi integrator",
                       epilog=EPILOG_RENDER, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(r)
    r.add_argument("--integrator", choices=INTEGRATORS, default=None,
                   help="integrator (default: the scene's own if it is vpl/lightcuts, else lightcuts)")
    r.add_argument("--coherence", default=None, help="lightcuts coherence strategy")
    r.add_argument("--error-threshold", type=float, default=None, help="lightcuts error threshold")
    r.add_argument("--stats-json", default=None, help="write the render statistics as JSON")
    r.add_argument("--heatmaps", action="store_true",
                   help="also write heat-map PNGs of cut size and shadow rays per pixel (lightcuts)")

    f = sub.add_parser("reference", help="path-traced reference with Mitsuba's path integrator",
                       epilog="example:\n  lightcuts-mi reference scenes/cbox_area.xml -o out/ref.exr "
                              "--res 256x256 --spp 512",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    common(f)
    f.add_argument("--indirect-depth", type=int, default=0,
                   help="bounces of indirect light (0: direct only = max_depth 2; -1: unbounded)")
    f.add_argument("--spp-per-pass", type=_positive_int("--spp-per-pass"), default=32)
    f.add_argument("--cache-dir", default=None,
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    f.add_argument("--force", action="store_true", help="ignore a cached reference")

    c = sub.add_parser("compare", help="error metrics of TEST against REF",
                       epilog="example:\n  lightcuts-mi compare out/cbox.exr out/ref.exr",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("test", help="test image (EXR)")
    c.add_argument("ref", help="reference image (EXR)")
    c.add_argument("--json", default=None, help="write the metrics as JSON")

    b = sub.add_parser("bench", help="speedups of the coherence modes over 'none', with errors "
                       "(resolution and light-complexity sweeps)", epilog=EPILOG_BENCH,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--sweep", choices=("resolution", "lights", "both"), default="resolution",
                   help="which sweep (default: resolution)")
    b.add_argument("--scene", default=None, help="scene of the resolution sweep")
    b.add_argument("--res", nargs="+", type=_parse_res, default=None, metavar="WxH",
                   help="resolutions (default: 1024x768 640x480 320x240 160x120 128x96; "
                        "lights sweep 640x480)")
    b.add_argument("--modes", nargs="+", default=None, metavar="MODE",
                   help="coherence modes ('none' is always run first, as the baseline)")
    b.add_argument("--repeats", type=_positive_int("--repeats"), default=None,
                   help="timed rounds per resolution (default 3; --quick: 1)")
    b.add_argument("--warmup", type=int, default=None, help="untimed rounds first (default 1)")
    b.add_argument("--ref-spp", type=_positive_int("--ref-spp"), default=None,
                   help="samples per pixel of the path-traced references (default 128)")
    b.add_argument("--quick", action="store_true",
                   help="laptop size: 160x120 and 80x60 (lights: 160x120), 1 repeat, 16-spp "
                        "references, 512 VPLs per area light and 2048 indirect")
    b.add_argument("--area-vpls", type=_positive_int("--area-vpls"), default=None,
                   help="resolution sweep: VPLs per area light")
    b.add_argument("--env-vpls", type=_positive_int("--env-vpls"), default=None)
    b.add_argument("--indirect-vpls", type=int, default=None)
    b.add_argument("--threshold", type=float, default=None, help="lightcuts error threshold")
    b.add_argument("--bf-points", type=_positive_int("--bf-points"), default=None,
                   help="shading points of the brute-force subset (default 2048)")
    b.add_argument("-o", "--output", default=None, help="rows file: .csv or .json")
    b.add_argument("--images", default=None, metavar="DIR",
                   help="folder for the renders and heat maps (default with -o: <stem>_images)")
    b.add_argument("--no-images", action="store_true", help="write no images")
    b.add_argument("--cache-dir", default=None,
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    b.add_argument("--variant", default="llvm_ad_rgb",
                   help="Mitsuba variant (llvm_ad_rgb, or cuda_ad_rgb on a GPU)")
    return p


# ----------------------------------------------------------------------------- errors

_CPP_PREFIX = re.compile(r"^\s*\[[^\]]*\.cpp:\d+\]\s*")


def error_line(exc: BaseException) -> str:
    """One readable line for an exception (see ``scene_io.mitsuba_error_line``)."""
    from .scene_io import mitsuba_error_line

    return _CPP_PREFIX.sub("", mitsuba_error_line(exc)) or type(exc).__name__


def _fail(msg: str) -> int:
    msg = " ".join(str(msg).split())  # exactly one line
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


# ----------------------------------------------------------------------------- outputs

def _check_output(path: str, what: str, ext: str | None = None) -> str:
    """Absolute ``path`` if it can be written (its folder exists or can be created);
    creates nothing, so a failed run leaves no trace."""
    path = os.path.abspath(path)
    if ext is not None and not path.lower().endswith(ext):
        raise CLIError(f"{what} {path}: the file name must end in {ext}")
    if os.path.isdir(path):
        raise CLIError(f"{what} {path} is a folder; name a file")
    folder = os.path.dirname(path)
    probe = folder
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise CLIError(f"cannot create the folder of {what} {path}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CLIError(f"cannot write {what} {path}: folder {probe} is not writable")
    return path


def _make_folder(path: str, what: str) -> None:
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    except OSError as e:
        raise CLIError(f"cannot create the folder of {what} {path}: {e.strerror}") from None


def _write_json(path: str, data: dict) -> None:
    from .imageio import _atomic_write

    text = json.dumps(data, indent=2, default=str)

    def w(tmp):
        with open(tmp, "w") as fh:
            fh.write(text + "\n")
    _atomic_write(path, w)


def _fmt_value(k: str, v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        s = f"{v:.4g}"
        return s + " s" if k.endswith("_s") else s
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, dict):
        return ", ".join(f"{kk}={_fmt_value(str(kk), vv)}" for kk, vv in v.items()) or "-"
    if isinstance(v, (list, tuple)):
        return ", ".join(str(x) for x in v) or "-"
    return str(v)


def format_stats(stats: dict) -> str:
    """Integrator statistics as aligned ``name  value`` lines (times in seconds)."""
    if not stats:
        return ""
    width = max(len(str(k)) for k in stats)
    return "\n".join(f"  {str(k):<{width}}  {_fmt_value(str(k), v)}" for k, v in stats.items())


# ----------------------------------------------------------------------------- commands

def _setup_variant(variant: str):
    import lightcuts_mi  # configures libLLVM before drjit loads, registers the integrators
    import mitsuba as mi

    if variant not in mi.variants():
        raise CLIError(f"unknown variant {variant!r}; available JIT variants: " + ", ".join(
            v for v in mi.variants() if not v.startswith("scalar")))
    if not (variant.startswith("llvm_") or variant.startswith("cuda_")):
        raise CLIError(f"variant {variant!r}: lightcuts_mi needs a JIT variant "
                       "(llvm_* or cuda_*, e.g. llvm_ad_rgb)")
    try:
        mi.set_variant(variant)
        lightcuts_mi.require_jit_variant()
        import drjit as dr
        backend = dr.JitBackend.CUDA if variant.startswith("cuda_") else dr.JitBackend.LLVM
        if not dr.has_backend(backend):
            raise CLIError(f"variant {variant!r}: the {backend.name} backend is not available on "
                           "this machine (no GPU/driver, or no libLLVM)")
    except CLIError:
        raise
    except (ImportError, RuntimeError) as e:
        raise CLIError(f"variant {variant!r} cannot be used: {error_line(e)}") from None
    return mi


def _default_output(scene: str, suffix: str = "") -> str:
    stem = os.path.splitext(os.path.basename(scene))[0]
    return os.path.join("out", f"{stem}{suffix}.exr")


def _split_defines(scene_path: str, defines) -> tuple[dict, dict]:
    """-D values: names the scene declares as ``<default>`` (its includes too) go to the
    scene, the rest to the integrator (coerced to int/float/bool where they read so)."""
    from .scene_io import scene_defaults

    declared = set(scene_defaults(scene_path))  # SceneError for a missing/malformed scene
    scene_params, integ_params = {}, {}
    for k, v in defines:
        if k in declared:
            scene_params[k] = v
        else:
            integ_params[k] = _coerce(v)
    return scene_params, integ_params


def _make_integrator(mi, name: str, params: dict):
    """Instantiate integrator ``name`` with ``params``; a bad value raises CLIError naming
    the integrator and the parameter."""
    try:
        return mi.load_dict({**params, "type": name})
    except (RuntimeError, ValueError, TypeError) as e:
        text = str(e)
        if "unreferenced propert" in text:
            names = re.findall(r'^\s*-\s*\w+\s+"([^"]+)"', text, flags=re.M)
            raise CLIError(f"integrator '{name}' has no parameter "
                           + ", ".join(repr(n) for n in names or ["?"])
                           + " (and it is not a <default> of the scene)") from None
        raise CLIError(f"integrator '{name}': {error_line(e)}") from None


def progress_bar(stream, width: int = 30):
    """A ``progress(phase, done, total)`` callback drawing one updating line on ``stream``."""
    def progress(phase: str, done: int, total: int) -> None:
        frac = done / total if total else 1.0
        bar = "#" * int(round(frac * width))
        stream.write(f"\r{PROG}: {phase:<22} [{bar:<{width}}] {100 * frac:5.1f}%")
        if done >= total:
            stream.write("\n")
        stream.flush()
    return progress


def cmd_render(args) -> int:
    mi = _setup_variant(args.variant)
    import numpy as np

    from .imageio import write_exr, write_png_preview
    from .scene_io import integrator_params, load_scene

    out = _check_output(args.output or _default_output(args.scene), "output", ".exr")
    png = os.path.splitext(out)[0] + ".png"
    stats_path = _check_output(args.stats_json, "--stats-json") if args.stats_json else None

    scene_params, integ = _split_defines(args.scene, args.defines)
    if args.coherence is not None:
        integ["coherence"] = args.coherence
    if args.error_threshold is not None:
        integ["error_threshold"] = args.error_threshold
    if args.heatmaps:
        integ["aovs"] = True
    own = integrator_params(args.scene, scene_params)
    own_name = own.get("type")
    name = args.integrator or (own_name if own_name in INTEGRATORS else "lightcuts")
    if args.heatmaps and name != "lightcuts":
        raise ValueError("option --heatmaps needs the lightcuts integrator (cut sizes and shadow rays "
                         f"per pixel); got '{name}'")
    base = {k: v for k, v in own.items() if k != "type"} if name == own_name else {}
    params = {**base, **integ}
    _make_integrator(mi, name, params)  # validates the parameters with a clear message
    scene = load_scene(args.scene, res=args.res, spp=args.spp, params=scene_params,
                       integrator={"type": name, **params})
    integrator = scene.integrator()
    if sys.stderr.isatty():  # a progress bar on a terminal, nothing when piped
        integrator.progress = progress_bar(sys.stderr)
    img = integrator.render(scene, scene.sensors()[0], seed=args.seed, spp=args.spp or 0)
    arr = np.array(img, dtype=np.float32)

    # the render succeeded: now (and only now) write, each file atomically
    _make_folder(out, "output")
    write_exr(out, arr)
    write_png_preview(png, arr)
    stats = dict(getattr(integrator, "stats", {}) or {})
    stats["output"] = out
    stats["preview"] = png
    if args.heatmaps:
        from .imageio import write_heatmap_png

        stem = os.path.splitext(out)[0]
        for key, label in (("cut_size", "cut size"), ("shadow_rays", "shadow rays")):
            path = f"{stem}_{key}.png"
            write_heatmap_png(path, integrator.aov_images[key], label)
            stats[f"heatmap_{key}"] = path
    if stats_path:
        _make_folder(stats_path, "--stats-json")
        _write_json(stats_path, stats)
    print(f"{PROG}: rendered {args.scene} with '{name}' -> {out} (+ {os.path.basename(png)})")
    print(format_stats(stats))
    return 0


def cmd_reference(args) -> int:
    _setup_variant(args.variant)
    from . import reference
    from .imageio import write_exr

    out = _check_output(args.output or _default_output(args.scene, "_ref"), "output", ".exr")
    scene_params, rest = _split_defines(args.scene, args.defines)
    if rest:
        raise CLIError("reference: unknown scene parameter(s) " + ", ".join(rest)
                       + " (not declared as <default> in the scene)")
    if args.cache_dir is not None:
        args.cache_dir = os.path.abspath(args.cache_dir)
    max_depth = reference.path_max_depth(args.indirect_depth)
    before = reference.render_count()
    img, cached = reference.render_reference(
        args.scene, max_depth=max_depth, spp=args.spp or 256, spp_per_pass=args.spp_per_pass,
        res=args.res, params=scene_params, seed=args.seed, variant=args.variant,
        cache_dir=args.cache_dir, force=args.force)
    hit = reference.render_count() == before
    _make_folder(out, "output")
    write_exr(out, img)
    print(f"{PROG}: reference of {args.scene} (path, max_depth {max_depth}, "
          f"{args.spp or 256} spp) -> {out}")
    print(format_stats({"width": img.shape[1], "height": img.shape[0],
                        "cache": cached, "cache_hit": hit}))
    return 0


def cmd_compare(args) -> int:
    from .imageio import read_image
    from .metrics import compare, format_metrics

    json_path = _check_output(args.json, "--json") if args.json else None
    imgs = []
    for p in (args.test, args.ref):
        if not os.path.isfile(p):
            raise CLIError(f"image not found: {p}")
        imgs.append(read_image(p))
    m = compare(imgs[0], imgs[1])
    print(format_metrics(m))
    if json_path:
        _make_folder(json_path, "--json")
        _write_json(json_path, {"test": os.path.abspath(args.test),
                                "ref": os.path.abspath(args.ref), **m})
    return 0


def cmd_bench(args) -> int:
    _setup_variant(args.variant)
    from . import bench

    out = _check_output(args.output, "output") if args.output else None
    if out and os.path.splitext(out)[1].lower() not in (".csv", ".json"):
        raise CLIError(f"output {out}: the file name must end in .csv or .json")
    if args.scene is not None and not os.path.isfile(args.scene):
        raise CLIError(f"scene not found: {args.scene}")
    images = None if args.no_images else (
        args.images or (os.path.splitext(out)[0] + "_images" if out else None))
    if images:
        images = os.path.dirname(_check_output(os.path.join(images, "x.exr"), "--images"))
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
            _make_folder(out, "output")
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


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lightcuts-mi``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return {"render": cmd_render, "reference": cmd_reference,
                "compare": cmd_compare, "bench": cmd_bench}[args.command](args)
    except KeyboardInterrupt:
        return _fail("interrupted")
    except CLIError as e:
        return _fail(str(e))
    except (ValueError, OSError, RuntimeError, ImportError) as e:
        return _fail(error_line(e))


if __name__ == "__main__":
    sys.exit(main())
