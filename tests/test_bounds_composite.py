"""Falsification tests of the M bounds of composite / transmissive BSDFs (lightcuts_mi.bounds):
roughdielectric (reflection + transmission), thindielectric, mask, blendbsdf, bumpmap,
normalmap, pplastic and nestings of them with twosided (principled, principledthin:
tests/test_bounds_principled.py).

Same style as tests/test_bounds.py (helpers shared in conftest.py): random BSDF parameters, points,
boxes of light positions; Mitsuba's ``bsdf.eval`` of directions inside a box must never exceed
``m_upper``; the table must not list the BSDF as unbounded.
"""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drjit as dr
import mitsuba as mi

from lightcuts_mi import bounds as B
from conftest import (SETTINGS, assert_le, bitmap, eval_and_bound, random_bsdf, random_normalmap,
                      random_side, refracted, rgb, run_family, set_alpha, unit)


# ----------------------------------------------------------------------------- generators

def weight_param(rng):
    """A blend weight / opacity: constant or a bitmap texture."""
    if rng.uniform() < 0.5:
        return float(rng.uniform())
    return {"type": "bitmap", "bitmap": bitmap(rng, 1), "raw": True}


def random_dielectric(rng, alpha, dist, eta):
    d = {"type": "roughdielectric", "distribution": dist, "int_ior": eta,
         "ext_ior": float(rng.choice([1.0, 1.0, 1.33]))}
    set_alpha(d, rng, alpha, 0.3)
    if rng.uniform() < 0.3:
        d["specular_reflectance"] = {"type": "rgb", "value": rgb(rng, 0.2, 1.0)}
    if rng.uniform() < 0.3:
        d["specular_transmittance"] = {"type": "rgb", "value": rgb(rng, 0.2, 1.0)}
    return d


def random_pplastic(rng, alpha, dist, eta):
    return {"type": "pplastic", "distribution": dist, "alpha": alpha, "int_ior": eta,
            "diffuse_reflectance": {"type": "rgb", "value": rgb(rng)}}


LEAVES = ["diffuse", "diffuse_tex", "plastic", "roughplastic", "roughconductor",
          "roughconductor_tex", "roughdielectric", "pplastic", "conductor"]
OPAQUE = [f for f in LEAVES if f != "roughdielectric"]       # twosided forbids transmission


def random_leaf(rng, alpha, dist, eta, leaves=LEAVES):
    fam = str(rng.choice(leaves))
    a = float(np.clip(alpha * rng.uniform(0.5, 2.0), 0.01, 1.0))
    if fam == "roughdielectric":
        return random_dielectric(rng, a, dist, eta)
    if fam == "pplastic":
        return random_pplastic(rng, a, dist, eta)
    if fam == "conductor":
        return {"type": "conductor"}
    return random_bsdf(fam, rng, a, dist, eta)


def random_composite(family, rng, alpha, dist, eta):
    leaf = lambda: random_leaf(rng, alpha, dist, eta)  # noqa: E731
    if family == "roughdielectric":
        return random_dielectric(rng, alpha, dist, eta)
    if family == "pplastic":
        return random_pplastic(rng, alpha, dist, eta)
    if family == "mask":
        inner = leaf()
        if rng.uniform() < 0.4:
            inner = {"type": "twosided", "inner": random_leaf(rng, alpha, dist, eta, OPAQUE)}
        return {"type": "mask", "opacity": weight_param(rng), "inner": inner}
    if family == "blend":
        # (at most 2 reflection lobes and 1 transmission lobe: the table's slots)
        return {"type": "blendbsdf", "weight": weight_param(rng), "a": leaf(),
                "b": random_leaf(rng, alpha, dist, eta, OPAQUE)}
    if family == "blend_nested":          # blend of blend / mask / twosided
        a = {"type": "blendbsdf", "weight": weight_param(rng), "a": leaf(),
             "b": random_leaf(rng, alpha, dist, eta, ["diffuse", "diffuse_tex", "conductor"])}
        b = {"type": "mask", "opacity": weight_param(rng),
             "inner": {"type": "twosided", "inner": random_leaf(
                 rng, alpha, dist, eta, ["diffuse", "roughplastic", "roughconductor"])}}
        return {"type": "blendbsdf", "weight": weight_param(rng), "a": a, "b": b}
    if family in ("normalmap", "bumpmap"):
        ts = rng.uniform() < 0.5              # the usual order: twosided outside
        inner = random_leaf(rng, alpha, dist, eta, OPAQUE) if ts else leaf()
        if family == "normalmap":
            d = {"type": "normalmap", "inner": inner,
                 "normalmap": {"type": "bitmap", "raw": True, "bitmap": random_normalmap(rng)}}
        else:
            d = {"type": "bumpmap", "inner": inner, "scale": float(rng.uniform(0.05, 1.0)),
                 "tex": {"type": "bitmap", "raw": True, "bitmap": bitmap(rng, 1)}}
        if ts:
            d = {"type": "twosided", "inner": d}
        return d
    raise AssertionError(family)


