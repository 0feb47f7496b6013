"""Shared fixtures: the llvm_ad_rgb variant (cuda_ad_rgb with LIGHTCUTS_TEST_VARIANT), paths."""
import os

import lightcuts_mi  # noqa: F401  (configures libLLVM before drjit loads)
import mitsuba as mi
import pytest

from lightcuts_mi.real_scenes import shared_root

VARIANT = os.environ.get("LIGHTCUTS_TEST_VARIANT", "llvm_ad_rgb")
mi.set_variant(VARIANT)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")
SHARED = shared_root()   # ../shared/scenes, or $LIGHTCUTS_SHARED_SCENES


@pytest.fixture(autouse=True)
def _variant():
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)
    yield


def render_lightcuts(scene, coherence="none", **params):
    """Render ``scene`` with the lightcuts integrator (1 spp); returns (image, integrator)."""
    import numpy as np

    integ = mi.load_dict({"type": "lightcuts", "coherence": coherence, **params})
    return np.array(integ.render(scene, scene.sensors()[0], seed=0, spp=1)), integ


def lit_rel_error(img, ref):
    """Per-pixel relative error (mean RGB) of ``img`` against ``ref`` on its lit pixels."""
    import numpy as np

    a, b = img.mean(2), ref.mean(2)
    lit = b > 1e-3 * b.mean()
    return np.abs(a - b)[lit] / b[lit]


def shared_scene(*parts):
    """The path of a shared (real) scene file; the test is skipped where it is absent."""
    path = os.path.join(SHARED, *parts)
    if not os.path.exists(path):
        pytest.skip(f"shared scene not available: {path}")
    return path


def cbox():
    """Mitsuba's own Cornell box (``mitsuba-data/cbox/cbox-rgb.xml``), or a skip."""
    return shared_scene("mitsuba-data", "cbox", "cbox-rgb.xml")
