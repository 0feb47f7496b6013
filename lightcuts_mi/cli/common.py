"""What the subcommands share: argument checks, output checks, variants,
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
from ..scene_io import error_line  # noqa: E402,F401  (one line per error, for every subcommand)
DEFAULT_VARIANT = "llvm_ad_rgb"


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
    generated benchmark scene (room.xml, sky_dome.xml, hall.xml, bulbs*.xml:
    ``generated/<scene>_*.ply``) if they are missing."""
    import lightcuts_scenes   # the scene generator: not the renderer's
    from ..scene_io import check_path, names_generated_meshes

    path = check_path(path)  # SceneError: not found / not a file, with what to do
    name = lightcuts_scenes.generated_scene(path)
    if name is not None and names_generated_meshes(path):   # not just any 'room.xml'
        gen = os.path.join(os.path.dirname(path), "generated")
        if not os.path.isfile(os.path.join(gen, f"{name}.json")):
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
