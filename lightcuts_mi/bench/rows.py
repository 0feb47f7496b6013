"""A benchmark's rows (one dict per scene, resolution and mode): printed as a table, written
and read back as CSV or JSON."""
from __future__ import annotations

import csv
import io
import json
import os
import sys
from typing import Sequence

import numpy as np

__all__ = ["TABLE_COLUMNS", "TABLE_WIDTHS", "scene_name", "format_table", "print_rows",
           "write_rows", "read_rows"]

#: columns of ``lightcuts-mi bench``'s printed table (rows hold more: see
#: :mod:`lightcuts_mi.bench.sweeps`)
TABLE_COLUMNS = ("scene", "resolution", "mode", "time", "speedup", "speedup_cpu", "nodes_per_px",
                 "rays_per_px", "err_bf_mean", "err_bf_p95", "err_ref_mean", "bias_ref",
                 "clusters", "over_cut")
#: widths of the printed table's text columns (chunks printed one by one line up)
TABLE_WIDTHS = {"scene": 15, "mode": 14, "light": 8}


def scene_name(path: str) -> str:
    """A scene's name in the rows: its file's stem."""
    return os.path.splitext(os.path.basename(path))[0]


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
    from ..imageio import atomic_write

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
