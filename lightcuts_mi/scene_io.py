"""Load a Mitsuba 3 XML scene with overrides of resolution, sample count and integrator.

Why not plain ``mi.load_file``: the experiments render the same scene at many resolutions and
with different integrators, and a scene's film/sampler/integrator may sit in an included
fragment (e.g. ``cbox-rgb.xml`` includes ``fragments/base.xml``), so editing the top-level XML
text is not enough. We use Mitsuba's own parser (``mi.parser``, Mitsuba >= 3.7): it expands
``<include>``, substitutes ``<default>``/``$name`` parameters and upgrades old scene versions
exactly as ``mi.load_file`` does; we then edit the parsed nodes (film size, sampler count,
integrator) and instantiate. Anything missing (a sampler or film in the sensor, the scene's
integrator) is inserted. The parser settings are those of ``mi.load_file`` with its defaults
(``parallel=True, optimize=True``).

No variant is needed at import time; one must be set (``mi.set_variant``) before loading.
"""
from __future__ import annotations

import os
import re
from typing import Any

import mitsuba as mi

__all__ = ["SceneError", "load_scene", "scene_bbox_diag", "scene_files", "scene_defaults",
           "integrator_params", "mitsuba_error_line", "error_line", "file_resolver"]


class SceneError(ValueError):
    """A scene cannot be loaded; the message names the file/element and what to do."""


# ----------------------------------------------------------------------------- helpers

_PREFIX_RE = re.compile(r"^\s*\[[^\]]*\]\s*")  # "[parser.cpp:1087] " style prefixes


_EXC_LINE_RE = re.compile(r"^([A-Za-z_][\w.]*(Error|Exception)):\s*(.*)$")


def mitsuba_error_line(exc: BaseException, max_lines: int = 3) -> str:
    """Mitsuba's error message as one line: the innermost ``__cause__``, source-location
    prefixes stripped, the first meaningful line plus up to ``max_lines - 1`` detail lines
    joined with '; '. When Mitsuba embeds a Python traceback (a Python plugin's constructor
    raised), the text before it plus the traceback's final ``XxxError: message``."""
    while exc.__cause__ is not None and str(exc.__cause__).strip():
        exc = exc.__cause__
    text = str(exc)
    tail = ""
    if "Traceback (most recent call last)" in text:
        text, _, tb = text.partition("Traceback (most recent call last)")
        for ln in reversed(tb.splitlines()):
            m = _EXC_LINE_RE.match(ln.strip())
            if m:
                tail = m.group(3).strip() or m.group(1)
                break
    lines = [_PREFIX_RE.sub("", ln).strip() for ln in text.splitlines()]
    lines = [ln.lstrip("- ").strip() for ln in lines if ln.strip()]
    if not lines:
        return tail or type(exc).__name__
    out = lines[0]
    for ln in lines[1:max_lines]:
        out += (" " if out.endswith(":") else "; ") + ln
    return f"{out.rstrip(': ')}: {tail}" if tail else out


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
    from . import INTEGRATORS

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
    """One readable line for an exception (:func:`mitsuba_error_line`), without Mitsuba's
    wrapper around a plugin's own message (:func:`strip_mitsuba_wrapper`): what the command
    line and the farm print."""
    text = strip_mitsuba_wrapper(_CPP_PREFIX.sub("", mitsuba_error_line(exc)))
    return text or type(exc).__name__


def _require_variant() -> str:
    v = mi.variant()
    if v is None:
        raise RuntimeError("no Mitsuba variant is set: call mi.set_variant(...) first "
                           "(e.g. 'llvm_ad_rgb' or 'cuda_ad_rgb')")
    return v


def file_resolver():
    """Mitsuba's file resolver that scene loading uses (global in Mitsuba >= 3.9,
    per-thread before): :func:`load_scene` prepends the scene's folder to it for the load
    and restores it after."""
    if hasattr(mi, "file_resolver"):
        return mi.file_resolver()
    return mi.Thread.thread().file_resolver()


class _PrependedResolverPath:
    """Context manager: prepend a folder to the file resolver, restore the exact old list."""

    def __init__(self, folder: str):
        self.folder = folder

    def __enter__(self):
        self.fr = file_resolver()
        self.saved = [str(p) for p in self.fr]
        self.fr.prepend(self.folder)
        return self

    def __exit__(self, *exc):
        self.fr.clear()
        for p in self.saved:
            self.fr.append(p)
        return False


