"""Falsification tests of the M bounds of ``principled`` and ``principledthin``
(lightcuts_mi.bounds): random parameters (constants and bitmap textures), random points, boxes
of light positions (a quarter around the mirror / refracted / mirrored-transmission peaks),
front and back sides, plain and nested in twosided / mask / bumpmap / normalmap.  Mitsuba's
``bsdf.eval`` of directions inside a box must never exceed ``m_upper``.

Same style as tests/test_bounds.py and tests/test_bounds_composite.py (helpers reused).
"""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drjit as dr
import mitsuba as mi

from lightcuts_mi import bounds as B
from conftest import (SETTINGS, assert_le, bitmap, random_normalmap, random_side, rgb, run_family,
                      shading_point, unit)


# ----------------------------------------------------------------------------- generators

def scalar_param(rng, lo, hi, textured):
    """A float in [lo, hi], or (textured) a 1-channel bitmap with values in [lo, hi]."""
    if textured:
        return {"type": "bitmap", "raw": True, "bitmap": bitmap(rng, 1, lo, hi)}
    return float(rng.uniform(lo, hi))


def random_principled(rng, thin=False, textures=0.3, opaque=False):
    """Random principled / principledthin parameters; each one absent, constant or a bitmap.
    ``opaque``: no transmission (spec_trans / diff_trans), e.g. for twosided."""
    tex = lambda: bool(rng.uniform() < textures)  # noqa: E731
    d = {"type": "principledthin" if thin else "principled"}
    if tex():
        d["base_color"] = {"type": "bitmap", "raw": True, "bitmap": bitmap(rng, 3)}
    else:
        d["base_color"] = {"type": "rgb", "value": rgb(rng)}
    rough = float(rng.choice([0.03, 0.1, 0.3, 0.6, 1.0])) * rng.uniform(0.5, 1.0)
    d["roughness"] = scalar_param(rng, 0.02, 1.0, True) if tex() else rough
    params = ["anisotropic", "sheen", "sheen_tint", "flatness", "spec_tint"]
    params += ["metallic", "clearcoat", "clearcoat_gloss"] if not thin else []
    params += [] if opaque else (["spec_trans"] + (["diff_trans"] if thin else []))
    for p in params:
        if rng.uniform() < 0.6:
            hi = 2.0 if p == "diff_trans" else 1.0
            d[p] = scalar_param(rng, 0.0, hi, tex())
    if thin:
        if rng.uniform() < 0.7:
            d["eta"] = scalar_param(rng, 1.05, 2.2, tex())
    elif rng.uniform() < 0.5:
        d["eta"] = float(rng.uniform(1.05, 2.2))
    elif rng.uniform() < 0.7:
        d["specular"] = float(rng.uniform(0.05, 1.0))
    return d


def wrap(rng, d, how):
    if how == "plain":
        return d
    if how == "twosided":
        return {"type": "twosided", "inner": d}
    if how == "mask":
        op = float(rng.uniform()) if rng.uniform() < 0.5 else \
            {"type": "bitmap", "raw": True, "bitmap": bitmap(rng, 1)}
        return {"type": "mask", "opacity": op, "inner": d}
    if how == "normalmap":
        return {"type": "normalmap", "inner": d,
                "normalmap": {"type": "bitmap", "raw": True, "bitmap": random_normalmap(rng)}}
    if how == "bumpmap":
        return {"type": "bumpmap", "inner": d, "scale": float(rng.uniform(0.05, 1.0)),
                "tex": {"type": "bitmap", "raw": True, "bitmap": bitmap(rng, 1)}}
    raise AssertionError(how)


def eta_of(d):
    e = d.get("eta")
    if isinstance(e, float):
        return e
    if "specular" in d:
        return 2.0 / (1.0 - np.sqrt(0.08 * d["specular"])) - 1.0
    return 1.5


def box_ratios(val, bound, k, s):
    """bound / max sampled value per box (channel sum), boxes with a non-zero sample."""
    v = val.sum(axis=1).reshape(k, s).max(axis=1)
    b = bound.sum(axis=1).reshape(k, s).max(axis=1)
    m = (v > 1e-6) & np.isfinite(b)
    return b[m] / v[m]


# ----------------------------------------------------------------------------- tests

WRAPS = ["plain", "plain", "twosided", "mask", "normalmap", "bumpmap"]


@settings(max_examples=30, **SETTINGS)  # (each example compiles its BSDF)
@given(seed=st.integers(0, 2**31 - 1), thin=st.booleans(), how=st.sampled_from(WRAPS),
       back=st.booleans(), textures=st.sampled_from([0.0, 0.4, 1.0]))
def test_principled_m_upper_dominates(seed, thin, how, back, textures):
    rng = np.random.default_rng(seed)
    if thin and how == "twosided":      # (thin has a diffuse transmission lobe; symmetric)
        how = "plain"
    d = random_principled(rng, thin, textures, opaque=how == "twosided")
    n = unit(rng, 1)[0]
    wo = random_side(rng, n, back)
    spread = 0.5 if (textures > 0 or how in ("normalmap", "bumpmap", "mask")) else 0.0
    val, bound, table, pm, keep = run_family(wrap(rng, d, how), rng, n, wo, eta_of(d),
                                             spread=spread)
    assert table.unbounded == [], table.unbounded
    assert isinstance(pm, B.PointMaterialPr)
    assert not np.any(np.isnan(bound))
    if how not in ("normalmap", "bumpmap"):         # (bump: a few degenerate lanes allowed)
        assert not np.asarray(pm.unbounded).any()
        assert np.isfinite(bound).all()
    assert_le(val[keep], bound[keep], what=f"m_upper/{d}/{how}/back={back}")


