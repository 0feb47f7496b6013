"""What the subcommands share: the parser, argument checks, output checks, variants,
scenes and their ``-D`` parameters, integrators, errors."""
from __future__ import annotations

import argparse
import difflib
import json
import os
import re
import sys
import tempfile

PROG = "lightcuts-mi"
EXIT_USAGE = 2
EXIT_INTERNAL = 1
from .. import INTEGRATORS  # noqa: E402  (the registered integrators)
DEFAULT_VARIANT = "llvm_ad_rgb"

EPILOG_MAIN = """a session (each subcommand has --help with an example):
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox.exr --res 256x256 -D area_vpls=4096
  lightcuts-mi reference scenes/cbox_area.xml -o out/ref.exr --res 256x256 --spp 256
  lightcuts-mi compare out/cbox.exr out/ref.exr        # metrics; out/cbox_error.png
  lightcuts-mi bench --quick -o out/bench.json         # speedups of the coherence modes

Parameters of the integrators (vpl, lightcuts): README.md, section "Plugin reference"."""

EPILOG_RENDER = """-D NAME=VALUE goes to the scene when it declares <default name="NAME">, else to the
integrator (see README.md, "Plugin reference"); repeat it for several values. Writes OUT.exr
and a tone-mapped OUT.png; --heatmaps adds OUT_cut_size.png and OUT_shadow_rays.png.

examples:
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox.exr --res 256x256 --spp 1 \\
      -D area_vpls=4096 --stats-json out/cbox.json
  lightcuts-mi render scenes/courtyard.xml -o out/court.exr --coherence spatial \\
      --error-threshold 0.01 --heatmaps
  lightcuts-mi render scenes/bulbs.xml -o out/bulbs.exr --estimator stochastic --spp 16 \\
      --coherence spatial          # unbiased: more samples per pixel converge
  lightcuts-mi render scenes/cbox_area.xml -o out/cbox_bf.exr --integrator vpl --res 128x128
  lightcuts-mi render scenes/room.xml -o out/room.exr --spp 64 --workers 2   # a local cluster"""

EPILOG_REFERENCE = """Renders with Mitsuba's own 'path' integrator in passes of --spp-per-pass samples and
caches the result (keyed by the scene's XML, --res, --spp, -D, --seed, the variant), so a
second run with the same settings is instant. Writes REF.exr and a tone-mapped REF.png.
--indirect-depth 0 (the default) is direct light only, as a render without indirect VPLs;
for a render with -D indirect_vpls=N, give the integrator's indirect_depth (1 by default).

example:
  lightcuts-mi reference scenes/cbox_area.xml -o out/ref.exr --res 256x256 --spp 512"""

EPILOG_COMPARE = """Metrics (RMSE, relMSE, relative luminance errors over the lit pixels, mean bias, HDR-FLIP;
see lightcuts_mi.metrics) of TEST against REF, both linear images of the same size. The
heat map shows the per-pixel relative luminance error (unlit pixels grey), its colour bar
topped at the 99th percentile unless --heatmap-max is given.

example:
  lightcuts-mi compare out/cbox.exr out/ref.exr --stats-json out/metrics.json"""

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
  equal-time  bounded and stochastic lightcuts (none, spatial) and Mitsuba's path at equal
              time (--budgets, in frames of stochastic spatial) against a cached --ref-spp
              path reference (default 4096) on --scene (default scenes/bulbs.xml) at --res
              (default 240x180): relMSE, mean relative error, bias, time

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


