"""Image blocks: what the image-space coherence baselines share (:mod:`lightcuts_mi.coherence.sharing`,
:mod:`lightcuts_mi.coherence.reconstruction`).

Both work on the first-hit shading points of a pass (the first point of each pixel in the
first point list; other points, e.g. the delta-split lists, are shaded with a plain
lightcut search). At one sample per pixel a corner is its pixel's own sample. A render of
several passes (Walter et al. 2005's several eye rays per pixel) takes its corners from
the camera rays through the pixel centres instead, a function of the scene alone: their
cuts are searched once and shared by every pass whose lights are the same (no
``fresh_vpls``; otherwise once per pass), and every sample of every pass is reconstructed
(or shared) from them or is a fallback, so a pass's image is the same whatever passes are
rendered with it.
The image is divided
into blocks of ``block_size`` pixels (aligned on multiples of the size), subdivided as a
quadtree down to ``min_block``. A block at ``(x0, y0)`` of size ``s`` owns the pixels
``[x0, x0+s) x [y0, y0+s)`` and has its corner *samples* at the pixels ``x0, min(x0+s, W-1)``
(and likewise in y): neighbouring blocks share corners. Corner samples get their own full
lightcut (searched from the roots in one search per quadtree level in :meth:`order`),
which is their pixel's result at one sample per pixel.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import from_numpy, host3, scatter, u32
from ..cutsearch import CutResult, CutSearch
from ..shading import ShadingPoints
from .options import ImageCoherenceOptions
from .base import CoherenceStrategy, PassContext
from ..vpls import geometry


_ROLE_FALLBACK, _ROLE_CORNER, _ROLE_INTERIOR = 0, 1, 2




@dataclass
class Leaves:
    """Leaf blocks of the quadtree (host arrays)."""

    x0: np.ndarray
    y0: np.ndarray
    x1: np.ndarray      #: corner column (inclusive)
    y1: np.ndarray
    size: np.ndarray
    corners: np.ndarray  #: (B, 4) pixel ids: (x0,y0), (x1,y0), (x0,y1), (x1,y1)
    ok: np.ndarray       #: passed the block test (else a min_block fallback)
    pixel_leaf: np.ndarray  #: per pixel, its leaf block


class ImageCoherence(CoherenceStrategy):
    """Shared machinery: primary points, quadtree blocks, corner cuts, batching."""

    #: what a pass hands the render's later passes when the corners are the pixel
    #: centres' samples (:attr:`PassContext.centres`): the blocks and the corners' cuts
    CORNER_STATE = ("pixel_corner", "leaves", "n_corners", "_c_pixel", "_c_res", "_c_cut")

    @classmethod
    def for_pass(cls, ctx: PassContext) -> "ImageCoherence":
        return cls(ctx.search, ctx.scene, ctx.image_options, ctx.width, ctx.height,
                   ctx.batch_points, ctx.centres, ctx.cache)

    def __init__(self, search: CutSearch, scene, opts: ImageCoherenceOptions, width: int,
                 height: int, batch_points: int, centres=None, cache: dict | None = None):
        opts.validate()
        super().__init__(search)
        #: the corner samples' shading points (a function: the pixel centres'), None: the
        #: pass's own first points; ``cache``: where the render's passes share them
        self.centres, self.cache = centres, cache
        self.scene, self.opts = scene, opts
        self.W, self.H = int(width), int(height)
        self.batch_points = int(batch_points)
        self._primary_done = False
        self._role = np.zeros(0, np.int64)
        self._cursor = 0
        # corner store (global corner ids)
        #: per pixel, its corner sample's id (the corners' own lightcuts, :meth:`corner_cuts`);
        #: -1 for a pixel that is no block corner (or has no shading point)
        self.pixel_corner = np.full(self.W * self.H, -1, np.int64)
        #: the leaf blocks of the image's quadtree (:class:`Leaves`), made by the first
        #: :meth:`order` (None before)
        self.leaves: Leaves | None = None
        self._c_pixel = []   # per chunk: pixel ids
        self._c_res = []     # per chunk: (radiance (n,3), cut_size, rays, nodes)
        self._c_cut = {k: [] for k in search.trees}   # per chunk: (corner, node, gvi, vis)
        self.n_corners = 0
        self.stats = {"blocks": 0, "fallback_blocks": 0, "blocks_by_size": {},
                      "corner_samples": 0, "corner_rays": 0, "corner_nodes": 0,
                      "interior_points": 0, "fallback_points": 0, "interior_rays": 0,
                      "fallback_rays": 0, "time_corners_s": 0.0}

    # ----------------------------------------------------------- corner cuts
    def _compute_corners(self, pts: ShadingPoints, pix2pt: np.ndarray, pixels: np.ndarray):
        """Full cuts (kept) for the given pixels that have a primary point and no cut yet."""
        s = self.search
        pixels = np.unique(pixels)
        pixels = pixels[(self.pixel_corner[pixels] < 0) & (pix2pt[pixels] >= 0)]
        if pixels.size == 0:
            return
        for a in range(0, pixels.size, self.batch_points):
            px = pixels[a:a + self.batch_points]
            cp = pts.take(u32(pix2pt[px]))
            res = self.run(cp, keep_cuts=True)
            self.stats["corner_nodes"] += res.counters["nodes_evaluated"]
            self.stats["corner_rays"] += res.counters["shadow_rays"]
            base = self.n_corners
            self.pixel_corner[px] = base + np.arange(px.size)
            self.n_corners += px.size
            self._c_pixel.append(px)
            self._c_res.append((host3(res.radiance), np.asarray(res.cut_size, np.int64),
                                np.asarray(res.rays, np.int64), np.asarray(res.nodes, np.int64)))
            for k, e in res.cuts.items():
                tree = s.trees[k]
                j = dr.gather(mi.UInt32, tree.rep, e.node)
                x = dr.gather(mi.Point3f, cp.si.p, e.point)
                _, _, G = geometry(tree.lights, j, x)
                gvi = e.est  # M G V I of the cut node at the corner
                self._c_cut[k].append((np.asarray(e.point, np.int64) + base,
                                       np.asarray(e.node, np.int64), host3(gvi),
                                       np.asarray(e.vis, bool),
                                       np.asarray(dr.select(e.vis, G, 0.0), np.float64)))
        self.stats["corner_samples"] += int(pixels.size)

    def _corner_radiance(self) -> np.ndarray:
        return np.concatenate([r[0] for r in self._c_res]) if self._c_res else np.zeros((0, 3))

    def corner_cuts(self, kind: str) -> tuple:
        """The corner samples' cuts in the tree of ``kind``, one entry per cut node (host
        arrays): its corner's id (:attr:`pixel_corner`), the node, the node's estimate
        ``M G V I`` at the corner (n, 3), its visibility and its ``G`` (0 where occluded)."""
        parts = self._c_cut[kind]
        if not parts:
            z = np.zeros(0, np.int64)
            return z, z, np.zeros((0, 3)), np.zeros(0, bool), np.zeros(0)
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(5))

    # ---------------------------------------------------------------- blocks
    def _block_test(self, level: int, corners: np.ndarray, ctx) -> np.ndarray:
        raise NotImplementedError

    def _build_blocks(self, ctx) -> Leaves:
        W, H = self.W, self.H
        sizes = self.opts.sizes()
        s0 = sizes[0]
        by, bx = np.meshgrid(np.arange(-(-H // s0)), np.arange(-(-W // s0)), indexing="ij")
        bx, by = bx.ravel(), by.ravel()
        out = {f: [] for f in ("x0", "y0", "x1", "y1", "size", "corners", "ok")}
        grids = []
        n_leaves = 0
        for lv, s in enumerate(sizes):
            x0, y0 = bx * s, by * s
            keep = (x0 < W) & (y0 < H)
            bx, by, x0, y0 = bx[keep], by[keep], x0[keep], y0[keep]
            x1, y1 = np.minimum(x0 + s, W - 1), np.minimum(y0 + s, H - 1)
            corners = np.stack([y0 * W + x0, y0 * W + x1, y1 * W + x0, y1 * W + x1], axis=1)
            ok = self._block_test(lv, corners, ctx) if bx.size else np.zeros(0, bool)
            last = lv == len(sizes) - 1
            leaf = ok | last
            grid = np.full((-(-H // s), -(-W // s)), -1, np.int64)
            grid[by[leaf], bx[leaf]] = n_leaves + np.arange(int(leaf.sum()))
            grids.append((s, grid))
            n_leaves += int(leaf.sum())
            for f, v in (("x0", x0), ("y0", y0), ("x1", x1), ("y1", y1),
                         ("size", np.full(bx.size, s)), ("corners", corners), ("ok", ok)):
                out[f].append(v[leaf])
            split = ~leaf
            bx = (2 * bx[split])[:, None] + np.array([0, 1, 0, 1])[None, :]
            by = (2 * by[split])[:, None] + np.array([0, 0, 1, 1])[None, :]
            bx, by = bx.ravel(), by.ravel()
        cat = {f: np.concatenate(v) for f, v in out.items()}
        py, px = np.divmod(np.arange(W * H), W)
        pixel_leaf = np.full(W * H, -1, np.int64)
        for s, grid in grids:
            pixel_leaf = np.maximum(pixel_leaf, grid[py // s, px // s])
        lv = Leaves(cat["x0"], cat["y0"], cat["x1"], cat["y1"], cat["size"],
                     cat["corners"].reshape(-1, 4), cat["ok"], pixel_leaf)
        st = self.stats
        st["blocks"] += int(lv.ok.size)
        st["fallback_blocks"] += int((~lv.ok).sum())
        for s in sizes:
            st["blocks_by_size"][int(s)] = st["blocks_by_size"].get(int(s), 0) + int((lv.size == s).sum())
        return lv

    # ------------------------------------------------------------- interface
    def _order(self, pts: ShadingPoints) -> ShadingPoints:
        """Classify the points (corner / interior / fallback), compute the corner cuts and
        sort the points by block. Only the first point list of a pass is treated. With
        :attr:`centres` the corners are the pixel centres' samples, shared by the
        render's passes while their lights are the same (the first pass computes them):
        every point of a pass is then interior or fallback."""
        if self._primary_done or pts.count == 0:
            self._append_roles(np.full(pts.count, _ROLE_FALLBACK), None)
            return pts
        self._primary_done = True
        dr.sync_thread()
        t0 = time.perf_counter()
        pix = np.asarray(pts.pixel, np.int64)
        uniq, first = np.unique(pix, return_index=True)
        pix2pt = np.full(self.W * self.H, -1, np.int64)
        pix2pt[uniq] = first
        primary = np.zeros(pts.count, bool)
        primary[first] = True
        shared = self.centres is not None
        if shared:
            self._corners_of_centres(pts, pix2pt)
        else:
            ctx = self._context(pts, pix2pt)
            leaves = self._build_blocks(ctx)
            self._finish_corners(pts, pix2pt, leaves, ctx)
            self.leaves = leaves
        leaves = self.leaves
        leaf = leaves.pixel_leaf[pix]
        corner = self.pixel_corner[pix]
        role = np.full(pts.count, _ROLE_FALLBACK)
        role[primary & self._usable(pts, leaf)] = _ROLE_INTERIOR
        if not shared:
            role[primary & (corner >= 0)] = _ROLE_CORNER
        o = np.lexsort((pix, np.where(primary, leaf, leaf.max() + 1)))
        self._append_roles(role[o], (leaf[o], corner[o], pix[o]))
        if not shared:
            self._prepare(leaves)
        dr.sync_thread()
        self.stats["time_corners_s"] += time.perf_counter() - t0
        return pts.take(u32(o))

    def _corners_of_centres(self, pts: ShadingPoints, own: np.ndarray) -> None:
        """The blocks and the corners' cuts from the pixel centres' samples, or the render
        cache's, made by an earlier pass with the same light trees (where no centre ray
        meets a surface to light: from the pass's own points ``pts``, pixel -> point
        ``own``, not shared)."""
        names = self.CORNER_STATE
        key = (type(self).__name__, id(self.search.trees))
        hit = self.cache.get(key) if self.cache is not None else None
        if hit is not None:   # (the trees are kept with it: their id is not reused)
            for n, v in zip(names, hit[1]):
                setattr(self, n, v)
            return
        cpts = self.centres()
        pix2pt = np.full(self.W * self.H, -1, np.int64)
        if cpts is not None and cpts.count:
            u, f = np.unique(np.asarray(cpts.pixel, np.int64), return_index=True)
            pix2pt[u] = f
        else:
            cpts, pix2pt = pts, own
        ctx = self._context(cpts, pix2pt)
        self.leaves = self._build_blocks(ctx)
        self._finish_corners(cpts, pix2pt, self.leaves, ctx)
        self._prepare(self.leaves)
        if self.cache is not None and cpts is not pts:
            self.cache[key] = (self.search.trees, tuple(getattr(self, n) for n in names))

    def _append_roles(self, role, extra):
        n = role.size
        if extra is None:
            extra = (np.full(n, -1), np.full(n, -1), np.full(n, -1))
        if self._role.size == 0:
            self._role, self._leaf, self._corner, self._pix = role, *extra
        else:
            self._role = np.concatenate([self._role, role])
            self._leaf = np.concatenate([self._leaf, extra[0]])
            self._corner = np.concatenate([self._corner, extra[1]])
            self._pix = np.concatenate([self._pix, extra[2]])

    def _context(self, pts, pix2pt):
        return {"pts": pts, "pix2pt": pix2pt}

    def _finish_corners(self, pts, pix2pt, leaves, ctx):
        pass

    def _usable(self, pts: ShadingPoints, leaf: np.ndarray) -> np.ndarray:
        """Per point of ``pts`` (in leaf block ``leaf``): whether it is an interior point
        if it is its pixel's first (the others are fallbacks: a full cut each)."""
        return self.leaves.ok[leaf]

    def _prepare(self, leaves: Leaves) -> None:
        pass

    def _shade(self, pts: ShadingPoints) -> CutResult:
        """Results for the next batch of the ordered points."""
        st = self.stats
        sl = slice(self._cursor, self._cursor + pts.count)
        self._cursor += pts.count
        role, leaf, corner, pix = self._role[sl], self._leaf[sl], self._corner[sl], self._pix[sl]
        P = pts.count
        out = {"radiance": dr.zeros(mi.Color3f, P), "cut_size": dr.zeros(mi.UInt32, P),
               "rays": dr.zeros(mi.UInt32, P), "nodes": dr.zeros(mi.UInt32, P),
               "bound": dr.zeros(mi.Float, P)}

        def put(idx: np.ndarray, res):
            i = u32(idx)
            for f in out:
                scatter(out[f], getattr(res, f), i)

        ci = np.flatnonzero(role == _ROLE_CORNER)
        if ci.size:
            cr = self._corner_results()
            c = corner[ci]
            put(ci, CutResult(mi.Color3f(*(from_numpy(mi.Float, cr[0][c, i]) for i in range(3))),
                              dr.zeros(mi.Float, ci.size), u32(cr[1][c]), u32(cr[2][c]),
                              u32(cr[3][c])))
        fi = np.flatnonzero(role == _ROLE_FALLBACK)
        if fi.size:
            res = self.run(pts.take(u32(fi)))
            put(fi, res)
            st["fallback_points"] += int(fi.size)
            st["fallback_rays"] += res.counters["shadow_rays"]
        ii = np.flatnonzero(role == _ROLE_INTERIOR)
        if ii.size:
            res = self._shade_interior(pts.take(u32(ii)), leaf[ii], pix[ii])
            put(ii, res)
            st["interior_points"] += int(ii.size)
            st["interior_rays"] += res.counters["shadow_rays"]
        dr.eval(out)
        return CutResult(out["radiance"], out["bound"], out["cut_size"], out["rays"], out["nodes"])

    def _corner_results(self):
        if getattr(self, "_cr_cache", None) is None or self._cr_cache[0] != self.n_corners:
            cat = tuple(np.concatenate([r[i] for r in self._c_res]) for i in range(4))
            self._cr_cache = (self.n_corners, cat)
        return self._cr_cache[1]

    def _shade_interior(self, pts, leaf, pix) -> CutResult:
        """The interior points' results (a search run by :meth:`run`)."""
        raise NotImplementedError


