"""The multi-pass wavefront skeleton shared by the many-light integrators.

``render()`` runs: VPL generation (once per scene and VPL parameters, cached on the
integrator), the camera pass (:mod:`lightcuts_mi.shading`), then the subclass's
``shade_points()`` over batches of shading points, and renders through the sensor's film as
Mitsuba's own integrators do: the samples are splatted with the film's reconstruction filter
(:class:`~lightcuts_mi.shading.Splat`, float64 sums: the same seed gives the same image),
the crop window is honoured, the sums go into one of the film's image blocks with their
weights (and the AOV channels of :meth:`aov_names`) and ``film.develop()`` gives the tensor
``mi.render`` returns.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi

from .. import require_jit_variant
from ..bounds import MaterialTable, build_material_table, near_mirror
from ..props import Param, Schema
from ..shading import ShadingPoints, accumulate, camera_pass
from ..vpls import VPL_PARAMS, SceneEmitters, VPLOptions, VPLSet, generate_vpls

#: the camera-side and working-memory parameters of every many-light integrator
RENDER_PARAMS = Schema(
    Param("max_delta_depth", int, 6, "delta (mirror/glass) bounces followed from the camera "
          "to the first non-delta surface", minimum=0),
    Param("near_mirror_alpha", float, 0.05, "a BSDF side made only of microfacet lobes no "
          "rougher than this (``roughconductor``, ``roughdielectric``) is followed from the "
          "camera like a delta lobe, with its BSDF sample's weight, instead of lit by the "
          "lights: its reflected lobe (about 2 alpha radians wide) is narrower than the "
          "spacing of an environment's VPLs; 0: never (point and spot lights' highlights "
          "in such a mirror are lost when it is followed)", minimum=0.0),
    Param("hide_emitters", bool, False, "hide the emitters seen directly, as ``path``'s: "
          "camera rays go on through area emitters to the surfaces behind them, and the "
          "environment seen directly is left out (emitters seen in mirrors and through "
          "glass stay)"),
    Param("max_depth", int, -1, "the longest light path, as ``path``'s ``max_depth`` (-1: "
          "unbounded, 2: direct light only, 1: emitters only); the camera's delta bounces "
          "count"),
    Param("batch_size", int, 1 << 21, "working-set budget per kernel launch ((point, VPL) "
          "pairs, cut entries): lower it to save memory", minimum=1024),
)


def _now() -> float:
    """Wall-clock time after the queued kernels finished (they run asynchronously)."""
    dr.sync_thread()
    return time.perf_counter()


@dataclass
class FilmSums:
    """A render's (or a part's) filtered float64 sums before the film develops them: RGB
    (flat, 3 per pixel), the filter weights and the alpha per pixel, over ``width x
    height`` pixels plus ``border`` pixels each side (a tile's splats past its edges)."""

    image: "mi.Float64"
    weights: "mi.Float64"
    alpha: "mi.Float64"
    width: int
    height: int
    border: int = 0


class ManyLightIntegrator(mi.SamplingIntegrator):
    """Base class: VPLs + camera pass + batched shading. Subclasses implement
    :meth:`shade_points` and may add statistics to ``self.stats``."""

    #: camera samples traced in one camera pass at most (its points then split into passes)
    CAMERA_SAMPLES = 1 << 22

    #: the XML parameters (subclasses: their own schema, these included)
    SCHEMA = Schema(VPL_PARAMS, RENDER_PARAMS)

    def __init__(self, props: "mi.Properties"):
        require_jit_variant()
        super().__init__(props)
        #: every XML parameter's value (read once, checked, by :attr:`SCHEMA`)
        self.params = self.SCHEMA.read(props)
        self.max_depth = self.params["max_depth"]
        if self.max_depth == 0 or self.max_depth < -1:
            raise ValueError(f"parameter 'max_depth': {self.max_depth} is not accepted; an "
                             "integer >= 1 (2: direct light only, as path's), or -1 for "
                             "unbounded paths")
        #: the VPL options as given (``indirect_vpls`` -1: chosen per image by render())
        self.vpl_options = VPLOptions.from_values(self.params, self.max_depth)
        self.max_delta_depth = self.params["max_delta_depth"]
        self.batch_size = self.params["batch_size"]
        self.hide_emitters = self.params["hide_emitters"]
        self.near_mirror_alpha = self.params["near_mirror_alpha"]
        self._materials = None     #: (id(scene), material table) of the last scene
        self.stats: dict = {}
        self._render_seed, self._pass = 0, 0   #: of the render (pass) being shaded
        #: the first pass of the camera group being shaded (its points' ``sample`` counts
        #: from it: pass = group start + sample)
        self._group_start = 0
        #: set by :meth:`_prepare_lights`: the lights do not depend on the pass (no VPL of
        #: theirs is drawn with the pass's seed), so later passes re-use pass 0's lights and
        #: (:attr:`pointwise`) a camera group's samples are shaded together, in the same
        #: kernels
        self.pass_independent = False
        #: what the passes of a render part share (:meth:`render_part` empties it), the
        #: render's passes and its sensor
        self.render_cache, self._render_spp, self._sensor = {}, 1, None
        self._vpl_cache = None
        self._time_gen = self._time_prep = 0.0   # (light_times)
        self._primed = None     #: (id(scene), options) whose pass 0 lights are known
        self._render_vpls = self.vpl_options   #: of the render (auto resolved: render())
        self._rendering = False
        self._emitters = None   #: (id(scene), SceneEmitters) of the last scene
        #: optional ``callable(phase: str, done: int, total: int)``, told of the progress of
        #: the phases (the command line draws a progress bar with it on a terminal)
        self.progress = None

    # ------------------------------------------------------------------ VPLs
    def scene_emitters(self, scene: "mi.Scene") -> SceneEmitters:
        """The scene's emitters as VPL generation reads them, once per scene (kept while
        the scene is the same)."""
        if self._emitters is None or self._emitters[0] != id(scene):
            self._emitters = (id(scene), SceneEmitters.of(scene))
        return self._emitters[1]

    def vpls(self, scene: "mi.Scene", p: int = 0) -> VPLSet:
        """The scene's VPLs of pass ``p`` (:meth:`VPLOptions.for_pass`; pass 0's when the
        lights are :attr:`pass_independent`); the last set made is kept and re-used while
        the scene and parameters stay the same (renders of one pass, ``fresh_vpls`` off,
        pass-independent lights)."""
        if not self._rendering:   # (outside a render: the image of the scene's sensor)
            self._resolve_vpls(scene.sensors()[0])
        opts = self._render_vpls.for_pass(0 if self.pass_independent else p)
        key = (id(scene), tuple(vars(opts).items()))
        self._time_gen = self._time_prep = 0.0
        if self._vpl_cache is None or self._vpl_cache[0] != key:
            t0 = _now()
            self._vpl_cache = (key, generate_vpls(scene, opts, self.scene_emitters(scene)))
            t1 = _now()
            self._prepare_lights(scene, self._vpl_cache[1])
            self._time_gen, self._time_prep = t1 - t0, _now() - t1
        return self._vpl_cache[1]

    @property
    def last_vpls(self) -> VPLSet | None:
        """The VPL set made last (None before any)."""
        return None if self._vpl_cache is None else self._vpl_cache[1]

    @property
    def light_times(self) -> tuple:
        """Seconds the last :meth:`vpls` spent making the VPLs and preparing them (the
        light trees); 0 when it re-used its last set."""
        return self._time_gen, self._time_prep

    def share_vpls(self, other: "ManyLightIntegrator") -> None:
        """Use ``other``'s VPLs (made with the same VPL parameters, for the same scene) as
        long as they fit: benchmarks compare integrators on the very same lights."""
        self._vpl_cache = other._vpl_cache

    @property
    def pointwise(self) -> bool:
        """Whether a point's estimate depends on that point alone (not on the points shaded
        with it): then the passes of a camera pass are shaded together when the lights are
        :attr:`pass_independent`. Either way a pass's image is the same whatever passes are
        traced or rendered with it."""
        return True

    def _prepare_lights(self, scene: "mi.Scene", vpls: VPLSet) -> None:
        """Hook for per-VPL-set preprocessing (light trees)."""

    def indirect_by_vpls(self) -> bool:
        """Whether the indirect light (``max_depth``) comes from indirect VPLs (the
        ``indirect_vpls=-1`` default then chooses their number)."""
        return True

    def _resolve_vpls(self, sensor: "mi.Sensor") -> None:
        """The render's VPL options (``indirect_vpls=-1`` chosen for the film's crop
        window: every part of a frame, a tile too, has the frame's VPLs)."""
        size = sensor.film().crop_size()
        self._render_vpls = self.vpl_options.resolved(int(size[0] * size[1])) \
            if self.indirect_by_vpls() else VPLOptions(**dict(vars(self.vpl_options),
                                                          indirect_vpls=0))

    def prime_lights(self, scene: "mi.Scene", sensor=0) -> None:
        """Make pass 0's lights (and so :attr:`pass_independent`) known, as the first pass
        of a whole render does: a part of a render that starts later (a farm's task) then
        shades with the same lights and trees as the whole render."""
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        self._resolve_vpls(sensor)
        if self._primed != self._prime_key(scene):
            self._pass = 0
            self.vpls(scene, 0)
            self._primed = self._prime_key(scene)

    def _prime_key(self, scene) -> tuple:
        return id(scene), tuple(vars(self._render_vpls).items())

    # ---------------------------------------------------------------- render
    def render(self, scene: "mi.Scene", sensor=0, seed: int = 0, spp: int = 0,
               develop: bool = True, evaluate: bool = True) -> "mi.TensorXf":
        """Render in passes of one sample per pixel (:meth:`render_part` of every pass) and
        develop the film."""
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        sums = self.render_part(scene, sensor, seed, spp)
        if not develop:   # (as Mitsuba's: the film holds the samples, develop() gives them)
            self.put_block(sensor.film(), sums)
            return mi.TensorXf()
        return self.develop(sensor.film(), sums)

    def render_part(self, scene: "mi.Scene", sensor=0, seed: int = 0, spp: int = 0,
                    passes: tuple[int, int] | None = None, tile=None) -> "FilmSums":
        """The float64 sums of passes ``passes = (p0, p1)`` (default: all ``spp``) over
        ``tile = (x, y, width, height)`` of the film's crop window (default: all of it),
        not developed: the sums of parts add up to a render's (:mod:`lightcuts_mi.farm`).
        Each pass has one sample per pixel, with its own VPLs and light trees with
        ``fresh_vpls``. The camera rays of up to ``CAMERA_SAMPLES`` samples are traced in
        one camera pass (its cost is partly per call: Mitsuba's emitter lookup with
        thousands of emitters) and split into the passes: the memory is bounded at any
        spp. Every camera sample is drawn from (seed, pass, pixel of the frame) alone
        (:class:`~lightcuts_mi.shading.CameraRandom`), and so are the estimator's random
        numbers: a pass's sums are the same whatever passes are traced with it, so parts
        split anywhere sum to the whole render's sums (and, for a :attr:`pointwise`
        estimate, tiles too). When the lights are :attr:`pass_independent` and the
        estimate :attr:`pointwise`, the samples of a camera pass are shaded together (the
        kernels that call the scene's emitters and BSDFs, whose tracing is paid per call,
        then run once for all of them)."""
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        if spp == 0:
            spp = sensor.sampler().sample_count()
        p0, p1 = (0, int(spp)) if passes is None else (int(passes[0]), int(passes[1]))
        if not 0 <= p0 < p1:
            raise ValueError(f"passes must be (p0, p1) with 0 <= p0 < p1, got {passes!r}")
        t0 = _now()
        c0 = time.process_time()
        self.stats = {}
        self._render_seed = int(seed)
        self.render_cache, self._render_spp, self._sensor = {}, int(spp), sensor
        report = self.progress or (lambda phase, done, total: None)
        times = dict.fromkeys(("time_vpls_s", "time_prepare_s", "time_camera_s",
                               "time_shading_s"), 0.0)
        n_points = 0
        whole = tuple(int(v) for v in sensor.film().crop_size())
        if tile is not None and tuple(int(v) for v in tile[2:]) != whole:
            self.check_tiles()
        size = whole if tile is None else tile[2:]
        self._resolve_vpls(sensor)
        self._rendering = True
        with dr.suspend_grad():
            if p0 > 0:
                self.prime_lights(scene, sensor)
            for p in range(p0, p1):
                self._pass = p
                report("VPLs and light trees", p - p0, p1 - p0)
                vpls = self.vpls(scene, p)
                if p == 0:
                    self._primed = self._prime_key(scene)
                if p == p0:   # (after the first pass's lights: pass_independent is known)
                    group = self.camera_group(int(size[0] * size[1]), p1 - p0)
                times["time_vpls_s"] += self._time_gen
                times["time_prepare_s"] += self._time_prep
                if (p - p0) % group == 0:
                    report("camera pass", p - p0, p1 - p0)
                    tc = _now()
                    group_cam = self.trace_camera(scene, sensor, seed, min(group, p1 - p),
                                                  tile, p)
                    n_points += group_cam.shaded
                    times["time_camera_s"] += _now() - tc
                    if p == p0:
                        # float64 sums: atomics add a pixel's samples in a different order
                        # from run to run, and float32 sums would differ in their last bits
                        b = group_cam.border
                        n_px = (group_cam.width + 2 * b) * (group_cam.height + 2 * b)
                        image = dr.zeros(mi.Float64, n_px * 3)
                        weights = dr.zeros(mi.Float64, n_px)
                        alpha = dr.zeros(mi.Float64, n_px)
                        splat = group_cam.splat(sensor.film())
                        self.begin_render(group_cam.width, group_cam.height, p1 - p0)
                    weights += group_cam.weights
                    alpha += group_cam.alpha
                    image += group_cam.emitted   # (hide_emitters: seen through delta only)
                together = self.pass_independent and self.pointwise
                if together and (p - p0) % group:
                    continue                 # (shaded with the first pass of its group)
                self._group_start = p - (p - p0) % group
                cam = group_cam if together else group_cam.of_sample((p - p0) % group)
                ts = _now()
                self.begin_shading(scene, vpls, cam)
                n_all = sum(q.count for q in cam.points)
                done = 0
                for pts in cam.points:
                    pts = self.prepare_points(pts)
                    step = max(1, self.points_per_batch(vpls))
                    for start in range(0, pts.count, step):
                        batch = pts.slice(start, start + step)
                        radiance = self.shade_points(scene, vpls, batch)
                        accumulate(image, batch, radiance, splat)
                        dr.eval(image)
                        done += batch.count
                        # shading points, of an estimated total (the passes left have as
                        # many points per pass as this camera pass: exact at the end)
                        left = n_points + (p1 - p) * n_all // cam.spp
                        report("shading", n_points + done, max(left, n_points + done))
                self.end_pass()
                n_points += done
                times["time_shading_s"] += _now() - ts
            dr.eval(image, weights, alpha)
        self.stats.update({
            "integrator": self.PLUGIN_NAME,
            "width": cam.width, "height": cam.height, "spp": p1 - p0,
            "vpls_total": vpls.total,
            "vpls_by_kind": vpls.by_kind(),
            "vpls_by_source": dict(vpls.counts),
            "indirect_clamp_g": vpls.clamp_g,
            "fresh_vpls": bool(self.vpl_options.fresh_vpls),
            "indirect_vpls": int(self._render_vpls.indirect_vpls),
            "indirect_vpls_auto": self.vpl_options.indirect_vpls == -1,
            "indirect_depth": int(self._render_vpls.indirect_depth),
            "max_depth": int(self.max_depth),
            "shading_points": n_points,
            **times,          # VPLs: 0 when re-used from an earlier render; trees (lightcuts)
            "time_total_s": _now() - t0,
            # CPU seconds of all threads: steadier than wall time on a shared machine
            "time_cpu_s": time.process_time() - c0,
        })
        self.end_shading()
        self._rendering = False
        return FilmSums(image, weights, alpha, cam.width, cam.height, cam.border)

    def camera_group(self, pixels: int, spp: int) -> int:
        """The passes traced in one camera pass (memory-bound: ``CAMERA_SAMPLES``)."""
        return int(max(1, min(int(spp), self.CAMERA_SAMPLES // max(pixels, 1))))

    def material_table(self, scene: "mi.Scene") -> MaterialTable:
        """The scene's BSDFs classified (:func:`~lightcuts_mi.bounds.build_material_table`),
        once per scene."""
        if self._materials is None or self._materials[0] != id(scene):
            self._materials = (id(scene), build_material_table(scene))
        return self._materials[1]

    def near_mirrors(self, scene: "mi.Scene"):
        """``mask(si, active)``: the points the camera follows like delta lobes
        (:func:`~lightcuts_mi.bounds.near_mirror`, ``near_mirror_alpha``); None when the
        scene has none."""
        table = self.material_table(scene)
        alpha = self.near_mirror_alpha
        if not any(lb.mirror_alpha <= alpha for lb in table.lobes):
            return None
        a = dr.opaque(mi.Float, alpha)
        return lambda si, active=True: near_mirror(table, si, a, active)

    def trace_camera(self, scene: "mi.Scene", sensor: "mi.Sensor", seed: int, spp: int,
                     tile, first_pass: int) -> "CameraPass":
        """The camera pass of ``spp`` passes from ``first_pass``: its shading points and the
        emitted light it sees (:func:`~lightcuts_mi.shading.camera_pass`)."""
        return camera_pass(scene, sensor, seed, spp, self.max_delta_depth,
                           not self.hide_emitters, self.max_depth, tile, first_pass=first_pass,
                           mirror=self.near_mirrors(scene))

    def centre_points(self, scene: "mi.Scene") -> "ShadingPoints | None":
        """The first shading points of the camera rays through the pixel centres of this
        render's sensor (one per pixel, delta chains followed as a pass's): a function of
        the scene alone, traced once per render part (:attr:`render_cache`); None where no
        ray meets a surface to light."""
        if "centre_points" not in self.render_cache:
            cam = camera_pass(scene, self._sensor, self._render_seed, 1, self.max_delta_depth,
                              not self.hide_emitters, self.max_depth, mirror=self.near_mirrors(scene),
                              centre=True)
            self.render_cache["centre_points"] = cam.points[0] if cam.points else None
        return self.render_cache["centre_points"]

    def check_tiles(self) -> None:
        """Raise ValueError unless a frame split into tiles is this integrator's frame: a
        :attr:`pointwise` estimate only (a tile would end the clusters of a mode that
        shares work between the points of a pass at its edges: another image)."""
        if not self.pointwise:
            raise ValueError(
                f"tiles: coherence {getattr(self, 'coherence', '?')!r} shares work between "
                "the shading points of a pass, and a tile would end its clusters at its "
                "edges (another image than the whole frame's); split the frame by passes "
                "(passes_per_task, the same image bit for bit) or use coherence 'none'")

    def develop(self, film: "mi.Film", sums: FilmSums) -> "mi.TensorXf":
        """The developed film of a render's (or a whole frame's) filtered sums
        (:meth:`put_block`, then ``film.develop()``): what :meth:`render` returns, and what
        the farm's client develops the frame with."""
        self.put_block(film, sums)
        return film.develop()

    def put_block(self, film: "mi.Film", sums: FilmSums) -> None:
        """The filtered sums into one image block of ``film`` (channels: RGB, alpha where
        the film has one, the weight, then the AOVs of the last render), as Mitsuba's
        integrators put theirs. ``sums.alpha``: the filtered coverage
        (:attr:`~lightcuts_mi.shading.CameraPass.alpha`); ``sums.border`` must be 0 (a
        whole crop window)."""
        if sums.border:
            raise ValueError("develop: the sums of a tile (border > 0); add the tiles' sums "
                             "into the frame's first (lightcuts_mi.farm)")
        image, weights, alpha = sums.image, sums.weights, sums.alpha
        width, height = sums.width, sums.height
        aovs = self.aov_names()
        n = film.prepare(aovs)
        base = n - len(aovs)           # R, G, B[, A], W
        if base not in (4, 5):
            raise ValueError(f"film {film.class_name()}: {n} channels with AOVs {aovs}; the "
                             "many-light integrators render to RGB films (hdrfilm with "
                             "pixel_format rgb or rgba)")
        px = dr.arange(mi.UInt32, width * height)
        w = mi.Float(weights)
        chans = [mi.Float(dr.gather(mi.Float64, image, px * 3 + c)) for c in range(3)]
        if base == 5:
            chans.append(mi.Float(alpha))
        chans.append(w)
        for v in self.aov_values(width, height):
            chans.append(mi.Float(v) * w)
        data = dr.zeros(mi.Float, width * height * n)
        for c, v in enumerate(chans):
            dr.scatter(data, v, px * n + c)
        block = mi.ImageBlock(mi.TensorXf(data, shape=(height, width, n)),
                              film.crop_offset(), film.rfilter())
        film.put_block(block)

    def aov_values(self, width: int, height: int) -> list:
        """Per-pixel values (Float, ``width * height``) of the channels of :meth:`aov_names`,
        in that order."""
        return []

    # ------------------------------------------------------- subclass hooks
    def begin_render(self, width: int, height: int, spp: int) -> None:
        """Called once per render, before the first pass (reset counters here)."""

    def begin_shading(self, scene, vpls: VPLSet, cam) -> None:
        """Called once per pass before its batches."""

    def end_pass(self) -> None:
        """Called once per pass after its batches (fold its counters)."""

    def end_shading(self) -> None:
        """Called once per render after the statistics are filled in."""

    def prepare_points(self, pts: ShadingPoints) -> ShadingPoints:
        """Hook: reorder a camera pass's points before batching (e.g. by cluster)."""
        return pts

    def points_per_batch(self, vpls: VPLSet) -> int:
        raise NotImplementedError

    def shade_points(self, scene, vpls: VPLSet, pts: ShadingPoints) -> "mi.Color3f":
        """Reflected radiance of the VPLs at each point of ``pts`` (one lane per point)."""
        raise NotImplementedError

    def sample(self, scene, sampler, ray, medium=None, active=True):
        raise RuntimeError(f"the '{self.PLUGIN_NAME}' integrator renders whole images "
                           "(mi.render / integrator.render), not single rays")

    def aov_names(self):
        return []

    def to_string(self) -> str:
        return f"{type(self).__name__}[{self.vpl_options}]"
