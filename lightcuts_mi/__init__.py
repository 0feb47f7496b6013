"""lightcuts_mi: Lightcuts with spatial-coherence common cuts for Mitsuba 3.

Importing the package registers the Mitsuba integrators ``vpl`` (brute-force sum over
virtual point lights) and ``lightcuts`` for the current JIT variant and for every variant
set later (``llvm_*``, ``cuda_*``)::

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    import lightcuts_mi
    scene = mi.load_file("scene.xml")   # <integrator type="lightcuts"> ... </integrator>
    img = mi.render(scene)

If drjit has not been imported yet and ``DRJIT_LIBLLVM_PATH`` is unset, the import first
points Dr.Jit at a libLLVM >= 17 when one is installed (see :mod:`lightcuts_mi._llvm`).
"""
from __future__ import annotations

from . import _llvm

_llvm.configure()  # must precede the first import of drjit

import importlib  # noqa: E402

import mitsuba as mi  # noqa: E402

__version__ = "0.1.0"

INTEGRATORS = ("vpl", "lightcuts")
_MODULES = ("lightcuts_mi.integrators.base", "lightcuts_mi.integrators.vpl",
            "lightcuts_mi.integrators.lightcuts")


class VariantError(RuntimeError):
    """The active Mitsuba variant cannot run lightcuts_mi."""


def _supported(v) -> bool:
    return v is not None and v.startswith(("llvm_", "cuda_")) and v.endswith("_rgb")


def require_jit_variant() -> str:
    """Return the active variant, or raise :class:`VariantError` if it is not an RGB JIT one
    (the VPLs, bounds and metrics are RGB: mono, spectral and polarized variants are not
    supported)."""
    v = mi.variant()
    if not _supported(v):
        raise VariantError(
            f"lightcuts_mi needs an RGB JIT variant of Mitsuba (llvm_ad_rgb or cuda_ad_rgb, "
            f"e.g. mi.set_variant('llvm_ad_rgb')); the active variant is {v!r}"
        )
    if v.startswith("llvm_"):
        _llvm.check_loaded()
    return v


def _register_scalar_stubs() -> None:
    def refuse(props):
        require_jit_variant()

    for name in INTEGRATORS:
        mi.register_integrator(name, refuse)


def register() -> None:
    """(Re-)define and register the integrators for the active variant."""
    v = mi.variant()
    if v is None:
        return
    if not _supported(v):
        _register_scalar_stubs()
        return
    require_jit_variant()
    import sys

    for name in _MODULES:  # the classes subclass the variant's mi.SamplingIntegrator
        if name in sys.modules:
            importlib.reload(sys.modules[name])
        else:
            importlib.import_module(name)


def _on_variant_change(old, new) -> None:
    try:
        register()
    except _llvm.LLVMVersionError as e:  # the constructor re-raises it when a scene is loaded
        import warnings

        warnings.warn(str(e))


register()
mi.detail.add_variant_callback(_on_variant_change)
