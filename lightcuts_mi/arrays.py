"""NumPy <-> Dr.Jit arrays: host arrays into Dr.Jit's own memory, 3-vectors back to NumPy.

Dr.Jit maps a NumPy buffer without copying it. A kernel that reads a buffer that is not
64-byte aligned is generated with ``align 1`` loads, so the kernel's IR (and hash) depend
on where NumPy happened to allocate: the same big kernel then misses the kernel cache and
recompiles from one render to the next (what compiling costs: docs/results.md,
"The cut cap, memory and kernel compilation"). Every host array that enters
the cut search goes through :func:`from_numpy`, which copies it into an aligned allocation
(the copy kernel is tiny, so its two variants are cheap).
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np


def from_numpy(T, a):
    """A 1-D Dr.Jit array of type ``T`` (``mi.Float``, ``mi.UInt32``, ``mi.Bool``...)
    holding a copy of ``a`` in aligned memory."""
    x = T(np.ascontiguousarray(a))
    n = dr.width(x)
    y = dr.empty(T, n)
    dr.scatter(y, x, dr.arange(mi.UInt32, n))
    dr.eval(y)
    return y


def u32(a) -> "mi.UInt32":
    """:func:`from_numpy` of indices."""
    return from_numpy(mi.UInt32, np.asarray(a, dtype=np.uint32))


def vec3(T, a):
    """A 3-vector type ``T`` (``mi.Point3f``, ``mi.Color3f``...) from an (n, 3) array."""
    a = np.asarray(a, dtype=np.float32)
    return T(*(from_numpy(mi.Float, a[:, i]) for i in range(3)))


def host3(v) -> np.ndarray:
    """An (n, 3) float64 NumPy copy of a Dr.Jit 3-vector (positions, normals, colours)."""
    return np.stack([np.asarray(v[i], np.float64).reshape(-1) for i in range(3)], axis=1)


def concat(parts: list):
    """``dr.concat`` with opaque offsets. ``dr.concat`` writes each part at a literal
    offset, so the kernel (with any gather fused into it) changes with the parts' sizes and
    is recompiled for nearly every call; here one kernel per type serves all sizes."""
    full = [p for p in parts if dr.width(p)]
    if len(full) <= 1:
        return full[0] if full else parts[0]
    parts = full
    out = dr.empty(type(parts[0]), sum(dr.width(p) for p in parts))
    off = 0
    for p in parts:
        n = dr.width(p)
        dr.scatter(out, p, dr.arange(mi.UInt32, n) + dr.opaque(mi.UInt32, off))
        off += n
    return out


def scatter_add(target, value, index, active=True) -> None:
    """``dr.scatter_reduce(Add, ...)`` that accepts an empty ``index``: Dr.Jit refuses a
    scatter of a literal value (or mask) with an empty index (operand sizes 1 and 0), and
    a batch, a light kind or a delta depth can have no entries. Atomic adds into the
    target itself (``ReduceMode.Direct``): the LLVM backend's default may expand the
    target into a copy per thread, and its kernel then holds the target's size as a
    literal (a counter per cluster or per common-cut entry would compile a new kernel in
    every render)."""
    if dr.width(index):
        if dr.is_array_v(value) and type(value) is not type(target):
            value = type(target)(value)   # e.g. float32 terms into a float64 sum
        dr.scatter_reduce(dr.ReduceOp.Add, target, value, index, active,
                          mode=dr.ReduceMode.Direct)


def scatter(target, value, index, active=True) -> None:
    """``dr.scatter`` that accepts an empty ``index`` (see :func:`scatter_add`)."""
    if dr.width(index):
        dr.scatter(target, value, index, active)


def index_range(start: int, n: int) -> "mi.UInt32":
    """The indices ``start, ..., start + n - 1`` with an opaque offset (a literal offset would
    make a new kernel for every value); empty for ``n = 0``, where adding the opaque scalar
    to an empty array would fail."""
    if n <= 0:
        return dr.zeros(mi.UInt32, 0)
    return dr.arange(mi.UInt32, n) + dr.opaque(mi.UInt32, start)


def mean_rgb(c):
    """The mean of a colour's three channels (errors and totals of the cut search compare
    on it)."""
    return (c[0] + c[1] + c[2]) * (1.0 / 3.0)


def scatter_add3(target, value: "mi.Color3f", index) -> None:
    """target[index] += value per channel (``target``: a float32 or float64 colour)."""
    for c in range(3):
        scatter_add(target[c], value[c], index)
