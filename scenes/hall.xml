<!-- "Hall" benchmark scene of the sketch's scale (its Table 1: 3.01M polygons; 16K direct,
     4K environment, 495K indirect = 515K lights): a 20 x 48 m hall with two arcades of 11
     fluted columns (moulded bases, capitals, abaci) carrying 20 moulded arches with keystones,
     coffered ceilings with rosettes (aisles at 10 m, nave at 13 m), a clerestory with windows
     and a balustrade of 157 balusters on either side, windows with mullions in the outer walls,
     steps up to a platform and an open doorway at the far end, and an open strip in the nave
     roof, through which the environment map (default assets/sky_64x32.exr: a sky with a sun;
     -D envmap=PATH for another, e.g. ../../shared/scenes/hdri/venice_sunset_1k.hdr) shines in.
     3,019,020 triangles in generated/hall_*.ply, written by lightcuts_scenes (call
     lightcuts_scenes.ensure(["hall"]) or `python scenes/make_scenes.py hall` before loading: the
     meshes are not committed). Sixteen sphere lamps hang in the aisles.
     Intended VPLs: area_vpls=1024 (16 x 1024 = 16,384 direct) + env_vpls=4096 +
     indirect_vpls=600000 light paths (indirect_depth=1; ~17% of the paths leave the scene
     without a hit, so they give ~495.5K indirect VPLs) = ~516K lights. Most of the
     indirect power (~87%, on ~8% of the indirect VPLs) lands on the sunlit outside of the
     building (roof, plaza) and reaches the inside only through the openings. -->
<scene version="3.0.0">
    <default name="res_x" value="320"/>
    <default name="res_y" value="240"/>
    <default name="spp" value="1"/>
    <default name="envmap" value="assets/sky_64x32.exr"/>
    <default name="env_scale" value="1.0"/>

    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="72"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="1.2, 1.8, 22.5" target="-0.6, 5.2, -10.0" up="0, 1, 0"/>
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

    <bsdf type="diffuse" id="stone"><rgb name="reflectance" value="0.6, 0.56, 0.5"/></bsdf>
    <bsdf type="diffuse" id="walls"><rgb name="reflectance" value="0.7, 0.65, 0.56"/></bsdf>
    <bsdf type="diffuse" id="ceiling"><rgb name="reflectance" value="0.72, 0.66, 0.55"/></bsdf>
    <bsdf type="roughplastic" id="floor">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.25"/>
        <rgb name="diffuse_reflectance" value="0.4, 0.37, 0.33"/>
    </bsdf>
    <bsdf type="roughplastic" id="metal">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.3"/>
        <rgb name="diffuse_reflectance" value="0.05, 0.05, 0.04"/>
    </bsdf>
    <bsdf type="diffuse" id="lamp"><rgb name="reflectance" value="0, 0, 0"/></bsdf>

    <shape type="ply"><string name="filename" value="generated/hall_stone.ply"/><ref id="stone"/></shape>
    <shape type="ply"><string name="filename" value="generated/hall_walls.ply"/><ref id="walls"/></shape>
    <shape type="ply"><string name="filename" value="generated/hall_ceiling.ply"/><ref id="ceiling"/></shape>
    <shape type="ply"><string name="filename" value="generated/hall_floor.ply"/><ref id="floor"/></shape>
    <shape type="ply"><string name="filename" value="generated/hall_metal.ply"/><ref id="metal"/></shape>

    <!-- sixteen sphere lamps in the aisles (lightcuts_scenes.hall.HALL_LAMPS; radius HALL_LAMP_RADIUS) -->
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="-14"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="-10"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="-6"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="-2"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="2"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="6"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="10"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-7.5" y="6.4" z="14"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="-14"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="-10"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="-6"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="-2"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="2"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="6"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="10"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>
    <shape type="sphere"><point name="center" x="7.5" y="6.4" z="14"/><float name="radius" value="0.25"/><ref id="lamp"/><emitter type="area"><rgb name="radiance" value="40, 34, 26"/></emitter></shape>

    <emitter type="envmap">
        <string name="filename" value="$envmap"/>
        <float name="scale" value="$env_scale"/>
        <!-- the sky's sun turned to shine along the hall, through the roof opening -->
        <transform name="to_world"><rotate y="1" angle="-50"/></transform>
    </emitter>
</scene>
