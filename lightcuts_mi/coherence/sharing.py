"""Image-space cut sharing (``coherence="sharing"``, "Bodt 2008" in the sketch), on the
image blocks of :mod:`lightcuts_mi.coherence.image_blocks`.

A block is subdivided while its four corner radiances do not agree, i.e. while
``max - min > error_threshold * mean`` (mean RGB of the corners' lightcut radiance),
or a corner has no shading point, down to ``min_block``. The block's *shared cut* is
the finest cut at or above every corner's cut: the leaves of the intersection of the
corners' upper trees (the nodes that are at or above the cut of each corner), which are
the coarsest cut in the union of the corners' cuts, computed on the host in one sweep
over the union in depth-first order (:func:`~.image_blocks.meet_cuts`, also the start
of reconstruction's pixels). Every other pixel of the block
starts ``CutSearch.search`` from the shared cut: it evaluates the cut with its own
shadow rays and refines it with its own bounds, so it keeps the lightcut error
guarantee (the shared cut is never used as is); a pixel whose cut reaches
``max_cut_size`` from it searches again from the roots, so that a capped cut is the
pixel's own (:meth:`~.base.CoherenceStrategy.run_from`). A block without any valid corner
starts from the roots; a min_block block whose corners still disagree shares anyway
(the shared cut only changes the work, not the guarantee).
"""
from __future__ import annotations

import numpy as np

from ..arrays import u32
from ..cutsearch import CutSearch
from .image_blocks import ImageCoherenceOptions, ImageCoherence, Leaves, meet_cuts


class CutSharingCoherence(ImageCoherence):
    """Image-space cut sharing (see the module docstring)."""

    CORNER_STATE = ImageCoherence.CORNER_STATE + ("shared_cuts",)

    def __init__(self, search: CutSearch, scene, opts: ImageCoherenceOptions, width: int,
                 height: int, batch_points: int, centres=None, cache=None):
        super().__init__(search, scene, opts, width, height, batch_points, centres, cache)
        #: kind -> the shared cut of every leaf block (:attr:`leaves`) as CSR arrays on the
        #: host: (offsets per block, nodes); made by the first :meth:`order`
        self.shared_cuts: dict = {}
        self.stats.update({"shared_cut_nodes": 0, "nodes_saved": 0, "roots_points": 0,
                           "searched_again": 0})

    def _block_test(self, level, corners, ctx):
        self._compute_corners(ctx["pts"], ctx["pix2pt"], corners.ravel())
        cid = self.pixel_corner[corners]
        valid = np.all(cid >= 0, axis=1)
        L = self._corner_radiance().mean(1)
        if L.size == 0:   # no corner of these blocks is a shading point
            return valid
        Lc = np.where(cid >= 0, L[np.maximum(cid, 0)], 0.0)
        eps = self.search.error_threshold
        return valid & (Lc.max(1) - Lc.min(1) <= eps * Lc.mean(1))

    def _usable(self, pts, leaf):
        return np.ones(leaf.size, bool)

    def _build_blocks(self, ctx) -> Leaves:
        lv = super()._build_blocks(ctx)
        # a min_block block whose corners disagree still shares (not a fallback)
        self.stats["unresolved_min_blocks"] = self.stats.pop("fallback_blocks")
        self.stats["fallback_blocks"] = 0
        return lv

    def _prepare(self, leaves: Leaves) -> None:
        """The shared cut of every leaf block, as CSR arrays per kind: the finest cut at
        or above its corners' cuts (:func:`~.image_blocks.meet_cuts`)."""
        B = leaves.ok.size
        cid = self.pixel_corner[leaves.corners]           # (B, 4), -1: none
        self.shared_cuts = {}
        for kind, tree in self.search.trees.items():
            cp, nd = self.corner_cuts(kind)[:2]
            blk, node = meet_cuts(tree.host, cp, nd, cid)
            cnt = np.bincount(blk, minlength=B)
            self.shared_cuts[kind] = (np.concatenate([[0], np.cumsum(cnt)]), node)

    def _shade_interior(self, pts, leaf, pix):
        s, st = self.search, self.stats
        start = {}
        for kind, tree in s.trees.items():
            off, nodes = self.shared_cuts[kind]
            c = off[leaf + 1] - off[leaf]
            none = c == 0
            c = np.where(none, 1, c)
            seg = np.repeat(np.cumsum(c) - c, c)
            idx = np.repeat(off[leaf], c) + (np.arange(int(c.sum())) - seg)
            node = np.where(np.repeat(none, c), tree.root,
                            nodes[np.minimum(idx, max(nodes.size - 1, 0))] if nodes.size else tree.root)
            start[kind] = (u32(np.repeat(np.arange(leaf.size), c)), u32(node))
            st["shared_cut_nodes"] += int(c[~none].sum())
            st["nodes_saved"] += int(np.maximum(c[~none] - 1, 0).sum())
            st["roots_points"] += int(none.sum())
        res = self.run_from(pts, start)
        st["searched_again"] += res.counters["searched_again"]
        return res
