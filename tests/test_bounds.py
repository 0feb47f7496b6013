"""Falsification tests of lightcuts_mi.bounds: sampled values must never exceed the bounds.

Each hypothesis example draws the structure (box type, cone, BSDF parameters) and a seed; the
samples themselves are one vectorized Dr.Jit / numpy batch.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drjit as dr
import mitsuba as mi

from conftest import (BOX_TYPES, SETTINGS, assert_le, eval_and_bound, make_boxes, np3,
                      random_bsdf, rep, rgb, sample_in_boxes, shading_point, unit, v3)
from lightcuts_mi import bounds as B  # the variant is set by conftest.py


# ----------------------------------------------------------------------------- geometry

@settings(max_examples=30, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(BOX_TYPES))
def test_box_cos_bound(seed, kind):
    rng = np.random.default_rng(seed)
    k, s = 64, 128
    bmin, bmax = make_boxes(rng, k, kind)
    axis = unit(rng, k)
    bound = np.asarray(B.box_cos_bound(v3(bmin), v3(bmax), v3(axis)), dtype=np.float64)
    assert np.all(np.isfinite(bound)) and np.all(bound <= 1 + 1e-6) and np.all(bound >= -1 - 1e-6)
    v = sample_in_boxes(rng, bmin, bmax, s)
    nv = np.linalg.norm(v, axis=1)
    keep = nv > 1e-9
    cosv = np.sum(v * rep(axis, s), axis=1) / np.where(keep, nv, 1)
    assert_le(cosv[keep], rep(bound, s)[keep], what=f"box_cos_bound/{kind}")
    if kind == "point":                          # exact for a degenerate box
        c = np.sum(bmin * axis, axis=1) / np.linalg.norm(bmin, axis=1)
        np.testing.assert_allclose(bound, c, atol=2e-5)
    if kind == "around":
        np.testing.assert_array_equal(bound, 1.0)


def test_box_cos_bound_negative_side():
    """A box entirely against the axis: the bound is negative and attained."""
    bmin = v3([[-1.0, -1.0, -3.0]])
    bmax = v3([[1.0, 1.0, -2.0]])
    b = float(B.box_cos_bound(bmin, bmax, v3([[0.0, 0.0, 1.0]]))[0])
    expected = -2.0 / math.sqrt(2.0 + 4.0)       # corner (1, 1, -2): farthest x, y at Mz = -2
    assert abs(b - expected) < 1e-5


@settings(max_examples=20, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(BOX_TYPES))
def test_dist2_to_box(seed, kind):
    rng = np.random.default_rng(seed)
    k, s = 64, 64
    x = rng.uniform(-2, 2, (k, 3))
    bmin, bmax = make_boxes(rng, k, kind, x=x)
    d2 = np.asarray(B.dist2_to_box(v3(x), v3(bmin), v3(bmax)), dtype=np.float64)
    y = sample_in_boxes(rng, bmin, bmax, s)
    d2s = np.sum((y - rep(x, s)) ** 2, axis=1)
    assert_le(rep(d2, s), d2s, what=f"dist2/{kind}")      # d2min <= every sample's d2
    nearest = np.clip(x, bmin, bmax)                         # tight: attained by the clamp
    np.testing.assert_allclose(d2, np.sum((nearest - x) ** 2, axis=1), rtol=1e-4, atol=1e-6)
    if kind == "around":
        np.testing.assert_array_equal(d2, 0.0)


def sample_cone(rng, axis, cos_half, s):
    """s unit vectors per cone (axis, cos_half), some on the boundary."""
    k = axis.shape[0]
    r = rng.uniform(0, 1, (k, s))
    r = np.where(rng.uniform(0, 1, (k, s)) < 0.2, 1.0, r)
    ct = 1 - r * (1 - cos_half[:, None])
    st_ = np.sqrt(np.maximum(0, 1 - ct ** 2))
    phi = rng.uniform(0, 2 * np.pi, (k, s))
    a = axis[:, None, :]
    helper = np.where(np.abs(a[..., :1]) > 0.9, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    t1 = np.cross(a, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(a, t1)
    d = (ct[..., None] * a + (st_ * np.cos(phi))[..., None] * t1
         + (st_ * np.sin(phi))[..., None] * t2)
    return d.reshape(-1, 3)


@settings(max_examples=40, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(BOX_TYPES),
       gkind=st.sampled_from(["omni", "oriented", "directional"]),
       clamped=st.booleans(), cone=st.sampled_from(["random", "full", "narrow", "point"]))
def test_g_upper(seed, kind, gkind, clamped, cone):
    rng = np.random.default_rng(seed)
    k, s = 64, 64
    x = rng.uniform(-2, 2, (k, 3))
    bmin, bmax = make_boxes(rng, k, kind, x=x)
    axis = unit(rng, k)
    cos_half = {"random": rng.uniform(-1, 1, k), "full": -np.ones(k),
                "narrow": rng.uniform(0.95, 1, k), "point": np.ones(k)}[cone]
    cos_half = cos_half.astype(np.float32).astype(np.float64)
    node_clamp = rng.uniform(0.1, 10, k) if clamped else np.full(k, np.inf)
    bound = np.asarray(B.g_upper(gkind, v3(x), v3(bmin), v3(bmax), v3(axis),
                                 mi.Float(cos_half.astype(np.float32)),
                                 mi.Float(node_clamp.astype(np.float32))), dtype=np.float64)
    assert not np.any(np.isnan(bound)) and np.all(bound >= 0)
    y = sample_in_boxes(rng, bmin, bmax, s)
    dv = rep(x, s) - y
    d2 = np.sum(dv ** 2, axis=1)
    if gkind == "omni":
        g = 1 / np.maximum(d2, 1e-300)
    elif gkind == "oriented":
        ny = sample_cone(rng, axis, cos_half, s)
        cosl = np.sum(ny * dv, axis=1) / np.sqrt(np.maximum(d2, 1e-300))
        g = np.maximum(0, cosl) / np.maximum(d2, 1e-300)
    else:
        g = np.ones(k * s)
    light_clamp = rep(node_clamp, s) * rng.uniform(0.2, 1, k * s)
    light_clamp = np.where(rng.uniform(0, 1, k * s) < 0.3, rep(node_clamp, s), light_clamp)
    g = np.minimum(g, light_clamp)
    assert_le(g, rep(bound, s), what=f"g_upper/{gkind}/{kind}/{cone}")
    if clamped:
        assert np.all(bound <= node_clamp * (1 + 1e-6))
    if gkind == "directional":
        np.testing.assert_allclose(bound, np.minimum(1, node_clamp), rtol=1e-6)
    if gkind == "omni" and kind == "point":     # tight for a single light
        np.testing.assert_allclose(bound, np.minimum(1 / np.sum((bmin - x) ** 2, axis=1),
                                                     node_clamp), rtol=1e-4)


def test_g_upper_inside_and_errors():
    x = v3([[0.0, 0.0, 0.0]])
    bmin, bmax = v3([[-1.0, -1.0, -1.0]]), v3([[1.0, 1.0, 1.0]])
    assert math.isinf(float(B.g_upper("omni", x, bmin, bmax)[0]))
    assert float(B.g_upper("omni", x, bmin, bmax, clamp=mi.Float(5.0))[0]) == 5.0
    assert math.isinf(float(B.g_upper("oriented", x, bmin, bmax, v3([[0.0, 0.0, 1.0]]),
                                      mi.Float(0.5))[0]))
    with pytest.raises(ValueError, match="kind"):
        B.g_upper("spot", x, bmin, bmax)
    with pytest.raises(ValueError, match="axis"):
        B.g_upper("oriented", x, bmin, bmax)


def test_g_upper_oriented_facing_away():
    """A one-sided light cluster that faces away from x gives exactly 0, not NaN."""
    x = v3([[0.0, 0.0, 0.0]])
    bmin, bmax = v3([[-0.1, -0.1, 1.0]]), v3([[0.1, 0.1, 1.2]])
    g = float(B.g_upper("oriented", x, bmin, bmax, v3([[0.0, 0.0, 1.0]]), mi.Float(0.9))[0])
    assert g == 0.0


# ----------------------------------------------------------------------------- materials


FAMILIES = ["diffuse", "diffuse_tex", "plastic", "roughplastic", "roughconductor",
            "roughconductor_tex", "blend_diffuse"]


@settings(max_examples=40, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), family=st.sampled_from(FAMILIES),
       twosided=st.booleans(),
       alpha=st.floats(0.01, 1.0), dist=st.sampled_from(["ggx", "beckmann"]),
       eta=st.floats(1.05, 2.5), back=st.booleans())
def test_m_upper_dominates(seed, family, twosided, alpha, dist, eta, back):
    rng = np.random.default_rng(seed)
    d = random_bsdf(family, rng, alpha, dist, eta)
    if twosided:
        d = {"type": "twosided", "inner": d}
    n = unit(rng, 1)[0]
    wo = unit(rng, 1)[0]
    if (np.dot(wo, n) < 0) != back:                 # choose the side explicitly
        wo = -wo
    if abs(np.dot(wo, n)) < 0.02:
        wo = wo + 0.05 * n * (-1 if back else 1)
        wo /= np.linalg.norm(wo)
    val, bound, table, pm, keep = eval_and_bound(
        d, rng, n, wo, ["general", "around", "near", "thin", "behind", "tiny", "point"])
    assert table.unbounded == []
    assert not np.any(np.isnan(bound))
    assert np.all(np.isfinite(bound)), "known families must get finite bounds"
    assert_le(val[keep], bound[keep], what=f"m_upper/{family}/{dist}/a={alpha}/ts={twosided}")
    if back and twosided:                           # seen from the back: still lit
        assert np.max(val) > 0 and np.max(bound) > 0
    if back and not twosided:                       # one-sided back: exactly zero
        assert np.all(val == 0) and np.all(bound == 0)


@settings(max_examples=8, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), twosided=st.booleans(), back=st.booleans())
def test_m_upper_diffuse_tight_for_a_point(seed, twosided, back):
    """For a single-point box the diffuse bound equals rho/pi*cos (within 1e-4)."""
    rng = np.random.default_rng(seed)
    rho = rgb(rng, 0.05, 1.0)
    d = {"type": "diffuse", "reflectance": {"type": "rgb", "value": rho}}
    if twosided:
        d = {"type": "twosided", "inner": d}
    n = unit(rng, 1)[0]
    wo = unit(rng, 1)[0]
    if (np.dot(wo, n) < 0) != back:
        wo = -wo
    k = 64
    scene, si = shading_point(d, n, wo, k)
    table = B.build_material_table(scene)
    pm = B.point_material(table, si)
    side = -1.0 if back else 1.0
    y = unit(rng, k) * rng.uniform(0.2, 3, (k, 1))
    y = np.where((y @ n)[:, None] * side < 0, -y, y).astype(np.float32).astype(np.float64)
    x = np3(si.p)
    bound = np3(B.m_upper(pm, si.sh_frame.n, si.to_world(si.wi), v3(y - x), v3(y - x)))
    wi = y - x
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    cos = np.abs(wi @ np3(si.sh_frame.n)[0])
    expected = np.asarray(rho)[None, :] / np.pi * cos[:, None]
    if back and not twosided:
        expected[:] = 0.0
    np.testing.assert_allclose(bound, expected, rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("back", [False, True])
def test_twosided_with_two_materials(back):
    """twosided(front=roughconductor, back=diffuse): each side gets its own bound."""
    rng = np.random.default_rng(11 + back)
    rho = [0.3, 0.6, 0.9]
    d = {"type": "twosided",
         "front": {"type": "roughconductor", "alpha": 0.2, "distribution": "ggx"},
         "back": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rho}}}
    n = np.array([0.0, 0.6, 0.8])
    wo = np.array([0.3, 0.3, 0.9]) * (-1 if back else 1)
    wo /= np.linalg.norm(wo)
    val, bound, table, pm, keep = eval_and_bound(d, rng, n, wo, BOX_TYPES, k=32, s=256)
    assert_le(val[keep], bound[keep], what=f"twosided pair back={back}")
    assert np.max(val) > 0
    kd, ks = np3(pm.kd), np3(pm.ks)
    if back:                                        # diffuse side: kd = rho/pi, no lobe
        np.testing.assert_allclose(kd[0], np.asarray(rho) / np.pi, rtol=1e-5)
        assert np.all(ks == 0)
    else:                                           # conductor side: lobe only
        assert np.all(kd == 0) and np.all(ks[0] > 0)


def test_conductor_and_delta_are_exact_zero():
    rng = np.random.default_rng(3)
    n, wo = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 0.95])
    wo /= np.linalg.norm(wo)
    for d in ({"type": "conductor"}, {"type": "dielectric"},
              {"type": "twosided", "m": {"type": "conductor"}}):
        val, bound, table, _, _ = eval_and_bound(d, rng, n, wo, ["general"], k=4, s=64)
        assert np.all(val == 0) and np.all(bound == 0) and table.unbounded == []


@pytest.mark.parametrize("d", [{"type": "hair"},
                               {"type": "normalmap", "a": {"type": "hair"},
                                "normalmap": {"type": "bitmap", "raw": True,
                                              "bitmap": mi.Bitmap(np.tile(np.array(
                                                  [[[0.9, 0.5, 0.6]]], np.float32), (4, 4, 1)))}}])
def test_unknown_bsdf_is_unbounded(d):
    rng = np.random.default_rng(5)
    n, wo = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.6, 0.8])
    val, bound, table, pm, _ = eval_and_bound(d, rng, n, wo, ["general"], k=4, s=64)
    assert np.all(np.isposinf(bound)), "unknown BSDFs must get +inf, never 0"
    assert "Hair" in table.unbounded              # composites report the unbounded leaf


def test_point_material_gather_and_lookup():
    """Registry-id lookup across several shapes, and dr.gather on PointMaterial."""
    rhos = [[0.2, 0.4, 0.6], [0.9, 0.1, 0.3], [0.5, 0.5, 0.05]]
    shapes = {f"s{i}": {"type": "rectangle",
                        "to_world": mi.ScalarTransform4f().translate([3.0 * i, 0, 0]),
                        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": r}}}
              for i, r in enumerate(rhos)}
    shapes["s3"] = {"type": "rectangle",
                    "to_world": mi.ScalarTransform4f().translate([9.0, 0, 0]),
                    "bsdf": {"type": "hair"}}
    scene = mi.load_dict({"type": "scene", **shapes})
    table = B.build_material_table(scene)
    xs = np.array([0.0, 3.0, 6.0, 9.0, 20.0, 3.0])  # last-but-one misses everything
    ray = mi.Ray3f(mi.Point3f(xs.astype(np.float32), 0.0, 1.0), mi.Vector3f(0, 0, -1))
    si = scene.ray_intersect(ray)
    pm = B.point_material(table, si)
    kd = np3(pm.kd)
    for i, r in enumerate(rhos):
        np.testing.assert_allclose(kd[i], np.asarray(r) / np.pi, rtol=1e-5)
    np.testing.assert_allclose(kd[5], np.asarray(rhos[1]) / np.pi, rtol=1e-5)
    unb = np.asarray(pm.unbounded)
    assert unb.tolist() == [False, False, False, True, False, False]
    assert np.all(kd[4] == 0)                       # no surface: no light
    idx = mi.UInt32([5, 0, 3, 3, 1])
    g = dr.gather(type(pm), pm, idx)
    assert isinstance(g, B.PointMaterial)
    np.testing.assert_allclose(np3(g.kd), kd[[5, 0, 3, 3, 1]])
    assert np.asarray(g.unbounded).tolist() == [False, False, True, True, False]
    # m_upper on the gathered struct equals m_upper on the original lanes
    z = v3(np.tile([[0.0, 0.0, 1.0]], (5, 1)))
    bmin, bmax = v3(np.tile([[0.5, 0.5, 1.0]], (5, 1))), v3(np.tile([[1.0, 1.0, 2.0]], (5, 1)))
    a = np3(B.m_upper(g, z, z, bmin, bmax))
    pm_sel = dr.gather(B.PointMaterial, pm, idx)
    b = np3(B.m_upper(pm_sel, z, z, bmin, bmax))
    np.testing.assert_array_equal(a, b)
    assert np.isposinf(a[2]).all() and np.isfinite(a[0]).all()


def test_material_table_holds_every_shapes_bsdf():
    """The table holds each plain shape's BSDF (read from the shape, not traversed), once
    per BSDF however many shapes share it. (The BSDFs of shapes inside a shape group are
    not reached: Mitsuba's instance exposes only its transform; their points are bounded
    by +inf, as any unknown BSDF's.)"""
    shared = {"type": "roughconductor", "alpha": 0.2, "id": "metal"}
    scene = mi.load_dict({
        "type": "scene", "metal": shared,
        **{f"ball{i}": {"type": "sphere", "center": [3.0 * i, 0, 0],
                        "bsdf": {"type": "ref", "id": "metal"}} for i in range(5)},
        "floor": {"type": "rectangle", "bsdf": {"type": "diffuse"}},
    })
    table = B.build_material_table(scene)
    assert sorted(table.names[2:]) == ["RoughConductor", "SmoothDiffuse"], table.names
    assert not table.unbounded
