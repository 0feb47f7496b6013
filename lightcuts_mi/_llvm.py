"""Finding a libLLVM that Dr.Jit's LLVM backend can use.

Dr.Jit 1.5 emits ``llvm.maximum``/``llvm.minimum`` intrinsics that libLLVM < 17 cannot
select: the process *aborts* (no Python exception) on the first kernel using
``dr.maximum``, which covers most BSDFs and Mitsuba's ``path`` integrator. Debian 12 ships
libLLVM 15 by default; its ``libllvm19`` package works.

This module never imports drjit: :func:`configure` must run *before* drjit is first
imported, because Dr.Jit reads ``DRJIT_LIBLLVM_PATH`` once, when it loads.
"""
from __future__ import annotations

import glob
import os
import re
import sys

MIN_LLVM_MAJOR = 17

INSTALL_HINT = (
    "install libLLVM >= 17 (on Debian/Ubuntu: `apt-get install libllvm19`) and set "
    "DRJIT_LIBLLVM_PATH to it (e.g. /usr/lib/x86_64-linux-gnu/libLLVM-19.so) before "
    "importing drjit, or use a cuda_* variant"
)

_SEARCH_DIRS = (
    "/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
    "/usr/local/lib", "/opt/homebrew/opt/llvm/lib", "/usr/local/opt/llvm/lib",
)


class LLVMVersionError(ImportError):
    """The libLLVM that Dr.Jit loaded is too old to run Mitsuba's kernels."""


def major_from_name(path: str) -> int | None:
    """The LLVM major version in a library's file name (``libLLVM-19.so``,
    ``libLLVM.so.18.1``), None if it names none."""
    m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else None


def find_libllvm(min_major: int = MIN_LLVM_MAJOR) -> str | None:
    """Return the path of the newest libLLVM >= ``min_major`` found in the usual places."""
    found = []
    for d in _SEARCH_DIRS:
        for pat in ("libLLVM-*.so*", "libLLVM.so.*", "llvm-*/lib/libLLVM*.so*", "libLLVM*.dylib"):
            for p in glob.glob(os.path.join(d, pat)):
                major = major_from_name(p)
                if major is not None and major >= min_major and os.path.isfile(p):
                    found.append((major, p))
    if not found:
        return None
    found.sort(key=lambda t: (t[0], -len(t[1])))
    return found[-1][1]


def configure() -> str | None:
    """Point Dr.Jit at a working libLLVM when the user has not chosen one.

    Does nothing if ``DRJIT_LIBLLVM_PATH`` is set or drjit is already imported (too late).
    Returns the path it chose, or None.
    """
    if os.environ.get("DRJIT_LIBLLVM_PATH") or "drjit" in sys.modules:
        return None
    path = find_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path


def check_version(version: tuple | None) -> None:
    """Raise :class:`LLVMVersionError` if ``version`` (Dr.Jit's loaded libLLVM) is too old."""
    if version is None or len(version) == 0 or version[0] == 0:
        return  # LLVM backend not initialised (e.g. CUDA-only machine): nothing to check here
    if version[0] < MIN_LLVM_MAJOR:
        loaded = ".".join(str(v) for v in version)
        raise LLVMVersionError(
            f"Dr.Jit loaded libLLVM {loaded}, which aborts the process on Mitsuba's kernels "
            f"(needs >= {MIN_LLVM_MAJOR}): {INSTALL_HINT}"
        )


def check_loaded() -> None:
    """Check the libLLVM that Dr.Jit actually loaded (imports drjit)."""
    import drjit as dr

    try:
        version = tuple(dr.detail.llvm_version())
    except Exception:  # backend unavailable: the variant itself will fail with Dr.Jit's message
        return
    check_version(version)
