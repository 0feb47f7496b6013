"""The same seed gives the same VPLs and the same image in every process.

``mi.load_file`` loads in parallel, so ``scene.emitters()`` (and the shapes, and the BSDFs'
registry ids) come in a different order in each process; nothing seeded may depend on it.
"""
import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT, SCENES, VARIANT

_CHILD = r"""
import hashlib, json, sys
import lightcuts_mi, mitsuba as mi, numpy as np
mi.set_variant(sys.argv[1])
import lightcuts_scenes
from lightcuts_mi.scene_io import load_scene
lightcuts_scenes.ensure_for(sys.argv[2])
out = {}
MODES = {"none": {}, "spatial": {"coherence": "spatial"},
         # emitter leaves, fresh indirect VPLs per pass
         "stochastic": {"coherence": "spatial", "estimator": "stochastic", "spp": 2},
         # emitter leaves only: pass-independent lights, the passes shaded together
         "stochastic-leaves": {"estimator": "stochastic", "indirect_vpls": 0, "spp": 3},
         # MIS and path-traced indirect light
         "stochastic-paths": {"estimator": "stochastic", "indirect_vpls": 0, "max_depth": 4,
                              "spp": 2}}
for mode, p in MODES.items():
    p = dict(p)
    spp = p.pop("spp", 1)
    scene = load_scene(sys.argv[2], res=(32, 24))   # each load: its own emitter order
    integ = mi.load_dict({"type": "lightcuts", "area_vpls": 256, "indirect_vpls": 1024,
                          "vpl_seed": 7, **p})
    img = np.array(integ.render(scene, seed=3, spp=spp))
    h = hashlib.sha256()
    for kind, lights in sorted(integ.vpls(scene).lights.items()):
        for v in (lights.p, lights.n, lights.intensity, lights.clamp):
            h.update(np.ascontiguousarray(np.array(v), np.float32).tobytes())
    out[mode] = {"vpls": h.hexdigest(), "n_vpls": integ.stats["vpls_total"],
                 "image": hashlib.sha256(np.ascontiguousarray(img).tobytes()).hexdigest()}
print(json.dumps(out))
"""


def _run_twice(scene):
    """The child's hashes from two processes run side by side (each compiles its own
    kernels: one per core); the scene's generated meshes written first, by this process."""
    import lightcuts_scenes

    lightcuts_scenes.ensure_for(scene)
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, VARIANT, scene], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
        outs.append(json.loads(out.strip().splitlines()[-1]))
    return outs


@pytest.mark.parametrize("name", ["room.xml", "lights_sphere.xml"])
def test_same_seed_same_vpls_and_image_in_two_processes(name):
    """The Room's three emitters come in a different order from one load to the next
    (measured: 3 loads, 3 orders); each process loads the scene once per mode."""
    a, b = _run_twice(os.path.join(SCENES, name))
    assert a["none"]["vpls"] == a["spatial"]["vpls"]   # two loads in one process
    for mode in a:
        assert a[mode]["n_vpls"] == b[mode]["n_vpls"]
        assert a[mode]["vpls"] == b[mode]["vpls"], f"{name} {mode}: VPLs differ"
        assert a[mode]["image"] == b[mode]["image"], f"{name} {mode}: images differ"
