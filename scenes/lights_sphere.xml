<!-- Light-complexity benchmark (sketch Figure 4), sphere variant: the geometry of
     include/lights_base.xml (a floor; a wall, a table, pillars, boxes and spheres that
     occlude; analytic shapes only, no generated mesh) lit by 16 lamps:
     spheres (radius 0.12 m, emitting outward).
     The three variants lights_disk/cylinder/sphere.xml emit the SAME total power
     (160, 136, 104 RGB: pi * L * area per lamp);
     radiance 17.5905, 14.9519, 11.4338 over an area of 0.180956 m^2.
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
    <shape type="sphere">
        <point name="center" x="-2.4" y="1.9" z="-2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 1 -->
    <shape type="sphere">
        <point name="center" x="-0.8" y="1.9" z="-2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 2 -->
    <shape type="sphere">
        <point name="center" x="0.8" y="1.9" z="-2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 3 -->
    <shape type="sphere">
        <point name="center" x="2.4" y="1.9" z="-2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 4 -->
    <shape type="sphere">
        <point name="center" x="-2.4" y="1.9" z="-0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 5 -->
    <shape type="sphere">
        <point name="center" x="-0.8" y="1.9" z="-0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 6 -->
    <shape type="sphere">
        <point name="center" x="0.8" y="1.9" z="-0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 7 -->
    <shape type="sphere">
        <point name="center" x="2.4" y="1.9" z="-0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 8 -->
    <shape type="sphere">
        <point name="center" x="-2.4" y="1.9" z="0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 9 -->
    <shape type="sphere">
        <point name="center" x="-0.8" y="1.9" z="0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 10 -->
    <shape type="sphere">
        <point name="center" x="0.8" y="1.9" z="0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 11 -->
    <shape type="sphere">
        <point name="center" x="2.4" y="1.9" z="0.8"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 12 -->
    <shape type="sphere">
        <point name="center" x="-2.4" y="1.9" z="2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 13 -->
    <shape type="sphere">
        <point name="center" x="-0.8" y="1.9" z="2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 14 -->
    <shape type="sphere">
        <point name="center" x="0.8" y="1.9" z="2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
    <!-- lamp 15 -->
    <shape type="sphere">
        <point name="center" x="2.4" y="1.9" z="2.4"/>
        <float name="radius" value="0.12"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="17.5905, 14.9519, 11.4338"/></emitter>
    </shape>
</scene>
