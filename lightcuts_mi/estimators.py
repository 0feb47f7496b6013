"""The estimators of the ``lightcuts`` integrator (``estimator``): what each decides about a
render, as one protocol the integrator and the coherence modes ask, never test by name.

=====================  ===================================  =================================
                       ``bounded`` (Walter et al. 2005)     ``stochastic`` (Yuksel 2019)
=====================  ===================================  =================================
lights                 the VPLs                             small area emitters and the
                                                            environment become leaves that
                                                            sample themselves
                                                            (``emitter_leaves``,
                                                            ``env_leaves``)
the cut search         traces a shadow ray per node (its    traces none: its cuts are
                       representative's visibility)         chosen by bounds alone
cut size cap           ``max_cut_size``                     ``cut_size``
the estimate           the cut's representatives, from the  one light drawn below each cut
                       search itself                        node, its own shadow ray
                                                            (:class:`~lightcuts_mi.
                                                            stochastic.LightSampler`)
error guarantee        the node bound (warnings where it    none: unbiased instead
                       cannot hold)
=====================  ===================================  =================================

The names: an *estimator* is the parameter's value, a name (``integrator.estimator``, the
keys of :data:`ESTIMATORS`, ``CoherenceMode.strategies``); its :class:`EstimatorSpec` is
what it decides (``integrator.estimator_spec``); the *light sampler*
(:class:`~lightcuts_mi.stochastic.LightSampler`, made per pass by
:meth:`EstimatorSpec.light_sampler`; ``PassContext.light_sampler``,
``CoherenceStrategy.light_sampler``) draws the stochastic estimate's lights, None for
``bounded``.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EstimatorSpec:
    """What one estimator (the ``estimator`` parameter's value, :attr:`name`) decides (see
    the module docstring)."""

    name: str
    #: the cut search traces the representatives' shadow rays (their visibility)
    search_traces_rays: bool
    #: the parameter that caps a point's cut
    cut_cap_param: str
    #: log2 of the most shading points per batch (small cuts: larger batches, fewer kernels)
    max_batch_log2: int
    #: whether the render warns of points that the error bound does not hold for
    #: (unbounded BSDFs, cuts at the cap)
    guarantees_error: bool

    @property
    def samples_lights(self) -> bool:
        """Whether it draws lights below the cut nodes (and then MIS with BSDF directions
        and path-traced indirect light apply)."""
        return not self.search_traces_rays

    def cut_cap(self, values: dict) -> int:
        """The most nodes of a point's cut, from the integrator's parameter values."""
        return int(values[self.cut_cap_param])

    def leaf_kinds(self, values: dict) -> tuple:
        """The light kinds whose emitters become leaves that sample themselves."""
        if not self.samples_lights:
            return ()
        return tuple(k for k, p in (("oriented", "emitter_leaves"),
                                    ("directional", "env_leaves")) if values[p])

    def light_sampler(self, search, scene, integrator) -> object | None:
        """What draws the estimate below each cut node in a pass: None for ``bounded`` (the
        search's own estimate), else a :class:`~lightcuts_mi.stochastic.LightSampler` of
        the pass's trees (``integrator``: its leaves, MIS and path settings)."""
        if self.search_traces_rays:
            return None
        from .stochastic import LightSampler

        i = integrator
        return LightSampler(search, scene, i.standins, i.near_mis, i.leaf_of_emitter,
                            i.mis_heuristic, i.max_depth if i.indirect == "paths" else 0,
                            i.rr_depth)


#: estimator name (the ``estimator`` parameter's value) -> its spec
ESTIMATORS = {
    "bounded": EstimatorSpec("bounded", search_traces_rays=True,
                             cut_cap_param="max_cut_size", max_batch_log2=16,
                             guarantees_error=True),
    "stochastic": EstimatorSpec("stochastic", search_traces_rays=False,
                                cut_cap_param="cut_size", max_batch_log2=18,
                                guarantees_error=False),
}