def check_path(path: str) -> str:
    if not isinstance(path, (str, os.PathLike)):
        raise SceneError(f"scene path must be a string, got {type(path).__name__}")
    path = os.path.abspath(os.fspath(path))
    if not os.path.exists(path):
        raise SceneError(f"scene file not found: {path} (check the path; relative paths are "
                         f"taken from the current directory {os.getcwd()})")
    if not os.path.isfile(path):
        raise SceneError(f"scene path is not a file: {path} (pass the .xml file itself)")
    return path


def _coerce_value(key: str, v: Any) -> Any:
    """Integrator parameter value -> bool/int/float/str for mi.Properties.

    Strings that read as an integer, a float or true/false are converted (so values coming
    from a command line work); any other string stays a string."""
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return int(v)
    if isinstance(v, float):
        return float(v)
    if isinstance(v, str):
        s = v.strip()
        if s.lower() in ("true", "false"):
            return s.lower() == "true"
        try:
            return int(s)
        except ValueError:
            pass
        try:
            return float(s)
        except ValueError:
            return v
    # numpy scalars
    try:
        import numpy as np
        if isinstance(v, np.bool_):
            return bool(v)
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.floating):
            return float(v)
    except ImportError:  # pragma: no cover
        pass
    raise ValueError(f"integrator parameter {key!r}: unsupported value {v!r} of type "
                     f"{type(v).__name__}; accepted: bool, int, float, str")


def _children(state, node_index: int, obj_type) -> list[int]:
    """Indices of the direct children of a node that have the given ObjectType."""
    props = state.nodes[node_index].props
    out = []
    for k in props.keys():
        if props.type(k) == mi.Properties.Type.ResolvedReference:
            idx = props[k].index()
            if state.nodes[idx].type == obj_type:
                out.append(idx)
    return out


def _new_node(state, obj_type, plugin: str, values: dict) -> int:
    n = mi.parser.SceneNode()
    n.type = obj_type
    n.props.set_plugin_name(plugin)
    for k, v in values.items():
        n.props[k] = v
    state.nodes.append(n)
    return len(state.nodes) - 1


def _apply_overrides(state, path: str, res, spp, integrator) -> None:
    OT = mi.ObjectType
    RR = mi.Properties.ResolvedReference
    root = 0
    if state.nodes[root].type != OT.Scene:
        raise SceneError(f"{path}: the root element is not <scene> (an include fragment or a "
                         f"single object?); wrap it in a <scene> with a <sensor>")
    sensors = [i for i, n in enumerate(state.nodes) if n.type == OT.Sensor]
    if (res is not None or spp is not None) and not sensors:
        raise SceneError(f"{path}: the scene has no <sensor>, so res/spp cannot be set; add a "
                         f"<sensor> (camera) element to the scene")
    for s in sensors:
        if res is not None:
            films = _children(state, s, OT.Film)
            if not films:
                films = [_new_node(state, OT.Film, "hdrfilm", {})]
                state.nodes[s].props["film"] = RR(films[0])
            for f in films:
                fp = state.nodes[f].props
                fp["width"] = int(res[0])
                fp["height"] = int(res[1])
                # a crop window of the old size would not fit the new one: render full frame
                for k in ("crop_offset_x", "crop_offset_y", "crop_width", "crop_height"):
                    if k in fp:
                        del fp[k]
        if spp is not None:
            samplers = _children(state, s, OT.Sampler)
            if not samplers:
                samplers = [_new_node(state, OT.Sampler, "independent", {})]
                state.nodes[s].props["sampler"] = RR(samplers[0])
            for smp in samplers:
                state.nodes[smp].props["sample_count"] = int(spp)
    if integrator is not None:
        vals = {k: _coerce_value(k, v) for k, v in integrator.items() if k != "type"}
        integs = _children(state, root, OT.Integrator)
        if integs:
            for i in integs:
                pr = state.nodes[i].props
                for k in list(pr.keys()):
                    del pr[k]
                pr.set_plugin_name(integrator["type"])
                for k, v in vals.items():
                    pr[k] = v
        else:
            idx = _new_node(state, OT.Integrator, integrator["type"], vals)
            state.nodes[root].props["integrator"] = RR(idx)