def positive_int(name: str):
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
        "Render Mitsuba 3 scenes lit by many lights with Lightcuts (lightcuts_mi)."),
        epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True,
                          metavar="{render,reference,compare,bench,farm-worker}")

    def variant_option(sp):
        sp.add_argument("--variant", default=DEFAULT_VARIANT,
                        help=f"Mitsuba variant: {DEFAULT_VARIANT} (CPU, the default) or "
                             "cuda_ad_rgb (NVIDIA GPU)")

    def common(sp, what):
        sp.add_argument("scene", metavar="SCENE.xml", help="Mitsuba 3 scene XML")
        sp.add_argument("-o", "--output", metavar="OUT.exr",
                        help=f"output EXR (default: out/<scene>{what}.exr); a PNG preview "
                             "is written beside it")
        sp.add_argument("--res", type=_parse_res, metavar="WxH",
                        help="film size, e.g. 640x480 (default: the scene's)")
        sp.add_argument("--spp", type=positive_int("--spp"),
                        help="samples per pixel (default: " + ("256)" if what else "the scene's)"))
        sp.add_argument("-D", dest="defines", action="append", type=_parse_define, default=[],
                        metavar="NAME=VALUE",
                        help="a scene <default> parameter" + (
                            "" if what else ", or else an integrator parameter"))
        variant_option(sp)
        sp.add_argument("--seed", type=int, default=0, help="sampler seed")
        sp.add_argument("--stats-json", default=None, metavar="FILE",
                        help="also write the statistics printed on stdout as JSON")

    r = sub.add_parser("render", help="render a scene with a lightcuts_mi integrator",
                       description="Render a Mitsuba 3 scene with the lightcuts (default) or the "
                                   "vpl (brute-force) integrator.",
                       epilog=EPILOG_RENDER, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(r, "")
    r.add_argument("--integrator", choices=INTEGRATORS, default=None,
                   help="integrator (default: the scene's own if it is vpl/lightcuts, else lightcuts)")
    from ..coherence import MODES, REGISTRY

    r.add_argument("--coherence", default=None, metavar="MODE",
                   help="lightcuts coherence: " + ", ".join(MODES))
    r.add_argument("--error-threshold", type=float, default=None, metavar="E",
                   help="lightcuts relative error bound per node (default 0.02)")
    r.add_argument("--estimator", default=None, metavar="KIND",
                   help="lightcuts estimator: bounded (Walter's error-bounded cuts, the "
                        "default) or stochastic (stochastic lightcuts: unbiased, converges "
                        "with --spp; coherence " + ", ".join(
                            n for n, m in REGISTRY.items() if "stochastic" in m.estimators)
                   + ")")
    r.add_argument("--heatmaps", action="store_true",
                   help="also write heat-map PNGs of cut size and shadow rays per pixel (lightcuts)")
    from .farm import add_render_options, add_worker_parser

    add_render_options(r)
    add_worker_parser(sub)

    f = sub.add_parser("reference", help="path-traced reference with Mitsuba's path integrator",
                       description="Render a converged reference with Mitsuba's 'path' "
                                   "integrator (cached on disk).",
                       epilog=EPILOG_REFERENCE, formatter_class=argparse.RawDescriptionHelpFormatter)
    common(f, "_ref")
    f.add_argument("--indirect-depth", type=int, default=0, metavar="N",
                   help="bounces of indirect light (0: direct only = max_depth 2; -1: unbounded)")
    f.add_argument("--hide-emitters", action="store_true",
                   help="leave out directly seen emitters (as -D hide_emitters=true for render)")
    f.add_argument("--spp-per-pass", type=positive_int("--spp-per-pass"), default=32, metavar="N",
                   help="samples per pass (bounds the memory; default 32)")
    f.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    f.add_argument("--force", action="store_true", help="ignore a cached reference")

    c = sub.add_parser("compare", help="error metrics of TEST against REF, and an error heat map",
                       description="Compare a rendered image with a reference.",
                       epilog=EPILOG_COMPARE, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("test", metavar="TEST", help="test image (EXR, or any format Mitsuba reads)")
    c.add_argument("ref", metavar="REF", help="reference image, the same size")
    c.add_argument("--heatmap", default=None, metavar="FILE.png",
                   help="error heat map PNG (default: <TEST folder>/<TEST stem>_error.png)")
    c.add_argument("--no-heatmap", action="store_true", help="write no heat map")
    c.add_argument("--heatmap-max", type=float, default=None, metavar="E",
                   help="relative error at the top of the colour bar (default: the 99th "
                        "percentile); larger errors are clipped to it")
    c.add_argument("--stats-json", "--json", dest="json", default=None, metavar="FILE",
                   help="also write the metrics as JSON")

    b = sub.add_parser("bench", help="speedups of the coherence modes over 'none', with errors "
                       "(resolution and light-complexity sweeps)", epilog=EPILOG_BENCH,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--sweep", choices=("resolution", "lights", "both", "equal-time"),
                   default="resolution", help="which sweep (default: resolution)")
    b.add_argument("--budgets", nargs="+", type=positive_int("--budgets"), default=[1, 4, 16],
                   help="equal-time: budgets in frames of stochastic spatial (default 1 4 16)")
    b.add_argument("--scene", default=None, help="scene of the resolution sweep")
    b.add_argument("--res", nargs="+", type=_parse_res, default=None, metavar="WxH",
                   help="resolutions (default: 1024x768 640x480 320x240 160x120 128x96; "
                        "lights sweep 640x480)")
    b.add_argument("--modes", nargs="+", default=None, metavar="MODE",
                   help="coherence modes ('none' is always run first, as the baseline)")
    b.add_argument("--repeats", type=positive_int("--repeats"), default=None,
                   help="timed rounds per resolution (default 3; --quick: 1)")
    b.add_argument("--warmup", type=int, default=None, help="untimed rounds first (default 1)")
    b.add_argument("--ref-spp", type=positive_int("--ref-spp"), default=None,
                   help="samples per pixel of the path-traced references (default 128)")
    b.add_argument("--quick", action="store_true",
                   help="laptop size: 160x120 and 80x60 (lights: 160x120), 1 repeat, 16-spp "
                        "references, 512 VPLs per area light and 2048 indirect")
    b.add_argument("--area-vpls", type=positive_int("--area-vpls"), default=None,
                   help="resolution sweep: VPLs per area light")
    b.add_argument("--env-vpls", type=positive_int("--env-vpls"), default=None)
    b.add_argument("--indirect-vpls", type=int, default=None)
    b.add_argument("--threshold", type=float, default=None, help="lightcuts error threshold")
    b.add_argument("--bf-points", type=positive_int("--bf-points"), default=None,
                   help="shading points of the brute-force subset (default 2048)")
    b.add_argument("-o", "--output", default=None, help="rows file: .csv or .json")
    b.add_argument("--images", default=None, metavar="DIR",
                   help="folder for the renders and heat maps (default with -o: <stem>_images)")
    b.add_argument("--no-images", action="store_true", help="write no images")
    b.add_argument("--cache-dir", default=None,
                   help="reference cache folder (default: <scene folder>/.lightcuts_refcache)")
    variant_option(b)
    return p


# ----------------------------------------------------------------------------- errors

_CPP_PREFIX = re.compile(r"^\s*\[[^\]]*\.cpp:\d+\]\s*")
#: Mitsuba's wrapper around an error raised while it instantiates a plugin, e.g.
#: 'At dictionary node "root": failed to instantiate unknown plugin of type "lightcuts": '
#: ('unknown': Mitsuba's PluginManager has no type for a plugin registered from Python and
#: loaded with mi.load_dict; an XML element gives its tag, 'integrator', and its location,
#: which is kept) or 'Found 1 unreferenced property in unknown plugin of type "lightcuts"'
_DICT_NODE = re.compile(r'(?:At|While loading) dictionary node "root":\s*')
_CPP_INNER = re.compile(r"\[[\w./-]+\.cpp:\d+\]\s*")   # a nested error's own prefix
_INSTANTIATE = re.compile(r'failed to instantiate (\w+) plugin of type "([^"]*)":\s*')
_PLUGIN_OF_TYPE = re.compile(r'\b(\w+) plugin of type "([^"]*)"')


def _plugin(kind: str, name: str) -> str:
    if kind == "unknown":   # (ours are integrators)
        kind = "integrator" if name in INTEGRATORS else "plugin"
    return f"{kind} '{name}'"


def strip_mitsuba_wrapper(text: str) -> str:
    """``text`` without Mitsuba's wrapper around a plugin's own error: the top-level
    dictionary node, source locations, and 'failed to instantiate unknown plugin of type
    "X": ' -> "integrator 'X': " (an XML element's own kind is kept, and so is its file
    location)."""
    text = _CPP_INNER.sub("", _DICT_NODE.sub("", text))
    text = _INSTANTIATE.sub(lambda m: _plugin(*m.groups()) + ": ", text)
    return _PLUGIN_OF_TYPE.sub(lambda m: _plugin(*m.groups()), text)


def error_line(exc: BaseException) -> str:
    """One readable line for an exception (see ``scene_io.mitsuba_error_line``), without
    Mitsuba's wrapper around a plugin's own message (:func:`strip_mitsuba_wrapper`)."""
    from ..scene_io import mitsuba_error_line

    text = strip_mitsuba_wrapper(_CPP_PREFIX.sub("", mitsuba_error_line(exc)))
    return text or type(exc).__name__


def fail(msg: str) -> int:
    msg = " ".join(str(msg).split())  # exactly one line
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


# ----------------------------------------------------------------------------- outputs

def _probe(folder: str) -> str | None:
    """None if a file can be created in ``folder`` (tried, then removed), else the reason."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".lightcuts-mi-probe-")
    except OSError as e:
        return e.strerror or type(e).__name__
    os.close(fd)
    os.remove(tmp)
    return None


def check_output(path: str, what: str, ext: str | None = None) -> str:
    """Absolute ``path`` if it can be written (its folder exists or can be created, and a
    file can be created there); leaves nothing behind, so a failed run leaves no trace."""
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
    why = None if os.access(probe, os.W_OK | os.X_OK) else "permission denied"
    why = why or _probe(probe)
    if why:
        raise CLIError(f"cannot write {what} {path}: folder {probe} is not writable ({why}); "
                       "choose another path")
    return path


def make_folder(path: str, what: str) -> None:
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    except OSError as e:
        raise CLIError(f"cannot create the folder of {what} {path}: {e.strerror}") from None


def write_json(path: str, data: dict) -> None:
    from ..imageio import atomic_write

    text = json.dumps(data, indent=2, default=str)

    def w(tmp):
        with open(tmp, "w") as fh:
            fh.write(text + "\n")
    atomic_write(path, w)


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

def supported_variants(mi) -> list[str]:
    """The installed Mitsuba variants lightcuts_mi renders with (JIT, RGB)."""
    return [v for v in mi.variants() if v.startswith(("llvm_", "cuda_")) and v.endswith("_rgb")]


def _setup_variant(variant: str):
    import warnings

    import lightcuts_mi  # configures libLLVM before drjit loads, registers the integrators
    import mitsuba as mi
    from .._llvm import INSTALL_HINT

    ok = supported_variants(mi)
    accepted = ", ".join(ok) or "none installed"
    if variant not in mi.variants():
        raise CLIError(f"unknown variant {variant!r}; accepted: {accepted}")
    if variant not in ok:
        why = ("needs a JIT variant (llvm_* or cuda_*)" if variant.startswith("scalar")
               else "renders RGB only")
        raise CLIError(f"variant {variant!r} is not supported: lightcuts_mi {why}; use "
                       f"--variant {DEFAULT_VARIANT} (CPU)"
                       + (" or cuda_ad_rgb (NVIDIA GPU)" if "cuda_ad_rgb" in ok else ""))
    cuda = variant.startswith("cuda_")

    def unavailable() -> CLIError:
        if cuda:
            return CLIError(f"variant {variant!r} needs CUDA (an NVIDIA GPU and its driver), "
                            "which Dr.Jit cannot use on this machine; render on the CPU with "
                            f"--variant {DEFAULT_VARIANT}")
        chosen = os.environ.get("DRJIT_LIBLLVM_PATH")
        return CLIError(f"variant {variant!r} needs Dr.Jit's LLVM backend, which could not load "
                        + (f"DRJIT_LIBLLVM_PATH={chosen}" if chosen else "a libLLVM")
                        + f": {INSTALL_HINT}")

    try:
        with warnings.catch_warnings():  # the same text is raised below as one error line
            warnings.filterwarnings("ignore", message="Dr.Jit loaded libLLVM")
            mi.set_variant(variant)
        lightcuts_mi.require_jit_variant()
        import drjit as dr
        if not dr.has_backend(dr.JitBackend.CUDA if cuda else dr.JitBackend.LLVM):
            raise unavailable()
    except CLIError:
        raise
    except lightcuts_mi._llvm.LLVMVersionError as e:
        raise CLIError(f"variant {variant!r} cannot be used: {e}") from None
    except (ImportError, RuntimeError) as e:
        text = error_line(e)
        if "backend" in text and ("initialized" in text or "inactive" in text
                                  or "could not be found" in text):
            raise unavailable() from None
        raise CLIError(f"variant {variant!r} cannot be used: {text}") from None
    return mi


def _scene_file(path: str) -> str:
    """The scene's absolute path, after checking it exists and writing the meshes of a
    generated benchmark scene (room.xml, hall.xml: ``generated/<stem>_*.ply``) if they are
    missing."""
    import lightcuts_scenes   # the scene generator: not the renderer's
    from ..scene_io import check_path

    path = check_path(path)  # SceneError: not found / not a file, with what to do
    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        with open(path, errors="replace") as fh:
            generated = f"generated/{stem}_" in fh.read()   # not just any 'room.xml'
    except OSError as e:
        raise CLIError(f"cannot read scene {path}: {e.strerror or e}") from None
    if stem in lightcuts_scenes.SCENES and generated:
        gen = os.path.join(os.path.dirname(path), "generated")
        if not os.path.isfile(os.path.join(gen, f"{stem}.json")):
            print(f"{PROG}: writing the meshes of {os.path.basename(path)} into {gen} "
                  "(once)", file=sys.stderr)
        try:
            lightcuts_scenes.ensure_for(path)
        except OSError as e:
            raise CLIError(f"cannot write the meshes of {path} into {gen}: "
                           f"{e.strerror or e}") from None
    return path


def default_output(scene: str, suffix: str = "") -> str:
    stem = os.path.splitext(os.path.basename(scene))[0]
    return os.path.join("out", f"{stem}{suffix}.exr")


def _split_defines(scene_path: str, defines) -> tuple[dict, dict, set]:
    """-D values: names the scene declares as ``<default>`` (its includes too) go to the
    scene, the rest to the integrator (coerced to int/float/bool where they read so).
    Returns (scene parameters, integrator parameters, the declared names)."""
    from ..scene_io import scene_defaults

    declared = set(scene_defaults(scene_path))  # SceneError for a missing/malformed scene
    scene_params, integ_params = {}, {}
    for k, v in defines:
        if k in declared:
            scene_params[k] = v
        else:
            integ_params[k] = _coerce(v)
    return scene_params, integ_params, declared


def integrator_parameters(name: str) -> list[str]:
    """The XML parameters of integrator ``name`` (its schema)."""
    from ..docs import integrator_docs

    doc = integrator_docs().get(name)
    return doc[1].names() if doc else []


def _unknown_parameter(name: str, unknown: list[str], declared) -> str:
    known = integrator_parameters(name)
    parts = []
    for n in unknown:
        close = difflib.get_close_matches(n, known + sorted(declared), n=1)
        parts.append(repr(n) + (f" (did you mean {close[0]!r}?)" if close else ""))
    where = (f"the scene's <default>s are {', '.join(sorted(declared))}" if declared
             else "the scene declares no <default>")
    return (f"integrator '{name}' has no parameter {', '.join(parts)}, and it is not a "
            f"<default> of the scene: the parameters of '{name}' are {', '.join(known)}; "
            f"{where}")


def _make_integrator(mi, name: str, params: dict, declared=()):
    """Instantiate integrator ``name`` with ``params``; a bad value raises CLIError naming
    the integrator and the parameter (an unknown name: with the accepted ones)."""
    try:
        return mi.load_dict({**params, "type": name})
    except (RuntimeError, ValueError, TypeError) as e:
        text = str(e)
        if "unreferenced propert" in text:
            names = re.findall(r'^\s*-\s*\w+\s+"([^"]+)"', text, flags=re.M)
            raise CLIError(_unknown_parameter(name, names or ["?"], declared)) from None
        text = error_line(e).removeprefix(f"integrator '{name}': ")   # (named just below)
        raise CLIError(f"integrator '{name}': {text}") from None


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


def _preview_path(exr: str) -> str:
    return os.path.splitext(exr)[0] + ".png"
