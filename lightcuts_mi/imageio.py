"""Image files: read EXR/PNG/HDR, write EXR, sRGB PNG previews and heat maps.

Every writer is atomic: it writes a temporary file in the destination folder and renames it
over the destination (``os.replace``), so a failed write leaves no half-written file and never
clobbers an existing one. EXR goes through ``mi.Bitmap`` (synchronous ``write``; no variant
needed); PNG is encoded here with zlib, so previews and heat maps need neither a Mitsuba
variant nor matplotlib. Heat maps use a built-in viridis-like colour map and a built-in
3x5 bitmap font for the label and the colour bar's tick numbers.
"""
from __future__ import annotations

import os
import struct
import tempfile
import zlib
from typing import Callable

import numpy as np

__all__ = ["read_image", "write_exr", "write_png_preview", "write_heatmap_png",
           "to_numpy_image", "tonemap_srgb8", "colormap_viridis"]


# ----------------------------------------------------------------------------- helpers

def to_numpy_image(img) -> np.ndarray:
    """np.ndarray / mi.TensorXf / mi.Bitmap / array-like -> float32 array (H,W) or (H,W,C)."""
    arr = np.asarray(img, dtype=np.float32)
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] < 1) or arr.size == 0:
        raise ValueError(f"image must have shape (H,W) or (H,W,C) with H,W,C >= 1, "
                         f"got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def _check_dest(path: str) -> str:
    path = os.path.abspath(os.fspath(path))
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"cannot write {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise PermissionError(f"cannot write {path}: folder {folder} is not writable")
    if os.path.isdir(path):
        raise IsADirectoryError(f"cannot write {path}: it is a directory")
    return path


def _new_file_mode() -> int:
    """The permissions ``open()`` gives a new file (0o666 less the umask)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str, write_tmp: Callable[[str], None]) -> str:
    """Call ``write_tmp(tmp_path)`` on a temporary file beside ``path``, then rename it
    (with the permissions of a plainly created file, not mkstemp's owner-only 0600): a
    reader never sees a partial file, and a failed write leaves the old one. The one
    atomic write of the package (images, JSON, generated scenes)."""
    path = _check_dest(path)
    folder, name = os.path.split(path)
    ext = os.path.splitext(name)[1]
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=f".tmp{ext}")
    os.close(fd)
    try:
        write_tmp(tmp)
        if not os.path.isfile(tmp) or os.path.getsize(tmp) == 0:
            raise OSError(f"writing {path} produced no data")
        os.chmod(tmp, _new_file_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    return path


# ----------------------------------------------------------------------------- reading

def read_image(path: str) -> np.ndarray:
    """Read EXR/HDR/PFM/PNG/JPEG as linear RGB float32 (H,W,3); sRGB files are linearized,
    grey images replicated to RGB, alpha dropped."""
    import mitsuba as mi

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"image file not found: {path}")
    try:
        bmp = mi.Bitmap(path)
        bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    except RuntimeError as e:
        raise ValueError(f"cannot read image {path}: {str(e).strip().splitlines()[0]}") from None
    arr = np.array(bmp, dtype=np.float32, copy=True)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    return arr[:, :, :3]


# ----------------------------------------------------------------------------- EXR

def encode_exr(tmp_path: str, arr: np.ndarray) -> None:
    """Encode ``arr`` (float32 (H,W) or (H,W,C)) as EXR at ``tmp_path`` (synchronously,
    not atomically: :func:`write_exr` writes through it to a temporary file)."""
    import mitsuba as mi

    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim == 3 and arr.shape[2] == 2:
        arr = np.concatenate([arr, np.zeros_like(arr[:, :, :1])], axis=2)
    if arr.ndim == 3 and arr.shape[2] > 4:
        mi.Bitmap(np.ascontiguousarray(arr), mi.Bitmap.PixelFormat.MultiChannel).write(tmp_path)
        return
    mi.Bitmap(np.ascontiguousarray(arr)).write(tmp_path)


def write_exr(path: str, img) -> str:
    """Write a linear float image (np.ndarray (H,W[,C]), mi.TensorXf or mi.Bitmap) as EXR,
    atomically. Returns the absolute path."""
    arr = to_numpy_image(img)
    return atomic_write(path, lambda tmp: encode_exr(tmp, arr))


# ----------------------------------------------------------------------------- PNG

def _png_bytes(rgb8: np.ndarray) -> bytes:
    """Minimal PNG encoder: uint8 (H,W,3) RGB, filter 0 on every row."""
    h, w, c = rgb8.shape
    assert c == 3 and rgb8.dtype == np.uint8
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb8.reshape(h, w * 3)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b""))


def _write_png(path: str, rgb8: np.ndarray) -> str:
    data = _png_bytes(np.ascontiguousarray(rgb8, dtype=np.uint8))

    def w(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    return atomic_write(path, w)


def tonemap_srgb8(img, exposure: float = 0.0) -> np.ndarray:
    """Linear RGB -> 8-bit sRGB (H,W,3): scale by 2**exposure, clip to [0,1], sRGB curve.
    NaN/inf pixels become black (negative) or white (+inf)."""
    arr = to_numpy_image(img)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    elif arr.shape[2] == 2:
        arr = np.concatenate([arr, np.zeros_like(arr[:, :, :1])], axis=2)
    x = np.nan_to_num(arr[:, :, :3] * np.float32(2.0 ** exposure), nan=0.0, posinf=1.0, neginf=0.0)
    x = np.clip(x, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.clip(np.round(s * 255.0), 0, 255).astype(np.uint8)


def write_png_preview(path: str, img, exposure: float = 0.0) -> str:
    """Write an sRGB tone-mapped 8-bit PNG preview of a linear image, atomically."""
    return _write_png(path, tonemap_srgb8(img, exposure))


# ----------------------------------------------------------------------------- heat maps

# viridis control points (t, r, g, b), sampled from the matplotlib colormap definition
_VIRIDIS = np.array([
    [0.000, 0.267, 0.005, 0.329], [0.125, 0.283, 0.141, 0.458], [0.250, 0.254, 0.265, 0.530],
    [0.375, 0.207, 0.372, 0.553], [0.500, 0.164, 0.471, 0.558], [0.625, 0.128, 0.567, 0.551],
    [0.750, 0.267, 0.679, 0.480], [0.875, 0.578, 0.797, 0.258], [1.000, 0.993, 0.906, 0.144],
], dtype=np.float64)


def colormap_viridis(t) -> np.ndarray:
    """t in [0,1] (any shape) -> uint8 RGB (..., 3), viridis-like; NaN -> mid grey."""
    t = np.asarray(t, dtype=np.float64)
    bad = ~np.isfinite(t)
    tc = np.clip(np.where(bad, 0.0, t), 0.0, 1.0)
    out = np.stack([np.interp(tc, _VIRIDIS[:, 0], _VIRIDIS[:, k]) for k in (1, 2, 3)], axis=-1)
    out[bad] = 0.5
    return np.round(out * 255).astype(np.uint8)


# 3x5 bitmap font: each glyph is 5 rows of 3 bits (MSB = left column)
_FONT = {
    "0": (7, 5, 5, 5, 7), "1": (2, 6, 2, 2, 7), "2": (7, 1, 7, 4, 7), "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1), "5": (7, 4, 7, 1, 7), "6": (7, 4, 7, 5, 7), "7": (7, 1, 1, 2, 2),
    "8": (7, 5, 7, 5, 7), "9": (7, 5, 7, 1, 7), ".": (0, 0, 0, 0, 2), "-": (0, 0, 7, 0, 0),
    "+": (0, 2, 7, 2, 0), " ": (0, 0, 0, 0, 0), "_": (0, 0, 0, 0, 7), ":": (0, 2, 0, 2, 0),
    "(": (1, 2, 2, 2, 1), ")": (4, 2, 2, 2, 4), "/": (1, 1, 2, 4, 4), "%": (5, 1, 2, 4, 5),
    "=": (0, 7, 0, 7, 0), ",": (0, 0, 0, 2, 4), "<": (1, 2, 4, 2, 1), ">": (4, 2, 1, 2, 4),
    "A": (2, 5, 7, 5, 5), "B": (6, 5, 6, 5, 6), "C": (3, 4, 4, 4, 3), "D": (6, 5, 5, 5, 6),
    "E": (7, 4, 6, 4, 7), "F": (7, 4, 6, 4, 4), "G": (3, 4, 5, 5, 3), "H": (5, 5, 7, 5, 5),
    "I": (7, 2, 2, 2, 7), "J": (1, 1, 1, 5, 2), "K": (5, 5, 6, 5, 5), "L": (4, 4, 4, 4, 7),
    "M": (5, 7, 7, 5, 5), "N": (6, 5, 5, 5, 5), "O": (2, 5, 5, 5, 2), "P": (6, 5, 6, 4, 4),
    "Q": (2, 5, 5, 6, 3), "R": (6, 5, 6, 5, 5), "S": (3, 4, 2, 1, 6), "T": (7, 2, 2, 2, 2),
    "U": (5, 5, 5, 5, 7), "V": (5, 5, 5, 5, 2), "W": (5, 5, 7, 7, 5), "X": (5, 5, 2, 5, 5),
    "Y": (5, 5, 2, 2, 2), "Z": (7, 1, 2, 4, 7), "?": (7, 1, 2, 0, 2),
}


def _text_mask(text: str, scale: int) -> np.ndarray:
    """Boolean bitmap (5*scale, 4*scale*len) of ``text`` in the 3x5 font (unknown -> '?')."""
    if not text:
        return np.zeros((5 * scale, 0), bool)
    glyphs = [_FONT.get(ch, _FONT.get(ch.upper(), _FONT["?"])) for ch in text]
    rows = np.array(glyphs, dtype=np.uint8)                       # (n, 5)
    bits = (rows[:, :, None] >> np.array([2, 1, 0], np.uint8)) & 1  # (n, 5, 3)
    bits = np.concatenate([bits, np.zeros((len(text), 5, 1), np.uint8)], axis=2)  # spacing
    m = bits.transpose(1, 0, 2).reshape(5, -1).astype(bool)
    return np.repeat(np.repeat(m, scale, axis=0), scale, axis=1)


def _draw_text(canvas: np.ndarray, text: str, y: int, x: int, scale: int, color=(255, 255, 255)):
    m = _text_mask(text, scale)
    h = min(m.shape[0], canvas.shape[0] - y)
    w = min(m.shape[1], canvas.shape[1] - x)
    if h > 0 and w > 0:
        canvas[y:y + h, x:x + w][m[:h, :w]] = color


def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    a = abs(v)
    if 1e-2 <= a < 1e4:
        return f"{v:.4g}"
    return f"{v:.2e}"


def write_heatmap_png(path: str, values2d, label: str, log: bool = False) -> str:
    """Write a viridis heat map of a 2-D array with a colour bar (min at the bottom, max at
    the top, and the midpoint) and a title ``label``, atomically. ``log=True`` maps
    log10(value) (non-positive values are shown at the minimum positive value). NaN pixels
    are grey. Small images are enlarged by an integer factor for legibility."""
    v = np.asarray(values2d, dtype=np.float64)
    if v.ndim != 2 or v.size == 0:
        raise ValueError(f"values2d must be a non-empty 2-D array, got shape {v.shape}")
    finite = np.isfinite(v)
    if log:
        pos = finite & (v > 0)
        vmin = float(v[pos].min()) if pos.any() else 1.0
        vmax = float(v[pos].max()) if pos.any() else 1.0
        tv = np.where(finite, np.log10(np.maximum(v, vmin)), np.nan)
        lo, hi = np.log10(vmin), np.log10(vmax)
    else:
        vmin = float(v[finite].min()) if finite.any() else 0.0
        vmax = float(v[finite].max()) if finite.any() else 0.0
        tv, lo, hi = np.where(finite, v, np.nan), vmin, vmax
    span = hi - lo
    t = (tv - lo) / span if span > 0 else np.where(np.isfinite(tv), 0.5, np.nan)

    h, w = v.shape
    up = max(1, min(8, 256 // max(h, w)))
    img = np.repeat(np.repeat(colormap_viridis(t), up, axis=0), up, axis=1)
    H, W = img.shape[:2]

    s = 2                                   # font scale
    th = 5 * s                              # text height
    pad = 6
    bar_w = 16
    ticks = [(hi, vmax), ((lo + hi) / 2, None), (lo, vmin)]
    tick_txt = []
    for tval, raw in ticks:
        real = raw if raw is not None else (10 ** tval if log else tval)
        tick_txt.append(_fmt(real))
    text_w = max(4 * s * len(x) for x in tick_txt)
    label = str(label) + ("  (LOG)" if log else "")
    top = th + 2 * pad
    Hc = top + max(H, 3 * th) + pad
    Wc = max(pad + W + pad + bar_w + pad + text_w + pad, pad + 4 * s * len(label) + pad)
    canvas = np.full((Hc, Wc, 3), 24, np.uint8)
    canvas[top:top + H, pad:pad + W] = img
    _draw_text(canvas, label, pad, pad, s)
    bx = pad + W + pad
    grad = np.linspace(1.0, 0.0, H)[:, None].repeat(bar_w, axis=1)
    canvas[top:top + H, bx:bx + bar_w] = colormap_viridis(grad)
    tx = bx + bar_w + pad
    for txt, y in zip(tick_txt, (top, top + (H - th) // 2, top + H - th)):
        _draw_text(canvas, txt, y, tx, s)
    return _write_png(path, canvas)
