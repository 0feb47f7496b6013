<!-- "Sky dome": the Room's furniture and floor (no walls, no ceiling; the same generated/room_*.ply,
     written by lightcuts_scenes: lightcuts_scenes.ensure_for("scenes/sky_dome.xml")), lit by the Room's
     three area lights, hanging 3 m above the floor, and by an emissive sky sphere of radius 100
     around it (an area emitter on the inside of a sphere) that the camera sees beyond the floor.
     The scene's bounding box is the sky sphere's, 20x the model's: the case of issue 21 (a
     spatial grid over the scene's box puts the whole model in a handful of cells). -->
<scene version="3.0.0">
    <default name="res_x" value="320"/>
    <default name="res_y" value="240"/>
    <default name="spp" value="1"/>

    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="72"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="4.5, 1.75, 3.7" target="-1.6, 0.5, -1.6" up="0, 1, 0"/>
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

        <bsdf type="diffuse" id="floor"><rgb name="reflectance" value="0.42, 0.3, 0.2"/></bsdf>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.78, 0.77, 0.74"/></bsdf>
    <bsdf type="diffuse" id="wood"><rgb name="reflectance" value="0.45, 0.28, 0.15"/></bsdf>
    <bsdf type="diffuse" id="fabric"><rgb name="reflectance" value="0.2, 0.3, 0.45"/></bsdf>
    <bsdf type="diffuse" id="cushion"><rgb name="reflectance" value="0.7, 0.55, 0.3"/></bsdf>
    <bsdf type="diffuse" id="books_a"><rgb name="reflectance" value="0.55, 0.12, 0.1"/></bsdf>
    <bsdf type="diffuse" id="books_b"><rgb name="reflectance" value="0.12, 0.25, 0.45"/></bsdf>
    <bsdf type="diffuse" id="books_c"><rgb name="reflectance" value="0.65, 0.6, 0.45"/></bsdf>
    <bsdf type="diffuse" id="cardboard"><rgb name="reflectance" value="0.55, 0.42, 0.28"/></bsdf>
    <bsdf type="diffuse" id="leaves"><rgb name="reflectance" value="0.12, 0.35, 0.1"/></bsdf>
    <bsdf type="roughplastic" id="glossy">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.15"/>
        <rgb name="diffuse_reflectance" value="0.1, 0.35, 0.4"/>
    </bsdf>
    <bsdf type="diffuse" id="lamp"><rgb name="reflectance" value="0, 0, 0"/></bsdf>

    <shape type="ply"><string name="filename" value="generated/room_floor.ply"/><ref id="floor"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_white.ply"/><ref id="white"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_wood.ply"/><ref id="wood"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_fabric.ply"/><ref id="fabric"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_cushion.ply"/><ref id="cushion"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_books_a.ply"/><ref id="books_a"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_books_b.ply"/><ref id="books_b"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_books_c.ply"/><ref id="books_c"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_cardboard.ply"/><ref id="cardboard"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_glossy.ply"/><ref id="glossy"/></shape>
    <shape type="ply"><string name="filename" value="generated/room_leaves.ply"/><ref id="leaves"/></shape>

    <!-- ceiling lights (centres and half sizes as lightcuts_scenes.room.ROOM_LIGHTS, 3 cm below the
         ceiling, inside their housings), facing down -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.6" y="0.25"/><rotate x="1" angle="90"/><translate x="1.3" y="2.97" z="-1.5"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="30, 27, 22"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.45" y="0.45"/><rotate x="1" angle="90"/><translate x="-2.7" y="2.97" z="0.7"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="30, 27, 22"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.5" y="0.3"/><rotate x="1" angle="90"/><translate x="2.6" y="2.97" z="2.2"/></transform>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="30, 27, 22"/></emitter>
    </shape>
    <!-- the sky: a sphere of radius 100 emitting inwards -->
    <shape type="sphere">
        <float name="radius" value="100"/>
        <boolean name="flip_normals" value="true"/>
        <ref id="lamp"/>
        <emitter type="area"><rgb name="radiance" value="0.35, 0.45, 0.6"/></emitter>
    </shape>
</scene>
