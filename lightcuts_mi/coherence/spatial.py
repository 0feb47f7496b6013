"""Coherence strategies: how the cut searches of neighbouring shading points share work.

``none``
    Every point searches its cut from the tree roots (original lightcuts).
``spatial``
    The sketch (Wang, Xie & Wang 2011), batched for a wavefront renderer:

    1. **Grid.** The box of the camera pass's shading points (the box holding 99% of them
       on each axis: the scene's box, which a sky sphere or a distant emitter inflates,
       would put a whole model in a handful of cells) is divided into ``k x bk x ck``
       cubic cells, ``1 : b : c`` the box's side ratios (longest side first), with
       ``k = ceil(sqrt(n) / grid_density)``, n the number of pixels covered by the scene;
       cells of the same size go on beyond the box for the points outside it. Where the
       footprint of ``FOOTPRINT_CELL * grid_density`` pixels is smaller than a cell (a
       model seen against a sky sphere that holds half of the points), a point's cell is
       that much smaller, by powers of two (:func:`footprints`, :meth:`Grid.levels`).
       The sketch's formula is lost from its text but for a square root of n; we read it
       as making the cell edge proportional to the footprint of ``grid_density`` pixels:
       a surface seen by the camera then puts about ``grid_density^2`` points in each cell
       it crosses at every resolution, which is what makes the method resolution-stable.
       ``grid_k`` overrides k.
    2. **Clusters.** Within a cell, points group by material (BSDF) and by normal: an
       octahedral bucket of the normal whose size follows ``normal_cone_deg``; the point
       nearest the group's centroid is the representative, and a point whose normal is
       more than ``normal_cone_deg`` from the representative's founds a cluster of its own
       (the sketch's join test). Points are sorted by cluster before batching, so a cluster
       is split only at batch boundaries.
    3. **Common cuts.** The representatives' cuts are searched from the roots, in one
       search for all the clusters of the frame together with the singletons (points
       alone in their cluster, which search from the roots anyway: in the members' batches
       they would make every wavefront batch as many steps deep as a root search). The
       loop engine (``cut_engine="loop"``) writes each kept cut out depth-first, so the
       common cuts and their sibling pairs (:meth:`SpatialCoherence._coarsen`'s
       candidates) are built on the device with no sort. Without
       adjustments (the default) a representative's cut is its own lightcut, and its
       result is final. With the sketch's adjustments, which keep the common cut above the
       members' cuts, the representative's search only yields the common cut (no final
       re-check of its frozen entries: the members apply the full stopping rule):
       *geometry-based* (``adjust_geometry``): G_up is the smallest over the cell's 8
       corners; *visibility-based* (``adjust_visibility``): a light that the cluster member
       farthest from the representative sees, but the representative does not, counts as
       visible in the representative's totals (likewise ``common_cut_relax`` > 1).
    4. **Members** (with adjustments, the representative too) start their own search from
       the common cut of their cluster and refine with their own bounds (a second search
       of the same engine, over batches that hold members only; on the loop engine each
       member reads its cluster's common cut where it is, a
       :class:`~lightcuts_mi.cutsearch.SharedStart`, and loads it into its heap; with
       ``coarsen_start_cuts``, coarsened as it is loaded: off by default, since the
       parents it loads are mostly refined again and a packet's lanes then load out of
       step, which costs more time than the rays it saves), so every point keeps the
       lightcut error guarantee.
    5. **The size cap.** Where the error rule cannot be met within ``max_cut_size``, the
       cap's nodes are the point's own choice, as in ``none``: the members of a cluster
       whose common cut reached the cap (or :data:`NEAR_CAP` of it, from where most
       members would reach it) search from the roots, and a member whose cut reaches
       the cap from its common cut searches again from the roots
       (:meth:`~.base.CoherenceStrategy.run_from`; with the
       representative's nodes filling its budget, points behind a hidden lamp, lit
       through nodes the representative left coarse, came out 100x too dark).

    Statistics (``stats``, reported under ``spatial``): clusters, singletons, clustered
    points; nodes and rays of the representatives' searches (``rep_*``), the singletons'
    (``singleton_*``) and the members' (``member_*``, their searches from the roots of
    step 5 included; ``member_searches``: their searches, one per batch, or more where a
    batch's common cuts are split into parts of ``MEMBER_START_ENTRIES``);
    ``limited_clusters``, ``members_from_roots`` and ``members_searched_again`` (step 5);
    ``nodes_saved`` (nodes a search from the roots would have evaluated above the common
    cuts); over-cut events and nodes; ``time_common_cuts_s``, the time of :meth:`order`
    (the clustering and the searches from the roots: the representatives', the
    singletons' and those of the members of clusters at the cap).

    ``over cut`` events: points whose start cut contains a node that their own search from
    the roots would not have reached (its parent is already within the threshold there);
    counted on every 16th clustered point and scaled (``over_cut_sampled_points``).
    They cost time (more nodes and rays than needed), never accuracy. The geometry-based
    adjustment can only make common cuts coarser (lower bounds); the visibility-based one
    raises the representative's total, which also coarsens them, except where a probe's
    extra visible light makes the representative refine a node it would otherwise have
    left alone as fully shadowed (a total of 0 refines everything anyway; on the
    courtyard at 48x48 that gave 5% more events than no adjustment, without the
    members' coarsening, and fewer with it). The adjustments cost time too (a probe ray
    per occluded representative entry, eight corner distances per bound), and coarser
    common cuts mean more refinement below them; with either on, a representative's
    search no longer gives its own final result, so representatives are searched twice. They lower the over-cut nodes, as the
    sketch says, but not the time (``benchmarks/bench_adjustments.py``; docs/results.md
    holds the figures): both are therefore off by default, and without them the
    accuracy against the brute-force sum is that of ``none``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from ..cutsearch import NO_MERGE, CutResult, CutSearch, SearchPolicy, SharedStart, over_cut
from ..arrays import concat, from_numpy, host3, index_range, scatter, scatter_add, u32, vec3
from ..bounds import dist2_to_box
from ..shading import ShadingPoints, light_terms, occluded
from .options import SpatialOptions
from .base import CoherenceStrategy, PassContext




@dataclass
class Grid:
    """Cubic cells of edge ``cell`` (host arrays): ``dims`` of them span the box the grid
    was made for (:meth:`over`, :meth:`over_points`), and the cells go on beyond it, so a
    point outside the box lies in a cell of the same size (never in a stretched edge cell)."""

    lo: np.ndarray
    cell: float
    dims: np.ndarray   #: cells per axis over the box

    #: a cell's index packs its level and its (i, j, k) relative to ``lo``, each within
    #: +-2^17 cells; a level l cell has the edge ``cell * 2^l`` (:meth:`cell_index`)
    _SPAN = 1 << 18
    _LEVELS = 16   #: levels -8 .. 7

    @classmethod
    def over(cls, lo, hi, k: int) -> "Grid":
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        ext = np.maximum(hi - lo, 1e-6 * max(float((hi - lo).max()), 1e-30))
        cell = float(ext.max()) / max(int(k), 1)
        dims = np.maximum(1, np.ceil(ext / cell - 1e-9)).astype(np.int64)
        pad = (dims * cell - ext) / 2  # centre the grid on the box
        return cls(lo - pad, cell, dims)

    @classmethod
    def over_points(cls, p: np.ndarray, k: int, share: float = 0.99) -> "Grid":
        """The grid of ``k`` cells along the longest side of the box of the shading points
        ``p`` (N,3): the box that holds ``share`` of them on every axis (the quantiles
        ``(1 - share) / 2`` and ``(1 + share) / 2``), so a few points on a distant emitter
        do not make the cells 20x too large (the scene's box would)."""
        if p.shape[0] == 0:
            return cls.over(np.zeros(3), np.ones(3), k)
        q = (1.0 - share) / 2
        lo, hi = np.quantile(p, [q, 1.0 - q], axis=0)
        return cls.over(lo, hi, k)

    @staticmethod
    def default_k(n_covered: int, density: float) -> int:
        return max(1, int(np.ceil(np.sqrt(max(n_covered, 1)) / density)))

    def levels(self, edge: np.ndarray) -> np.ndarray:
        """Per point, the level whose cell edge is nearest ``edge`` (a length per point)."""
        h = self._LEVELS // 2
        with np.errstate(divide="ignore", invalid="ignore"):
            lv = np.round(np.log2(np.asarray(edge, np.float64) / self.cell))
        return np.clip(np.nan_to_num(lv, nan=0.0, posinf=h - 1, neginf=-h), -h, h - 1) \
            .astype(np.int64)

    def cell_index(self, p: np.ndarray, level: np.ndarray | None = None) -> np.ndarray:
        """The cell of each point (``level``: per point, default 0)."""
        h, S = self._SPAN // 2, self._SPAN
        lv = np.zeros(p.shape[0], np.int64) if level is None else np.asarray(level, np.int64)
        size = self.cell * np.exp2(lv.astype(np.float64))[:, None]
        ijk = np.clip(np.floor((p - self.lo) / size), -h, h - 1).astype(np.int64) + h
        return (((lv + self._LEVELS // 2) * S + ijk[:, 2]) * S + ijk[:, 1]) * S + ijk[:, 0]

    def cell_bounds(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, S = self._SPAN // 2, self._SPAN
        ijk = np.stack([index % S, (index // S) % S, (index // (S * S)) % S], axis=1) - h
        lv = index // (S * S * S) - self._LEVELS // 2
        size = self.cell * np.exp2(lv.astype(np.float64))[:, None]
        lo = self.lo + ijk * size
        return lo, lo + size


#: a point's cell is the grid's, or smaller where the footprint of ``FOOTPRINT_CELL *
#: grid_density`` pixels at the point is (by powers of two): the grid's cell assumes the
#: points' box is what the camera sees, and a model seen against a sky sphere is far less
#: (measured: 4 keeps the Room's clusters, and halves the over-cut nodes of a model
#: inside a sky sphere, ``scenes/sky_dome.xml``)
FOOTPRINT_CELL = 4.0

#: the members of a cluster whose common cut holds at least this share of
#: ``max_cut_size`` search from the roots (step 5): a member's cut only grows from its
#: start, so from such a cut most reach the cap and search again, tracing their start
#: cut's rays twice (measured on the bulbs at 128x96: 88% of the members whose common cut
#: held 950-1,000 nodes reached the cap, 10% of those at 800-900)
NEAR_CAP = 0.95


def footprints(p: np.ndarray, pixel: np.ndarray, width: int) -> np.ndarray:
    """Per shading point, the length one pixel spans on its surface: the distance to the
    point of the next pixel to the right or below, the smaller of the two, where the batch
    holds those pixels' points (elsewhere, at silhouettes and in sparse batches, the
    batch's median footprint)."""
    n = p.shape[0]
    if n == 0:
        return np.zeros(0)
    pixel = np.asarray(pixel, np.int64)
    at = np.full(int(pixel.max()) + width + 2, -1, np.int64)
    at[pixel] = np.arange(n)
    best = np.full(n, np.inf)
    for step, ok in ((1, (pixel % width) != width - 1), (width, np.ones(n, bool))):
        j = at[pixel + step]
        has = ok & (j >= 0)
        d = np.full(n, np.inf)
        d[has] = np.linalg.norm(p[has] - p[j[has]], axis=1)
        best = np.minimum(best, d)
    good = np.isfinite(best) & (best > 0)
    fill = float(np.median(best[good])) if good.any() else 1.0
    return np.where(good, best, fill)


def _octahedral_bucket(n: np.ndarray, res: int) -> np.ndarray:
    """Bucket of unit vectors on a res x res octahedral map of the sphere."""
    a = n / np.maximum(np.abs(n).sum(1, keepdims=True), 1e-12)
    u, v = a[:, 0], a[:, 1]
    neg = a[:, 2] < 0
    u2 = np.where(neg, (1 - np.abs(v)) * np.sign(u + 1e-30), u)
    v2 = np.where(neg, (1 - np.abs(u)) * np.sign(v + 1e-30), v)
    iu = np.clip(((u2 + 1) / 2 * res).astype(np.int64), 0, res - 1)
    iv = np.clip(((v2 + 1) / 2 * res).astype(np.int64), 0, res - 1)
    return iv * res + iu


@dataclass
class Clusters:
    """Cluster assignment of a batch of points (host arrays)."""

    cluster: np.ndarray   #: cluster id per point (0..C-1)
    rep: np.ndarray       #: representative point per cluster
    size: np.ndarray      #: points per cluster
    far: np.ndarray       #: per cluster, the member farthest from the representative
    cell: np.ndarray      #: grid cell per cluster


def material_ids(si) -> np.ndarray:
    return np.asarray(dr.reinterpret_array(mi.UInt32, si.bsdf()), np.int64)


def cluster_keys(pts: ShadingPoints, grid: Grid, opts: SpatialOptions,
                 p: np.ndarray | None = None, n: np.ndarray | None = None,
                 level: np.ndarray | None = None) -> np.ndarray:
    """Sort key per point: (cell, material, normal bucket) packed in an int64 each
    (``p``, ``n``: the points' host positions and normals, if already copied; ``level``:
    each point's cell level, :meth:`Grid.cell_index`)."""
    p = host3(pts.si.p) if p is None else p
    n = host3(pts.si.sh_frame.n) if n is None else n
    res = max(1, int(round(120.0 / opts.normal_cone_deg)))
    cell = grid.cell_index(p, level)
    return np.stack([cell, material_ids(pts.si), _octahedral_bucket(n, res)], axis=1)


def cluster_points(pts: ShadingPoints, grid: Grid, opts: SpatialOptions,
                   width: int | None = None) -> Clusters:
    """Group points by cell, material and normal; pick representatives (see module doc).
    ``width``: the image's, to size each point's cell by its pixel footprint (otherwise
    every cell is the grid's)."""
    p = host3(pts.si.p)
    n = host3(pts.si.sh_frame.n)
    level = None
    if width is not None:
        level = np.minimum(grid.levels(FOOTPRINT_CELL * opts.grid_density
                                       * footprints(p, np.asarray(pts.pixel), width)), 0)
    keys = cluster_keys(pts, grid, opts, p, n, level)
    # one int64 per point (cell, material rank, bucket): a 1-D unique is much faster
    _, mat = np.unique(keys[:, 1], return_inverse=True)
    packed = (keys[:, 0] * (int(mat.max(initial=0)) + 1) + mat.reshape(-1)) \
        * (int(keys[:, 2].max(initial=0)) + 1) + keys[:, 2]
    _, group = np.unique(packed, return_inverse=True)
    group = group.reshape(-1)
    G = int(group.max()) + 1 if group.size else 0
    cnt = np.bincount(group, minlength=G).astype(np.float64)
    mean = np.stack([np.bincount(group, p[:, i], G) for i in range(3)], 1) / cnt[:, None]
    d2 = ((p - mean[group]) ** 2).sum(1)
    order = np.lexsort((d2, group))
    first = np.ones(order.size, bool)
    first[1:] = group[order][1:] != group[order][:-1]
    rep_of_group = order[first]  # the point nearest to the centroid of each group
    # the join test: normal within the cone of the representative's normal
    cos_cone = np.cos(np.radians(opts.normal_cone_deg))
    ok = (n * n[rep_of_group[group]]).sum(1) >= cos_cone
    ok[rep_of_group] = True
    cluster = np.where(ok, group, -1)
    loners = np.flatnonzero(~ok)
    cluster[loners] = G + np.arange(loners.size)
    C = G + loners.size
    rep = np.concatenate([rep_of_group, loners])
    size = np.bincount(cluster, minlength=C)
    dist = ((p - p[rep[cluster]]) ** 2).sum(1)
    far = rep.copy()
    o2 = np.lexsort((-dist, cluster))
    f2 = np.ones(o2.size, bool)
    f2[1:] = cluster[o2][1:] != cluster[o2][:-1]
    far[cluster[o2[f2]]] = o2[f2]
    return Clusters(cluster, rep, size, far, keys[rep, 0])


def block_clusters(pts: ShadingPoints, width: int, block: int) -> Clusters:
    """Clusters of image blocks of ``block`` x ``block`` pixels (the real-time stochastic
    lightcuts paper's tiles, the image-space baseline of shared cuts): the points of a
    block form a cluster whatever their material or normal; the representative is the
    point nearest the block's centre."""
    pix = np.asarray(pts.pixel, np.int64)
    x, y = pix % width, pix // width
    key = (y // block) * ((width + block - 1) // block) + x // block
    _, cluster = np.unique(key, return_inverse=True)
    cluster = cluster.reshape(-1)
    C = int(cluster.max()) + 1 if cluster.size else 0
    d2 = (x % block - (block - 1) / 2) ** 2 + (y % block - (block - 1) / 2) ** 2
    order = np.lexsort((d2, cluster))
    first = np.ones(order.size, bool)
    first[1:] = cluster[order][1:] != cluster[order][:-1]
    rep = order[first]
    size = np.bincount(cluster, minlength=C)
    return Clusters(cluster, rep, size, rep.copy(), key[rep])


def expand_csr(off: np.ndarray, values, local: np.ndarray, *more):
    """The rows ``local`` of a CSR array (offsets ``off`` on the host, ``values`` on the
    device: a batch of members has millions of entries), on the device: per row k
    (``local[k]``, e.g. a member's common cut), the entries ``values[off[c]:off[c+1]]``
    of c = ``local[k]``, in order. Returns the rank k and the value of each entry, and
    each row's first entry (host); then the entries of each array in ``more`` (CSR arrays
    with the same offsets). Rows without entries are kept (their first is the next's)."""
    c = off[local + 1] - off[local]
    n = int(c.sum())
    first = np.cumsum(c) - c
    # rank k of entry e: the rows after the first whose first entry is <= e (a running
    # count; rows without entries share their first with the next one); the value at
    # off[local[k]] + e - first entry of the row
    mark = dr.zeros(mi.UInt32, n)
    later = first[1:]
    scatter_add(mark, 1, u32(later[later < n]))
    rank = dr.cumsum(mark)
    e = dr.arange(mi.UInt32, n)
    at = dr.gather(mi.UInt32, u32(off[local]), rank) + e - dr.gather(mi.UInt32, u32(first), rank)
    out = (rank, dr.gather(mi.UInt32, values, at), *(dr.gather(mi.UInt32, v, at) for v in more))
    dr.eval(out)
    return (*out[:2], first, *out[2:])


def _select_points(point, node, sample: np.ndarray, n_points: int):
    """The (point, node) entries whose point is in ``sample``."""
    keep = np.zeros(n_points, bool)
    keep[sample] = True
    idx = dr.compress(dr.gather(mi.Bool, from_numpy(mi.Bool, keep), point))
    return dr.gather(mi.UInt32, point, idx), dr.gather(mi.UInt32, node, idx)


class CommonCutAdjustments(SearchPolicy):
    """The sketch's adjustments of a common-cut search (module docstring, 3.), as a
    policy of the cut search, per representative: ``probe``, a cluster member (a light it
    sees counts as visible for the representative); ``cell``, the (lo, hi) box of the
    cluster's grid cell (G_up's distance term is that of the cell corner farthest from
    the light box: d^2_min to a box is convex, so its maximum over the cell is at a
    corner, and the bound holds for the whole cell)."""

    def __init__(self, search: CutSearch, probe: ShadingPoints | None = None, cell=None):
        self.search, self.probe, self.cell = search, probe, cell
        self.adjusts_visibility = probe is not None
        self.adjusts_bound = cell is not None

    def g_upper(self, kind, point, x, bmin, bmax, g_up):
        if kind == "directional":
            return g_up
        lo = dr.gather(mi.Point3f, self.cell[0], point)
        hi = dr.gather(mi.Point3f, self.cell[1], point)
        d2x = dist2_to_box(x, bmin, bmax)
        d2c = mi.Float(0.0)
        for c in range(8):
            corner = mi.Point3f(*(hi[i] if (c >> i) & 1 else lo[i] for i in range(3)))
            d2c = dr.maximum(d2c, dist2_to_box(corner, bmin, bmax))
        return dr.select(d2x > 0, g_up * (d2x / d2c), g_up)

    def visible(self, tree, point, j, unseen):
        _, ray, act = light_terms(self.probe, point, tree.lights, j, unseen)
        s = self.search
        return act & ~occluded(s.scene, ray, act, s.ray_clock), mi.UInt32(act)


class SpatialCoherence(CoherenceStrategy):
    """Shading with grid-clustered common cuts (see the module docstring).

    :meth:`order` clusters all shading points of a camera pass at once, sorts them by
    cluster and searches the representatives' and the singletons' cuts from the roots in
    one search (in batches of at most ``batch_points``); :meth:`shade` then runs the
    members' searches for consecutive batches of the sorted points and copies the results
    found in :meth:`order` for the others.

    After an :meth:`order`, :attr:`common_cuts` holds the common cuts of its clusters
    (kind -> CSR arrays: the offsets per common cut on the host, the nodes on the device,
    each cut in depth-first order), :attr:`common_cut_of` each ordered point's common cut
    (-1 for a singleton, searched from the roots), and :meth:`start_cuts` makes the
    members' start entries from them.
    """

    OVER_CUT_STRIDE = 16
    #: the most start entries (members' expanded common cuts, ~60 bytes each with their
    #: terms and the coarsening's candidates) of one members' search: a batch's members
    #: are searched in parts of at most this many (the Hall's 1,000-node cuts made 63M
    #: entries of a 67K-point batch otherwise)
    MEMBER_START_ENTRIES = 1 << 24

    def __init__(self, search: CutSearch, scene: "mi.Scene", opts: SpatialOptions,
                 n_covered: int, batch_points: int, light_sampler=None,
                 image_blocks: tuple[int, int] | None = None, key: tuple = (0, 0),
                 width: int | None = None):
        super().__init__(search, light_sampler, key)
        #: (image width, block edge): cluster by image block instead of by grid cell (the
        #: stochastic estimator's image-space baseline, coherence "sharing")
        self.image_blocks = image_blocks
        self._pre = {}   # kind -> depth-first position of every node (LightTree.preorder)
        # (with the stochastic estimator a cluster's common cut is every member's cut as it
        # is: any cut is an unbiased stratification, the search runs once per cluster)
        self.opts = opts
        self.batch_points = batch_points
        self.k = opts.grid_k or Grid.default_k(n_covered, opts.grid_density)
        self.grid = None   # over the shading points of each camera pass (:meth:`_order`)
        #: kind -> the common cuts of the last :meth:`order`'s clusters, CSR: (offsets per
        #: common cut (host), nodes (device))
        self.common_cuts: dict = {}
        #: per point of the last :meth:`order` (in its order), its common cut's index in
        #: :attr:`common_cuts`; -1: none (a singleton)
        self.common_cut_of = np.zeros(0, np.int64)
        #: the image width: cells sized by the points' pixel footprints (``grid_k`` not given)
        self.width = None if opts.grid_k else width
        self.stats = {"grid_k": self.k, "grid_dims": [],
                      "clusters": 0, "singletons": 0, "clustered_points": 0,
                      "rep_nodes": 0, "rep_rays": 0, "member_nodes": 0, "member_rays": 0,
                      "member_searches": 0,
                      "singleton_nodes": 0, "singleton_rays": 0,
                      "nodes_saved": 0, "over_cut_events": 0, "over_cut_nodes": 0,
                      "over_cut_sampled_points": 0, "coarsened_nodes": 0,
                      "limited_clusters": 0, "members_from_roots": 0,
                      "members_searched_again": 0,
                      "time_common_cuts_s": 0.0}

    @classmethod
    def for_pass(cls, ctx: PassContext) -> "SpatialCoherence":
        return cls(ctx.search, ctx.scene, ctx.spatial_options, ctx.covered, ctx.batch_points,
                   ctx.light_sampler, key=ctx.key, width=ctx.width)

    @classmethod
    def for_blocks(cls, ctx: PassContext) -> "SpatialCoherence":
        """Clusters of image blocks of ``block_size`` pixels that share their centre
        point's cut (``sharing`` with the stochastic estimator)."""
        return cls(ctx.search, ctx.scene, ctx.spatial_options, 0, ctx.batch_points,
                   ctx.light_sampler, image_blocks=(ctx.width, ctx.image_options.block_size),
                   key=ctx.key)

    @property
    def exact_common_cuts(self) -> bool:
        """Whether a representative's common cut is its own lightcut (no adjustment): its
        search from the roots is then its final result, and it is not searched again."""
        o = self.opts
        return not (o.adjust_visibility or o.adjust_geometry) and o.common_cut_relax == 1.0

    @staticmethod
    def summary(stats: dict) -> dict:
        return {**stats,
                "points_per_cluster": stats["clustered_points"] / max(stats["clusters"], 1)}

    def _order(self, pts: ShadingPoints) -> ShadingPoints:
        """Cluster ``pts``, sort them by cluster and run the searches from the roots: the
        representatives' (their cuts become the common cuts) and the singletons', in one
        search (each batch of :meth:`shade` then holds only members, whose searches
        start low in the trees and end in fewer steps)."""
        s, st = self.search, self.stats
        dr.sync_thread()
        t0 = time.perf_counter()
        if self.image_blocks is None:
            self.grid = Grid.over_points(host3(pts.si.p), self.k)
            st["grid_dims"] = [int(d) for d in self.grid.dims]
            cl = cluster_points(pts, self.grid, self.opts, self.width)
        else:
            cl = block_clusters(pts, *self.image_blocks)
        o = np.argsort(cl.cluster, kind="stable")
        sorted_pts = pts.take(u32(o))
        self._cursor = 0
        pos = np.empty(o.size, np.int64)
        pos[o] = np.arange(o.size)               # sorted position of each point
        share = self.light_sampler is not None  # (a one-point cluster shares with itself)
        multi = np.flatnonzero(cl.size >= (1 if share else 2))
        singles = cl.rep[cl.size < (1 if share else 2)]   # the points of one-point clusters
        st["clusters"] += int(multi.size)
        st["singletons"] += int(singles.size)
        st["clustered_points"] += int(cl.size[multi].sum())
        local = np.full(cl.size.size, -1, np.int64)   # cluster -> its common cut
        local[multi] = np.arange(multi.size)
        self.common_cut_of = local[cl.cluster[o]]
        self.common_cuts = {}
        self._pairs = {}                         # kind -> their sibling pairs, CSR
        # results of the points searched here (singletons; representatives if exact)
        n = pts.count
        self._done = np.zeros(n, bool)
        self._result = {"radiance": dr.zeros(mi.Color3f, n), "bound": dr.zeros(mi.Float, n),
                        "cut_size": dr.zeros(mi.UInt32, n), "rays": dr.zeros(mi.UInt32, n),
                        "nodes": dr.zeros(mi.UInt32, n)}
        parts = {k: ([], []) for k in s.trees}
        self._rep_total = np.zeros(multi.size)   # the total a member's coarsening expects
        rep_limited = np.zeros(multi.size, bool)  # the common cut at (or near) the cap
        near_cap = int(np.ceil(NEAR_CAP * s.max_cut_size))
        exact = self.exact_common_cuts
        roots = np.concatenate([cl.rep[multi], singles]) if exact else cl.rep[multi]
        for a in range(0, roots.size, self.batch_points):
            r = roots[a:a + self.batch_points]
            m = multi[a:a + self.batch_points]   # the clusters of the representatives in r
            policy = None
            if not exact:
                probe = pts.take(u32(cl.far[m])) if self.opts.adjust_visibility else None
                cell = None
                if self.opts.adjust_geometry:
                    lo, hi = self.grid.cell_bounds(cl.cell[m])
                    cell = (vec3(mi.Point3f, lo), vec3(mi.Point3f, hi))
                policy = CommonCutAdjustments(s, probe, cell)
            # (the cuts of the representatives only, the first m.size points of r)
            res = self.run(pts.take(u32(r)), keep_cuts=int(m.size), policy=policy,
                           threshold_scale=self.opts.common_cut_relax, final_check=exact)
            self._rep_total[a:a + m.size] = np.asarray(res.radiance_mean())[:m.size]
            rep_limited[a:a + m.size] = (np.asarray(res.limited)[:m.size] |
                                         (np.asarray(res.cut_size)[:m.size] >= near_cap))
            if exact and not share:
                self._put(pos[r], res)
                self._rep_share(res, m.size, r.size)
            else:
                st["rep_nodes"] += res.counters["nodes_evaluated"]
                st["rep_rays"] += res.counters["shadow_rays"]   # (0 for stochastic cuts)
            for k, e in res.cuts.items():   # the representatives' cuts
                if not e.count:
                    continue
                rp, nd = e.point, e.node
                if not res.depth_first:   # (the wavefront's cuts)
                    o2 = np.lexsort((self._preorder(k)[np.asarray(nd, np.int64)],
                                     np.asarray(rp, np.int64)))
                    rp, nd = dr.gather(mi.UInt32, rp, u32(o2)), dr.gather(mi.UInt32, nd, u32(o2))
                parts[k][0].append(rp + dr.opaque(mi.UInt32, a))
                parts[k][1].append(nd)
        if not exact:
            for a in range(0, singles.size, self.batch_points):
                r = singles[a:a + self.batch_points]
                res = self.run(pts.take(u32(r)))
                self._put(pos[r], res)
                self._rep_share(res, 0, r.size)
        if not share:
            self._done[pos[roots if exact else singles]] = True
            self._search_limited_clusters(sorted_pts, np.flatnonzero(rep_limited))
        self._shared = {}
        for k, (rp, nd) in parts.items():
            if rp:
                self.common_cuts[k], self._pairs[k], self._shared[k] = \
                    self._csr(k, concat(rp), concat(nd), multi.size)
        dr.sync_thread()
        st["time_common_cuts_s"] += time.perf_counter() - t0
        return sorted_pts

    def _search_limited_clusters(self, sorted_pts: ShadingPoints, limited: np.ndarray) -> None:
        """The members of the clusters whose common cut stopped at (or near:
        :data:`NEAR_CAP`) ``max_cut_size`` (``limited``: their indices) search from the
        roots, as in ``none``: from a common
        cut that holds the whole budget a member could refine nothing, and its cut would be
        the one the representative's bounds chose (a point behind a hidden lamp, whose
        light reaches it through nodes the representative left coarse, came out 100x too
        dark). Counted as members (``members_from_roots``)."""
        st = self.stats
        if not limited.size:
            return
        todo = np.flatnonzero(~self._done & np.isin(self.common_cut_of, limited))
        st["limited_clusters"] += int(limited.size)
        st["members_from_roots"] += int(todo.size)
        for a in range(0, todo.size, self.batch_points):
            r = todo[a:a + self.batch_points]
            res = self.run(sorted_pts.take(u32(r)))
            self._put(r, res)
            st["member_nodes"] += res.counters["nodes_evaluated"]
            st["member_rays"] += res.counters["shadow_rays"]
        self._done[todo] = True

    def _csr(self, kind: str, rp, nd, n_clusters: int) -> tuple:
        """The common cuts of one kind as CSR arrays from their entries (cluster ``rp``,
        node ``nd``; per cluster in depth-first order: two siblings of a cut are adjacent):
        offsets per cluster on the host, the nodes on the device; their sibling pairs
        (the candidates of :meth:`_coarsen`) likewise: per pair, the position of the left
        sibling in its cluster's cut, and the parent; and the cuts as the loop engine
        reads them (a :class:`~lightcuts_mi.cutsearch.SharedStart`'s ``(offsets, nodes,
        merge)``, all on the device)."""
        def offsets(index) -> np.ndarray:   # (on the host: a device histogram's expanded
            # reduction takes the cluster count as a literal, a new kernel per frame)
            count = np.bincount(np.asarray(index, np.int64), minlength=n_clusters)
            return np.concatenate([[0], np.cumsum(count)])

        dr.eval(rp, nd)
        off = offsets(rp)
        n = dr.width(nd)
        no_pairs = (np.zeros(n_clusters + 1, np.int64), dr.zeros(mi.UInt32, 0),
                    dr.zeros(mi.UInt32, 0))
        merge = dr.full(mi.UInt32, NO_MERGE, n)
        if n < 2:
            return (off, nd), no_pairs, (u32(off), nd, merge)
        tree = self.search.trees[kind]
        i = dr.arange(mi.UInt32, n - 1)
        n0, n1 = dr.gather(mi.UInt32, nd, i), dr.gather(mi.UInt32, nd, i + 1)
        par = dr.gather(mi.UInt32, tree.parent, n0)   # (the root's is itself: never a pair)
        pair = (dr.gather(mi.UInt32, rp, i) == dr.gather(mi.UInt32, rp, i + 1)) & \
            (par == dr.gather(mi.UInt32, tree.parent, n1)) & \
            (dr.gather(mi.UInt32, tree.left, par) == n0) & (n0 != n1)
        at = dr.compress(pair)
        if not dr.width(at):
            return (off, nd), no_pairs, (u32(off), nd, merge)
        prp = dr.gather(mi.UInt32, rp, at)
        pos = at - dr.gather(mi.UInt32, u32(off[:-1]), prp)
        out = (offsets(prp), pos, dr.gather(mi.UInt32, par, at))
        dr.scatter(merge, out[2], at)
        dr.eval(out[1:], merge)
        return (off, nd), out, (u32(off), nd, merge)

    def _preorder(self, kind: str) -> np.ndarray:
        if kind not in self._pre:
            self._pre[kind] = self.search.trees[kind].host.preorder()
        return self._pre[kind]

    def _put(self, positions: np.ndarray, res) -> None:
        idx = u32(positions)
        for f, v in self._result.items():
            scatter(v, getattr(res, f), idx)
        dr.eval(self._result)

    def _rep_share(self, res, n_reps: int, n: int) -> None:
        """Split the nodes and rays of a root search (representatives first, then
        singletons) between the two statistics."""
        st = self.stats
        nodes, rays = np.asarray(res.nodes, np.int64), np.asarray(res.rays, np.int64)
        st["rep_nodes"] += int(nodes[:n_reps].sum())
        st["rep_rays"] += int(rays[:n_reps].sum())
        st["singleton_nodes"] += int(nodes[n_reps:n].sum())
        st["singleton_rays"] += int(rays[n_reps:n].sum())

    def shared_start(self, cuts: np.ndarray, mpts: ShadingPoints) -> tuple:
        """The start of a batch of members ``mpts`` on the loop engine: their common cuts
        (``cuts``, as in :meth:`start_cuts`) read in place, coarsened by the loop as they
        are loaded (the rule of :meth:`_coarsen`; not with ``coarsen_start_cuts=false``).
        Returns a :class:`~lightcuts_mi.cutsearch.SharedStart` and no point data."""
        for off, _ in self.common_cuts.values():
            self.stats["nodes_saved"] += max(int((off[cuts + 1] - off[cuts]).sum())
                                             - mpts.count, 0)
        expect = from_numpy(mi.Float, self._rep_total[cuts].astype(np.float32)) \
            if self.opts.coarsen else None
        return SharedStart(u32(cuts), self._shared, expect), None

    def start_cuts(self, cuts: np.ndarray, mpts: ShadingPoints, coarsen: bool = True,
                   count: bool = True):
        """Start entries of a batch of members ``mpts``: the common cut of each one
        (``cuts``: their indices into :attr:`common_cuts`, their :attr:`common_cut_of`),
        coarsened where the member's own bounds allow (:meth:`_coarsen`; not with
        ``coarsen=False`` or ``coarsen_start_cuts=false``). Returns them (kind -> (point,
        node): the member's rank in ``mpts`` and the node of each entry) and the members'
        point data if the coarsening made it. ``count``: add to the statistics
        (``nodes_saved``, ``coarsened_nodes``)."""
        s = self.search
        local = cuts
        start = {}
        coarsen &= self.opts.coarsen
        pdata = s.point_data(mpts) if coarsen else None
        for kind in s.trees:
            off, nodes = self.common_cuts[kind]   # every common cut covers every tree
            rank, node, first = expand_csr(off, nodes, local)
            if coarsen:
                rank, node = self._coarsen(kind, pdata, local, rank, node, first, count)
            start[kind] = (rank, node)
            # a search from the roots evaluates 2C - 1 nodes to reach a C-node cut
            if count:
                self.stats["nodes_saved"] += max(dr.width(rank) - mpts.count, 0)
        return start, pdata

    def _member_parts(self, cuts: np.ndarray) -> list:
        """Consecutive slices of a batch's members (of common cuts ``cuts``) whose common
        cuts hold about :attr:`MEMBER_START_ENTRIES` entries together (at most that and one
        member's more); none for no members."""
        if not cuts.size:
            return []
        n = np.zeros(cuts.size, np.int64)
        for off, _ in self.common_cuts.values():
            n += off[cuts + 1] - off[cuts]
        ends = np.cumsum(n)
        cut = np.searchsorted(ends, np.arange(1, int(ends[-1]) // self.MEMBER_START_ENTRIES + 1)
                              * self.MEMBER_START_ENTRIES, side="right")
        bounds = np.unique(np.concatenate([[0], cut, [cuts.size]]))
        return [slice(int(b0), int(b1)) for b0, b1 in zip(bounds[:-1], bounds[1:]) if b1 > b0]

    def _coarsen(self, kind: str, pdata: dict, local, rank, node, first, count=True):
        """A member's start cut, coarsened before any ray is traced: two sibling nodes of
        its common cut whose parent's bound at the member is within the threshold of the
        representative's total (the member's guess of its own) are replaced by the
        parent. A common cut is often finer than a member needs (a representative nearer
        a light refines what a member farther away does not). One level: the rounds of a
        multi-level merge cost more than the rays they save (measured). A wrong guess costs
        no accuracy, and no ray: the member refines the parent again, and the child that
        shares the parent's representative reuses its visibility; but it costs a
        refinement step, and on the loop engine the merges cost more time than they save
        (``coarsen_start_cuts`` is off by default: docs/results.md)."""
        poff, pos, parent = self._pairs[kind]
        prank, ppos, _, ppar = expand_csr(poff, pos, local, parent)
        if not dr.width(prank):
            return rank, node
        tree = self.search.trees[kind]
        expect = from_numpy(mi.Float, self._rep_total[local].astype(np.float32))
        eps = dr.opaque(mi.Float, self.search.error_threshold)
        ok = self.search.bound(tree, pdata, prank, ppar) <= eps * dr.gather(mi.Float, expect, prank)
        m = dr.compress(ok)
        if not dr.width(m):
            return rank, node
        at = dr.gather(mi.UInt32, u32(first), dr.gather(mi.UInt32, prank, m)) + \
            dr.gather(mi.UInt32, ppos, m)        # the left sibling's entry
        node = mi.UInt32(node)
        scatter(node, dr.gather(mi.UInt32, ppar, m), at)
        keep = dr.full(mi.Bool, True, dr.width(node))
        scatter(keep, False, at + 1)
        idx = dr.compress(keep)
        out = dr.gather(mi.UInt32, rank, idx), dr.gather(mi.UInt32, node, idx)
        dr.eval(out)
        if count:
            self.stats["coarsened_nodes"] += dr.width(m)
        return out

    def _shade(self, pts: ShadingPoints) -> CutResult:
        """Results for the next batch of the sorted points: the members' searches from
        their common cuts; the points searched in :meth:`order` are copied."""
        s, st = self.search, self.stats
        a = self._cursor
        self._cursor += pts.count
        base = index_range(a, pts.count)
        out = {f: dr.gather(type(v), v, base) for f, v in self._result.items()}
        todo = np.flatnonzero(~self._done[a:a + pts.count])
        if self.light_sampler is not None:   # every point estimated from its cluster's cut
            start, _ = self.start_cuts(self.common_cut_of[a:a + pts.count], pts,
                                       coarsen=False)
            st["shared_cut_entries"] = st.get("shared_cut_entries", 0) + \
                sum(dr.width(p) for p, _ in start.values())
            return self.estimate(pts, start)
        cuts = self.common_cut_of[a:a + pts.count][todo]
        shared = s.engine == "loop"   # (the common cuts read in place: one search a batch)
        parts = ([slice(0, todo.size)] if todo.size else []) if shared else \
            self._member_parts(cuts)
        for part in parts:
            mpts = pts.take(u32(todo[part]))
            start, pdata = self.shared_start(cuts[part], mpts) if shared else \
                self.start_cuts(cuts[part], mpts)
            res = self.run_from(mpts, start, pdata=pdata)
            st["members_searched_again"] += res.counters["searched_again"]
            st["member_searches"] += 1
            st["member_nodes"] += res.counters["nodes_evaluated"]
            st["member_rays"] += res.counters["shadow_rays"]
            st["coarsened_nodes"] += res.counters.get("start_coarsened", 0)
            idx = u32(todo[part])
            for f in out:
                scatter(out[f], getattr(res, f), idx)
            # over-cut events, counted on every OVER_CUT_STRIDE-th member (a parent bound
            # per start entry costs as much as the members' own bounds) and scaled, of
            # the start cut each member loaded (shared: made again for those members)
            sample = np.arange(0, mpts.count, self.OVER_CUT_STRIDE)
            total = dr.gather(mi.Float, res.radiance_mean(), u32(sample))
            if shared:
                sub_pts = mpts.take(u32(sample))
                sub = self.start_cuts(cuts[part][sample], sub_pts, count=False)[0]
                ov = np.asarray(over_cut(s, sub_pts, sub, total))
            else:
                sub = {k: _select_points(p_, n_, sample, mpts.count)
                       for k, (p_, n_) in start.items()}
                ov = np.asarray(over_cut(s, mpts, sub, res.radiance_mean()))[sample]
            st["over_cut_events"] += int((ov > 0).sum()) * self.OVER_CUT_STRIDE
            st["over_cut_nodes"] += int(ov.sum()) * self.OVER_CUT_STRIDE
            st["over_cut_sampled_points"] += int(sample.size)
        dr.eval(out)
        return CutResult(out["radiance"], out["bound"], out["cut_size"], out["rays"], out["nodes"])
