"""Benchmark machinery: the coherence modes measured side by side (docs/DESIGN.md §3).

One implementation for ``benchmarks/bench_*.py``, ``lightcuts-mi bench`` and the notebooks:

* **resolution sweep** (Figure 3): ``none``, ``reconstruction``, ``sharing`` and ``spatial``
  on one scene (default ``scenes/room.xml`` when it exists, else ``scenes/courtyard.xml``)
  at 1024x768 ... 128x96;
* **light-complexity sweep** (Figure 4): ``none`` against ``spatial`` on
  ``scenes/lights_{disk,cylinder,sphere}.xml``, each lamp discretized into ``light_vpls``
  (256) VPLs; missing scene files are skipped with a message.

Method, per scene and resolution (:func:`run_modes`): the modes share ONE VPL set and light
trees (built once; their times are reported as ``time_vpls_s`` / ``time_prepare_s`` and are
not in ``time``); ``warmup`` untimed rounds compile the kernels (at the very resolution:
a new resolution recompiles most of them); then ``repeats`` rounds
alternate the modes, so that drifts of a noisy machine hit all modes alike. A row's
``time`` is the median of its mode's render times (camera pass + shading) and its phases
and counters are those of its median run; ``speedup`` = median time of ``none`` / median
time of the mode, measured in the same rounds; ``speedup_cpu`` the same ratio of the
medians of the CPU seconds (all threads) of each render, steadier than wall time when other
processes share the machine.

Errors (every row): against the brute-force VPL sum at a stratified subset of the first-hit
shading points (``bf_points``; mean and 95th percentile of the per-pixel relative error of
the RGB mean) and against Mitsuba's path tracer on the same pixels (cached reference,
emitters hidden, ``max_depth = 2 + indirect_depth``, or direct light only when there are
no indirect VPLs): mean relative error and the bias of the mean. Shares of the time:
shadow rays (rays x measured per-ray cost of ``scene.ray_test``), spatial common cuts, rest.

With ``images_dir``, every mode renders once more (untimed, with ``aovs``; at every
resolution, or with ``images_all=False`` at each scene's largest) and writes EXRs:
the render, its relative error against the reference (``metrics.error_heatmap``, emitters
removed), its cut size per pixel, and PNG heat maps of both; plus the reference per
resolution. Rows name these files (``image``, ``err_image``, ``cut_image``, ``ref_image``).
"""
from __future__ import annotations

import csv
import io
import json
import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import drjit as dr
import mitsuba as mi
import numpy as np

from .coherence import MODES

__all__ = ["BenchConfig", "Job", "preset", "PRESETS", "default_scene", "light_scene_paths",
           "ensure_scene", "sweep_vpl_params", "vpl_params", "shadow_ray_cost", "rel_errors",
           "brute_force_subset", "reference_at", "plan", "run_modes", "run_sweeps",
           "resolution_sweep", "lights_sweep", "format_table", "print_rows", "write_rows",
           "read_rows", "rows_for_notebook", "TABLE_COLUMNS", "DEFAULT_RESOLUTIONS", "RESOLUTION_MODES",
           "LIGHTS_MODES", "LIGHT_SHAPES", "REAL_MODES", "REAL_VPLS", "real_scene_rows",
           "EQUAL_TIME_MODES", "equal_time_rows"]

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES_DIR = os.path.join(ROOT, "scenes")

DEFAULT_RESOLUTIONS = ((1024, 768), (640, 480), (320, 240), (160, 120), (128, 96))
RESOLUTION_MODES = tuple(sorted(MODES))
LIGHTS_MODES = ("none", "spatial")
LIGHT_SHAPES = ("disk", "cylinder", "sphere")
#: VPL parameters a sweep passes to the integrators (the scene's own values are kept)
VPL_KEYS = ("area_vpls", "env_vpls", "indirect_vpls", "indirect_depth", "indirect_clamp",
            "vpl_seed")
#: VPL parameters of the resolution sweep where neither the scene nor the config sets them
DEFAULT_VPLS = {"area_vpls": 4096, "env_vpls": 4096, "indirect_vpls": 24576, "indirect_depth": 1}
#: the VPL counts the scenes of the sketch's scale are meant for (their XML comments)
SCENE_VPLS = {"room": {"area_vpls": 1024, "indirect_vpls": 32000, "indirect_depth": 1},
              "hall": {"area_vpls": 1024, "env_vpls": 4096, "indirect_vpls": 495000,
                       "indirect_depth": 1}}
#: columns of the printed table (rows hold more: see the module docstring)
TABLE_COLUMNS = ("scene", "resolution", "mode", "time", "speedup", "speedup_cpu", "nodes_per_px",
                 "rays_per_px", "err_bf_mean", "err_bf_p95", "err_ref_mean", "bias_ref",
                 "clusters", "over_cut")
#: widths of the printed table's text columns (chunks printed one by one line up)
TABLE_WIDTHS = {"scene": 15, "mode": 14, "light": 8}

Progress = Callable[[str, int, int], None]


# ----------------------------------------------------------------------------- settings

