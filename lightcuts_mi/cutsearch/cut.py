"""The data of a cut search: a light tree on the device (:class:`DeviceTree`), a cut's
entries (:class:`Entries`: one lane per (point, node)), a search's per-point result
(:class:`CutResult`) and its counters (:data:`COUNTERS`), and the padded per-point
accumulators both engines sum into."""
from __future__ import annotations

from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from ..arrays import concat, from_numpy, mean_rgb, u32, vec3
from ..lighttree import LightTree
from ..vpls import PointLights


@dataclass
class DeviceTree:
    """A :class:`~lightcuts_mi.lighttree.LightTree` as Dr.Jit arrays, with its lights."""

    kind: str
    lights: PointLights
    n_lights: int
    root: int
    bmin: "mi.Vector3f"
    bmax: "mi.Vector3f"
    axis: "mi.Vector3f"
    cos_half: "mi.Float"
    intensity: "mi.Color3f"
    rep: "mi.UInt32"
    left: "mi.UInt32"
    right: "mi.UInt32"
    parent: "mi.UInt32"   #: the root's parent is itself
    clamp: "mi.Float"
    host: LightTree = None
    #: every node's depth-first position and its subtree's node count: node n holds
    #: node m iff ``pre[n] <= pre[m] < pre[n] + span[n]`` (which cut node holds a light)
    pre: "mi.UInt32" = None
    span: "mi.UInt32" = None

    @classmethod
    def from_host(cls, tree: LightTree, lights: PointLights) -> "DeviceTree":
        v3 = lambda a, T=mi.Vector3f: vec3(T, a)  # noqa: E731
        u = lambda a: u32(np.where(a < 0, 0, a))  # noqa: E731
        clamp = np.where(np.isfinite(tree.clamp), tree.clamp, np.float32(3.0e38))
        return cls(tree.kind, lights, tree.n_lights, tree.root, v3(tree.bmin), v3(tree.bmax),
                   v3(tree.axis), from_numpy(mi.Float, tree.cos_half), v3(tree.intensity, mi.Color3f),
                   u(tree.rep), u(tree.left), u(tree.right),
                   u32(np.where(tree.parent < 0, tree.root, tree.parent)),
                   from_numpy(mi.Float, clamp), tree, u32(tree.preorder()),
                   u32(tree.subtree_sizes()))

    def holds(self, node, pre_m, active=True) -> "mi.Bool":
        """Whether ``node`` is (or is above) the node at depth-first position ``pre_m``."""
        pre_n = dr.gather(mi.UInt32, self.pre, node, active)
        return mi.Bool(active) & (pre_m >= pre_n) & \
            (pre_m < pre_n + dr.gather(mi.UInt32, self.span, node, active))


@dataclass
class Entries:
    """Cut entries of one light kind (one lane per (point, node))."""

    point: "mi.UInt32"
    node: "mi.UInt32"
    mgv: "mi.Color3f"     #: M * G * V of the node's representative at the point
    est: "mi.Color3f"     #: mgv * I_node
    err: "mi.Float"       #: error bound (mean RGB), 0 for leaves
    vis: "mi.Bool"        #: the representative is visible (unoccluded and M*G > 0)
    state: dict = field(default_factory=dict)   #: the policy's per-entry arrays

    @property
    def count(self) -> int:
        return dr.width(self.point)

    def arrays(self) -> tuple:
        return (self.point, self.node, self.mgv, self.est, self.err, self.vis,
                *self.state.values())

    def take(self, idx) -> "Entries":
        g = lambda v: dr.gather(type(v), v, idx)  # noqa: E731
        return Entries(g(self.point), g(self.node), g(self.mgv), g(self.est), g(self.err),
                       g(self.vis), {k: g(v) for k, v in self.state.items()})


#: :attr:`SharedStart.cuts`' ``merge`` value of an entry that starts no sibling pair
NO_MERGE = 0xFFFFFFFF


@dataclass
class SharedStart:
    """Start cuts that groups of points share (a spatial cluster's common cut), read by
    the loop engine where they are, with no (point, node) entry per point: per kind, the
    cuts as CSR rows on the device, ``(offsets, nodes, merge)`` (``offsets``: rows + 1;
    a row's nodes in depth-first order; ``merge``: per entry, the parent of the sibling
    pair it is the left node of, else :data:`NO_MERGE`), and per point its ``row``.

    With ``expect`` (per point, the total it expects: its representative's), a lane
    loads a pair's parent in place of the pair where the parent's bound at the point is
    within the threshold of ``expect``: the start cut coarsened, before any ray."""

    row: "mi.UInt32"
    cuts: dict
    expect: "mi.Float" = None

    def take(self, idx) -> "SharedStart":
        """The start of the points ``idx``."""
        g = lambda v: None if v is None else dr.gather(type(v), v, idx)  # noqa: E731
        return SharedStart(g(self.row), self.cuts, g(self.expect))


