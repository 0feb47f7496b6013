"""The resolution and light-complexity sweeps: the coherence modes side by side.

* **resolution sweep** (Figure 3): ``none``, ``reconstruction``, ``sharing`` and ``spatial``
  on one scene (:attr:`BenchConfig.scene`) at 1024x768 ... 128x96;
* **light-complexity sweep** (Figure 4): ``none`` against ``spatial`` on each scene of
  :attr:`BenchConfig.light_scenes` (e.g. one per lamp shape), each lamp discretized into
  ``light_vpls`` (256) VPLs. A row's ``light`` names its scene: the file's stem less the
  prefix all of them share up to a ``_`` or ``-`` (``lights_disk.xml``,
  ``lights_sphere.xml``: ``disk``, ``sphere``).

Scenes are paths of files whose meshes exist (``lightcuts-mi bench`` writes a generated
scene's first); nothing here knows a checkout.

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

import os
import statistics
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import mitsuba as mi
import numpy as np

from ..coherence import MODES
from .measure import brute_force_subset, reference_at, rel_errors, shadow_ray_cost
from .rows import scene_name

__all__ = ["BenchConfig", "Job", "PRESETS", "preset", "DEFAULT_VPLS", "RESOLUTION_MODES",
           "sweep_vpl_params", "plan", "run_modes", "run_sweeps"]

DEFAULT_RESOLUTIONS = ((1024, 768), (640, 480), (320, 240), (160, 120), (128, 96))
RESOLUTION_MODES = tuple(sorted(MODES))
LIGHTS_MODES = ("none", "spatial")
#: VPL parameters a sweep passes to the integrators (the scene's own values are kept)
VPL_KEYS = ("area_vpls", "env_vpls", "indirect_vpls", "indirect_depth", "indirect_clamp",
            "vpl_seed")
#: VPL parameters of the resolution sweep where neither the scene nor the config sets them
DEFAULT_VPLS = {"area_vpls": 4096, "env_vpls": 4096, "indirect_vpls": 24576, "indirect_depth": 1}

Progress = Callable[[str, int, int], None]


# ----------------------------------------------------------------------------- settings

@dataclass
class BenchConfig:
    """Settings of the sweeps (defaults: the full-size benchmark; see :func:`preset`)."""

    scene: str | None = None                  #: the resolution sweep's scene file
    resolutions: Sequence[tuple[int, int]] = DEFAULT_RESOLUTIONS
    modes: Sequence[str] = RESOLUTION_MODES
    lights_resolutions: Sequence[tuple[int, int]] = ((640, 480),)
    light_scenes: Sequence[str] = ()          #: the light-complexity sweep's scene files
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

    def validate(self) -> "BenchConfig":
        """Raise ValueError naming a bad setting (modes are checked against the integrator)."""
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


#: sizes of the sweeps: ``full`` (the paper's), ``quick`` (minutes on 2 cores)
PRESETS = {
    "full": {},
    "quick": dict(resolutions=((160, 120), (80, 60)), lights_resolutions=((160, 120),),
                  repeats=1, ref_spp=16, bf_points=512, ray_cost_rays=1 << 18,
                  vpls={"area_vpls": 512, "env_vpls": 512, "indirect_vpls": 2048}),
}


def preset(name: str = "full", presets: dict | None = None, **overrides) -> BenchConfig:
    """A :class:`BenchConfig` of one of ``presets`` (:data:`PRESETS`), with ``overrides``
    on top (None values ignored)."""
    presets = PRESETS if presets is None else presets
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; accepted: {', '.join(presets)}")
    kw = {**presets[name], **{k: v for k, v in overrides.items() if v is not None}}
    return BenchConfig(**kw)


def sweep_vpl_params(scene_path: str, overrides: dict | None = None,
                     defaults: dict | None = None) -> dict:
    """VPL parameters for a scene: ``defaults`` (:data:`DEFAULT_VPLS`) < the scene's own
    ``lightcuts``/``vpl`` integrator values < ``overrides`` (None values ignored)."""
    from ..scene_io import integrator_params

    own = integrator_params(scene_path)
    own = {k: v for k, v in own.items() if k in VPL_KEYS} \
        if own.get("type") in ("lightcuts", "vpl") else {}
    return {**(DEFAULT_VPLS if defaults is None else defaults), **own,
            **{k: v for k, v in (overrides or {}).items() if v is not None}}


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


def _scene_file(path: str, what: str) -> str:
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{what}: scene not found: {path}")
    return path


def _light_labels(paths: Sequence[str]) -> list[str]:
    """The ``light`` of each light scene's rows: its stem less the prefix all the stems
    share up to a ``_`` or ``-`` (the whole stem when that leaves nothing)."""
    stems = [scene_name(p) for p in paths]
    common = os.path.commonprefix(stems) if len(stems) > 1 else ""
    cut = max(common.rfind("_"), common.rfind("-")) + 1
    return [s[cut:] or s for s in stems]


def plan(cfg: BenchConfig, sweeps: Iterable[str] = ("resolution",)) -> list[Job]:
    """The jobs of the sweeps (``resolution``: :attr:`~BenchConfig.scene`, ``lights``:
    :attr:`~BenchConfig.light_scenes`); ValueError when a sweep has no scene,
    FileNotFoundError when a scene file is missing."""
    jobs = []
    for sweep in sweeps:
        if sweep == "resolution":
            if not cfg.scene:
                raise ValueError("resolution sweep: no scene (BenchConfig.scene)")
            scene = _scene_file(cfg.scene, "resolution sweep")
            vpl = sweep_vpl_params(scene, cfg.vpls)
            jobs += [Job("resolution", scene, tuple(r), _baseline_first(cfg.modes), vpl)
                     for r in cfg.resolutions]
        elif sweep == "lights":
            if not cfg.light_scenes:
                raise ValueError("light-complexity sweep: no scenes (BenchConfig.light_scenes)")
            paths = [_scene_file(p, "light-complexity sweep") for p in cfg.light_scenes]
            for p, label in zip(paths, _light_labels(paths)):
                vpl = sweep_vpl_params(p, {"area_vpls": cfg.light_vpls},
                                       defaults={"indirect_vpls": cfg.light_indirect_vpls,
                                                 "env_vpls": cfg.vpls.get("env_vpls", 1024),
                                                 "indirect_depth": 1})
                jobs += [Job("lights", p, tuple(r), _baseline_first(cfg.lights_modes), vpl, label)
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


def _f(x) -> float:
    return float(x) if x is not None and np.isfinite(x) else float("nan")


def run_modes(job: Job, cfg: BenchConfig, tick: Callable[[str], None] | None = None) -> list[dict]:
    """Render ``job``'s scene in its modes side by side; one row dict per mode."""
    from ..scene_io import load_scene

    tick = tick or (lambda phase: None)
    w, h = job.res
    label = f"{scene_name(job.scene)} {w}x{h}"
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
            "sweep": job.sweep, "scene": scene_name(job.scene), "light": job.light,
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


def _write_images(job, cfg, scene, base, make, ref, emitted_img, rows, tick, label) -> None:
    from ..imageio import write_exr, write_heatmap_png
    from ..metrics import error_heatmap

    os.makedirs(cfg.images_dir, exist_ok=True)
    w, h = job.res
    stem = os.path.join(os.path.abspath(cfg.images_dir), f"{scene_name(job.scene)}_{w}x{h}")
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
               on_rows: Callable[[list[dict]], None] | None = None) -> list[dict]:
    """Run the sweeps' jobs (see :func:`plan`); ``progress(phase, done, total)`` is told of
    every render, ``on_rows(rows)`` of each job's rows. Returns all rows."""
    cfg.validate()
    jobs = plan(cfg, sweeps)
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
