"""Deterministic, procedurally generated benchmark scenes of the sketch's scale.

Not part of the renderer (:mod:`lightcuts_mi` never imports it at import time): the
command line and the benchmarks call :func:`ensure_for` before they load a generated
scene. The XML files are committed in ``scenes/``; the big meshes they reference are
written on demand, as binary PLY, into ``scenes/generated/`` (not committed) by
:func:`ensure`::

    import lightcuts_scenes
    lightcuts_scenes.ensure()      # or ensure(["room"]); returns the PLY paths
    scene = mi.load_file("scenes/room.xml")

or ``python scenes/make_scenes.py`` (``--force`` rewrites them). Anything that loads
``room.xml``/``hall.xml``/``bulbs*.xml`` calls :func:`ensure` (or
:func:`ensure_for` with the XML's path) first; :func:`lightcuts_mi.scene_io.load_scene`
does not.

==========  ===========  ===============================================================
module      triangles    what
==========  ===========  ===============================================================
``room``    524K         ``room.xml``: a furnished room, three ceiling area lights
``hall``    3.02M        ``hall.xml``: a columned hall, sixteen sphere lamps and the sky
                         through an open roof strip
``bulbs``   68K / 244K   ``bulbs.xml``: a night street lit by 2,194 bulbs, each its own
                         sphere emitter (``generated/bulbs_lights.xml``:
                         :data:`SCENE_FILES`); ``bulbs_mesh.xml``: all bulbs in one mesh
                         emitter; ``bulbs_panels.xml``: the bulbs and four big panels
``lights``  (none)       ``lights_{disk,cylinder,sphere}.xml``: analytic shapes only, no
                         PLY; :func:`~lightcuts_scenes.lights.lights_xml` writes them
==========  ===========  ===============================================================

and beside them :mod:`~lightcuts_scenes.mesh` (the mesh type and the primitives),
:mod:`~lightcuts_scenes.files` (PLY, the XML files' opening, atomic writes) and
:mod:`~lightcuts_scenes.generate` (the registry, :func:`ensure`, the command line).

Generating is numpy and the standard library (no Mitsuba; writing a file goes through
:func:`lightcuts_mi.imageio.atomic_write`), vectorised: the meshes are templates instanced
with ``einsum``. Layout jitter comes from ``default_rng`` with fixed
seeds, so the same numpy gives the same bytes (across machines, transcendental functions
may differ in the last bit; the triangle counts never do).
"""
from .generate import (SCENE_FILES, SCENES, ensure, ensure_for, generated_scene, main,
                       scene_meshes, triangle_counts)
from .files import GENERATED, SCENES_DIR

__all__ = ["SCENES", "SCENE_FILES", "GENERATED", "SCENES_DIR", "scene_meshes",
           "triangle_counts", "ensure", "ensure_for", "generated_scene", "main"]
