"""Path-traced ground-truth references with Mitsuba's own ``path`` integrator, cached on disk.

A reference is rendered in passes of ``spp_per_pass`` samples, fewer where the image is so
large that a pass would exceed ``MAX_LANES`` paths (bounded memory), each pass with its own
seed, and the passes are averaged weighted by their sample counts. Pass ``k``
of a reference with seed ``s`` uses Mitsuba seed ``s * 65536 + k``, so references with
different ``seed`` never share a pass (``seed + k`` would make seed 0 and seed 1 share all
but one pass, and their agreement would say nothing about noise).

The result is cached as ``<stem>-d<max_depth>-s<spp>-<key>.exr`` plus a JSON sidecar
``<same>.exr.json`` holding the settings the key is the hash of: the scene path, the SHA-256
of the scene XML and of every XML it includes, res, spp, spp_per_pass, max_depth, params,
seed, the Mitsuba version and the variant. A cached image is reused only if its sidecar's
settings equal the requested ones. Changes to meshes/textures referenced by the XML are not
detected (pass ``force=True``), except for the generated meshes of :mod:`lightcuts_scenes`,
whose stamp file (``generated/<stem>.json``, holding their hashes) is hashed too. The sidecar is written after the EXR, both atomically, so a
sidecar always describes a complete image.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time

import numpy as np

from .imageio import atomic_write, read_image, write_exr
from .scene_io import SceneError, validate_args, load_scene, scene_files

__all__ = ["path_max_depth", "render_reference", "default_cache_dir", "render_count",
           "reference_settings", "emitter_pixels"]

_render_calls = 0  # number of references actually rendered (not served from the cache)


def render_count() -> int:
    """How many references this process has rendered (cache hits do not count)."""
    return _render_calls


def path_max_depth(indirect_depth: int) -> int:
    """Mitsuba ``path`` max_depth for a number of indirect bounces: 0 -> 2 (direct light
    only: camera vertex + one emitter connection), k -> 2 + k; -1 -> -1 (unbounded)."""
    if isinstance(indirect_depth, bool) or not isinstance(indirect_depth, (int, np.integer)) \
            or indirect_depth < -1:
        raise ValueError(f"indirect_depth must be an integer >= 0 (or -1 for unbounded), "
                         f"got {indirect_depth!r}")
    return -1 if indirect_depth == -1 else 2 + int(indirect_depth)


def _writable_dir(d: str) -> bool:
    try:
        os.makedirs(d, exist_ok=True)
    except OSError:
        return False
    return os.path.isdir(d) and os.access(d, os.W_OK)


def default_cache_dir(scene_path: str) -> str:
    """``<scene folder>/.lightcuts_refcache`` if it can be written, else
    ``~/.cache/lightcuts_mi/references``."""
    d = os.path.join(os.path.dirname(os.path.abspath(scene_path)), ".lightcuts_refcache")
    if _writable_dir(d):
        return d
    return os.path.join(os.path.expanduser("~"), ".cache", "lightcuts_mi", "references")


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_int(name: str, v, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    return int(v)


#: paths traced by one pass at most (Mitsuba's wavefront keeps ~0.3 KB of state per path)
MAX_LANES = 1 << 22


def reference_settings(scene_path: str, *, max_depth: int = 2, spp: int = 256,
                       spp_per_pass: int = 32, res=None, params=None, seed: int = 0,
                       variant: str | None = None, hide_emitters: bool = False) -> dict:
    """The settings dict that identifies a reference (what the cache key hashes)."""
    import mitsuba as mi

    path = os.path.abspath(os.fspath(scene_path))
    files = scene_files(path, params)
    # generated meshes (lightcuts_scenes) are identified by their stamp file, which
    # holds the meshes' hashes
    stamps = [os.path.join(os.path.dirname(f), "generated",
                           os.path.splitext(os.path.basename(f))[0] + ".json") for f in files]
    files += [f for f in stamps if os.path.isfile(f)]
    return {
        "scene": path,
        "xml_sha256": {f: _sha256(f) for f in files},
        "res": None if res is None else [int(res[0]), int(res[1])],
        "spp": int(spp),
        "spp_per_pass": int(spp_per_pass),
        "max_depth": int(max_depth),
        "params": {str(k): str(v) for k, v in sorted((params or {}).items())},
        "seed": int(seed),
        "integrator": "path",
        "hide_emitters": bool(hide_emitters),
        "mitsuba_version": mi.__version__,
        "variant": variant or mi.variant(),
    }


def render_reference(scene_path: str, *, max_depth: int = 2, spp: int = 256,
                     spp_per_pass: int = 32, res=None, params=None,
                     cache_dir: str | None = None, seed: int = 0,
                     variant: str | None = None, force: bool = False,
                     hide_emitters: bool = False) -> tuple[np.ndarray, str]:
    """Render (or fetch from the cache) a ``path``-integrator reference of a scene.

    ``max_depth``: Mitsuba's path depth (2 = direct only, see ``path_max_depth``; -1
    unbounded). ``res``: (width, height) override; ``params``: the scene's ``<default>``
    parameters. ``variant``: set this Mitsuba variant first (changes the global variant);
    default: the current one. ``force``: re-render even if cached. ``hide_emitters``: leave
    out directly seen emitters (as the integrators' parameter of that name). Returns
    ``(image float32 (H,W,3), exr_path)``."""
    import mitsuba as mi

    global _render_calls
    if not (max_depth == -1 or (isinstance(max_depth, (int, np.integer))
                                and not isinstance(max_depth, bool) and max_depth >= 1)):
        raise ValueError(f"max_depth must be an integer >= 1 or -1 (unbounded), got {max_depth!r}")
    spp = _check_int("spp", spp, 1)
    spp_per_pass = _check_int("spp_per_pass", spp_per_pass, 1)
    seed = _check_int("seed", seed, 0)
    if seed >= 65536:
        raise ValueError(f"seed must be < 65536 (pass seeds are seed*65536 + k), got {seed}")
    validate_args(res, None, None, params)
    if variant is not None:
        if variant not in mi.variants():
            raise ValueError(f"variant {variant!r} is not available; available: {mi.variants()}")
        if mi.variant() != variant:
            mi.set_variant(variant)
    elif mi.variant() is None:
        raise RuntimeError("no Mitsuba variant is set: pass variant=... or call mi.set_variant")

    settings = reference_settings(scene_path, max_depth=max_depth, spp=spp,
                                  spp_per_pass=spp_per_pass, res=res, params=params,
                                  seed=seed, variant=variant, hide_emitters=hide_emitters)
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    if cache_dir is None:
        cache_dir = default_cache_dir(settings["scene"])
    if not _writable_dir(cache_dir):
        raise OSError(f"reference cache folder {cache_dir} cannot be created or written; "
                      f"pass cache_dir=... naming a writable folder")
    stem = os.path.splitext(os.path.basename(settings["scene"]))[0]
    exr_path = os.path.join(os.path.abspath(cache_dir), f"{stem}-d{max_depth}-s{spp}-{key}.exr")
    side_path = exr_path + ".json"

    if not force and os.path.isfile(exr_path) and os.path.isfile(side_path):
        try:
            with open(side_path) as f:
                side = json.load(f)
            if side.get("settings") == settings:
                img = read_image(exr_path)
                if res is None or img.shape[:2] == (int(res[1]), int(res[0])):
                    return img, exr_path
        except (OSError, ValueError):
            pass  # unreadable cache entry: render again and overwrite it

    scene = load_scene(settings["scene"], res=res, spp=spp_per_pass, params=params,
                       integrator={"type": "path", "max_depth": int(max_depth),
                                   "hide_emitters": bool(hide_emitters)})
    size = scene.sensors()[0].film().crop_size()
    spp_per_pass = max(1, min(spp_per_pass, MAX_LANES // max(int(size[0]) * int(size[1]), 1)))
    t0 = time.perf_counter()
    n_pass = math.ceil(spp / spp_per_pass)
    acc = None
    for k in range(n_pass):
        count = min(spp_per_pass, spp - k * spp_per_pass)
        img = np.array(mi.render(scene, spp=count, seed=seed * 65536 + k), dtype=np.float64)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        img = img[:, :, :3] * count
        acc = img if acc is None else acc + img
    out = (acc / spp).astype(np.float32)
    render_s = time.perf_counter() - t0
    _render_calls += 1

    write_exr(exr_path, out)
    side = {"settings": settings, "width": out.shape[1], "height": out.shape[0],
            "passes": n_pass, "render_s": render_s,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
    data = json.dumps(side, indent=2, sort_keys=True)

    def w(tmp):
        with open(tmp, "w") as f:
            f.write(data)
    atomic_write(side_path, w)
    return out, exr_path


# re-exported for callers that catch scene problems here
SceneError = SceneError


def emitter_pixels(scene, samples: int = 64, seed: int = 0) -> np.ndarray:
    """Bool (H, W) image of the pixels where any of ``samples`` camera rays per pixel
    (jittered) hits an emitter's shape: what metrics leave out when emitters are hidden.
    Mitsuba's ``path`` does not hide them fully there (measured, mitsuba 3.9.1: with 20
    sphere emitters over a plane and ``hide_emitters``, the sphere pixels keep ~9% of the
    emission at max_depth 2, none at max_depth 1), while this package's integrators do."""
    import drjit as dr
    import mitsuba as mi

    sensor = scene.sensors()[0]
    film = sensor.film()
    W, H = (int(v) for v in film.crop_size())
    off = mi.ScalarVector2f(film.crop_offset())
    n = W * H * samples
    pixel = dr.arange(mi.UInt32, n) // samples
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n)
    pos = (mi.Point2f(mi.Float(pixel % W), mi.Float(pixel // W)) + sampler.next_2d() + off) \
        / mi.ScalarVector2f(film.size())
    ray, _ = sensor.sample_ray(sensor.shutter_open(), 0.5, pos, mi.Point2f(0.5, 0.5))
    si = scene.ray_intersect(ray)
    hit = mi.UInt32(si.is_valid() & (si.shape.emitter() != None))  # noqa: E711
    return np.array(dr.block_reduce(dr.ReduceOp.Add, hit, samples)).reshape(H, W) > 0
