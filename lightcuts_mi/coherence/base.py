"""The coherence-strategy protocol: how the cut searches of a pass's shading points share
work (``coherence``), driven by the integrator over the cut search
(:class:`~lightcuts_mi.cutsearch.CutSearch`).

The batching contract: for each point list of a camera pass the integrator calls
:meth:`CoherenceStrategy.order` once, then :meth:`CoherenceStrategy.shade` with
consecutive slices of the points it returned, in order, covering them exactly once,
before the next :meth:`~CoherenceStrategy.order`. A strategy may search ahead in
``order`` (representatives, image-block corners) and hand those results out in ``shade``;
the protocol checks the contract and raises on a violation.

Every search a strategy runs goes through :meth:`CoherenceStrategy.cuts` or
:meth:`CoherenceStrategy.run`, which add the search's counters (they travel with its
:class:`~lightcuts_mi.cutsearch.CutResult`) into :attr:`CoherenceStrategy.counters`; a
strategy's own statistics are in :attr:`CoherenceStrategy.stats`. The estimate is a
policy too, the strategy's :attr:`~CoherenceStrategy.light_sampler`: ``None`` is the
bounded lightcut estimate (the representatives'), a
:class:`~lightcuts_mi.stochastic.LightSampler` (``estimator="stochastic"``) draws a light
below each node of a cut.
"""
from __future__ import annotations

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import scatter, u32
from ..cutsearch import CutResult, CutSearch, fold, new_counters
from ..shading import ShadingPoints


@dataclass
class PassContext:
    """What a strategy of a camera pass is made from (:meth:`CoherenceStrategy.for_pass`)."""

    search: CutSearch
    scene: "mi.Scene"
    light_sampler: object         #: None: bounded; else a LightSampler
    key: tuple                    #: the light sampler's random key
    batch_points: int             #: shading points per batch of searches
    width: int                    #: the image (crop window) the pass covers
    height: int
    covered: int                  #: pixels that hold a shading point
    spatial_options: object = None   #: SpatialOptions
    image_options: object = None     #: ImageCoherenceOptions
    #: the image modes' corner samples when the render has several passes: a function
    #: returning the pixel centres' shading points (None: each pass's own samples)
    centres: object = None
    cache: dict = None               #: what the render's passes share (None: nothing)


class CoherenceStrategy:
    """``coherence="none"``: every point searches its cut from the tree roots (original
    lightcuts); the base of the other strategies (see the module docstring)."""

    def __init__(self, search: CutSearch, light_sampler=None, key: tuple = (0, 0)):
        self.search = search
        self.light_sampler = light_sampler   #: None: bounded; else a LightSampler
        self.key = key                       #: its random key (LightSampler.estimate)
        self.counters = new_counters()       #: of every search this strategy ran
        self.stats = {}                      #: the strategy's own statistics
        self._pending = 0                    #: points of the last order() not yet shaded

    @classmethod
    def for_pass(cls, ctx: PassContext) -> "CoherenceStrategy":
        """The strategy of a camera pass."""
        return cls(ctx.search, ctx.light_sampler, ctx.key)

    # ------------------------------------------------------------- protocol
    def order(self, pts: ShadingPoints) -> ShadingPoints:
        """The points of one point list in the order :meth:`shade` will receive them."""
        if self._pending:
            raise RuntimeError(f"{type(self).__name__}.order(): {self._pending} points of the "
                               "last order() were not shaded")
        self._pending = pts.count
        return self._order(pts)

    def shade(self, pts: ShadingPoints) -> CutResult:
        """Results for the next consecutive slice of the ordered points."""
        if pts.count > self._pending:
            raise RuntimeError(f"{type(self).__name__}.shade(): {pts.count} points, but only "
                               f"{self._pending} of the last order() are left")
        self._pending -= pts.count
        return self._shade(pts)

    @staticmethod
    def summary(stats: dict) -> dict:
        """The strategy's statistics summed over passes, with derived numbers."""
        return stats

    # ------------------------------------------------------------- searches
    def run(self, pts: ShadingPoints, **kw) -> CutResult:
        """``CutSearch.search`` whose counters count as this strategy's."""
        res = self.search.search(pts, **kw)
        fold(self.counters, res.counters)
        return res

    def run_from(self, pts: ShadingPoints, start, **kw) -> CutResult:
        """:meth:`run` from a shared ``start`` cut (a cluster's common cut, an image
        block's shared cut); a point whose cut reaches ``max_cut_size`` there searches
        again from the roots, so that the nodes filling a capped cut are the point's own
        largest bounds, as in ``none``, not the ones the cut's owner chose (from a shared
        cut at the cap a point refines nothing: behind a hidden lamp, lit through nodes
        the owner left coarse, points came out up to 100x too dark). The points' rays and
        nodes are both searches'; ``counters["searched_again"]`` counts those points."""
        res = self.run(pts, start=start, **kw)
        again = np.flatnonzero(np.asarray(res.limited)) if pts.count else np.zeros(0, int)
        res.counters["searched_again"] = int(again.size)
        if not again.size:
            return res
        idx = u32(again)
        r2 = self.run(pts.take(idx))
        for f in ("radiance", "bound", "cut_size", "limited"):
            scatter(getattr(res, f), getattr(r2, f), idx)
        for f in ("rays", "nodes"):
            scatter(getattr(res, f), dr.gather(mi.UInt32, getattr(res, f), idx) +
                    getattr(r2, f), idx)
        dr.eval(res.radiance, res.bound, res.cut_size, res.limited, res.rays, res.nodes)
        # (the limited points counted again: once, as their second search's)
        for c in (res.counters, self.counters):
            c["limited_points"] -= int(again.size)
        fold(res.counters, {k: v for k, v in r2.counters.items() if k != "unbounded_points"})
        return res

    def cuts(self, pts: ShadingPoints, start: dict | None = None) -> CutResult:
        """The points' cuts searched from ``start`` (default the roots), estimated by the
        strategy's light sampler (none: the search's own estimate)."""
        if self.light_sampler is None:
            return self.run(pts, start=start)
        res = self.run(pts, start=start, keep_cuts=True)
        return self.estimate(pts, {k: (e.point, e.node) for k, e in res.cuts.items()}, res)

    def estimate(self, pts: ShadingPoints, cuts: dict, res: CutResult | None = None) -> CutResult:
        """The stochastic estimate of the points from their cuts (kind -> (point, node));
        ``res``: the search that found them (its bound and nodes)."""
        radiance, rays, size = self.light_sampler.estimate(pts, cuts, self.key)
        self.counters["shadow_rays"] += int(dr.sum(rays)[0]) if pts.count else 0
        z = lambda T: dr.zeros(T, pts.count)  # noqa: E731
        return CutResult(radiance, res.bound if res else z(mi.Float), size, rays,
                         res.nodes if res else z(mi.UInt32))

    # ------------------------------------------------------------- the mode
    def _order(self, pts: ShadingPoints) -> ShadingPoints:
        return pts

    def _shade(self, pts: ShadingPoints) -> CutResult:
        return self.cuts(pts)
