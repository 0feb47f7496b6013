"""Shared fixtures and helpers: the llvm_ad_rgb variant (cuda_ad_rgb with
LIGHTCUTS_TEST_VARIANT), paths, renders, the test scenes' VPLs, the command line, the BSDF
bound helpers. Tests import what they share from here, never from each other."""
import os
import subprocess
import sys

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit loads)
import drjit as dr
import mitsuba as mi
import numpy as np
import pytest
from hypothesis import HealthCheck

from lightcuts_mi.real_scenes import shared_root

VARIANT = os.environ.get("LIGHTCUTS_TEST_VARIANT", "llvm_ad_rgb")
mi.set_variant(VARIANT)

from lightcuts_mi import bounds as B  # noqa: E402  (after the variant: the BSDF helpers')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")
SHARED = shared_root()   # ../shared/scenes, or $LIGHTCUTS_SHARED_SCENES


@pytest.fixture(autouse=True)
def _variant():
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    yield


def render_lightcuts(scene, coherence="none", **params):
    """Render ``scene`` with the lightcuts integrator (1 spp); returns (image, integrator)."""
    import numpy as np

    integ = mi.load_dict({"type": "lightcuts", "coherence": coherence, **params})
    return np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1)), integ


def lit_rel_error(img, ref):
    """Per-pixel relative error (mean RGB) of ``img`` against ``ref`` on its lit pixels."""
    import numpy as np

    a, b = img.mean(2), ref.mean(2)
    lit = b > 1e-3 * b.mean()
    return np.abs(a - b)[lit] / b[lit]


def shared_scene(*parts):
    """The path of a shared (real) scene file; the test is skipped where it is absent."""
    path = os.path.join(SHARED, *parts)
    if not os.path.exists(path):
        pytest.skip(f"shared scene not available: {path}")
    return path


def cbox():
    """Mitsuba's own Cornell box (``mitsuba-data/cbox/cbox-rgb.xml``), or a skip."""
    return shared_scene("mitsuba-data", "cbox", "cbox-rgb.xml")


#: VPLs per test scene: every light kind and BSDF family of the project's scenes
#: (test_lightcuts.py, test_cutloop.py)
SCENE_VPLS = {
    "cbox_area.xml": dict(area_vpls=1024, indirect_vpls=2048),
    "env_spheres.xml": dict(env_vpls=2048, indirect_vpls=0),
    "point_spot.xml": dict(indirect_vpls=2048),
    "glossy_delta.xml": dict(area_vpls=1024, indirect_vpls=1024),
}


def mean_and_error(a, b) -> tuple[float, float]:
    """The mean of two renders' image means (``a``, ``b``: the same pixels of each) and its
    standard error, from the pixels' spread between the renders: each pixel's variance is
    half its squared difference."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    se_one = np.sqrt(np.sum((a - b) ** 2 / 2.0)) / a.size
    return float(0.5 * (a.mean() + b.mean())), float(se_one / np.sqrt(2.0))


def compiled_kernels(integ, scene, seed: int, spp: int = 1) -> list[int]:
    """Operation counts of the JIT kernels new to this process (compiled, or loaded from
    the disk cache) while rendering; kernels over 1 or 2 lanes are left out (Dr.Jit
    generates other code for width-1 inputs, and a frontier that small is rare)."""
    dr.sync_thread()
    dr.kernel_history()   # clear
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.eval(integ.render(scene, seed=seed, spp=spp))
        dr.sync_thread()
        hist = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return sorted(k["operation_count"] for k in hist
                  if k.get("type") == dr.KernelType.JIT
                  and (not k.get("cache_hit", True) or k.get("cache_disk", False))
                  and k["size"] > 2)


# ----------------------------------------------------------------------------- command line

def cli(*args, cwd=None, timeout=120, env=None):
    """Run ``python -m lightcuts_mi ARGS``; returns the CompletedProcess (text mode).
    ``env``: variables to set (None values: removed) over this process's environment."""
    full = None
    if env is not None:
        full = {**os.environ, **{k: v for k, v in env.items() if v is not None}}
        for k in (k for k, v in env.items() if v is None):
            full.pop(k, None)
    return subprocess.run([sys.executable, "-m", "lightcuts_mi", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, env=full)


def assert_usage_error(p, *mentions, foreign_lines=0):
    """Exit status 2, exactly one stderr line 'lightcuts-mi: error: ...' naming ``mentions``
    (after ``foreign_lines`` lines that Dr.Jit itself prints, for a libLLVM it refuses)."""
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 + foreign_lines, p.stderr
    line = lines[-1]
    assert line.startswith("lightcuts-mi: error: "), line
    for m in mentions:
        assert m in line, (m, line)


# ----------------------------------------------------------------------------- BSDF bounds
# The falsification helpers of test_bounds*.py: random BSDFs, points, boxes of light
# positions, and Mitsuba's eval against ``m_upper`` there.

SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])
REL = 1e-4
BOX_TYPES = ["general", "around", "near", "thin", "behind", "tiny", "point"]


def unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def v3(a):
    a = np.asarray(a, dtype=np.float32)
    return mi.Vector3f(a[:, 0], a[:, 1], a[:, 2])


def np3(v):
    return np.stack([np.asarray(v.x), np.asarray(v.y), np.asarray(v.z)], axis=1).astype(np.float64)


def make_boxes(rng, k, kind, scale=1.0, x=None):
    """k boxes (float32-representable) of a given kind, relative to the point x (default 0)."""
    x = np.zeros((k, 3)) if x is None else x
    if kind == "general":
        c = x + rng.uniform(-2, 2, (k, 3)) * scale
        h = rng.uniform(0.01, 1.5, (k, 3)) * scale
    elif kind == "around":                       # contains x
        h = rng.uniform(0.05, 1.0, (k, 3)) * scale
        c = x + rng.uniform(-0.9, 0.9, (k, 3)) * h
    elif kind == "near":                         # a face close to x
        h = rng.uniform(0.05, 1.0, (k, 3)) * scale
        c = x + rng.uniform(-1, 1, (k, 3)) * h
        ax = rng.integers(0, 3, k)
        s = rng.choice([-1.0, 1.0], k)
        c[np.arange(k), ax] = x[np.arange(k), ax] + s * (h[np.arange(k), ax] + 1e-3 * scale)
    elif kind == "thin":
        c = x + rng.uniform(-2, 2, (k, 3)) * scale
        h = rng.uniform(0.01, 1.5, (k, 3)) * scale
        h[np.arange(k), rng.integers(0, 3, k)] = 0.0
    elif kind == "behind":                       # caller orients: z < 0 side
        c = x + rng.uniform(-1, 1, (k, 3)) * scale
        c[:, 2] = x[:, 2] - rng.uniform(0.3, 2, k) * scale
        h = rng.uniform(0.01, 0.25, (k, 3)) * scale
    elif kind == "tiny":
        c = x + unit(rng, k) * rng.uniform(0.2, 3, (k, 1)) * scale
        h = rng.uniform(1e-4, 1e-2, (k, 3)) * scale
    elif kind == "point":
        c = x + unit(rng, k) * rng.uniform(0.2, 3, (k, 1)) * scale
        h = np.zeros((k, 3))
    else:
        raise AssertionError(kind)
    bmin = (c - h).astype(np.float32).astype(np.float64)
    bmax = (c + h).astype(np.float32).astype(np.float64)
    return bmin, bmax


def sample_in_boxes(rng, bmin, bmax, s):
    """s samples per box, a third of the coordinates snapped to faces / corners."""
    k = bmin.shape[0]
    u = rng.uniform(0, 1, (k, s, 3))
    snap = rng.uniform(0, 1, (k, s, 3)) < 0.3
    u = np.where(snap, np.round(u), u)
    y = bmin[:, None, :] + u * (bmax - bmin)[:, None, :]
    return y.reshape(-1, 3)


def rep(a, s):
    return np.repeat(a, s, axis=0)


def assert_le(values, bound, rel=REL, abs_tol=1e-6, what=""):
    values = np.asarray(values, dtype=np.float64)
    bound = np.asarray(bound, dtype=np.float64)
    ok = values <= bound + rel * np.abs(bound) + abs_tol
    ok |= np.isinf(bound) & (bound > 0)
    if not ok.all():
        i = np.argmin(np.where(ok, np.inf, bound - values))
        pytest.fail(f"{what}: {np.count_nonzero(~ok)} violations, e.g. value {values.flat[i]!r} "
                    f"> bound {bound.flat[i]!r} (index {i})")


