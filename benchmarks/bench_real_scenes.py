"""The real scenes of ``../shared/scenes`` in every mode, against ``vpl`` on the same VPLs.

    python benchmarks/bench_real_scenes.py [--res 160x120] [--scenes cbox matpreview veach living-room]
                                           [--repeats 3] [--warmup 1] [-o rows.json]

Per scene and mode: median render time, speedup over the ``vpl`` brute-force sum, time and
shadow rays relative to ``none`` (the ``-total`` modes: to ``none-total``), the share of lit
pixels within 2% of ``vpl`` and the errors (:func:`lightcuts_mi.bench.real_scene_rows`).
VPLs: area 1024, env 1024, indirect 4096, seed 7.
"""
from __future__ import annotations

import argparse
import json
import sys

import lightcuts_mi  # noqa: F401
import mitsuba as mi

COLS = ("scene", "mode", "time", "speedup_vpl", "time_vs_none", "cpu_vs_none", "rays_vs_none", "cut",
        "within_2pct", "err_mean", "err_p95", "limited")


def main(argv=None) -> int:
    from lightcuts_mi.bench import format_table, real_scene_rows
    from lightcuts_mi.real_scenes import REAL_SCENES

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", default="160x120")
    ap.add_argument("--scenes", nargs="+", default=list(REAL_SCENES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    mi.set_variant(a.variant)
    w, h = (int(v) for v in a.res.lower().split("x"))
    rows = []
    for i, name in enumerate(a.scenes):
        r = real_scene_rows(name, (w, h), repeats=a.repeats, warmup=a.warmup,
                            tick=lambda p: print(f"  .. {p}", file=sys.stderr, flush=True))
        rows += r
        print(format_table(r, COLS, header=i == 0), flush=True)
        if a.output:
            with open(a.output, "w") as f:
                json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
