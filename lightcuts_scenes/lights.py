"""The light-complexity scenes (``scenes/lights_{disk,cylinder,sphere}.xml``, sketch Figure
4): the geometry of ``scenes/include/lights_base.xml`` (analytic shapes only, no PLY) lit
by 16 lamps of one shape, every variant with the same total power; :func:`lights_xml`
writes their XML files."""
from __future__ import annotations

import math
from pathlib import Path

from .files import XML_HEAD, fmt, write_scene_xml

#: lamp shapes of lights_<shape>.xml, each lamp with the same emitted power
LIGHT_SHAPES = ("disk", "cylinder", "sphere")
DISK_RADIUS, CYL_RADIUS, CYL_LENGTH, SPHERE_RADIUS = 0.2, 0.05, 0.5, 0.12
#: emitted power of one lamp (per RGB channel, before LAMP_COLOR): pi * L * area
LAMP_POWER = 10.0
LAMP_COLOR = (1.0, 0.85, 0.65)
#: lamp centres: a 4 x 4 grid, 1.6 m apart, 1.9 m above the floor
LAMP_CENTRES = tuple((x, 1.9, z) for z in (-2.4, -0.8, 0.8, 2.4) for x in (-2.4, -0.8, 0.8, 2.4))


def lamp_area(shape: str) -> float:
    """Emitting area of one lamp (one-sided disk; cylinder side and sphere emit outward)."""
    if shape == "disk":
        return math.pi * DISK_RADIUS ** 2
    if shape == "cylinder":
        return 2 * math.pi * CYL_RADIUS * CYL_LENGTH
    if shape == "sphere":
        return 4 * math.pi * SPHERE_RADIUS ** 2
    raise ValueError(f"unknown lamp shape {shape!r}; known: {', '.join(LIGHT_SHAPES)}")


def lamp_radiance(shape: str) -> tuple:
    """RGB radiance making one lamp emit ``LAMP_POWER * LAMP_COLOR`` (power = pi L A)."""
    L = LAMP_POWER / (math.pi * lamp_area(shape))
    return tuple(L * c for c in LAMP_COLOR)


def lights_xml(shape: str) -> str:
    """The text of ``scenes/lights_<shape>.xml``."""
    L = lamp_radiance(shape)
    n = len(LAMP_CENTRES)
    total = [n * LAMP_POWER * c for c in LAMP_COLOR]
    desc = {"disk": f"planar disks (radius {DISK_RADIUS} m, facing down, one-sided)",
            "cylinder": f"horizontal cylinders (radius {CYL_RADIUS} m, length {CYL_LENGTH} m, "
                        "emitting outward, no caps)",
            "sphere": f"spheres (radius {SPHERE_RADIUS} m, emitting outward)"}[shape]
    lines = [
        f"<!-- Light-complexity benchmark (sketch Figure 4), {shape} variant: the geometry of",
        "     include/lights_base.xml (a floor; a wall, a table, pillars, boxes and spheres that",
        f"     occlude; analytic shapes only, no generated mesh) lit by {n} lamps:",
        f"     {desc}.",
        "     The three variants lights_disk/cylinder/sphere.xml emit the SAME total power",
        f"     ({fmt(total[0])}, {fmt(total[1])}, {fmt(total[2])} RGB: pi * L * area per lamp);",
        f"     radiance {fmt(L[0])}, {fmt(L[1])}, {fmt(L[2])} over an area of {fmt(lamp_area(shape))} m^2.",
        f"     Meant for area_vpls=256 (each lamp discretised into 256 point lights: {256 * n}",
        "     direct VPLs), optionally indirect VPLs.",
        "     Written by `python scenes/make_scenes.py --xml` (lightcuts_scenes.lights.lights_xml). -->",
        *XML_HEAD,
        '    <include filename="include/lights_base.xml"/>',
        "",
    ]
    for i, (x, y, z) in enumerate(LAMP_CENTRES):
        lines.append(f"    <!-- lamp {i} -->")
        if shape == "disk":
            lines += ['    <shape type="disk">',
                      f'        <transform name="to_world"><scale value="{fmt(DISK_RADIUS)}"/>'
                      '<rotate x="1" angle="90"/>'
                      f'<translate x="{fmt(x)}" y="{fmt(y)}" z="{fmt(z)}"/></transform>']
        elif shape == "cylinder":
            h = CYL_LENGTH / 2
            lines += ['    <shape type="cylinder">',
                      f'        <point name="p0" x="{fmt(x - h)}" y="{fmt(y)}" z="{fmt(z)}"/>'
                      f'<point name="p1" x="{fmt(x + h)}" y="{fmt(y)}" z="{fmt(z)}"/>',
                      f'        <float name="radius" value="{fmt(CYL_RADIUS)}"/>']
        else:
            lines += ['    <shape type="sphere">',
                      f'        <point name="center" x="{fmt(x)}" y="{fmt(y)}" z="{fmt(z)}"/>',
                      f'        <float name="radius" value="{fmt(SPHERE_RADIUS)}"/>']
        rgb = ", ".join(fmt(c) for c in L)
        lines += ['        <ref id="lamp"/>',
                  f'        <emitter type="area"><rgb name="radiance" value="{rgb}"/></emitter>',
                  "    </shape>"]
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def write_lights_xml(scenes_dir=None) -> list[Path]:
    """Write ``lights_<shape>.xml`` for every shape into ``scenes_dir`` (default ``scenes/``)."""
    return write_scene_xml({f"lights_{s}": lights_xml(s) for s in LIGHT_SHAPES}, scenes_dir)
