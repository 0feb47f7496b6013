<!-- Light-complexity benchmark (sketch Figure 4), disk variant: the geometry of
     include/lights_base.xml (a floor; a wall, a table, pillars, boxes and spheres that
     occlude; analytic shapes only, no generated mesh) lit by 16 lamps:
     planar disks (radius 0.2 m, facing down, one-sided).
     The three variants lights_disk/cylinder/sphere.xml emit the SAME total power
     (160, 136, 104 RGB: pi * L * area per lamp);
     radiance 25.3303, 21.5308, 16.4647 over an area of 0.125664 m^2.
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
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-2.4" y="1.9" z="-2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 1 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-0.8" y="1.9" z="-2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 2 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="0.8" y="1.9" z="-2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 3 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="2.4" y="1.9" z="-2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 4 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-2.4" y="1.9" z="-0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 5 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-0.8" y="1.9" z="-0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 6 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="0.8" y="1.9" z="-0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 7 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="2.4" y="1.9" z="-0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 8 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-2.4" y="1.9" z="0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 9 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-0.8" y="1.9" z="0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 10 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="0.8" y="1.9" z="0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 11 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="2.4" y="1.9" z="0.8"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 12 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-2.4" y="1.9" z="2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 13 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="-0.8" y="1.9" z="2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 14 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="0.8" y="1.9" z="2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
    <!-- lamp 15 -->
    <shape type="disk">
        <transform name="to_world"><scale value="0.2"/><rotate x="1" angle="90"/><translate x="2.4" y="1.9" z="2.4"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="25.3303, 21.5308, 16.4647"/></emitter>
    </shape>
</scene>