@settings(max_examples=20, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), thin=st.booleans(), back=st.booleans(),
       rough=st.sampled_from([0.02, 0.05, 0.15, 0.4]))
def test_principled_glossy_peaks(seed, thin, back, rough):
    """Low roughness / glossy clearcoat, tiny boxes around the peaks (mirror, refracted,
    thin transmission): the lobes are lit and bounded."""
    rng = np.random.default_rng(seed)
    d = random_principled(rng, thin, 0.0)
    d["roughness"] = rough
    d["spec_trans"] = float(rng.uniform(0.3, 1.0))
    if not thin:
        d["clearcoat"], d["clearcoat_gloss"] = float(rng.uniform(0.5, 1)), float(rng.uniform())
    n = unit(rng, 1)[0]
    wo = random_side(rng, n, back)
    val, bound, table, pm, keep = run_family(d, rng, n, wo, eta_of(d), k=32)
    assert table.unbounded == []
    assert np.all(np.isfinite(bound))
    assert_le(val[keep], bound[keep], what=f"peaks/{d}/back={back}")
    assert np.max(val) > 0


@pytest.mark.parametrize("d", [
    {"type": "principled"}, {"type": "principledthin"},
    {"type": "principled", "spec_trans": 0.5, "clearcoat": 1.0, "metallic": 0.3},
    {"type": "principledthin", "spec_trans": 0.5, "diff_trans": 1.0, "eta": 1.3},
    {"type": "twosided", "m": {"type": "principled", "sheen": 0.5}},
    {"type": "mask", "opacity": 0.5, "m": {"type": "principled"}},
    {"type": "normalmap", "m": {"type": "principledthin", "spec_trans": 0.2},
     "normalmap": {"type": "bitmap", "raw": True, "bitmap": mi.Bitmap(np.tile(np.array(
         [[[0.5, 0.5, 1.0]]], np.float32), (4, 4, 1)))}},
    {"type": "blendbsdf", "weight": 0.0, "a": {"type": "principled"},
     "b": {"type": "conductor"}},
])
def test_table_lists_principled_as_bounded(d):
    scene = mi.load_dict({"type": "scene", "r": {"type": "rectangle", "bsdf": d}})
    table = B.build_material_table(scene)
    assert table.unbounded == []
    assert "Principled" not in table.unbounded and "PrincipledThin" not in table.unbounded
    assert table.extended and table.principled


def test_principled_in_a_blend_stays_unbounded():
    """blend(principled, X): principled's eval ignores the lobe mask (the blend's diffuse probe
    would include its glossy lobes) and the lobes exceed the row's slots: +inf."""
    d = {"type": "blendbsdf", "weight": 0.5, "a": {"type": "principled"},
         "b": {"type": "diffuse"}}
    scene, si = shading_point(d, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.6, 0.8]), 4)
    table = B.build_material_table(scene)
    assert table.unbounded == ["BlendBSDF"]
    pm = B.point_material(table, si)
    assert np.asarray(pm.unbounded).all()


def test_scene_without_principled_keeps_its_struct():
    """The extra principled fields only appear in scenes with a principled row."""
    for d, cls in (({"type": "roughplastic"}, B.PointMaterial),
                   ({"type": "roughdielectric"}, B.PointMaterialExt)):
        scene, si = shading_point(d, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.6, 0.8]), 4)
        table = B.build_material_table(scene)
        assert type(B.point_material(table, si)) is cls


@pytest.mark.parametrize("rough", [0.0, 0.5])
def test_principled_diffuse_bound_is_tight_for_a_point(rough):
    """Disney diffuse (no sheen / flatness, near-zero specular): for a single light the bound
    is ``(g(0) + (g(1) - g(0)) w(cos_o)) rho/pi cos_o`` (retro taken at cos_d = 1): exact for
    roughness 0, and within the retro factor for roughness 0.5."""
    rng = np.random.default_rng(3)
    d = {"type": "principled", "roughness": rough, "specular": 0.0001,
         "base_color": {"type": "rgb", "value": [0.8, 0.5, 0.2]}}
    n = np.array([0.0, 0.0, 1.0])
    wo = np.array([0.3, 0.1, 0.9])
    wo /= np.linalg.norm(wo)
    k = 256
    scene, si = shading_point(d, n, wo, k)
    table = B.build_material_table(scene)
    pm = B.point_material(table, si)
    y = unit(rng, k)
    y[:, 2] = np.abs(y[:, 2]) + 0.05
    y = (y / np.linalg.norm(y, axis=1, keepdims=True)).astype(np.float32).astype(np.float64)
    yv = mi.Vector3f(y[:, 0], y[:, 1], y[:, 2])
    bound = B.m_upper(pm, si.sh_frame.n, si.to_world(si.wi), yv, yv)
    val = si.bsdf().eval(mi.BSDFContext(), si, si.to_local(yv))
    v = np.stack([np.asarray(val[i]) for i in range(3)], 1)
    b = np.stack([np.asarray(bound[i]) for i in range(3)], 1)
    assert_le(v, b, what="principled diffuse point")
    ratio = b[:, 0] / v[:, 0]
    if rough == 0.0:
        assert np.median(ratio) < 1.01
    else:
        assert np.median(ratio) < 1.6
