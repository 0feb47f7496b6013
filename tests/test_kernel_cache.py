"""Renders after the first reuse their compiled kernels.

A Python int that depends on the data (a batch's size, a part's offset, the number of
clusters) must not reach a kernel as a literal: it changes the kernel's hash, and the
kernel is compiled again (0.01-0.3 s each) in every render."""
import os

import drjit as dr
import mitsuba as mi
import pytest

from conftest import SCENES, VARIANT
from lightcuts_mi.scene_io import load_scene


def _compiled(integ, scene, seed: int) -> list[int]:
    """Operation counts of the JIT kernels new to this process (compiled, or loaded from
    the disk cache) while rendering; kernels over 1 or 2 lanes are left out (Dr.Jit
    generates other code for width-1 inputs, and a frontier that small is rare)."""
    dr.sync_thread()
    dr.kernel_history()   # clear
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.eval(integ.render(scene, seed=seed, spp=1))
        dr.sync_thread()
        hist = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return sorted(k["operation_count"] for k in hist
                  if k.get("type") == dr.KernelType.JIT
                  and (not k.get("cache_hit", True) or k.get("cache_disk", False))
                  and k["size"] > 2)


@pytest.mark.skipif(not VARIANT.startswith("llvm"), reason="checked on the LLVM backend")
@pytest.mark.parametrize("coherence", ["none", "spatial", "reconstruction"])
def test_later_renders_compile_no_kernels(coherence):
    scene = load_scene(os.path.join(SCENES, "courtyard.xml"), res=(80, 60))
    integ = mi.load_dict({"type": "lightcuts", "coherence": coherence, "area_vpls": 256,
                          "env_vpls": 256, "indirect_vpls": 1024})
    for seed in range(2):            # the kernels of this size, and the batches' variants
        _compiled(integ, scene, seed)
    # new seeds: other jitter, other cluster counts, other part sizes. A rare path taken
    # for the first time (the over-budget histogram, a new power-of-two accumulator width)
    # may compile a few kernels (measured: up to 5 on "none", the gathers of a 4-lane
    # frontier met for the first time); a data-dependent literal compiled dozens per render.
    later = [_compiled(integ, scene, seed) for seed in (5, 9, 13)]
    assert all(len(c) <= 6 for c in later), later