def unique_rows(x: np.ndarray, counts: bool = False):
    """Sorted unique values (sort based: faster here than numpy's hash unique)."""
    x = np.sort(x)
    first = np.ones(x.size, bool)
    first[1:] = x[1:] != x[:-1]
    if not counts:
        return x[first]
    start = np.flatnonzero(first)
    return x[start], np.diff(np.append(start, x.size))


def sorted_search(a: np.ndarray, q: np.ndarray, side: str = "left") -> np.ndarray:
    """``np.searchsorted(a, q, side)`` with the queries sorted first: millions of
    queries in order walk ``a`` in order, several times faster than in any order."""
    o = np.argsort(q, kind="stable")
    out = np.empty(q.shape, np.int64)
    out[o] = np.searchsorted(a, q[o], side=side)
    return out


def block_member(a: np.ndarray, sorted_b: np.ndarray) -> np.ndarray:
    """``a in sorted_b`` element-wise (``sorted_b`` sorted)."""
    if sorted_b.size == 0:
        return np.zeros(a.shape, bool)
    i = np.minimum(sorted_search(sorted_b, a), sorted_b.size - 1)
    return sorted_b[i] == a


def meet_cuts(host, cp: np.ndarray, nd: np.ndarray, block_corners: np.ndarray):
    """Per block (rows of ``block_corners``: its corner ids, -1 for none), the coarsest cut
    in the union of its corners' cuts (``cp``, ``nd``: the corner and node of every corner
    cut entry): the union's nodes with no ancestor in the union. It is also the finest cut
    at or above every corner's cut (the leaves of the intersection of their upper trees:
    sharing's shared cut), and where a traversal from the roots that refines every node
    strictly above all the corners' cuts without evaluating it (Walter et al. 2005's
    reconstruction cuts) first stops. Returns the block and node of each entry, sorted by
    block and depth-first position (host arrays); a block without corners has none."""
    pre = host.preorder().astype(np.int64)
    end = pre + host.subtree_sizes().astype(np.int64)
    n_corners = max(int(cp.max()) + 1 if cp.size else 0,
                    int(block_corners.max()) + 1 if block_corners.size else 0, 1)
    o = np.lexsort((pre[nd], cp))
    nd_s = nd[o]
    coff = np.concatenate([[0], np.cumsum(np.bincount(cp, minlength=n_corners))])
    rows = block_corners.ravel()
    cnt = np.where(rows >= 0, coff[np.maximum(rows, 0) + 1] - coff[np.maximum(rows, 0)], 0)
    total = int(cnt.sum())
    blk = np.repeat(np.repeat(np.arange(block_corners.shape[0]), block_corners.shape[1]), cnt)
    at = np.repeat(coff[np.maximum(rows, 0)] - (np.cumsum(cnt) - cnt), cnt) + np.arange(total)
    node = nd_s[at]
    span = 2 * host.n_lights   # (> every depth-first position: blocks apart)
    pk, ek = blk * span + pre[node], blk * span + end[node]
    o2 = np.argsort(pk, kind="stable")
    blk, node, pk, ek = blk[o2], node[o2], pk[o2], ek[o2]
    # a node is in the meet iff no earlier node (a smaller depth-first position: an
    # ancestor, or the same node from another corner) of its block holds it
    before = np.concatenate([[-1], np.maximum.accumulate(ek)[:-1]]) if total else ek
    keep = pk >= before
    return blk[keep], node[keep]


def upper_trees(host, corner: np.ndarray, node: np.ndarray):
    """Keys ``corner * M + node`` (sorted, unique) of every corner's cut nodes and their
    ancestors (climbed one depth at a time), and the mask of the cut nodes among them."""
    M = 2 * host.n_lights - 1
    cut_keys = unique_rows(corner * M + node)
    depth = host.depth.astype(np.int64)
    parent = host.parent.astype(np.int64)
    kd = depth[cut_keys % M]
    have, carry = [], np.zeros(0, np.int64)
    for d in range(int(kd.max()) if kd.size else 0, -1, -1):
        level = unique_rows(np.concatenate([cut_keys[kd == d], carry]))
        have.append(level)
        c, n = np.divmod(level, M)
        p = parent[n]
        carry = c[p >= 0] * M + p[p >= 0]
    keys = unique_rows(np.concatenate(have)) if have else cut_keys
    return keys, block_member(keys, cut_keys), M
