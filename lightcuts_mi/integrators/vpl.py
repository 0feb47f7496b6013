"""The ``vpl`` integrator: the exact sum over all VPLs at every shading point.

This is the brute-force reference that lightcuts approximate: every (shading point, VPL)
pair is evaluated with the VPL's geometric term, ``bsdf.eval`` and a shadow ray
(``scene.ray_test``). Pairs are processed in batches of ``batch_size`` so that the working
memory stays bounded for any number of VPLs and pixels.

.. list-table:: XML parameters
   :header-rows: 1

   * - name
     - type
     - default
     - meaning
   * - area_vpls
     - int
     - 1024
     - oriented VPLs per area emitter (stratified ``sample_position``)
   * - env_vpls
     - int
     - 1024
     - directional VPLs per ``envmap``/``constant`` emitter (importance-sampled)
   * - indirect_vpls
     - int
     - 0
     - light paths traced for indirect VPLs (instant radiosity); 0: direct lighting only
   * - indirect_depth
     - int
     - 1
     - bounces of indirect light carried by the indirect VPLs
   * - indirect_clamp
     - float
     - 0.05
     - minimum distance for indirect VPLs, as a fraction of the scene's bounding-box
       diagonal (their geometric term is clamped to ``1/d_min^2``); direct VPLs are unclamped
   * - vpl_seed
     - int
     - 0
     - seed of the VPL generation (same seed, same VPLs, in every process)
   * - fresh_vpls
     - bool
     - true
     - a render of ``spp`` samples is ``spp`` passes of one sample per pixel; each pass
       after the first draws its own VPLs (new seed; the indirect clamp distance shrinks
       as ``(pass + 1)^(-1/6)``), so the average converges to the emitters' own light;
       false: every pass uses pass 0's VPLs (their exact sum, e.g. to test against)
   * - max_delta_depth
     - int
     - 6
     - delta (mirror/glass) bounces followed from the camera to the first non-delta surface
   * - hide_emitters
     - bool
     - false
     - do not add the radiance of directly seen emitters and of the environment
   * - batch_size
     - int
     - 2097152
     - (point, VPL) pairs per kernel launch: lower it to save memory

After ``mi.render``, ``integrator.stats`` holds: ``vpls_total``, ``vpls_by_kind``,
``vpls_by_source``, ``shadow_rays``, ``shading_points``, ``time_total_s``, ``time_vpls_s``,
``time_camera_s``, ``time_shading_s``.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

from ..shading import ShadingPoints, exact_sum
from ..vpls import VPLSet
from .base import ManyLightIntegrator


class VPLIntegrator(ManyLightIntegrator):
    __doc__ = __doc__
    PLUGIN_NAME = "vpl"
    LIGHTS_PER_CHUNK = 256
    _rays = 0   #: shadow rays of the render so far

    def begin_render(self, width, height, spp):
        self._rays = 0

    def end_shading(self):
        self.stats["shadow_rays"] = int(self._rays)

    def points_per_batch(self, vpls: VPLSet) -> int:
        return max(1, self.batch_size // min(self.LIGHTS_PER_CHUNK, max(vpls.total, 1)))

    def shade_points(self, scene, vpls: VPLSet, pts: ShadingPoints) -> "mi.Color3f":
        total, rays = exact_sum(scene, list(vpls.lights.values()), pts, self.batch_size)
        self._rays += int(dr.sum(rays)[0])
        return total


mi.register_integrator("vpl", lambda props: VPLIntegrator(props))
