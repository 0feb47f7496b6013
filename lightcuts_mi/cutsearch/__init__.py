"""The lightcut search: for each shading point, a cut through the light trees (a set of
nodes covering every light once) whose every node's error bound is within
``error_threshold`` of the point's estimate.

For a shading point x and a cut C the radiance estimate is ``sum_C M_j G_j V_j I_C`` (j:
the cluster's representative) and the error of a node is bounded by ``M_up G_up I_C``
(V_up = 1, :mod:`lightcuts_mi.bounds`). Starting from the roots (or a given start cut:
a spatial cluster's common cut), every node whose bound exceeds the threshold is replaced
by its two children, until none does or the cut has ``max_cut_size`` nodes. Leaves are
exact.

==================  ======================================================================
module              what
==================  ======================================================================
:mod:`.rule`        the stopping rule, once: the cutoff, the total rule, the size cap
:mod:`.cut`         the data: the tree on the device, a cut's entries, a search's result
                    and counters
:mod:`.search`      :class:`CutSearch`: the shared pieces (point data, bounds, the
                    evaluation of entries) and the search on its engine;
                    :class:`SearchPolicy`, what a coherence mode changes
:mod:`.wavefront`   the engine of kernels over (point, node) entries: policies, timed rays
:mod:`.loop`        the engine of one loop over the points, each lane's cut in a heap in
                    local memory; its refinement step serves the path loop's cuts too
==================  ======================================================================

The integrator chooses the engine (``cut_engine``) when it makes the search, and reports
it in ``stats["cut_engine"]``; a search with a policy runs on the wavefront.
"""
from .cut import (COUNTERS, NO_MERGE, CutResult, DeviceTree, Entries, SharedStart,
                  accumulator_width, concat_entries, fold, new_counters, unpad)
from .loop import (LOOP_MAX_CUT, heap_push, heap_replace_top, heap_sum, loop_work_units,
                   put_children, split_top)
from .rule import ERROR_BOUNDS, MIN_SCALE, cutoff, lane_rule, lowered_scale
from .search import CutSearch, SearchPolicy, over_cut, unbounded_names

__all__ = ["COUNTERS", "NO_MERGE", "CutResult", "DeviceTree", "Entries", "SharedStart", "accumulator_width",
           "concat_entries", "fold", "new_counters", "unpad", "LOOP_MAX_CUT", "heap_push",
           "heap_replace_top", "heap_sum", "loop_work_units", "put_children", "split_top",
           "ERROR_BOUNDS", "MIN_SCALE", "cutoff", "lane_rule", "lowered_scale", "CutSearch",
           "SearchPolicy", "over_cut", "unbounded_names"]
