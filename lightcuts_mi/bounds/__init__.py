"""Upper bounds on the geometric term G and the material term M over a cluster of lights.

Lightcuts refines a cluster when ``M_up * G_up * I_C`` exceeds the error threshold, so every
bound here must dominate the exact per-light value the VPL estimate (``vpls.py``) computes:

* omni ``G = 1/d^2``; oriented ``G = max(0, n_y . (x-y)/d) / d^2``; directional ``G = 1``;
  then ``G := min(G, clamp)``;
* ``M = bsdf.eval(ctx, si, si.to_local(wi))`` (Mitsuba's BSDF value *with* the receiver cosine).

All functions are Dr.Jit code over flat arrays (one lane per (point, node) entry); Mitsuba types
are looked up at call time, so the package works with any JIT RGB variant (``llvm_ad_rgb``,
``cuda_ad_rgb``). Scalar variants are not supported by :func:`point_material` (no registry ids).

The bounds, by idea:

* :mod:`~lightcuts_mi.bounds.geometric`: ``G_up`` over a light cluster's box and cone
  (:func:`g_upper`), from the box-cosine lemma (:func:`box_cos_bound`);
* :mod:`~lightcuts_mi.bounds.materials`: the host-side reading of the scene's BSDFs, each
  classified once into a bound recipe (:func:`build_material_table`);
* :mod:`~lightcuts_mi.bounds.material_bounds`: ``M_up`` per shading point and cluster
  (:func:`point_material`, :func:`m_upper`), the microfacet lobes' suprema included.
"""
from .geometric import box_cos_bound, cos_cone_box, dist2_to_box, g_upper
from .material_bounds import (PointMaterial, PointMaterialExt, PointMaterialPr, has_glossy,
                              m_upper, near_mirror, point_material)
from .materials import MaterialTable, build_material_table

__all__ = [
    "box_cos_bound", "cos_cone_box", "dist2_to_box", "g_upper", "MaterialTable",
    "build_material_table", "PointMaterial", "PointMaterialExt", "PointMaterialPr",
    "point_material", "near_mirror", "has_glossy", "m_upper",
]
