<!-- Geometry, materials and camera shared by the light-complexity scenes
     ../lights_disk.xml, ../lights_cylinder.xml and ../lights_sphere.xml (an include fragment:
     no lights, no <default>s: the including scene declares res_x, res_y, spp). A 16 x 16 m
     floor under a 4 x 4 grid of lamps 1.9 m up (lightcuts_scenes.lights.LAMP_CENTRES); a
     low wall, a table, four pillars taller than the lamps, boxes and spheres cast shadows
     from the lamps onto the floor and each other. Analytic shapes only (nothing generated). -->
<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="62"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="0.6, 5.6, 8.2" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res_x"/>
            <integer name="height" value="$res_y"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="ground"><rgb name="reflectance" value="0.5, 0.5, 0.48"/></bsdf>
    <bsdf type="diffuse" id="stone"><rgb name="reflectance" value="0.6, 0.56, 0.5"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.7, 0.15, 0.1"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.15, 0.25, 0.6"/></bsdf>
    <bsdf type="diffuse" id="wood"><rgb name="reflectance" value="0.45, 0.28, 0.15"/></bsdf>
    <bsdf type="roughplastic" id="glossy">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.2"/>
        <rgb name="diffuse_reflectance" value="0.1, 0.4, 0.25"/>
    </bsdf>
    <bsdf type="diffuse" id="lamp"><rgb name="reflectance" value="0, 0, 0"/></bsdf>

    <shape type="rectangle">
        <transform name="to_world"><scale value="8"/><rotate x="1" angle="-90"/></transform>
        <ref id="ground"/>
    </shape>
    <!-- a low wall across the left half, between the lamp rows z = -0.8 and 0.8 -->
    <shape type="cube">
        <transform name="to_world"><scale x="1.7" y="0.5" z="0.08"/><translate x="-1.4" y="0.5" z="0"/></transform>
        <ref id="stone"/>
    </shape>
    <!-- a table on the right: top and four legs -->
    <shape type="cube">
        <transform name="to_world"><scale x="0.55" y="0.03" z="0.45"/><translate x="1.6" y="0.95" z="0"/></transform>
        <ref id="wood"/>
    </shape>
    <shape type="cylinder"><point name="p0" x="1.15" y="0" z="-0.35"/><point name="p1" x="1.15" y="0.92" z="-0.35"/><float name="radius" value="0.035"/><ref id="wood"/></shape>
    <shape type="cylinder"><point name="p0" x="2.05" y="0" z="-0.35"/><point name="p1" x="2.05" y="0.92" z="-0.35"/><float name="radius" value="0.035"/><ref id="wood"/></shape>
    <shape type="cylinder"><point name="p0" x="1.15" y="0" z="0.35"/><point name="p1" x="1.15" y="0.92" z="0.35"/><float name="radius" value="0.035"/><ref id="wood"/></shape>
    <shape type="cylinder"><point name="p0" x="2.05" y="0" z="0.35"/><point name="p1" x="2.05" y="0.92" z="0.35"/><float name="radius" value="0.035"/><ref id="wood"/></shape>
    <!-- four pillars between the lamps, taller than them -->
    <shape type="cylinder"><point name="p0" x="-1.6" y="0" z="-1.6"/><point name="p1" x="-1.6" y="2.6" z="-1.6"/><float name="radius" value="0.2"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="1.6" y="0" z="-1.6"/><point name="p1" x="1.6" y="2.6" z="-1.6"/><float name="radius" value="0.2"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="-1.6" y="0" z="1.6"/><point name="p1" x="-1.6" y="2.6" z="1.6"/><float name="radius" value="0.2"/><ref id="stone"/></shape>
    <shape type="cylinder"><point name="p0" x="1.6" y="0" z="1.6"/><point name="p1" x="1.6" y="2.6" z="1.6"/><float name="radius" value="0.2"/><ref id="stone"/></shape>
    <!-- objects -->
    <shape type="sphere"><point name="center" x="-0.9" y="0.45" z="1.3"/><float name="radius" value="0.45"/><ref id="glossy"/></shape>
    <shape type="sphere"><point name="center" x="0.4" y="0.25" z="2.3"/><float name="radius" value="0.25"/><ref id="red"/></shape>
    <shape type="sphere"><point name="center" x="1.6" y="1.13" z="0.1"/><float name="radius" value="0.15"/><ref id="blue"/></shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.35"/><rotate y="1" angle="30"/><translate x="0.5" y="0.35" z="0.9"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.3" y="0.6" z="0.3"/><rotate y="1" angle="-20"/><translate x="-1.0" y="0.6" z="-1.4"/></transform>
        <ref id="blue"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.5" y="0.2" z="0.3"/><rotate y="1" angle="10"/><translate x="0.3" y="0.2" z="-2.6"/></transform>
        <ref id="stone"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.25" y="0.35" z="0.25"/><rotate y="1" angle="45"/><translate x="2.8" y="0.35" z="1.5"/></transform>
        <ref id="wood"/>
    </shape>
</scene>