def validate_args(res, spp, integrator, params) -> None:
    if res is not None:
        ok = (isinstance(res, (tuple, list)) and len(res) == 2
              and all(hasattr(x, "__index__") and not isinstance(x, bool) for x in res))
        if not ok or min(int(res[0]), int(res[1])) < 1:
            raise ValueError(f"res must be a (width, height) pair of positive integers, got {res!r}")
    if spp is not None and (not isinstance(spp, int) or isinstance(spp, bool) or spp < 1):
        raise ValueError(f"spp must be a positive integer, got {spp!r}")
    if integrator is not None:
        if not isinstance(integrator, dict) or not isinstance(integrator.get("type"), str) \
                or not integrator["type"]:
            raise ValueError("integrator must be a dict with a 'type' key naming the plugin, "
                             f"e.g. {{'type': 'path', 'max_depth': 2}}; got {integrator!r}")
    if params is not None and not isinstance(params, dict):
        raise ValueError(f"params must be a dict of the scene's <default> names, got {params!r}")


# ----------------------------------------------------------------------------- public API

def _parse(path: str, params: dict | None):
    cfg = mi.parser.ParserConfig(_require_variant())
    kwargs = {str(k): (v if isinstance(v, str) else str(v)) if not isinstance(v, bool)
              else ("true" if v else "false") for k, v in (params or {}).items()}
    state = mi.parser.parse_file(cfg, path, **kwargs)
    return cfg, state


def _parse_resolved(path: str, params: dict | None):
    """Parse, upgrade and resolve a scene (inside the scene folder's resolver scope)."""
    try:
        cfg, state = _parse(path, params)
        mi.parser.transform_upgrade(cfg, state)
        mi.parser.transform_resolve(cfg, state)
    except RuntimeError as e:
        raise SceneError(f"cannot parse scene {path}: {mitsuba_error_line(e)}") from None
    return cfg, state


def load_scene(path: str, *, res: tuple[int, int] | None = None, spp: int | None = None,
               integrator: dict | None = None, params: dict | None = None) -> "mi.Scene":
    """Load a Mitsuba XML scene, optionally overriding:

    - ``res``: film (width, height) of every sensor (a crop window is dropped);
    - ``spp``: every sensor's sampler ``sample_count`` (an ``independent`` sampler is
      inserted if the sensor has none);
    - ``integrator``: ``{"type": name, param: value, ...}`` replaces the scene's
      ``<integrator>`` (inserted if absent). Values are bool/int/float/str; numeric-looking
      strings are converted to numbers.
    - ``params``: values of the scene's ``<default name=...>`` parameters (as for
      ``mi.load_file(path, **params)``; an undeclared name is an error, as in Mitsuba).

    Relative paths (meshes, textures, includes) resolve against the scene's folder whatever
    the current directory. Raises SceneError (a ValueError) naming the file and the problem.
    """
    validate_args(res, spp, integrator, params)
    path = check_path(path)
    _require_variant()
    folder = os.path.dirname(path)
    with _PrependedResolverPath(folder):
        # Edit before the merge transforms, which move the scene's children under a
        # 'merge' shape node; transform_all re-runs upgrade/resolve as no-ops.
        cfg, state = _parse_resolved(path, params)
        _apply_overrides(state, path, res, spp, integrator)
        msg = None
        try:
            mi.parser.transform_all(cfg, state)
            scene = mi.parser.instantiate(cfg, state)
        except RuntimeError as e:
            msg = mitsuba_error_line(e)
    if msg is not None:
        # Raised outside the handler, with the parse state dropped: a traceback kept alive
        # (a notebook's, pytest's) must not hold the half-instantiated objects, which stay
        # registered with Dr.Jit: the next emitter call of any scene traced them and
        # crashed (a segfault in generate_vpls; tests/test_scene_io.py).
        cfg = state = None
        hint = ""
        if "not found" in msg and "Plugin" in msg:
            hint = (" (check the type= name; a Python plugin must be registered, e.g. by "
                    "'import lightcuts_mi', before loading)")
        elif "file not found" in msg and names_generated_meshes(path):
            hint = (" (the project's generated scenes write their meshes on demand: call "
                    "lightcuts_scenes.ensure_for(path) or run 'python scenes/make_scenes.py' "
                    "first; 'lightcuts-mi render' does it itself)")
        raise SceneError(f"cannot load scene {path}: {msg}{hint}") from None
    if not isinstance(scene, mi.Scene):
        raise SceneError(f"{path} describes a {type(scene).__name__}, not a <scene>")
    return scene