def frame_to_world(n):
    n = np.asarray(n, dtype=np.float64)
    up = [1.0, 0.0, 0.0] if abs(n[2]) > 0.9 else [0.0, 0.0, 1.0]
    return mi.ScalarTransform4f().look_at(origin=[0, 0, 0], target=list(n), up=up)


def shading_point(bsdf_dict, n, wo, lanes, spread=0.0, rng=None):
    """Intersect `lanes` rays along -wo with a unit rectangle (normal n) at the origin; they all
    hit the origin, or (spread > 0) points spread over the rectangle (textures vary)."""
    scene = mi.load_dict({"type": "scene",
                          "rect": {"type": "rectangle", "to_world": frame_to_world(n),
                                   "bsdf": bsdf_dict}})
    o = np.tile(np.asarray(wo) * 1.0, (lanes, 1))
    if spread > 0:
        off = rng.uniform(-spread, spread, (lanes, 3))
        o = o + off - np.outer(off @ np.asarray(n), n)      # offsets in the plane
    ray = mi.Ray3f(mi.Point3f(v3(o)), v3(-np.tile(np.asarray(wo) * 1.0, (lanes, 1))))
    si = scene.ray_intersect(ray)
    return scene, si


def eval_and_bound(bsdf_dict, rng, n, wo, box_kinds, k=16, s=256, box_scale=1.0, spread=0.0,
                   peaks=None):
    """(eval values, bounds) over k boxes x s light samples, one vectorized call each.

    ``peaks``: directions around which a quarter of the boxes sit (default: the mirror
    direction of wo); ``spread``: see :func:`shading_point`."""
    lanes = k * s
    scene, si = shading_point(bsdf_dict, n, wo, lanes, spread, rng)
    assert dr.all(si.is_valid())
    table = B.build_material_table(scene)
    pm = B.point_material(table, si)
    # boxes of light positions relative to x (= the origin), mixed kinds
    boxes = [make_boxes(rng, k, kd, scale=box_scale) for kd in box_kinds]
    pick = rng.integers(0, len(box_kinds), k)
    bmin = np.stack([boxes[p][0][i] for i, p in enumerate(pick)])
    bmax = np.stack([boxes[p][1][i] for i, p in enumerate(pick)])
    # a quarter of the boxes sit around the mirror direction of wo (the glossy peak)
    refl = 2 * np.dot(wo, n) * np.asarray(n) - np.asarray(wo)
    peaks = np.asarray([refl] if peaks is None else peaks, dtype=np.float64)
    m = rng.uniform(0, 1, k) < 0.25
    dist = rng.uniform(0.3, 3, (k, 1))
    half = rng.uniform(0, 0.05, (k, 3)) * dist
    c = (peaks[rng.integers(0, len(peaks), k)] * dist
         + rng.normal(0, 0.01, (k, 3)) * dist)
    bmin = np.where(m[:, None], (c - half).astype(np.float32), bmin).astype(np.float64)
    bmax = np.where(m[:, None], (c + half).astype(np.float32), bmax).astype(np.float64)
    y = sample_in_boxes(rng, bmin, bmax, s)
    keep = np.linalg.norm(y, axis=1) > 1e-6
    y[~keep] = bmax[np.repeat(np.arange(k), s)][~keep]
    x = np3(si.p)
    wi = v3(y - x)
    wi = dr.normalize(wi)
    val = si.bsdf().eval(mi.BSDFContext(), si, si.to_local(wi))
    nw, wow = si.sh_frame.n, si.to_world(si.wi)
    bound = B.m_upper(pm, nw, wow, v3(rep(bmin, s) - x), v3(rep(bmax, s) - x))
    return np3(val), np3(bound), table, pm, keep


def rgb(rng, lo=0.0, hi=1.0):
    return [float(v) for v in rng.uniform(lo, hi, 3)]