@dataclass
class BenchConfig:
    """Settings of the sweeps (defaults: the full-size benchmark; see :func:`preset`)."""

    scene: str | None = None                  #: resolution sweep; None: default_scene()
    resolutions: Sequence[tuple[int, int]] = DEFAULT_RESOLUTIONS
    modes: Sequence[str] = RESOLUTION_MODES
    lights_resolutions: Sequence[tuple[int, int]] = ((640, 480),)
    lights_modes: Sequence[str] = LIGHTS_MODES
    repeats: int = 3
    warmup: int = 1                           #: untimed rounds before the timed ones
    threshold: float = 0.02
    vpls: dict = field(default_factory=dict)  #: VPL parameter overrides (resolution sweep)
    light_vpls: int = 256                     #: area_vpls per lamp (lights sweep)
    light_indirect_vpls: int = 0              #: indirect VPLs of the lights sweep
    bf_points: int = 2048
    ref_spp: int = 128
    cache_dir: str | None = None              #: reference cache (None: beside the scene)
    images_dir: str | None = None
    images_all: bool = True                   #: False: images at each scene's largest resolution only
    ray_cost_rays: int = 1 << 20
    scenes_dir: str = SCENES_DIR              #: where lights_<shape>.xml are looked for

    def validate(self) -> "BenchConfig":
        """Raise ValueError naming a bad setting (modes are checked against the integrator)."""
        from .coherence import MODES

        for name in ("modes", "lights_modes"):
            ms = list(getattr(self, name))
            bad = [m for m in ms if m not in MODES]
            if bad or not ms:
                raise ValueError(f"{name}: unknown coherence mode(s) {', '.join(bad) or '(none)'}; "
                                 f"accepted: {', '.join(MODES)}")
        for name in ("resolutions", "lights_resolutions"):
            for r in getattr(self, name):
                if len(r) != 2 or min(r) <= 0:
                    raise ValueError(f"{name}: {r!r} is not a positive (width, height)")
        for name, lo in (("repeats", 1), ("warmup", 0), ("bf_points", 1), ("ref_spp", 1),
                         ("light_vpls", 1), ("light_indirect_vpls", 0), ("ray_cost_rays", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo} (got {v!r})")
        if not self.threshold > 0:
            raise ValueError(f"threshold must be > 0 (got {self.threshold!r})")
        unknown = set(self.vpls) - set(VPL_KEYS)
        if unknown:
            raise ValueError(f"vpls: unknown parameter(s) {', '.join(sorted(unknown))}; "
                             f"accepted: {', '.join(VPL_KEYS)}")
        return self


#: sizes of the sweeps: ``full`` (the paper's), ``quick`` (minutes on 2 cores), ``tiny``
#: (tests and the notebooks' smoke runs; always the courtyard scene)
PRESETS = {
    "full": {},
    "quick": dict(resolutions=((160, 120), (80, 60)), lights_resolutions=((160, 120),),
                  repeats=1, ref_spp=16, bf_points=512, ray_cost_rays=1 << 18,
                  vpls={"area_vpls": 512, "env_vpls": 512, "indirect_vpls": 2048}),
    "tiny": dict(scene=os.path.join(SCENES_DIR, "courtyard.xml"),
                 resolutions=((48, 36), (32, 24)), lights_resolutions=((48, 36),),
                 repeats=1, ref_spp=4, bf_points=256, ray_cost_rays=1 << 16, light_vpls=64,
                 vpls={"area_vpls": 64, "env_vpls": 64, "indirect_vpls": 256}),
}


def preset(name: str = "full", **overrides) -> BenchConfig:
    """A :class:`BenchConfig` of one of :data:`PRESETS`, with ``overrides`` on top."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; accepted: {', '.join(PRESETS)}")
    kw = {**PRESETS[name], **{k: v for k, v in overrides.items() if v is not None}}
    return BenchConfig(**kw)


def default_scene() -> str:
    """``scenes/room.xml`` when it exists, else ``scenes/courtyard.xml``."""
    room = os.path.join(SCENES_DIR, "room.xml")
    return room if os.path.isfile(room) else os.path.join(SCENES_DIR, "courtyard.xml")


def light_scene_paths(scenes_dir: str = SCENES_DIR) -> dict[str, str]:
    """{shape: path of ``lights_<shape>.xml``} for disk, cylinder, sphere (existing or not)."""
    return {s: os.path.join(scenes_dir, f"lights_{s}.xml") for s in LIGHT_SHAPES}


def ensure_scene(path: str) -> None:
    """Generate the meshes a scene needs (:func:`lightcuts_scenes.ensure_for`)."""
    from lightcuts_scenes import ensure_for   # the scene generator: not the renderer's

    ensure_for(path)


def sweep_vpl_params(scene_path: str, overrides: dict | None = None,
                     defaults: dict | None = None) -> dict:
    """VPL parameters for a scene: ``defaults`` (:data:`DEFAULT_VPLS`) < its entry in
    :data:`SCENE_VPLS` < the scene's own ``lightcuts``/``vpl`` integrator values <
    ``overrides`` (None values ignored)."""
    from .scene_io import integrator_params

    own = integrator_params(scene_path)
    own = {k: v for k, v in own.items() if k in VPL_KEYS} \
        if own.get("type") in ("lightcuts", "vpl") else {}
    return {**(DEFAULT_VPLS if defaults is None else defaults),
            **SCENE_VPLS.get(_stem(scene_path), {}), **own,
            **{k: v for k, v in (overrides or {}).items() if v is not None}}


def vpl_params(args) -> dict:
    """The VPL parameters of a benchmark script's arguments (area/env/indirect, depth)."""
    return dict(area_vpls=args.area_vpls, env_vpls=args.env_vpls,
                indirect_vpls=args.indirect_vpls, indirect_depth=args.indirect_depth)


# ----------------------------------------------------------------------------- measurements

def shadow_ray_cost(scene: "mi.Scene", pts, lights, n: int = 1 << 20) -> float:
    """Seconds per shadow ray (``scene.ray_test``) from these points to random lights.

    The rays are ordered by point, as the cut search's entries are (a point's entries are
    adjacent in its wavefront; Embree traces rays in packets, and neighbouring origins make
    a packet more coherent). Rays to random lights still cost more than a cut's, whose
    lights are mostly near clusters: the measured share of the integrators' ``time_rays``
    (README: one engine) is the one to quote."""
    from .shading import light_terms

    rng = np.random.default_rng(1)
    pidx = mi.UInt32(np.sort(rng.integers(0, pts.count, n)).astype(np.uint32))
    j = mi.UInt32(rng.integers(0, lights.count, n).astype(np.uint32))
    _, ray, active = light_terms(pts, pidx, lights, j)
    dr.eval(ray, active)
    dr.sync_thread()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        occ = scene.ray_test(ray, active)
        dr.eval(occ)
        dr.sync_thread()  # kernels run asynchronously
        best = min(best, time.perf_counter() - t0)
    return best / max(int(dr.count(active)[0]), 1)


def rel_errors(test: np.ndarray, ref: np.ndarray, floor: float) -> np.ndarray:
    """|test - ref| / ref where ref > floor (the lit samples)."""
    lit = ref > floor
    return np.abs(test - ref)[lit] / ref[lit]


def brute_force_subset(scene: "mi.Scene", lc, vpl: dict, n_points: int):
    """Brute force over ``lc``'s VPLs at a stratified subset (every k-th, at least
    ``n_points``) of the camera pass's first-hit points (seed 0, 1 spp). Returns
    ``(subset, L_bf (n,) mean RGB, estimated full-frame brute-force shading time, camera pass)``."""
    from .shading import camera_pass

    vpls = lc.vpls(scene)
    cam = camera_pass(scene, scene.sensors()[0], 0, 1, lc.max_delta_depth)
    pts = cam.points[0]
    k = max(1, pts.count // n_points)
    sub = pts.take(dr.arange(mi.UInt32, 0, pts.count, k))
    bf = mi.load_dict({"type": "vpl", **vpl})
    bf.begin_shading(scene, vpls, cam)
    dr.sync_thread()
    t0 = time.perf_counter()
    L_bf = bf.shade_points(scene, vpls, sub)
    dr.eval(L_bf)
    dr.sync_thread()
    t_sub = time.perf_counter() - t0
    n_all = sum(p.count for p in cam.points)
    return sub, np.array(L_bf).mean(0), t_sub * n_all / sub.count, cam


def reference_at(scene_path: str, res: tuple[int, int], sub, *, indirect_depth: int,
                 spp: int, cache_dir: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The path-traced reference (emitters hidden, cached) at ``res``: ``(mean RGB at the
    subset's pixels times their weights, full image (H,W,3))``."""
    from .reference import path_max_depth, render_reference

    ref, _ = render_reference(scene_path, max_depth=path_max_depth(indirect_depth), spp=spp,
                              res=res, hide_emitters=True, cache_dir=cache_dir)
    return ref.mean(2).ravel()[np.array(sub.pixel)] * np.array(sub.weight).mean(0), ref


# ----------------------------------------------------------------------------- sweeps

@dataclass
class Job:
    """One scene at one resolution, rendered in ``modes`` (the first is the baseline)."""

    sweep: str
    scene: str
    res: tuple[int, int]
    modes: tuple[str, ...]
    vpl: dict
    light: str = ""
    images: bool = False                      #: write this job's images (see BenchConfig)

    def units(self, cfg: BenchConfig) -> int:
        """Progress units: renders, plus the error evaluation, plus image renders."""
        n = len(self.modes)
        return n * (cfg.warmup + cfg.repeats) + 1 + (n if self.images else 0)


def _baseline_first(modes: Iterable[str]) -> tuple[str, ...]:
    ms = [m for m in modes if m != "none"]
    return tuple(["none"] + list(dict.fromkeys(ms)))


def plan(cfg: BenchConfig, sweeps: Iterable[str] = ("resolution",),
         log: Callable[[str], None] | None = None) -> list[Job]:
    """The jobs of the sweeps (``resolution``, ``lights``); generates meshes the scenes need
    (:func:`ensure_scene`) and skips missing light scenes with a message to ``log``."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    jobs = []
    for sweep in sweeps:
        if sweep == "resolution":
            scene = os.path.abspath(cfg.scene or default_scene())
            if not os.path.isfile(scene):
                raise FileNotFoundError(f"scene not found: {scene}")
            ensure_scene(scene)
            vpl = sweep_vpl_params(scene, cfg.vpls)
            jobs += [Job("resolution", scene, tuple(r), _baseline_first(cfg.modes), vpl)
                     for r in cfg.resolutions]
        elif sweep == "lights":
            paths = light_scene_paths(cfg.scenes_dir)
            missing = [p for p in paths.values() if not os.path.isfile(p)]
            if missing:
                log("light-complexity sweep: skipping " + ", ".join(
                    os.path.relpath(p) for p in missing) + " (not found; written by "
                    "lightcuts_scenes: python scenes/make_scenes.py --xml)")
            for shape, p in paths.items():
                if p in missing:
                    continue
                ensure_scene(p)
                vpl = sweep_vpl_params(p, {"area_vpls": cfg.light_vpls},
                                       defaults={"indirect_vpls": cfg.light_indirect_vpls,
                                                 "env_vpls": cfg.vpls.get("env_vpls", 1024),
                                                 "indirect_depth": 1})
                jobs += [Job("lights", p, tuple(r), _baseline_first(cfg.lights_modes), vpl, shape)
                         for r in cfg.lights_resolutions]
        else:
            raise ValueError(f"unknown sweep {sweep!r}; accepted: resolution, lights")
    for j in jobs:
        largest = max((k.res for k in jobs if k.scene == j.scene), key=lambda r: r[0] * r[1])
        j.images = bool(cfg.images_dir) and (cfg.images_all or j.res == largest)
    return jobs



def _phases(stats: dict) -> dict:
    """The ``time_*`` entries of the statistics, nested dictionaries' too."""
    out = {k: v for k, v in stats.items() if k.startswith("time_")}
    for d in stats.values():
        if isinstance(d, dict):
            out.update({k: v for k, v in d.items() if k.startswith("time_")})
    return out


def _stem(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0]


def _f(x) -> float:
    return float(x) if x is not None and np.isfinite(x) else float("nan")


def run_modes(job: Job, cfg: BenchConfig, tick: Callable[[str], None] | None = None) -> list[dict]:
    """Render ``job``'s scene in its modes side by side; one row dict per mode."""
    from .scene_io import load_scene

    tick = tick or (lambda phase: None)
    w, h = job.res
    label = f"{_stem(job.scene)} {w}x{h}"
    scene = load_scene(job.scene, res=(w, h))
    modes = list(job.modes)
    make = lambda m, **kw: mi.load_dict({"type": "lightcuts", "coherence": m,  # noqa: E731
                                          "error_threshold": cfg.threshold, **job.vpl, **kw})
    integ = {m: make(m) for m in modes}
    base = integ[modes[0]]
    vpls = base.vpls(scene)
    t_vpls, t_trees = base.light_times
    for m in modes[1:]:
        integ[m].share_vpls(base)

    for _ in range(cfg.warmup):
        for m in modes:
            tick(f"{label} {m} warm-up")
            integ[m].render(scene, seed=0, spp=1)
    runs = {m: [] for m in modes}        # (time, stats) per round
    images = {}
    for _ in range(cfg.repeats):
        for m in modes:
            tick(f"{label} {m}")
            images[m] = np.array(integ[m].render(scene, seed=0, spp=1))
            runs[m].append((integ[m].stats["time_total_s"], dict(integ[m].stats)))
    stats = {m: sorted(r, key=lambda x: x[0])[len(r) // 2][1] for m, r in runs.items()}
    med = {m: statistics.median(t for t, _ in r) for m, r in runs.items()}
    cpu = {m: statistics.median(s["time_cpu_s"] for _, s in r) for m, r in runs.items()}

    tick(f"{label} errors")
    ref_depth = int(job.vpl.get("indirect_depth", 1)) if job.vpl.get("indirect_vpls", 0) else 0
    sub, bf_y, _, cam = brute_force_subset(scene, base, job.vpl, cfg.bf_points)
    pix = np.array(sub.pixel)
    emitted_img = np.array(cam.emitted).reshape(h, w, 3)
    emitted = emitted_img.mean(2).ravel()[pix]
    bf_px = bf_y + emitted                 # the images include directly seen emitters
    ref_y, ref = reference_at(job.scene, (w, h), sub, indirect_depth=ref_depth,
                              spp=cfg.ref_spp, cache_dir=cfg.cache_dir)
    lights = max(vpls.lights.values(), key=lambda l: l.count)
    t_ray = shadow_ray_cost(scene, cam.points[0], lights, cfg.ray_cost_rays)

    rows = []
    s0, t0 = stats[modes[0]], med[modes[0]]
    phase_keys = sorted({k for m in modes for k in _phases(stats[m])}
                        | {"time_vpls_s", "time_prepare_s"})
    for m in modes:
        s, t = stats[m], med[m]
        y = images[m].mean(2).ravel()[pix]
        e_bf = rel_errors(y, bf_px, 1e-3 * bf_px.mean())
        lit = y - emitted                  # the reference hides emitters
        e_ref = rel_errors(lit, ref_y, 1e-3 * ref_y.mean())
        sp = s.get("spatial")
        t_rays = s["shadow_rays"] * t_ray
        t_cc = sp.get("time_common_cuts_s", 0.0) if sp else 0.0
        times = [x for x, _ in runs[m]]
        phases = {k: None for k in phase_keys}  # the same columns in every mode's row
        phases.update(_phases(s), time_vpls_s=t_vpls, time_prepare_s=t_trees)  # built once
        rows.append({
            "sweep": job.sweep, "scene": _stem(job.scene), "light": job.light,
            "resolution": f"{w}x{h}", "width": w, "height": h, "pixels": w * h, "mode": m,
            "repeats": cfg.repeats, "vpls": vpls.total, "threshold": cfg.threshold,
            "time": t, "speedup": t0 / t, "spread": (max(times) - min(times)) / t,
            "cpu": cpu[m], "speedup_cpu": cpu[modes[0]] / cpu[m],
            **phases,
            "nodes_per_px": s["nodes_per_pixel"], "rays_per_px": s["shadow_rays_per_pixel"],
            "nodes_vs_none": s["nodes_evaluated"] / max(s0["nodes_evaluated"], 1),
            "rays_vs_none": s["shadow_rays"] / max(s0["shadow_rays"], 1),
            "cut": s["avg_cut_size"],
            "err_bf_mean": _f(e_bf.mean()) if e_bf.size else float("nan"),
            "err_bf_p95": _f(np.percentile(e_bf, 95)) if e_bf.size else float("nan"),
            "err_ref_mean": _f(e_ref.mean()) if e_ref.size else float("nan"),
            "bias_ref": _f(lit.mean() / ref_y.mean() - 1) if ref_y.mean() > 0 else float("nan"),
            "share_rays": t_rays / t, "share_common": t_cc / t,
            "share_rest": max(s["time_shading_s"] - t_rays - t_cc, 0.0) / t,
            "clusters": sp["clusters"] if sp else None,
            "over_cut": sp["over_cut_nodes"] / max(s["nodes_evaluated"], 1) if sp else None,
            "over_cut_events": sp["over_cut_events"] if sp else None,
            "bf_points": sub.count, "ref_spp": cfg.ref_spp,
            "image": "", "err_image": "", "cut_image": "", "ref_image": "",
        })

    if job.images:
        _write_images(job, cfg, scene, base, make, ref, emitted_img, rows, tick, label)
    return rows


#: (label, lightcuts parameters) of the real-scenes benchmark
REAL_MODES = (("none", {"coherence": "none"}),
              ("spatial", {"coherence": "spatial"}),
              ("spatial-nocoarsen", {"coherence": "spatial", "coarsen_start_cuts": False}),
              ("sharing", {"coherence": "sharing"}),
              ("reconstruction", {"coherence": "reconstruction"}),
              ("none-total", {"coherence": "none", "error_bound": "total"}),
              ("spatial-total", {"coherence": "spatial", "error_bound": "total"}))
#: the real scenes' VPLs (issue 12's setting)
REAL_VPLS = {"area_vpls": 1024, "env_vpls": 1024, "indirect_vpls": 4096, "vpl_seed": 7}


def real_scene_rows(name: str, res: tuple[int, int], modes=REAL_MODES, vpl: dict = REAL_VPLS,
                    repeats: int = 3, warmup: int = 1,
                    tick: Callable[[str], None] | None = None) -> list[dict]:
    """One scene (a real scene's name, :mod:`lightcuts_mi.real_scenes`, or an XML path)
    in every mode against ``vpl``: all
    integrators share one VPL set; ``vpl`` renders once after a warm-up (its time is the
    baseline of ``speedup_vpl``), the modes in alternating rounds after ``warmup`` (median
    times). Per mode: time, speedup over ``vpl``, time and shadow rays relative to
    ``none`` (or to ``none-total`` for the total bound), nodes and cut size, and errors
    against the ``vpl`` image over its lit pixels: the share within 2% and 5%, mean, p95."""
    from .real_scenes import real_scene_path
    from .scene_io import load_scene

    tick = tick or (lambda phase: None)
    if name.endswith(".xml"):
        ensure_scene(name)
        scene = load_scene(name, res=res)
        name = _stem(name)
    else:
        scene = load_scene(real_scene_path(name), res=res)
    integ = {m: mi.load_dict({"type": "lightcuts", **p, **vpl}) for m, p in modes}
    base = integ[modes[0][0]]
    base.vpls(scene)
    for m, _ in modes[1:]:
        integ[m].share_vpls(base)
    bf_int = mi.load_dict({"type": "vpl", **vpl})
    bf_int.share_vpls(base)
    tick(f"{name} vpl")
    bf_int.render(scene, seed=0, spp=1)
    bf = np.array(bf_int.render(scene, seed=0, spp=1))
    t_vpl = bf_int.stats["time_total_s"]
    lit = bf.mean(2) > 1e-3 * bf.mean()
    for _ in range(warmup):
        for m, _ in modes:
            tick(f"{name} {m} warm-up")
            integ[m].render(scene, seed=0, spp=1)
    runs = {m: [] for m, _ in modes}
    images = {}
    for _ in range(repeats):
        for m, _ in modes:
            tick(f"{name} {m}")
            images[m] = np.array(integ[m].render(scene, seed=0, spp=1))
            runs[m].append(dict(integ[m].stats))
    med = {m: statistics.median(s["time_total_s"] for s in r) for m, r in runs.items()}
    cpu = {m: statistics.median(s["time_cpu_s"] for s in r) for m, r in runs.items()}
    stats = {m: sorted(r, key=lambda s: s["time_total_s"])[len(r) // 2] for m, r in runs.items()}
    rows = []
    for m, _ in modes:
        s = stats[m]
        ref = "none-total" if m.endswith("-total") and "none-total" in med else "none"
        e = rel_errors(images[m].mean(2)[lit], bf.mean(2)[lit], -1.0)
        rows.append({
            "scene": name, "resolution": f"{res[0]}x{res[1]}", "mode": m,
            "vpls": s["vpls_total"], "time": med[m], "time_vpl": t_vpl,
            "speedup_vpl": t_vpl / med[m],
            "time_vs_none": med[m] / med[ref] if ref in med else float("nan"),
            "cpu": cpu[m], "cpu_vs_none": cpu[m] / cpu[ref] if ref in cpu else float("nan"),
            "rays_vs_none": s["shadow_rays"] / max(stats[ref]["shadow_rays"], 1)
            if ref in stats else float("nan"),
            "rays_per_px": s["shadow_rays_per_pixel"], "nodes_per_px": s["nodes_per_pixel"],
            "cut": s["avg_cut_size"],
            "within_2pct": float(np.mean(e <= 0.02)), "within_5pct": float(np.mean(e <= 0.05)),
            "err_mean": float(e.mean()), "err_p95": float(np.percentile(e, 95)),
            "limited": s["cut_limited_points"] / max(s["shading_points"], 1),
            "exact_points": s["exact_points"], "unbounded": s["unbounded_points"],
            "repeats": repeats,
        })
    return rows


#: (label, integrator dict) of the equal-time sweep; "path" is Mitsuba's own
EQUAL_TIME_MODES = (
    ("bounded-none", {"type": "lightcuts", "coherence": "none"}),
    ("bounded-spatial", {"type": "lightcuts", "coherence": "spatial"}),
    ("stochastic-none", {"type": "lightcuts", "estimator": "stochastic", "coherence": "none"}),
    ("stochastic-spatial", {"type": "lightcuts", "estimator": "stochastic",
                            "coherence": "spatial"}),
    ("path", {"type": "path"}))


def _timed_render(scene, integ, spp: int, seed: int) -> tuple[np.ndarray, float]:
    dr.sync_thread()
    t0 = time.perf_counter()
    img = np.array(mi.render(scene, integrator=integ, spp=spp, seed=seed))
    dr.sync_thread()
    return img, time.perf_counter() - t0


def equal_time_rows(scene_path: str, res: tuple[int, int], budgets=(1, 4, 16),
                    vpl: dict | None = None, ref_spp: int = 4096, cache_dir: str | None = None,
                    modes=EQUAL_TIME_MODES, tick: Callable[[str], None] | None = None,
                    max_depth: int | None = None) -> list[dict]:
    """Every mode and Mitsuba's ``path`` at equal time, against a cached high-spp ``path``
    reference (same ``max_depth``; emitters hidden, and the pixels that see an emitter left
    out of the metrics: :func:`~lightcuts_mi.reference.emitter_pixels`). A budget ``b`` is ``b`` times the time of one
    frame (1 spp) of ``stochastic-spatial``; each mode gets the spp that fits the budget,
    from a fit ``a + b spp`` of its renders at 1 and 4 spp or more (until the samples cost
    as much as the call; every mode pays a fixed cost
    per call: Mitsuba traces the shapes' and emitters' calls anew, about a second with
    thousands of emitters), and is then timed at that spp. ``max_depth``: given, the
    reference's, ``path``'s and every mode's (``indirect="paths"`` modes need it). Rows: scene,
    budget, mode, spp, time, relMSE (floor 0.01), mean relative error, bias of the mean."""
    from .metrics import compare
    from .reference import emitter_pixels, path_max_depth, render_reference
    from .scene_io import load_scene

    tick = tick or (lambda phase: None)
    vpl = dict(vpl or {})
    ensure_scene(scene_path)
    depth = path_max_depth(int(vpl.get("indirect_depth", 1))) if vpl.get("indirect_vpls") \
        else 2
    if max_depth is not None:
        depth = int(max_depth)
    scene = load_scene(scene_path, res=res)
    tick(f"{_stem(scene_path)} reference ({ref_spp} spp)")
    # passes of up to 4M paths (Mitsuba's path pays a fixed cost per call)
    per_pass = min(ref_spp, max(32, (1 << 22) // (res[0] * res[1])))
    ref, _ = render_reference(scene_path, max_depth=depth, spp=ref_spp, res=res,
                              spp_per_pass=per_pass, cache_dir=cache_dir, hide_emitters=True)
    keep = ~emitter_pixels(scene)   # (see emitter_pixels: path does not hide them fully)
    integ = {}
    for m, d in modes:
        d = dict(d, hide_emitters=True)
        if d["type"] == "path":
            d["max_depth"] = depth
        else:
            d.update(vpl)
            if max_depth is not None:
                d["max_depth"] = depth
        integ[m] = mi.load_dict(d)
    frame, fixed, per = {}, {}, {}
    for m, _ in modes:                    # warm-up (kernels); the cost per call and per spp
        tick(f"{_stem(scene_path)} {m} frame")
        _timed_render(scene, integ[m], 1, 0)
        frame[m] = _timed_render(scene, integ[m], 1, 1)[1]
        # the second point of the fit: 4 spp, or more until the samples cost as much as
        # the call (path's cost per call can be 100 of its samples)
        k = 4
        while True:
            tk = _timed_render(scene, integ[m], k, 2)[1]
            if tk > 1.5 * frame[m] or k >= 4096:
                break
            k *= 4
        per[m] = max((tk - frame[m]) / (k - 1), 1e-6)
        fixed[m] = max(frame[m] - per[m], 0.0)
    unit = frame.get("stochastic-spatial", min(frame.values()))
    rows = []
    for b in budgets:
        T = b * unit
        for m, _ in modes:
            spp = max(1, int(round((T - fixed[m]) / per[m])))
            tick(f"{_stem(scene_path)} budget {b} {m} ({spp} spp)")
            img, t = _timed_render(scene, integ[m], spp, 100 + b)
            c = compare(img, ref, mask=keep, with_flip=False)
            rows.append({"sweep": "equal-time", "scene": _stem(scene_path),
                         "resolution": f"{res[0]}x{res[1]}",
                         "budget": b, "budget_s": T, "mode": m, "spp": spp, "time": t,
                         "relmse": c["relmse"], "mean_rel_err": c["mean_rel_err"],
                         "bias": c["mean_bias"], "ref_spp": ref_spp, "max_depth": depth})
    for r in rows:                        # path's relMSE at the same budget, side by side
        p = [q for q in rows if q["budget"] == r["budget"] and q["mode"] == "path"]
        r["relmse_vs_path"] = r["relmse"] / p[0]["relmse"] if p and p[0]["relmse"] > 0 \
            else float("nan")
    return rows


def _write_images(job, cfg, scene, base, make, ref, emitted_img, rows, tick, label) -> None:
    from .imageio import write_exr, write_heatmap_png
    from .metrics import error_heatmap

    os.makedirs(cfg.images_dir, exist_ok=True)
    w, h = job.res
    stem = os.path.join(os.path.abspath(cfg.images_dir), f"{_stem(job.scene)}_{w}x{h}")
    ref_path = write_exr(f"{stem}_ref.exr", ref)
    for row in rows:
        m = row["mode"]
        tick(f"{label} {m} images")
        it = make(m, aovs=True)
        it.share_vpls(base)
        img = np.array(it.render(scene, seed=0, spp=1))[..., :3]   # (the AOV channels follow)
        err = error_heatmap(img - emitted_img, ref)
        cut = it.aov_images["cut_size"].astype(np.float32)
        p = f"{stem}_{m}"
        row.update(image=write_exr(f"{p}.exr", img), err_image=write_exr(f"{p}_err.exr", err),
                   cut_image=write_exr(f"{p}_cut.exr", cut), ref_image=ref_path)
        write_heatmap_png(f"{p}_err.png", err, "rel. error vs path tracer")
        write_heatmap_png(f"{p}_cut.png", cut, "cut size")


def run_sweeps(cfg: BenchConfig, sweeps: Iterable[str] = ("resolution",),
               progress: Progress | None = None,
               on_rows: Callable[[list[dict]], None] | None = None,
               log: Callable[[str], None] | None = None) -> list[dict]:
    """Run the sweeps' jobs (see :func:`plan`); ``progress(phase, done, total)`` is told of
    every render, ``on_rows(rows)`` of each job's rows. Returns all rows."""
    cfg.validate()
    jobs = plan(cfg, sweeps, log)
    total = sum(j.units(cfg) for j in jobs)
    done = [0]

    def tick(phase: str) -> None:
        if progress is not None:
            progress(phase, done[0], total)
        done[0] += 1

    rows = []
    for job in jobs:
        new = run_modes(job, cfg, tick)
        rows += new
        if on_rows is not None:
            on_rows(new)
    if progress is not None and jobs:
        progress("done", total, total)
    return rows


def resolution_sweep(cfg: BenchConfig, **kw) -> list[dict]:
    """Figure 3's sweep: the modes against ``none`` at each of ``cfg.resolutions``."""
    return run_sweeps(cfg, ("resolution",), **kw)


def lights_sweep(cfg: BenchConfig, **kw) -> list[dict]:
    """Figure 4's sweep: ``lights_modes`` on the disk, cylinder and sphere lamp scenes."""
    return run_sweeps(cfg, ("lights",), **kw)


# ----------------------------------------------------------------------------- rows

def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    return str(v)


def format_table(rows: Sequence[dict], cols: Sequence[str] | None = None, header: bool = True,
                 min_width: int = 11, widths: dict | None = None) -> str:
    """Rows as right-aligned columns of width ``max(len(name), min_width, widths[name])``
    (independent of the values, so that tables printed in chunks line up); floats with 4
    significant digits."""
    if not rows:
        return ""
    cols = list(cols or rows[0].keys())
    widths = [max(len(c), min_width, (widths or {}).get(c, 0)) for c in cols]
    lines = ["  ".join(f"{c:>{w}}" for c, w in zip(cols, widths))] if header else []
    for r in rows:
        lines.append("  ".join(f"{_cell(r.get(c)):>{w}}" for c, w in zip(cols, widths)))
    return "\n".join(lines)


def print_rows(rows: Sequence[dict], header: bool = True, cols: Sequence[str] | None = None,
               file=None, widths: dict | None = None) -> None:
    """Print :func:`format_table` of ``rows`` (and flush)."""
    file = file or sys.stdout
    if rows:
        print(format_table(rows, cols, header, widths=widths), file=file)
    file.flush()


def _columns(rows: Sequence[dict]) -> list[str]:
    return list(dict.fromkeys(k for r in rows for k in r))


def write_rows(path: str, rows: Sequence[dict]) -> str:
    """Write rows as CSV (``.csv``: the union of the rows' keys as columns) or JSON
    (``.json``: a list of objects), atomically. Returns the absolute path."""
    from .imageio import atomic_write

    ext = os.path.splitext(path)[1].lower()
    if ext == ".json":
        text = json.dumps([dict(r) for r in rows], indent=1, default=_jsonable) + "\n"
    elif ext == ".csv":
        buf = io.StringIO()
        wr = csv.DictWriter(buf, fieldnames=_columns(rows), restval="", lineterminator="\n")
        wr.writeheader()
        for r in rows:
            wr.writerow({k: ("" if v is None else v) for k, v in r.items()})
        text = buf.getvalue()
    else:
        raise ValueError(f"rows file {path}: the name must end in .csv or .json")

    def w(tmp):
        with open(tmp, "w", newline="") as fh:
            fh.write(text)
    return atomic_write(path, w)


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    return str(v)


def _parse_cell(s: str):
    if s == "":
        return None
    for t in (int, float):
        try:
            return t(s)
        except ValueError:
            pass
    return s


def read_rows(path: str) -> list[dict]:
    """Rows written by :func:`write_rows` (CSV values back to int/float, blanks to None)."""
    if path.lower().endswith(".json"):
        with open(path) as fh:
            data = json.load(fh)
        if not isinstance(data, list):
            raise ValueError(f"{path}: expected a JSON list of rows")
        return data
    with open(path, newline="") as fh:
        return [{k: _parse_cell(v) for k, v in r.items()} for r in csv.DictReader(fh)]


IMAGE_KEYS = ("image", "err_image", "cut_image", "ref_image")


def _relocate_images(rows: list[dict], rows_path: str) -> None:
    """Image paths that do not exist here: look for them in ``<rows stem>_images/`` beside
    the rows file (where ``lightcuts-mi bench -o`` writes them), else blank them."""
    folder = os.path.splitext(os.path.abspath(rows_path))[0] + "_images"
    for r in rows:
        for k in IMAGE_KEYS:
            p = r.get(k) or ""
            if p and not os.path.isfile(p):
                q = os.path.join(folder, os.path.basename(p))
                r[k] = q if os.path.isfile(q) else ""


def rows_for_notebook(sweep: str, results_dir: str = "results", size: str = "quick",
                      **overrides) -> tuple[list[dict], str]:
    """The rows of ``sweep`` from the newest rows file in ``results_dir`` (``*.json``,
    ``*.csv``) that has any; else run the sweep at preset ``size`` with ``overrides``
    (e.g. ``images_dir``, ``cache_dir``). Returns ``(rows, where they came from)``."""
    import glob

    files = glob.glob(os.path.join(results_dir, "*.json")) + glob.glob(os.path.join(results_dir, "*.csv"))
    for f in sorted(files, key=os.path.getmtime, reverse=True):
        try:
            rows = [r for r in read_rows(f) if isinstance(r, dict) and r.get("sweep") == sweep]
        except (OSError, ValueError):
            continue
        if rows:
            _relocate_images(rows, f)
            return rows, f"{len(rows)} rows read from {f}"
    cfg = preset(size, **overrides)
    rows = run_sweeps(cfg, (sweep,))
    return rows, f"{len(rows)} rows measured now (no rows file in {results_dir}; preset {size!r})"

