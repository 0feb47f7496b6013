"""The registry of generated scenes and :func:`ensure`, which writes their meshes when
missing or stale (the stamp file ``generated/<scene>.json`` says what was written, by
which generator); :func:`main` is ``scenes/make_scenes.py``."""
from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

from .bulbs import bulbs_lights_xml, bulbs_mesh_meshes, bulbs_meshes, write_bulbs_xml
from .files import GENERATED, atomic_write_bytes, ply_bytes, read_ply_counts
from .hall import hall_meshes
from .lights import write_lights_xml
from .room import room_meshes

#: format version of the stamp files; the stamp also holds a hash of the sources of this
#: package (every module of lightcuts_scenes), so any edit of the generator makes
#: ensure() regenerate the meshes
VERSION = 1


#: scene name -> function returning {group: Mesh}; files are generated/<scene>_<group>.ply
SCENES = {"room": room_meshes, "hall": hall_meshes, "bulbs": bulbs_meshes,
          "bulbs_mesh": bulbs_mesh_meshes}
#: scene file -> the generated scene whose meshes it loads (when not its own name)
USES = {"sky_dome": "room", "bulbs_panels": "bulbs"}
#: scene name -> function returning {file name: bytes}: the scene's generated files besides
#: its meshes, written beside them (generated/<file name>) and stamped with them
SCENE_FILES = {"bulbs": lambda: {"bulbs_lights.xml": bulbs_lights_xml().encode()}}


def scene_meshes(name: str) -> dict:
    """{group: Mesh} of a generated scene (pure numpy, nothing written)."""
    if name not in SCENES:
        raise ValueError(f"unknown generated scene {name!r}; known: {', '.join(SCENES)}")
    return SCENES[name]()


def triangle_counts(name: str) -> dict:
    """{group: triangles} of a generated scene."""
    return {k: m.triangles for k, m in scene_meshes(name).items()}


def _generator_key() -> str:
    h = hashlib.sha256()
    for p in sorted(Path(__file__).resolve().parent.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return f"{VERSION}-" + h.hexdigest()[:16]


def _stamp_path(out: Path, name: str) -> Path:
    return out / f"{name}.json"


def _up_to_date(name: str, out: Path) -> list[Path] | None:
    sp = _stamp_path(out, name)
    try:
        st = json.loads(sp.read_text())
    except (OSError, ValueError):
        return None
    if st.get("generator") != _generator_key() or st.get("scene") != name:
        return None
    files = [out / f for f in st.get("files", [])]
    if not files or not all(p.is_file() for p in files):
        return None
    for p, nf in zip(files, st.get("faces", [])):
        if read_ply_counts(p)[1] != nf:
            return None
    for f, size in st.get("extra", {}).items():        # SCENE_FILES: name -> bytes
        if not (out / f).is_file() or (out / f).stat().st_size != size:
            return None
    return files


def ensure(names=None, force: bool = False, out_dir=None, verbose: bool = False) -> list[Path]:
    """Generate the missing (or stale, or with ``force`` all) meshes of the generated scenes
    ``names`` (default: all of :data:`SCENES`) into ``out_dir`` (default
    ``scenes/generated/``), and the scene's other generated files (:data:`SCENE_FILES`:
    bulbs.xml's fragment of bulbs). Returns the paths of the PLY files. Safe to call
    concurrently (atomic writes of identical bytes)."""
    if names is None:
        names = list(SCENES)
    elif isinstance(names, str):
        names = [names]
    out = Path(out_dir) if out_dir is not None else GENERATED
    paths: list[Path] = []
    for name in names:
        if name not in SCENES:
            raise ValueError(f"unknown generated scene {name!r}; known: {', '.join(SCENES)}")
        files = None if force else _up_to_date(name, out)
        if files is None:
            t0 = time.perf_counter()
            meshes = scene_meshes(name)
            files, faces, digests = [], [], []
            for g, m in meshes.items():
                data = ply_bytes(m)
                p = out / f"{name}_{g}.ply"
                atomic_write_bytes(p, data)
                files.append(p)
                faces.append(m.triangles)
                digests.append(hashlib.sha256(data).hexdigest()[:16])
            extra = SCENE_FILES[name]() if name in SCENE_FILES else {}
            for f, data in extra.items():
                atomic_write_bytes(out / f, data)
            stamp = {"scene": name, "generator": _generator_key(), "files": [p.name for p in files],
                     "faces": faces, "triangles": int(sum(faces)), "sha256_16": digests}
            if extra:
                stamp["extra"] = {f: len(data) for f, data in extra.items()}
            atomic_write_bytes(_stamp_path(out, name), (json.dumps(stamp, indent=1) + "\n").encode())
            if verbose:
                print(f"{name}: {sum(faces):,} triangles in {len(files)} PLY files, "
                      f"{time.perf_counter() - t0:.2f} s -> {out}")
        elif verbose:
            print(f"{name}: up to date in {out}")
        paths += files
    return paths


def generated_scene(xml_path) -> str | None:
    """The generated scene whose meshes a scene file loads, by its name: ``room.xml`` ->
    room, ``hall.xml`` -> hall, ``bulbs.xml``, ``bulbs_mesh.xml``, ``sky_dome.xml`` ->
    room, ``bulbs_panels.xml`` -> bulbs (:data:`USES`); None for any other name."""
    stem = Path(xml_path).stem
    name = USES.get(stem, stem)
    return name if name in SCENES else None


def ensure_for(xml_path) -> list[Path]:
    """:func:`ensure` the meshes a scene file needs (:func:`generated_scene`) in
    ``generated/`` beside the XML; [] for any other scene."""
    p = Path(xml_path).resolve()
    name = generated_scene(p)
    if name is not None:
        return ensure([name], out_dir=p.parent / "generated")
    return []


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="make_scenes.py", description=(
        "Write the generated benchmark meshes (scenes/generated/*.ply) when missing or stale."))
    ap.add_argument("names", nargs="*", help=f"scenes to generate (default: all of {', '.join(SCENES)})")
    ap.add_argument("--force", action="store_true", help="rewrite even when up to date")
    ap.add_argument("--out", default=None, help="output folder (default: scenes/generated)")
    ap.add_argument("--xml", action="store_true",
                    help="also rewrite scenes/lights_{disk,cylinder,sphere}.xml and "
                         "scenes/bulbs.xml, bulbs_mesh.xml, bulbs_panels.xml")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    paths = ensure(a.names or None, force=a.force, out_dir=a.out, verbose=True)
    if a.xml:
        for p in write_lights_xml() + write_bulbs_xml():
            print("wrote", p)
    print(f"{len(paths)} PLY files ready in {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
