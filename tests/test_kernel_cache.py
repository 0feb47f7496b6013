"""Renders after the first reuse their compiled kernels.

A Python int that depends on the data (a batch's size, a part's offset, the number of
clusters) must not reach a kernel as a literal: it changes the kernel's hash, and the
kernel is compiled again (0.01-0.3 s each) in every render."""
import os

import mitsuba as mi
import pytest

from conftest import SCENES, VARIANT, compiled_kernels
from lightcuts_mi.scene_io import load_scene


@pytest.mark.skipif(not VARIANT.startswith("llvm"), reason="checked on the LLVM backend")
@pytest.mark.parametrize("coherence", ["none", "spatial", "reconstruction"])
def test_later_renders_compile_no_kernels(coherence):
    scene = load_scene(os.path.join(SCENES, "courtyard.xml"), res=(80, 60))
    integ = mi.load_dict({"type": "lightcuts", "coherence": coherence, "area_vpls": 256,
                          "env_vpls": 256, "indirect_vpls": 1024})
    for seed in range(2):            # the kernels of this size, and the batches' variants
        compiled_kernels(integ, scene, seed)
    # new seeds: other jitter, other cluster counts, other part sizes. A rare path taken
    # for the first time (a new power-of-two accumulator width, the gathers of a 3-lane
    # frontier) may compile a few small kernels (measured: none on "none" and "spatial", up
    # to 3 on "reconstruction"); a data-dependent literal compiles one per render and
    # batch (the LLVM backend's expanded scatter-adds held their target's size: 6 on
    # "spatial" before arrays.scatter_add added into the target directly)
    later = [compiled_kernels(integ, scene, seed) for seed in (5, 9, 13)]
    assert all(len(c) <= 4 for c in later), later