# ----------------------------------------------------------------------------- tests

FAMILIES = ["roughdielectric", "pplastic", "mask", "blend", "blend_nested", "normalmap",
            "bumpmap"]


@settings(max_examples=60, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), family=st.sampled_from(FAMILIES),
       alpha=st.floats(0.01, 1.0), dist=st.sampled_from(["ggx", "beckmann"]),
       eta=st.floats(1.05, 2.5), back=st.booleans())
def test_composite_m_upper_dominates(seed, family, alpha, dist, eta, back):
    rng = np.random.default_rng(seed)
    d = random_composite(family, rng, alpha, dist, eta)
    n = unit(rng, 1)[0]
    wo = random_side(rng, n, back)
    spread = 0.5 if family in ("normalmap", "bumpmap", "mask", "blend", "blend_nested") else 0.0
    val, bound, table, pm, keep = run_family(d, rng, n, wo, eta, spread=spread)
    assert table.unbounded == [], table.unbounded
    assert not np.any(np.isnan(bound))
    unb = np.asarray(pm.unbounded)
    if family not in ("normalmap", "bumpmap"):       # (bump: a few degenerate lanes allowed)
        assert not unb.any()
    assert np.isfinite(bound[~np.isinf(bound).any(axis=1)]).all()
    assert_le(val[keep], bound[keep], what=f"m_upper/{family}/{dist}/a={alpha}/eta={eta}")


@settings(max_examples=25, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), alpha=st.floats(0.02, 1.0),
       dist=st.sampled_from(["ggx", "beckmann"]), eta=st.floats(1.1, 2.5),
       back=st.booleans())
def test_roughdielectric_transmission_is_lit_and_bounded(seed, alpha, dist, eta, back):
    """Boxes around the refracted direction: transmitted light is non-zero and bounded."""
    rng = np.random.default_rng(seed)
    d = {"type": "roughdielectric", "distribution": dist, "alpha": alpha, "int_ior": eta}
    n = unit(rng, 1)[0]
    wo = random_side(rng, n, back)
    t = refracted(wo, n, eta)
    if t is None:
        t = -wo
    val, bound, table, pm, keep = eval_and_bound(d, rng, n, wo, ["tiny", "point"], k=16,
                                                 s=128, peaks=[t])
    assert table.unbounded == []
    assert np.all(np.isfinite(bound))
    assert_le(val[keep], bound[keep], what=f"roughdielectric/T/{dist}/a={alpha}/eta={eta}")
    assert np.max(val) > 0


def test_thindielectric_and_delta_composites_are_zero():
    rng = np.random.default_rng(4)
    n, wo = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 0.95])
    wo /= np.linalg.norm(wo)
    for d in ({"type": "thindielectric"},
              {"type": "mask", "opacity": 0.3, "m": {"type": "conductor"}},
              {"type": "blendbsdf", "weight": 0.4, "a": {"type": "dielectric"},
               "b": {"type": "thindielectric"}},
              {"type": "mask", "m": {"type": "twosided", "m": {"type": "conductor"}}}):
        val, bound, table, _, _ = eval_and_bound(d, rng, n, wo, ["general"], k=4, s=64)
        assert np.all(val == 0) and np.all(bound == 0) and table.unbounded == []


@pytest.mark.parametrize("d", [
    {"type": "roughdielectric"}, {"type": "thindielectric"}, {"type": "pplastic"},
    {"type": "mask", "opacity": 0.5, "m": {"type": "roughconductor"}},
    {"type": "blendbsdf", "weight": 0.3, "a": {"type": "roughplastic"},
     "b": {"type": "roughconductor", "alpha": 0.3}},
    {"type": "twosided", "m": {"type": "bumpmap", "m": {"type": "roughplastic"},
                               "t": {"type": "checkerboard"}}},
    {"type": "mask", "m": {"type": "twosided", "m": {"type": "diffuse"}}},
    {"type": "blendbsdf", "weight": 0.5,
     "a": {"type": "twosided", "m": {"type": "roughconductor"}},
     "b": {"type": "twosided", "m": {"type": "plastic"}}},
])
def test_table_no_longer_unbounded(d):
    scene = mi.load_dict({"type": "scene", "r": {"type": "rectangle", "bsdf": d}})
    table = B.build_material_table(scene)
    assert table.unbounded == []


def test_scene_without_new_bsdfs_keeps_the_plain_struct():
    """Scenes with only the original families keep PointMaterial (same kernels as before)."""
    scene = mi.load_dict({"type": "scene", "r": {"type": "rectangle",
                                                 "bsdf": {"type": "roughplastic"}}})
    table = B.build_material_table(scene)
    assert not table.extended
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(0, 0, 1), mi.Vector3f(0, 0, -1)))
    assert type(B.point_material(table, si)) is B.PointMaterial
