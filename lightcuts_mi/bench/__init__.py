"""The coherence modes measured side by side (docs/DESIGN.md §3): what ``lightcuts-mi bench``
runs, on the scene files it is given (the project's own scenes, presets and the notebooks'
rows are ``benchmarks/lab.py``'s).

* :mod:`~lightcuts_mi.bench.sweeps`: settings (:class:`BenchConfig`, :func:`preset`), the
  jobs of the resolution and light-complexity sweeps (:func:`plan`) and the runner
  (:func:`run_modes`, :func:`run_sweeps`), which also writes the images;
* :mod:`~lightcuts_mi.bench.measure`: the errors and costs beside every time (the
  brute-force subset, the path-traced reference, the cost of a shadow ray);
* :mod:`~lightcuts_mi.bench.equal_time`: every mode and Mitsuba's ``path`` at equal time;
* :mod:`~lightcuts_mi.bench.rows`: the rows as a printed table, CSV or JSON.
"""
from .equal_time import equal_time_rows
from .measure import brute_force_subset, reference_at, rel_errors, shadow_ray_cost
from .rows import TABLE_COLUMNS, TABLE_WIDTHS, format_table, print_rows, read_rows, write_rows
from .sweeps import (DEFAULT_VPLS, PRESETS, RESOLUTION_MODES, BenchConfig, Job, plan, preset,
                     run_modes, run_sweeps, sweep_vpl_params)

__all__ = ["BenchConfig", "Job", "preset", "PRESETS", "RESOLUTION_MODES", "DEFAULT_VPLS",
           "sweep_vpl_params", "plan", "run_modes", "run_sweeps", "shadow_ray_cost",
           "rel_errors", "brute_force_subset", "reference_at", "equal_time_rows",
           "format_table", "print_rows", "write_rows", "read_rows", "TABLE_COLUMNS",
           "TABLE_WIDTHS"]