@dataclass
class CutResult:
    """Per-point results of a search, plus the final cuts when asked for."""

    radiance: "mi.Color3f"
    bound: "mi.Float"         #: sum of the final cut's error bounds (mean RGB)
    cut_size: "mi.UInt32"
    rays: "mi.UInt32"
    nodes: "mi.UInt32"
    cuts: dict = field(default_factory=dict)   #: kind -> Entries (final cut) if keep_cuts
    #: the search's counters (:data:`COUNTERS`; ``unbounded_points``: BSDF name -> points)
    counters: dict = field(default_factory=dict)
    #: the cuts' entries are in ascending order of point, then of the node's depth-first
    #: position (the loop engine's; the wavefront's are in no order)
    depth_first: bool = False
    #: per point: the cut stopped at ``max_cut_size`` before the rule was met (and was
    #: not summed exactly instead, :meth:`~.search.CutSearch._exact_unbounded`)
    limited: "mi.Bool" = None

    @classmethod
    def empty(cls, counters: dict) -> "CutResult":
        """The result of a search over no points."""
        z = dr.zeros(mi.UInt32, 0)
        return cls(dr.zeros(mi.Color3f, 0), dr.zeros(mi.Float, 0), z, z, z, counters=counters,
                   limited=dr.zeros(mi.Bool, 0))

    def radiance_mean(self) -> "mi.Float":
        """The per-point total the threshold is relative to (mean of RGB)."""
        return mean_rgb(self.radiance)


#: what a search counts: nodes evaluated (a representative's M G V and the bound), shadow
#: rays traced, children that reused their parent's visibility, wavefront steps, points
#: whose cut reached the size cap before every node met the threshold (limited), and of
#: those the points of a BSDF without a bound, summed exactly (exact)
COUNTERS = ("nodes_evaluated", "shadow_rays", "shadow_rays_reused", "steps",
            "limited_points", "exact_points")


def new_counters() -> dict:
    """Zeroed search counters (:data:`COUNTERS`, ``unbounded_points`` per BSDF name)."""
    return {**dict.fromkeys(COUNTERS, 0), "unbounded_points": {}}


def fold(total: dict, part: dict, settings: tuple = ()) -> dict:
    """Add the numbers of ``part`` into ``total`` (nested dicts too; other values, and the
    keys in ``settings``: the last one's); returns ``total``."""
    for k, v in part.items():
        if k in settings:
            total[k] = v
        elif isinstance(v, dict):
            fold(total.setdefault(k, {}), v, settings)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and \
                isinstance(total.get(k, 0), (int, float)):
            total[k] = total.get(k, 0) + v
        else:
            total[k] = v
    return total



def accumulator_width(n: int) -> int:
    """Width of per-point accumulators for n points: the next power of two, at least 4096.

    Dr.Jit's LLVM ``scatter_reduce`` (expanded per thread) bakes the target's width into
    the kernel, so accumulators as wide as the batch would give every batch size (the
    number of clusters, the last batch) its own kernels, recompiled in every render;
    padded widths leave a handful of kernels that the cache keeps."""
    return max(1 << 12, 1 << max(int(n) - 1, 0).bit_length())


def unpad(n: int, *accumulators) -> tuple:
    """The first n lanes of padded accumulators (:func:`accumulator_width`), evaluated;
    double-precision sums come back in single precision."""
    first = dr.arange(mi.UInt32, n)
    single = {mi.Float64: mi.Float, mi.Color3d: mi.Color3f}   # double-precision sums
    out = tuple(single.get(type(a), type(a))(dr.gather(type(a), a, first)) for a in accumulators)
    dr.eval(*out)
    return out



def concat_entries(parts: list):
    """One Entries from a list of them (None if empty)."""
    parts = [p for p in parts if p.count]
    if not parts:
        return None
    if len(parts) == 1:
        return parts[0]
    cat = lambda f: concat([getattr(p, f) for p in parts])  # noqa: E731
    out = Entries(cat("point"), cat("node"), cat("mgv"), cat("est"), cat("err"), cat("vis"),
                  {k: concat([p.state[k] for p in parts]) for k in parts[0].state})
    dr.eval(*out.arrays())
    return out

