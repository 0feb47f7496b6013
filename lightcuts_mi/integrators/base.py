"""The multi-pass wavefront skeleton shared by the many-light integrators.

``render()`` runs: VPL generation (once per scene and VPL parameters, cached on the
integrator), the camera pass (:mod:`lightcuts_mi.shading`), then the subclass's
``shade_points()`` over batches of shading points, and develops a ``(height, width, 3)``
tensor. The pixel filter is a box (each sample counts for its own pixel only).
"""
from __future__ import annotations

import time

import drjit as dr
import mitsuba as mi

from .. import require_jit_variant
from ..props import prop, prop_int
from ..shading import ShadingPoints, accumulate, camera_pass
from ..vpls import VPLOptions, VPLSet, generate_vpls


def _now() -> float:
    """Wall-clock time after the queued kernels finished (they run asynchronously)."""
    dr.sync_thread()
    return time.perf_counter()


class ManyLightIntegrator(mi.SamplingIntegrator):
    """Base class: VPLs + camera pass + batched shading. Subclasses implement
    :meth:`shade_points` and may add statistics to ``self.stats``."""

    #: pairs / entries processed by one kernel launch (bounds the working memory)
    DEFAULT_BATCH = 1 << 21

    def __init__(self, props: "mi.Properties"):
        require_jit_variant()
        super().__init__(props)
        self.vpl_options = VPLOptions.from_props(props)
        self.max_delta_depth = prop_int(props, "max_delta_depth", 6)
        self.batch_size = prop_int(props, "batch_size", self.DEFAULT_BATCH, minimum=1024)
        self.hide_emitters = prop(props, "hide_emitters", False, bool)
        self.stats: dict = {}
        self._render_seed, self._pass = 0, 0   #: of the render (pass) being shaded
        self._vpl_cache = None
        #: optional ``callable(phase: str, done: int, total: int)``, told of the progress of
        #: the phases (the command line draws a progress bar with it on a terminal)
        self.progress = None

    # ------------------------------------------------------------------ VPLs
    def vpls(self, scene: "mi.Scene") -> VPLSet:
        """The scene's VPLs (generated once per scene and parameters, then re-used)."""
        key = (id(scene), tuple(vars(self.vpl_options).items()))
        self._time_gen = self._time_prep = 0.0
        if self._vpl_cache is None or self._vpl_cache[0] != key:
            t0 = _now()
            self._vpl_cache = (key, generate_vpls(scene, self.vpl_options))
            t1 = _now()
            self._prepare_lights(scene, self._vpl_cache[1])
            self._time_gen, self._time_prep = t1 - t0, _now() - t1
        return self._vpl_cache[1]

    def _prepare_lights(self, scene: "mi.Scene", vpls: VPLSet) -> None:
        """Hook for per-VPL-set preprocessing (light trees)."""

    # ---------------------------------------------------------------- render
    def render(self, scene: "mi.Scene", sensor=0, seed: int = 0, spp: int = 0,
               develop: bool = True, evaluate: bool = True) -> "mi.TensorXf":
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        if spp == 0:
            spp = sensor.sampler().sample_count()
        t0 = _now()
        c0 = time.process_time()
        self.stats = {}
        self._render_seed, self._pass = int(seed), 0
        report = self.progress or (lambda phase, done, total: None)
        with dr.suspend_grad():
            report("VPLs and light trees", 0, 1)
            vpls = self.vpls(scene)
            report("VPLs and light trees", 1, 1)
            report("camera pass", 0, 1)
            tc = _now()
            cam = camera_pass(scene, sensor, int(seed), int(spp), self.max_delta_depth)
            t_cam = _now() - tc
            report("camera pass", 1, 1)
            # float64 sums: atomics add a pixel's samples in a different order from run to
            # run, and float32 sums would differ in their last bits (same seed, same image)
            image = dr.zeros(mi.Float64, cam.width * cam.height * 3)
            if not self.hide_emitters:
                image += cam.emitted
            ts = _now()
            self.begin_shading(scene, vpls, cam)
            n_points, n_all = 0, sum(p.count for p in cam.points)
            report("shading", 0, n_all)
            for pts in cam.points:
                pts = self.prepare_points(pts)
                step = max(1, self.points_per_batch(vpls))
                for start in range(0, pts.count, step):
                    batch = pts.slice(start, start + step)
                    radiance = self.shade_points(scene, vpls, batch)
                    accumulate(image, batch, radiance)
                    dr.eval(image)
                    n_points += batch.count
                    report("shading", n_points, n_all)
            t_shade = _now() - ts
            image = mi.Float(image / spp)
            dr.eval(image)
        self.stats.update({
            "integrator": self.PLUGIN_NAME,
            "width": cam.width, "height": cam.height, "spp": int(spp),
            "vpls_total": vpls.total,
            "vpls_by_kind": vpls.by_kind(),
            "vpls_by_source": dict(vpls.counts),
            "indirect_clamp_g": vpls.clamp_g,
            "shading_points": n_points,
            "time_vpls_s": self._time_gen,        # 0 when re-used from an earlier render
            "time_prepare_s": self._time_prep,    # light trees (lightcuts)
            "time_camera_s": t_cam,
            "time_shading_s": t_shade,
            "time_total_s": _now() - t0,
            # CPU seconds of all threads: steadier than wall time on a shared machine
            "time_cpu_s": time.process_time() - c0,
        })
        self.end_shading()
        return mi.TensorXf(image, shape=(cam.height, cam.width, 3))

    # ------------------------------------------------------- subclass hooks
    def begin_shading(self, scene, vpls: VPLSet, cam) -> None:
        """Called once per render before the batches (reset counters here)."""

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
