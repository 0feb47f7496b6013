"""Walter's stopping rule, once for both engines.

A cut node is refined while its error bound is above ``error_threshold`` times the point's
current total (:func:`cutoff`; ``error_bound="node"``), or, with ``error_bound="total"`` (a
per-pixel guarantee), while the cut's bounds sum to more than ``error_threshold`` times the
total; and never past ``max_cut_size`` nodes (a point stopped there is *limited*). The
wavefront applies the total rule by rounds, lowering the point's node threshold
(:func:`lowered_scale`); the loop, one node at a time from its heap (:func:`lane_rule`).
Totals and bounds are compared on the mean of the RGB channels.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

from ..arrays import mean_rgb

#: the ``error_bound`` values
ERROR_BOUNDS = ("node", "total")
#: lowest node threshold (relative) of error_bound="total": far below it, bounds are
#: denormal floats that some kernels flush to zero
MIN_SCALE = 1e-6


def cutoff(eps, total, scale) -> "mi.Float":
    """Per point, the bound above which a node is refined: ``eps`` times the point's total
    (Walter's rule), times the point's ``scale`` (1, but lowered round by round by
    ``error_bound="total"``, :func:`lowered_scale`)."""
    # (a total of ~0 can come out a hair below 0 in floating point: a negative cutoff
    # would make the leaves, whose bound is 0, candidates for refinement)
    return eps * dr.maximum(mi.Float(mean_rgb(total)), 0.0) * scale


def lowered_scale(scale, eps, tot, bsum, limited, size, max_cut) -> tuple:
    """The total rule's round (the wavefront): a point whose cut's bounds sum ``bsum`` to
    more than ``eps`` times its total ``tot`` lowers its node threshold, about in the ratio
    of the two (between 1/16 and 0.9 a round: bounds shrink with the threshold), down to
    :data:`MIN_SCALE`, where it is limited instead. Returns (scale, limited, over): over,
    the points whose threshold was lowered."""
    over = (bsum > eps * tot) & ~limited & (size < max_cut)
    limited = limited | (over & (scale <= MIN_SCALE))
    over &= scale > MIN_SCALE
    ratio = eps * tot / bsum
    scale = dr.select(over, dr.maximum(scale * dr.clip(0.9 * ratio, 1.0 / 16, 0.9), MIN_SCALE),
                      scale)
    return scale, limited, over


def lane_rule(top, count, size, max_cut, total, eps, bound_sum=None) -> tuple:
    """The rule for one lane's cut in a heap (the loop engines): ``top`` the largest bound
    of the ``count`` in the heap, ``size`` the cut's nodes; ``bound_sum`` (the total rule):
    ``(sum of the finite bounds, count of the infinite ones)``, else the node rule. Returns
    (go: refine the top node, limited: the rule wants more but the cut is at ``max_cut``)."""
    if bound_sum is not None:
        tot = dr.maximum(mi.Float(mean_rgb(total)), 0.0)
        rule = (bound_sum[1] > 0) | (bound_sum[0] > mi.Float64(eps * tot))
        go = rule & (top > eps * tot * MIN_SCALE)
    else:
        rule = go = top > cutoff(eps, total, 1.0)
    rule = rule & (count > 0)
    go = go & rule & (size < max_cut)
    return go, rule & ~go
