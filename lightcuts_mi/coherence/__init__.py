"""Coherence modes: how the cut searches of a pass's shading points share work, each a
strategy over the cut search (:class:`~lightcuts_mi.cutsearch.CutSearch`).

====================  =======================================================================
module                what
====================  =======================================================================
:mod:`.base`          the strategy protocol (``order``, then ``shade`` in slices) and
                      ``none``: every cut searched from the tree roots
:mod:`.spatial`       ``spatial``: grid clusters of shading points whose members start from
                      their representative's cut, the *common cut* (the seed's method)
:mod:`.image_blocks`  image blocks, what ``sharing`` and ``reconstruction`` share
:mod:`.sharing`       ``sharing``: a block's points start from the cuts of its corners
:mod:`.reconstruction` ``reconstruction``: Walter et al.'s reconstruction cuts
====================  =======================================================================

:data:`REGISTRY` is the one list of the modes: name -> :class:`CoherenceMode` (its
strategy per estimator, its parameters, the error bounds it accepts). The integrator's
schema, its dispatch and its checks, the command line and the benchmarks read it; a new
mode is one module and one entry here.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

from ..props import Schema
from .options import IMAGE_PARAMS, SPATIAL_PARAMS, ImageCoherenceOptions, SpatialOptions


@dataclass(frozen=True)
class CoherenceMode:
    """One coherence mode: what the docs say of it, and the strategy that runs it for each
    estimator it accepts: ``"module:Class.factory"`` in this package, a function of the
    pass (:class:`~.base.PassContext`), imported when first used (the schema and the
    command line read the registry before a Mitsuba variant is set)."""

    name: str
    doc: str                                   #: one sentence, for the parameter table
    strategies: dict                           #: estimator -> "module:Class.factory"
    params: tuple = ()                         #: the XML parameters it reads
    error_bounds: tuple = ("node", "total")    #: the ``error_bound`` values it accepts
    #: its searches (from the roots or from start cuts, with kept cuts or not) may run as
    #: one loop per point (``cut_engine``); a search with a policy (the common cuts'
    #: adjustments) runs on the wavefront anyway
    loop_engine: bool = False
    #: a point's estimate depends on that point alone, never on the points shaded with it:
    #: the passes of a camera pass may be shaded together (pass-independent lights), and a
    #: frame split into tiles is the same image; the other modes share work between the
    #: points of a pass, so each pass is shaded alone and tile edges bound their clusters
    pointwise: bool = False

    @property
    def estimators(self) -> tuple:
        return tuple(self.strategies)

    def strategy(self, estimator: str, ctx):
        """The strategy of a camera pass (``ctx``: its :class:`~.base.PassContext`)."""
        module, attr = self.strategies[estimator].split(":")
        obj = importlib.import_module(f"{__name__}.{module}")
        for part in attr.split("."):
            obj = getattr(obj, part)
        return obj(ctx)


#: name -> mode, in the order the docs list them
REGISTRY: dict[str, CoherenceMode] = {m.name: m for m in (
    CoherenceMode("none", "original lightcuts, every cut searched from the tree roots",
                  {"bounded": "base:CoherenceStrategy.for_pass",
                   "stochastic": "base:CoherenceStrategy.for_pass"}, loop_engine=True,
                  pointwise=True),
    CoherenceMode("spatial", "grid-clustered common cuts (:mod:`lightcuts_mi.coherence.spatial`)",
                  {"bounded": "spatial:SpatialCoherence.for_pass",
                   "stochastic": "spatial:SpatialCoherence.for_pass"},
                  tuple(SPATIAL_PARAMS.names()), loop_engine=True),
    CoherenceMode("reconstruction", "Walter 2005 reconstruction cuts "
                  "(:mod:`lightcuts_mi.coherence.reconstruction`)",
                  {"bounded": "reconstruction:ReconstructionCoherence.for_pass"},
                  ("block_size", "min_block", "normal_deg"), error_bounds=("node",),
                  loop_engine=True),
    CoherenceMode("sharing", "image-space cut sharing (:mod:`lightcuts_mi.coherence.sharing`; "
                  "stochastic: the cut of the point nearest each block's centre)",
                  {"bounded": "sharing:CutSharingCoherence.for_pass",
                   "stochastic": "spatial:SpatialCoherence.for_blocks"},
                  ("block_size", "min_block"), loop_engine=True),
)}

#: the modes' names
MODES = tuple(REGISTRY)
#: the XML parameters of every mode (each once)
PARAMS = Schema(SPATIAL_PARAMS, IMAGE_PARAMS)


def mode(name: str, estimator: str = "bounded", error_bound: str = "node") -> CoherenceMode:
    """The mode ``name``, checked against the estimator and the error bound: a ValueError
    naming the parameter and what is accepted otherwise."""
    if name not in REGISTRY:
        raise ValueError(f"parameter 'coherence': unknown value {name!r}; accepted: "
                         + ", ".join(MODES))
    m = REGISTRY[name]
    if estimator not in m.strategies:
        ok = ", ".join(n for n, o in REGISTRY.items() if estimator in o.strategies)
        raise ValueError(f"parameter 'coherence': {name!r} is not available with "
                         f"estimator={estimator!r}; accepted: {ok}")
    if error_bound not in m.error_bounds:
        ok = ", ".join(n for n, o in REGISTRY.items() if error_bound in o.error_bounds)
        raise ValueError(f"parameter 'error_bound': {error_bound!r} is not available with "
                         f"coherence={name!r}; use coherence {ok}")
    return m


def doc() -> str:
    """The ``coherence`` parameter's text: every mode, one sentence each."""
    return "; ".join(f"``{m.name}``: {m.doc}" for m in REGISTRY.values())


#: names of the modules' classes and functions, importable from here (loaded when asked for)
_LAZY = {"CoherenceStrategy": "base", "PassContext": "base", "SpatialCoherence": "spatial",
         "Grid": "spatial", "Clusters": "spatial", "cluster_points": "spatial",
         "footprints": "spatial", "material_ids": "spatial",
         "CutSharingCoherence": "sharing", "ReconstructionCoherence": "reconstruction"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CoherenceMode", "REGISTRY", "MODES", "PARAMS", "mode", "doc", "SpatialOptions",
           "ImageCoherenceOptions", *_LAZY]
