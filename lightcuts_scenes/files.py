"""The files the scene generator writes, and where: binary PLY meshes
(:func:`ply_bytes`, :func:`write_ply`, :func:`read_ply_counts`), the generated scene XML
files (:func:`write_scene_xml`; their opening :data:`XML_HEAD`, numbers by :func:`fmt`),
every file written atomically through :func:`lightcuts_mi.imageio.atomic_write`
(:func:`atomic_write_bytes`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .mesh import Mesh

#: the project's scenes/ folder (the committed XML files) and the meshes' folder in it
SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
GENERATED = SCENES_DIR / "generated"


_VDT = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                 ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")])
_FDT = np.dtype([("n", "u1"), ("i", "<i4", (3,))])


def ply_bytes(m: Mesh) -> bytes:
    """Binary little-endian PLY: float x y z nx ny nz, uchar/int vertex_indices."""
    vert = np.empty(len(m.v), _VDT)
    v, n = m.v.astype(np.float32), m.n.astype(np.float32)
    vert["x"], vert["y"], vert["z"] = v.T
    vert["nx"], vert["ny"], vert["nz"] = n.T
    face = np.empty(len(m.f), _FDT)
    face["n"] = 3
    face["i"] = m.f.astype(np.int32)
    head = ("ply\nformat binary_little_endian 1.0\ncomment lightcuts_scenes\n"
            f"element vertex {len(vert)}\n"
            + "".join(f"property float {c}\n" for c in ("x", "y", "z", "nx", "ny", "nz"))
            + f"element face {len(face)}\nproperty list uchar int vertex_indices\nend_header\n")
    return head.encode("ascii") + vert.tobytes() + face.tobytes()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (its folder created) atomically: a temporary file renamed
    over it, so a reader never sees a partial file."""
    from lightcuts_mi.imageio import atomic_write   # not at import: it loads Mitsuba

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(str(path), write)


def write_ply(path, m: Mesh) -> Path:
    """Write ``m`` as binary PLY (:func:`ply_bytes`) to ``path``, atomically."""
    path = Path(path)
    atomic_write_bytes(path, ply_bytes(m))
    return path


def write_scene_xml(texts: dict, scenes_dir=None) -> list[Path]:
    """Write each ``{stem: text}`` as ``<stem>.xml`` into ``scenes_dir`` (default
    :data:`SCENES_DIR`), atomically; returns the paths."""
    d = Path(scenes_dir) if scenes_dir is not None else SCENES_DIR
    out = []
    for stem, text in texts.items():
        p = d / f"{stem}.xml"
        atomic_write_bytes(p, text.encode())
        out.append(p)
    return out


def read_ply_counts(path) -> tuple[int, int]:
    """(vertices, faces) from a PLY header."""
    nv = nf = 0
    with open(path, "rb") as f:
        for line in f:
            line = line.decode("ascii", "replace").strip()
            if line.startswith("element vertex"):
                nv = int(line.split()[-1])
            elif line.startswith("element face"):
                nf = int(line.split()[-1])
            elif line == "end_header":
                break
    return nv, nf


def fmt(x: float) -> str:
    """A number as the generated XML files write it (6 significant digits)."""
    return f"{x:.6g}"


#: the opening of a generated scene file: 320x240, 1 spp, Mitsuba's path with max_depth 3
XML_HEAD = ['<scene version="3.0.0">',
            '    <default name="res_x" value="320"/>',
            '    <default name="res_y" value="240"/>',
            '    <default name="spp" value="1"/>',
            "",
            '    <integrator type="path">',
            '        <integer name="max_depth" value="3"/>',
            "    </integrator>",
            ""]