def set_alpha(d, rng, alpha, p_aniso):
    """``alpha`` into the microfacet BSDF dict ``d``; with probability ``p_aniso`` as
    ``alpha_u`` with a random ``alpha_v`` (anisotropic)."""
    if rng.uniform() < p_aniso:
        d["alpha_u"] = alpha
        d["alpha_v"] = float(np.clip(alpha * rng.uniform(0.3, 3), 0.01, 1.0))
    else:
        d["alpha"] = alpha


def random_bsdf(family, rng, alpha, dist, eta):
    if family == "diffuse":
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb(rng)}}
    if family == "diffuse_tex":
        return {"type": "diffuse", "reflectance": {"type": "checkerboard",
                                                   "color0": {"type": "rgb", "value": rgb(rng)},
                                                   "color1": {"type": "rgb", "value": rgb(rng)}}}
    if family == "plastic":
        return {"type": "plastic", "int_ior": eta, "nonlinear": bool(rng.integers(0, 2)),
                "diffuse_reflectance": {"type": "rgb", "value": rgb(rng)}}
    if family == "roughplastic":
        d = {"type": "roughplastic", "int_ior": eta, "alpha": alpha, "distribution": dist,
             "nonlinear": bool(rng.integers(0, 2)),
             "diffuse_reflectance": {"type": "rgb", "value": rgb(rng)}}
        if rng.uniform() < 0.5:
            d["specular_reflectance"] = {"type": "rgb", "value": rgb(rng, 0.2, 1.0)}
        return d
    if family == "roughconductor":
        d = {"type": "roughconductor", "distribution": dist,
             "material": str(rng.choice(["Au", "Cu", "Al", "Ag", "none"]))}
        set_alpha(d, rng, alpha, 0.35)
        if rng.uniform() < 0.5:
            d["specular_reflectance"] = {"type": "rgb", "value": rgb(rng, 0.2, 1.0)}
        return d
    if family == "roughconductor_tex":
        return {"type": "roughconductor", "distribution": dist,
                "alpha": {"type": "checkerboard", "color0": alpha,
                          "color1": float(np.clip(alpha * 3, 0.01, 1.0))}}
    if family == "blend_diffuse":                   # unknown class, diffuse-only flags
        return {"type": "blendbsdf", "weight": float(rng.uniform()),
                "a": random_bsdf("diffuse", rng, alpha, dist, eta),
                "b": random_bsdf("diffuse", rng, alpha, dist, eta)}
    raise AssertionError(family)


def bitmap(rng, channels, lo=0.0, hi=1.0, res=8):
    return mi.Bitmap(rng.uniform(lo, hi, (res, res, channels)).astype(np.float32))


def random_normalmap(rng):
    """Random normals with z >= 0.35 (tilts up to ~70 deg), stored as (n + 1) / 2."""
    res = 8
    nrm = rng.normal(size=(res, res, 3))
    nrm[..., 2] = np.abs(nrm[..., 2]) + 0.35 * np.linalg.norm(nrm, axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return mi.Bitmap(((nrm + 1) / 2).astype(np.float32))


def random_side(rng, n, back):
    wo = unit(rng, 1)[0]
    if (np.dot(wo, n) < 0) != back:
        wo = -wo
    if abs(np.dot(wo, n)) < 0.02:
        wo = wo + 0.05 * n * (-1 if back else 1)
        wo /= np.linalg.norm(wo)
    return wo


def refracted(wo, n, eta):
    """Refraction of the camera direction wo through the surface (relative eta of wo's side),
    or None (total internal reflection)."""
    c = float(np.dot(wo, n))
    nn = n if c > 0 else -n
    c = abs(c)
    e = eta if np.dot(wo, n) > 0 else 1 / eta
    s2 = (1 - c * c) / (e * e)
    if s2 >= 1:
        return None
    t = -wo / e + (c / e - np.sqrt(1 - s2)) * nn
    return t / np.linalg.norm(t)


def run_family(d, rng, n, wo, eta=1.5, k=24, s=256, spread=0.0):
    refl = 2 * np.dot(wo, n) * n - wo
    peaks = [refl, -wo]
    t = refracted(wo, n, eta)
    if t is not None:
        peaks.append(t)
    return eval_and_bound(d, rng, n, wo, BOX_TYPES, k=k, s=s, spread=spread, peaks=peaks)
