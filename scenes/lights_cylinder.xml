<!-- Light-complexity benchmark (sketch Figure 4), cylinder variant: the geometry of
     include/lights_base.xml (a floor; a wall, a table, pillars, boxes and spheres that
     occlude; analytic shapes only, no generated mesh) lit by 16 lamps:
     horizontal cylinders (radius 0.05 m, length 0.5 m, emitting outward, no caps).
     The three variants lights_disk/cylinder/sphere.xml emit the SAME total power
     (160, 136, 104 RGB: pi * L * area per lamp);
     radiance 20.2642, 17.2246, 13.1718 over an area of 0.15708 m^2.
     Meant for area_vpls=256 (each lamp discretised into 256 point lights: 4096
     direct VPLs), optionally indirect VPLs.
     Written by `python scenes/make_scenes.py --xml` (lightcuts_scenes.lights.lights_xml). -->
<scene version="3.0.0">
    <default name="res_x" value="320"/>
    <default name="res_y" value="240"/>
    <default name="spp" value="1"/>

    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <include filename="include/lights_base.xml"/>

    <!-- lamp 0 -->
    <shape type="cylinder">
        <point name="p0" x="-2.65" y="1.9" z="-2.4"/><point name="p1" x="-2.15" y="1.9" z="-2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 1 -->
    <shape type="cylinder">
        <point name="p0" x="-1.05" y="1.9" z="-2.4"/><point name="p1" x="-0.55" y="1.9" z="-2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 2 -->
    <shape type="cylinder">
        <point name="p0" x="0.55" y="1.9" z="-2.4"/><point name="p1" x="1.05" y="1.9" z="-2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 3 -->
    <shape type="cylinder">
        <point name="p0" x="2.15" y="1.9" z="-2.4"/><point name="p1" x="2.65" y="1.9" z="-2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 4 -->
    <shape type="cylinder">
        <point name="p0" x="-2.65" y="1.9" z="-0.8"/><point name="p1" x="-2.15" y="1.9" z="-0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 5 -->
    <shape type="cylinder">
        <point name="p0" x="-1.05" y="1.9" z="-0.8"/><point name="p1" x="-0.55" y="1.9" z="-0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 6 -->
    <shape type="cylinder">
        <point name="p0" x="0.55" y="1.9" z="-0.8"/><point name="p1" x="1.05" y="1.9" z="-0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 7 -->
    <shape type="cylinder">
        <point name="p0" x="2.15" y="1.9" z="-0.8"/><point name="p1" x="2.65" y="1.9" z="-0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 8 -->
    <shape type="cylinder">
        <point name="p0" x="-2.65" y="1.9" z="0.8"/><point name="p1" x="-2.15" y="1.9" z="0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 9 -->
    <shape type="cylinder">
        <point name="p0" x="-1.05" y="1.9" z="0.8"/><point name="p1" x="-0.55" y="1.9" z="0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 10 -->
    <shape type="cylinder">
        <point name="p0" x="0.55" y="1.9" z="0.8"/><point name="p1" x="1.05" y="1.9" z="0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 11 -->
    <shape type="cylinder">
        <point name="p0" x="2.15" y="1.9" z="0.8"/><point name="p1" x="2.65" y="1.9" z="0.8"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 12 -->
    <shape type="cylinder">
        <point name="p0" x="-2.65" y="1.9" z="2.4"/><point name="p1" x="-2.15" y="1.9" z="2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 13 -->
    <shape type="cylinder">
        <point name="p0" x="-1.05" y="1.9" z="2.4"/><point name="p1" x="-0.55" y="1.9" z="2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 14 -->
    <shape type="cylinder">
        <point name="p0" x="0.55" y="1.9" z="2.4"/><point name="p1" x="1.05" y="1.9" z="2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
    <!-- lamp 15 -->
    <shape type="cylinder">
        <point name="p0" x="2.15" y="1.9" z="2.4"/><point name="p1" x="2.65" y="1.9" z="2.4"/>
        <float name="radius" value="0.05"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="20.2642, 17.2246, 13.1718"/></emitter>
    </shape>
</scene>
