"""The real scenes beside the project (``../shared/scenes``), by name, ready to load.

These are scenes nobody here wrote (see ``../shared/scenes/README.md``); they are read
where they are, never copied into the project. ``veach`` is an include fragment whose
meshes are named ``meshes/veach/*.obj`` although they sit in ``veach/meshes/``: it is
loaded through a wrapper scene in a temporary folder that links the meshes where the
fragment expects them.
"""
from __future__ import annotations

import os
import tempfile

__all__ = ["REAL_SCENES", "shared_root", "real_scene_path"]

#: name -> path below the shared scenes folder
REAL_SCENES = {
    "cbox": "mitsuba-data/cbox/cbox-rgb.xml",
    "matpreview": "mitsuba-data/matpreview/matpreview.xml",
    "veach": "mitsuba-data/veach/veach_mis.xml",
    "living-room": "living-room/scene_mi3.xml",
}


def shared_root() -> str:
    """``$LIGHTCUTS_SHARED_SCENES``, else ``../shared/scenes`` from the project's root."""
    env = os.environ.get("LIGHTCUTS_SHARED_SCENES")
    if env:
        return env
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(os.path.dirname(root), "shared", "scenes")


def real_scene_path(name: str) -> str:
    """The XML file to load for the real scene ``name`` (one of :data:`REAL_SCENES`).

    Raises FileNotFoundError naming the folder when the shared scenes are not there."""
    if name not in REAL_SCENES:
        raise ValueError(f"unknown real scene {name!r}; accepted: {', '.join(REAL_SCENES)}")
    path = os.path.join(shared_root(), REAL_SCENES[name])
    if not os.path.exists(path):
        raise FileNotFoundError(f"real scene {name!r} not found at {path} (the shared scenes "
                                "sit at ../shared/scenes, or set LIGHTCUTS_SHARED_SCENES)")
    if name != "veach":
        return path
    wrap = os.path.join(tempfile.gettempdir(), f"lightcuts_mi_veach_{os.getuid()}")
    os.makedirs(os.path.join(wrap, "meshes"), exist_ok=True)
    link = os.path.join(wrap, "meshes", "veach")
    target = os.path.join(os.path.dirname(path), "meshes")
    if os.path.realpath(link) != os.path.realpath(target):
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(target, link)
    xml = os.path.join(wrap, "veach.xml")
    text = f'<scene version="3.0.0">\n    <include filename="{path}"/>\n</scene>\n'
    if not os.path.exists(xml) or open(xml).read() != text:
        tmp = xml + f".{os.getpid()}"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, xml)
    return xml
