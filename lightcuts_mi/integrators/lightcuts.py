"""The ``lightcuts`` integrator: Lightcuts (Walter et al. 2005) over the scene's VPLs.

The VPLs (the same as the ``vpl`` integrator's for the same parameters) are clustered in
one light tree per kind (:mod:`lightcuts_mi.lighttree`); every shading point gets a cut
whose nodes' error bounds are below ``error_threshold`` times its total estimate
(:mod:`lightcuts_mi.cutsearch`). The ``coherence`` parameter selects how the searches
share work (:mod:`lightcuts_mi.coherence`). The ``estimator`` is Walter's bounded estimate
or stochastic lightcuts; by default (``auto``) the bounded one at one sample per pixel and
the stochastic one at several, where every bounded sample would pay a full cut for an
error that does not fall (:meth:`LightcutsIntegrator.ran_by`).

XML parameters:

<parameters>

After a render, ``integrator.stats`` holds the ``vpl`` statistics plus ``tree_build_s``,
``avg_cut_size``, ``max_cut_size_seen``, ``nodes_evaluated``, ``shadow_rays``,
``shadow_rays_reused``, ``wavefront_steps``, ``cut_limited_points``, ``unbounded_bsdfs``,
``unbounded_points`` (shading points per BSDF lobe without an error bound),
``exact_points`` (those of them whose cut reached ``max_cut_size``: summed exactly over all
VPLs instead, so that no point is left with an unbounded error) and
the times per phase; with ``spatial``, ``stats["spatial"]``: grid, clusters, points per
cluster, nodes and rays of the representatives (common cuts), the singletons and the
members, nodes saved against searches from
the roots, over-cut events and nodes, and the common cuts' time; with ``reconstruction`` /
``sharing``, ``stats["reconstruction"]`` / ``stats["sharing"]``: blocks (by size), fallback
blocks, corner samples and their rays, interior / fallback points and their rays;
reconstruction: interpolated, dropped, evaluated and below-cut nodes, shadow rays saved;
sharing: shared-cut nodes and nodes saved against searches from the roots.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from .. import coherence
from ..coherence import ImageCoherenceOptions, SpatialOptions
from ..coherence.base import PassContext
from ..cutsearch import LOOP_MAX_CUT, CutSearch, DeviceTree, fold, new_counters
from ..lighttree import build_light_tree, widen_leaves
from ..pathloop import PathLoop
from ..shading import RayClock, ShadingPoints
from ..estimators import ESTIMATORS
from ..stochastic import (EMITTER_LEAF_SIZE, ENV_LEAVES, NO_LEAF, emitter_boxes,
                           emitter_lights)
from ..arrays import u32
from ..vpls import SOURCE_DIRECT, VPLSet
from ..props import Param, Schema
from ..vpls import VPL_PARAMS
from .base import RENDER_PARAMS, ManyLightIntegrator


#: default max_cut_size per error_bound: the sum of bounds takes larger cuts (measured:
#: ~2700 nodes on Veach's scene with 9K VPLs, where 1000 left 96% of the points capped)
MAX_CUT = {"node": 1000, "total": 4000}

SCHEMA = Schema(
    Param("coherence", str, "none", coherence.doc(), choices=coherence.MODES),
    coherence.PARAMS,
    Param("cut_engine", str, "loop", "every mode (bounded): ``loop``, "
          "one Dr.Jit loop per point with its cut in a max-heap by bound, spatial members "
          "starting from their common cut, reconstruction pixels from their block's meet "
          "cut (:mod:`lightcuts_mi.cutsearch.loop`); "
          "``wavefront``, the search as kernels over (point, node) entries (reconstruction "
          "settles the meet cut's nodes on the loop, their children's too on the wavefront). "
          "Spatial's adjustments, renders with ``time_rays`` (the loop's rays are inside "
          "its kernel) and ``max_cut_size`` above 8192 use the wavefront; "
          "``stats[\"cut_engine\"]`` says which ran",
          choices=CutSearch.ENGINES),
    Param("error_threshold", float, 0.02, "relative error bound per node (Walter's 2%); 0 "
          "gives the exact VPL sum", minimum=0.0),
    Param("error_bound", str, "node", "``node``: Walter's rule, every node's bound within "
          "``error_threshold`` of the point's total (the pixel's error is not bounded by it: "
          "bounds add up); ``total``: refine until the *sum* of the cut's bounds is within "
          "``error_threshold`` of the total, a per-pixel guarantee (more nodes); not with "
          "``reconstruction``", choices=tuple(CutSearch.ERROR_BOUNDS)),
    Param("max_cut_size", int, lambda v: MAX_CUT[v["error_bound"]], "largest cut per shading "
          "point; a point that reaches it before every node meets the threshold is counted "
          "(``cut_limited_points``) and, above 10% of the points, a warning says to raise it",
          minimum=1, default_text='1000 (4000 with ``error_bound="total"``)'),
    Param("estimator", str, "auto", "``bounded``: Walter's lightcut estimate (each cut "
          "node's representative); ``stochastic``: stochastic lightcuts (Yuksel 2019), one "
          "light drawn below each node of a cut of at most ``cut_size`` nodes by importance "
          "(:mod:`lightcuts_mi.stochastic`): unbiased, so passes converge; with ``spatial``, "
          "a cluster's common cut is every member's cut as it is; with ``sharing``, the cut "
          "of the point nearest an image block's centre (``block_size`` pixels: the "
          "real-time paper's tiles); not with ``reconstruction``; ``auto``: per render, "
          "``stochastic`` when it takes more than one sample per pixel with ``coherence`` "
          "``none`` and ``error_bound`` ``node`` (the bounded estimate's error does not fall "
          "with samples, and each costs a full cut: docs/results.md, the default for several "
          "samples per pixel) or with ``indirect=\"paths\"``, ``bounded`` otherwise; "
          "``stats[\"estimator\"]`` says which ran", choices=("auto",) + tuple(ESTIMATORS)),
    Param("stochastic_engine", str, "loop", "stochastic with coherence ``none``: ``loop``, "
          "every camera sample's whole path (camera ray, cut, lights, BSDF directions, "
          "Russian roulette) one symbolic loop, one kernel per camera pass "
          "(:mod:`lightcuts_mi.pathloop`); ``wavefront``, kernels per path vertex and light "
          "kind (:class:`~lightcuts_mi.stochastic.LightSampler`). ``error_bound=\"total\"``, "
          "``aovs`` and ``time_rays`` use the wavefront; ``stats[\"stochastic_engine\"]`` says "
          "which ran", choices=("loop", "wavefront")),
    Param("cut_size", int, 1, "stochastic: largest cut per point (the lights sampled, and "
          "shadow rays, per point); 1 (a light drawn from the whole tree by importance) gave "
          "the least error at equal time on the bulbs, the mixed-size street and the Room "
          "(docs/results.md, the cut_size sweep); larger cuts lower the noise of direct "
          "light per camera sample at the cost of a light sample each", minimum=1),
    Param("emitter_leaves", bool, True, "stochastic: the direct VPLs of an area "
          "emitter (box diagonal at most ``emitter_leaf_size`` of the scene's) are one tree "
          "leaf that stands "
          "for the emitter, which samples its own direction when drawn "
          "(``sample_direction``, as ``path`` does): direct light converges to the emitters' "
          "own integral without the near-field 1/d^2 of point lights; within one box "
          "diagonal of an emitter sampled by area (not a sphere), half its directions are "
          "the BSDF's (one-sample MIS), which bounds the near field's weight"),
    Param("emitter_leaf_size", float, EMITTER_LEAF_SIZE, "stochastic with "
          "``emitter_leaves``: the largest area emitter that is a leaf, its box diagonal "
          "over the scene's; 1: every area emitter, the lights then the same in every pass "
          "(a larger emitter keeps its VPLs: its importance local, but drawn again in "
          "every pass with ``fresh_vpls``, with its light tree)",
          minimum=0.0),
    Param("env_leaves", bool, True, "stochastic: each environment emitter is one tree leaf "
          "(16 without ``mis``, each for 1/16 of it) in place of its ``env_vpls`` VPLs, which "
          "samples its own importance map when drawn (with ``emitter_leaves``, an "
          "environment-lit scene's lights are then the same in every pass)"),
    Param("mis", bool, True, "stochastic: every shading point also draws one BSDF "
          "direction; an emitter it hits that a tree leaf stands for (``emitter_leaves``, "
          "``env_leaves``) counts with the MIS weight against the cut's probability of "
          "drawing that leaf, and the leaf's own samples with theirs (as ``path`` combines "
          "emitter and BSDF sampling); with ``indirect=\"paths\"`` the direction also "
          "continues the path"),
    Param("mis_heuristic", str, "balance", "stochastic with ``mis``: the MIS weights, "
          "``balance`` or ``power`` (Veach's heuristics)", choices=("balance", "power")),
    Param("rr_depth", int, 5, "with ``indirect=\"paths\"``: the depth from which Russian "
          "roulette ends paths (as ``path``'s)", minimum=1),
    VPL_PARAMS, RENDER_PARAMS,
    Param("indirect", str,
          lambda v: "paths" if v["estimator"] == "stochastic" and v["indirect_vpls"] <= 0
          else "vpls",
          "``vpls``: indirect light from the indirect VPLs (instant radiosity, "
          "``indirect_vpls``, clamped); ``paths`` (stochastic): path-traced indirect light, "
          "every path vertex lit by one light per tree drawn from its root and by its BSDF "
          "direction (MIS), Russian roulette as ``path``, up to ``max_depth`` (-1: until "
          "Russian roulette ends them): unbiased, it converges to ``path``'s image",
          choices=("vpls", "paths"), default_text='``paths`` with ``estimator="stochastic"`` '
          '(unless ``indirect_vpls`` > 0 is given), else ``vpls``'),
    Param("time_rays", bool, False, "profiling: time the shadow rays alone (statistic "
          "``time_rays_s``, the ray-tracing share of the render); it splits the evaluation "
          "kernels, so the render is a little slower"),
    Param("aovs", bool, False, "per-pixel cut size, shadow rays and nodes evaluated (means "
          "over the pixel's samples) as film channels ``cut_size``, ``shadow_rays``, "
          "``nodes`` after the RGB ones (``mi.render`` returns them, as with Mitsuba's "
          "``aov`` integrator), and as images in ``integrator.aov_images``"),
)
__doc__ = __doc__.replace("<parameters>", SCHEMA.table())


class LightcutsIntegrator(ManyLightIntegrator):
    __doc__ = __doc__
    PLUGIN_NAME = "lightcuts"
    #: share of points at max_cut_size above which a render warns (points on an area light's
    #: own plane reach it by design: 1-3% of the Cornell box's and the Room's points)
    LIMITED_WARN = 0.10
    SCHEMA = SCHEMA
    MAX_CUT = MAX_CUT
    #: the film channels of ``aovs=true`` (per pixel, means over its samples)
    AOVS = ("cut_size", "shadow_rays", "nodes")

    def __init__(self, props: "mi.Properties"):
        super().__init__(props)
        v = self.params
        self.coherence = v["coherence"]
        self.cut_engine = v["cut_engine"]
        self.error_threshold = v["error_threshold"]
        self.error_bound = v["error_bound"]
        self.max_cut_size = v["max_cut_size"]
        self.keep_aovs = v["aovs"]
        #: the ``estimator`` parameter as given (``auto``: resolved per render, :meth:`ran_by`)
        self.estimator_param = v["estimator"]
        #: the estimator's name: the parameter's value; with ``auto``, the one-sample
        #: estimator (``bounded``, ``stochastic`` with ``indirect="paths"``)
        self.estimator = v["estimator"] if v["estimator"] != "auto" else \
            "stochastic" if v["indirect"] == "paths" else "bounded"
        self._props = mi.Properties(props)   #: (the stochastic twin's, with auto)
        self._twin = None   #: with auto, the stochastic integrator of several-sample renders
        #: what the estimator decides (:class:`~lightcuts_mi.estimators.EstimatorSpec`)
        self.estimator_spec = ESTIMATORS[self.estimator]
        self.cut_size = v["cut_size"]
        self.emitter_leaves = v["emitter_leaves"]
        self.env_leaves = v["env_leaves"]
        self.emitter_leaf_size = v["emitter_leaf_size"]
        self.mis, self.mis_heuristic = v["mis"], v["mis_heuristic"]
        self.indirect, self.rr_depth = v["indirect"], v["rr_depth"]
        if self.indirect == "paths":
            if not self.estimator_spec.samples_lights:
                raise ValueError("parameter 'indirect': 'paths' needs "
                                 "estimator='stochastic' (the bounded estimator's indirect "
                                 "light is its indirect VPLs); use indirect='vpls'")
            if self.vpl_options.indirect_vpls > 0:
                raise ValueError("parameter 'indirect_vpls': with indirect='paths' the "
                                 "indirect light is path traced; set indirect_vpls=0 or use "
                                 "indirect='vpls'")
        self.time_rays = v["time_rays"]
        #: the engine of the stochastic estimate (``stochastic_engine``, where it applies)
        self.stochastic_engine = v["stochastic_engine"] if (
            self.estimator_spec.samples_lights and self.coherence == "none"
            and self.error_bound == "node" and not self.time_rays and not v["aovs"]) \
            else "wavefront"
        self._loop_stats: list = []   #: the path loop's statistics of the pass (end_pass)
        self._ray_clock = None     #: a RayClock per render with time_rays (begin_render)
        #: the coherence mode (checked against the estimator and the error bound)
        self.mode = coherence.mode(self.coherence, self.estimator, self.error_bound)
        self.spatial_options = SpatialOptions.from_values(v)   #: coherence "spatial"'s
        #: the image-block modes' ("sharing", "reconstruction")
        self.image_options = ImageCoherenceOptions.from_values(v)
        self.trees: dict = {}
        self.standins: dict = {}   #: kind -> each light's share of the emitter it stands for
        self.near_mis = False     #: some emitter leaf's emitter is sampled by area
        #: kind -> UInt32 table, emitter id -> the tree light that stands for it (mis)
        self.leaf_of_emitter: dict = {}
        self.aov_images: dict = {}

    # ---------------------------------------------------------------- trees
    def _prepare_lights(self, scene, vpls: VPLSet) -> None:
        self.trees = {}
        self.standins = {}
        self.near_mis = False
        self.leaf_of_emitter = {}
        mis = self.estimator_spec.samples_lights and self.mis
        for kind, lights in vpls.lights.items():
            leaves = np.zeros(0)
            if kind in self.estimator_spec.leaf_kinds(self.params):
                boxes = emitter_boxes(self.scene_emitters(scene), vpls.scene_diag, kind,
                                      1 if mis else ENV_LEAVES, self.emitter_leaf_size)
                lights, leaves, lo, hi, standin = emitter_lights(lights, boxes)
            h = lights.numpy()
            tree = build_light_tree(kind, h["p"], h["n"], h["intensity"], h["clamp"],
                                    scene_diag=vpls.scene_diag,
                                    seed=self.vpl_options.for_pass(self._pass).vpl_seed)
            if leaves.size:
                tree = widen_leaves(tree, leaves, lo, hi)
                self.standins[kind] = standin
                # (the emitter-leaf sample's BSDF share near emitters sampled by area)
                emitter = np.asarray(lights.emitter, np.int64)[leaves]
                self.near_mis |= kind == "oriented" and \
                    bool(self.scene_emitters(scene).by_area[emitter].any())
                if mis:
                    self.leaf_of_emitter[kind] = _leaf_table(scene, emitter, leaves)
            self.trees[kind] = DeviceTree.from_host(tree, lights)
        self.pass_independent = not self.vpl_options.fresh_vpls or all(
            self._seedless(scene, k, t.lights) for k, t in self.trees.items())
        self.materials = self.material_table(scene)

    # ---------------------------------------------------------------- auto
    def ran_by(self, scene: "mi.Scene", sensor=0, spp: int = 0) -> "LightcutsIntegrator":
        """The integrator that renders ``spp`` samples per pixel (0: the sensor's sampler's):
        this one, or with ``estimator="auto"`` at several samples (``coherence`` ``none``,
        ``error_bound`` ``node``), its stochastic twin (the same parameters, made once)."""
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        if spp == 0:
            spp = sensor.sampler().sample_count()
        if self.estimator_param != "auto" or self.estimator == "stochastic" or spp <= 1 \
                or self.coherence != "none" or self.error_bound != "node":
            return self
        if self._twin is None:
            props = mi.Properties(self._props)
            props["estimator"] = "stochastic"
            self._twin = LightcutsIntegrator(props)
        self._twin.progress = self.progress
        return self._twin

    def _adopt(self, ran: "LightcutsIntegrator | None") -> None:
        """Take what a render by the twin ``ran`` leaves to be read: its statistics,
        per-pixel images and AOV state (the base class's ``render`` develops with them)
        and its lights (:attr:`last_vpls`, :attr:`light_times`); None: this one rendered.
        (This one is never stored: a reference to itself would make Dr.Jit's traversal of
        the integrator's attributes recurse.)"""
        self._last_ran = ran
        if ran is not None:
            self.stats, self.aov_images = ran.stats, ran.aov_images
            self._aov, self._shape = ran._aov, ran._shape   # (develop's AOVs: aov_values)

    @property
    def last_vpls(self):
        ran = getattr(self, "_last_ran", None)
        return super().last_vpls if ran is None else ran.last_vpls

    @property
    def light_times(self) -> tuple:
        ran = getattr(self, "_last_ran", None)
        return super().light_times if ran is None else ran.light_times

    def render_part(self, scene, sensor=0, seed: int = 0, spp: int = 0, passes=None,
                    tile=None):
        ran = self.ran_by(scene, sensor, spp)
        if ran is self:
            self._adopt(None)
            return super().render_part(scene, sensor, seed, spp, passes, tile)
        sums = ran.render_part(scene, sensor, seed, spp, passes, tile)
        self._adopt(ran)
        return sums

    def prime_lights(self, scene, sensor=0) -> None:
        ran = self.ran_by(scene, sensor)
        if ran is self:
            return super().prime_lights(scene, sensor)
        ran.prime_lights(scene, sensor)

    def share_vpls(self, other) -> None:
        """Use ``other``'s VPLs, and its light trees and material table if it is a
        ``lightcuts`` integrator too (the same VPL and estimator parameters)."""
        super().share_vpls(other)
        if isinstance(other, LightcutsIntegrator):
            self.trees, self.materials = other.trees, other.materials

    def indirect_by_vpls(self) -> bool:
        return self.indirect == "vpls"

    @property
    def pointwise(self) -> bool:
        return self.mode.pointwise

    def _seedless(self, scene, kind: str, lights) -> bool:
        """Whether every light of a tree is the same in every pass: a leaf that stands for
        its emitter (drawn by the emitter itself: the VPLs only placed it, in pass 0), or
        a point, spot or directional emitter's (no random number)."""
        em = self.scene_emitters(scene)
        standin = self.standins.get(kind)
        seedless = np.isin(em.kind[np.asarray(lights.emitter, np.int64)], ("point", "directional"))
        if standin is not None:
            seedless |= np.asarray(standin) > 0
        return bool(np.all(seedless & (np.asarray(lights.source) == SOURCE_DIRECT)))

    # --------------------------------------------------------------- shading
    def points_per_batch(self, vpls: VPLSet) -> int:
        # The frozen cut entries (~40 bytes each) dominate the memory: even if every point
        # of a batch reached max_cut_size in every tree, 2^27 entries are ~5 GB. Stochastic
        # cuts are small (cut_size): larger batches, fewer kernels (each kernel that calls
        # the emitters pays their tracing)
        worst = self.estimator_spec.cut_cap(self.params) * max(1, len(vpls.lights))
        return int(np.clip((self.batch_size * 64) // worst, 1024,
                           1 << self.estimator_spec.max_batch_log2))

    def begin_shading(self, scene, vpls, cam) -> None:
        # (stochastic: small cuts chosen without shadow rays; the light sampler traces its own)
        spec = self.estimator_spec
        self.search = CutSearch(scene, self.trees, self.materials, self.error_threshold,
                                spec.cut_cap(self.params), self.error_bound,
                                visibility=spec.search_traces_rays,
                                engine=self.search_engine(), ray_clock=self._ray_clock)
        light_sampler = spec.light_sampler(self.search, scene, self)
        # the light sampler's random key: the render's seed and the pass of each point (the
        # group's first pass plus the point's sample: see LightSampler.estimate)
        key = ((int(self._render_seed) * 0x9E3779B1) & 0xFFFFFFFF, int(self._group_start))
        batch = self.points_per_batch(vpls)
        covered = np.unique(np.concatenate([np.asarray(p.pixel) for p in cam.points])).size \
            if cam.points else 0
        # (several passes: the image modes' corners are the pixel centres' samples, whose
        # cuts every pass shares while its lights are the same)
        centres = (lambda: self.centre_points(scene)) if self._render_spp > 1 else None
        ctx = PassContext(self.search, scene, light_sampler, key, batch, cam.width, cam.height,
                          covered, self.spatial_options, self.image_options, centres,
                          self.render_cache)
        self.strategy = self.mode.strategy(self.estimator, ctx)

    def search_engine(self) -> str:
        """The cut search's engine (``stats["cut_engine"]``): ``cut_engine`` where the mode
        searches on it (every bounded one) with the estimator's shadow rays, without
        ``time_rays`` (the loop's rays are inside its kernel) and within the loop's heap
        (:data:`~lightcuts_mi.cutsearch.LOOP_MAX_CUT`); the wavefront otherwise."""
        if self.mode.loop_engine and self.estimator_spec.search_traces_rays and \
                self._ray_clock is None and \
                self.estimator_spec.cut_cap(self.params) <= LOOP_MAX_CUT:
            return self.cut_engine
        return "wavefront"

    def camera_group(self, pixels: int, spp: int) -> int:
        # (the path loop estimates in the camera pass: lights that change per pass, one
        # camera pass each)
        if self.stochastic_engine == "loop" and not self.pass_independent:
            return 1
        return super().camera_group(pixels, spp)

    def trace_camera(self, scene, sensor, seed, spp, tile, first_pass):
        if self.stochastic_engine != "loop":
            return super().trace_camera(scene, sensor, seed, spp, tile, first_pass)
        spec = self.estimator_spec
        search = CutSearch(scene, self.trees, self.materials, self.error_threshold,
                           spec.cut_cap(self.params), self.error_bound, visibility=False)
        loop = PathLoop(spec.light_sampler(search, scene, self), self.cut_size,
                        self.error_threshold, self.max_depth, self.max_delta_depth,
                        self.hide_emitters, self.indirect == "paths", self.rr_depth,
                        self.near_mirrors(scene))
        cam, stats = loop.render(sensor, seed, spp, tile, first_pass)
        cam.shaded = stats["camera_vertices"]
        self._loop_stats.append(stats)
        return cam

    def begin_render(self, width: int, height: int, spp: int) -> None:
        self._cut_sum = 0
        self._cut_max = 0
        self._points = 0
        self._aov = {k: dr.zeros(mi.Float, width * height) for k in self.AOVS} \
            if self.keep_aovs else None
        self._shape = (height, width, spp)
        self._counters = new_counters()   # the passes' search counters, summed
        self._ray_clock = RayClock() if self.time_rays else None
        self._strategy_stats = {}

    def end_pass(self) -> None:
        fold(self._counters, self.strategy.counters)
        for st in self._loop_stats:   # (the path loop's camera pass)
            self._counters["shadow_rays"] += st["shadow_rays"]
            # (every tree's root, then two children per node refined)
            self._counters["nodes_evaluated"] += \
                2 * st["cut_nodes"] - len(self.trees) * st["camera_vertices"]
            self._cut_sum += st["cut_nodes"]
            self._points += st["camera_vertices"]
            self._cut_max = max(self._cut_max, st["max_cut"])
        self._loop_stats = []
        fold(self._strategy_stats, self.strategy.stats, settings=("grid_k",))

    def prepare_points(self, pts: ShadingPoints) -> ShadingPoints:
        return self.strategy.order(pts)

    def shade_points(self, scene, vpls: VPLSet, pts: ShadingPoints) -> "mi.Color3f":
        res = self.strategy.shade(pts)
        self._record(pts, res)
        return res.radiance

    def aov_names(self) -> list:
        return list(self.AOVS) if self.keep_aovs else []

    def aov_values(self, width: int, height: int) -> list:
        spp = self._shape[2]
        return [self._aov[k] / spp for k in self.AOVS] if self._aov is not None else []

    def _record(self, pts: ShadingPoints, res) -> None:
        self._cut_sum += int(dr.sum(res.cut_size)[0])
        self._cut_max = max(self._cut_max, int(dr.max(res.cut_size)[0]))
        self._points += pts.count
        if self._aov is not None:
            for k, v in zip(self.AOVS, (res.cut_size, res.rays, res.nodes)):
                dr.scatter_reduce(dr.ReduceOp.Add, self._aov[k], mi.Float(v), pts.pixel)
            dr.eval(self._aov)

    def end_shading(self) -> None:
        c = self._counters
        self.stats.update({
            "coherence": self.coherence,
            "error_threshold": self.error_threshold,
            "error_bound": self.error_bound,
            "max_cut_size": self.max_cut_size,
            "tree_build_s": self._time_prep,
            "avg_cut_size": self._cut_sum / max(self._points, 1),
            "max_cut_size_seen": self._cut_max,
            "nodes_evaluated": c["nodes_evaluated"],
            "shadow_rays": c["shadow_rays"],
            "shadow_rays_reused": c["shadow_rays_reused"],
            "estimator": self.estimator,
            "indirect": self.indirect,
            "mis": bool(self.estimator_spec.samples_lights and self.mis),
            "cut_engine": self.search.engine,
            "stochastic_engine": self.stochastic_engine if self.estimator_spec.samples_lights
            else None,
            "wavefront_steps": c["steps"],
            "cut_limited_points": c["limited_points"],
            "unbounded_bsdfs": sorted(set(getattr(self.materials, "unbounded", []) or [])),
            "unbounded_points": c["unbounded_points"],
            "exact_points": c["exact_points"],
        })
        if self._ray_clock is not None:
            self.stats["time_rays_s"] = self._ray_clock.seconds
        if c.get("loop_lane_slots"):   # (the loop engine's active lanes over all)
            self.stats["loop_lane_utilization"] = c["loop_lane_iterations"] / c["loop_lane_slots"]
            self.stats["loop_packet_utilization"] = \
                c["loop_lane_iterations"] / c["loop_packet_slots"]
        if self._strategy_stats:   # (none has no statistics of its own)
            self.stats[self.coherence] = self.strategy.summary(dict(self._strategy_stats))
        if c["unbounded_points"] and self.estimator_spec.guarantees_error:
            import warnings

            seen = ", ".join(f"{name} ({n:,} points)" for name, n in
                             sorted(c["unbounded_points"].items()))
            warnings.warn(f"lightcuts: no error bound is known for the BSDF(s) {seen}: their "
                          "points are refined down to single lights, and the "
                          f"{c['exact_points']:,} whose cut reached max_cut_size="
                          f"{self.max_cut_size} are summed exactly over all VPLs (as slow as "
                          "the vpl integrator there)")
        limited = (c["limited_points"] - c["exact_points"]) / max(self._points, 1)
        if limited > self.LIMITED_WARN and self.estimator_spec.guarantees_error:
            import warnings

            warnings.warn(f"lightcuts: {c['limited_points'] - c['exact_points']:,} of "
                          f"{self._points:,} shading points "
                          f"({limited:.1%}) reached max_cut_size={self.max_cut_size} before their "
                          f"cut met error_threshold={self.error_threshold}: their error is not "
                          "bounded by the threshold there; raise max_cut_size")
        h, w, spp = self._shape
        px = max(w * h, 1)
        self.stats["shadow_rays_per_pixel"] = self.stats["shadow_rays"] / px
        self.stats["nodes_per_pixel"] = c["nodes_evaluated"] / px
        if self._aov is not None:
            self.aov_images = {k: np.array(v).reshape(h, w) / spp for k, v in self._aov.items()}


def _leaf_table(scene: "mi.Scene", emitter: np.ndarray, leaves: np.ndarray) -> "mi.UInt32":
    """Emitter id (``dr.reinterpret_array(UInt32, EmitterPtr)``, what a ray's hit gives)
    -> the tree light that stands for it (``NO_LEAF`` for the other ids); ``emitter``: the
    index into ``scene.emitters()`` of each leaf of ``leaves``."""
    ids = np.asarray(dr.reinterpret_array(mi.UInt32, scene.emitters_dr()), np.int64)
    table = np.full(int(ids.max()) + 1 if ids.size else 1, NO_LEAF, np.uint32)
    table[ids[emitter]] = leaves
    return u32(table)


mi.register_integrator("lightcuts", lambda props: LightcutsIntegrator(props))