def names_generated_meshes(path: str) -> bool:
    """Whether a scene file references meshes under ``generated/`` (lightcuts_scenes')."""
    try:
        with open(path, errors="replace") as fh:
            return 'value="generated/' in fh.read()
    except OSError:
        return False


def scene_files(path: str, params: dict | None = None) -> list[str]:
    """The XML files a scene consists of (the file itself and everything it includes)."""
    path = check_path(path)
    _require_variant()
    with _PrependedResolverPath(os.path.dirname(path)):
        try:
            _, state = _parse(path, params)
        except RuntimeError as e:
            raise SceneError(f"cannot parse scene {path}: {mitsuba_error_line(e)}") from None
    files = [os.path.abspath(str(f)) for f in state.files]
    # Mitsuba's list omits an included fragment that declares only <default> elements:
    # follow the <include> elements too (relative to the including file).
    import xml.etree.ElementTree as ET

    todo, seen = list(files), set()
    while todo:
        f = todo.pop()
        if f in seen or not os.path.isfile(f):
            continue
        seen.add(f)
        if f not in files:
            files.append(f)
        try:
            root = ET.parse(f).getroot()
        except ET.ParseError:
            continue
        todo += [os.path.abspath(os.path.join(os.path.dirname(f), el.get("filename")))
                 for el in root.iter("include")
                 if el.get("filename") and "$" not in el.get("filename")]
    return files


def scene_defaults(path: str) -> dict[str, str]:
    """The ``<default name=... value=...>`` parameters a scene declares, its includes'
    included (first declaration wins, as in Mitsuba)."""
    import xml.etree.ElementTree as ET

    out: dict[str, str] = {}
    for f in scene_files(path):
        try:
            root = ET.parse(f).getroot()
        except ET.ParseError as e:
            raise SceneError(f"malformed XML in {f}: {e}") from None
        for el in root.iter("default"):
            out.setdefault(el.get("name"), el.get("value"))
    return out


def _node_to_dict(state, idx: int) -> dict:
    props = state.nodes[idx].props
    d: dict = {"type": props.plugin_name()}
    for k in props.keys():
        if props.type(k) == mi.Properties.Type.ResolvedReference:
            d[k] = _node_to_dict(state, props[k].index())
        else:
            d[k] = props[k]
    return d


def integrator_params(path: str, params: dict | None = None) -> dict:
    """The scene's own ``<integrator>`` as a ``mi.load_dict``-style dict
    (``{"type": name, param: value, ...}``, nested plugins as nested dicts); ``{}`` if the
    scene declares none. ``params``: the scene's ``<default>`` values, as for load_scene."""
    path = check_path(path)
    _require_variant()
    with _PrependedResolverPath(os.path.dirname(path)):
        cfg, state = _parse_resolved(path, params)
    integs = _children(state, 0, mi.ObjectType.Integrator)
    return _node_to_dict(state, integs[0]) if integs else {}


def scene_bbox_diag(scene) -> float:
    """Length of the diagonal of the scene's bounding box (0.0 for an empty scene)."""
    bbox = scene.bbox()
    if not bbox.valid():
        return 0.0
    d = bbox.max - bbox.min
    return float((float(d[0]) ** 2 + float(d[1]) ** 2 + float(d[2]) ** 2) ** 0.5)


def load_film(path: str, *, res: tuple[int, int] | None = None,
              params: dict | None = None) -> "mi.Film":
    """The film of the scene's first sensor alone (``res`` and ``params`` as for
    :func:`load_scene`), without loading its shapes: what a client that only develops the
    sums of others' renders needs (:mod:`lightcuts_mi.farm`)."""
    validate_args(res, None, None, params)
    path = check_path(path)
    _require_variant()
    with _PrependedResolverPath(os.path.dirname(path)):
        cfg, state = _parse_resolved(path, params)
        _apply_overrides(state, path, res, None, None)
    sensors = [i for i, n in enumerate(state.nodes) if n.type == mi.ObjectType.Sensor]
    films = _children(state, sensors[0], mi.ObjectType.Film) if sensors else []
    try:
        return mi.load_dict(_node_to_dict(state, films[0]) if films else {"type": "hdrfilm"})
    except RuntimeError as e:
        raise SceneError(f"cannot load the film of scene {path}: {mitsuba_error_line(e)}") from None
