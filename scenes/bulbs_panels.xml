<!-- Many-emitter night street of mixed emitter sizes: the scene of bulbs.xml, a 52 m
     street between two rows of facades (brick and plaster, recessed dark-glass windows
     with sills, cornices, shop fronts under red and green awnings) and a theatre with a
     marquee canopy and a blade sign; a wet road (roughplastic, alpha 0.08), sidewalks,
     unlit lamp posts, benches, bollards, two parked cars (red paint: roughplastic,
     alpha 0.15; chrome: roughconductor, alpha 0.25). Lit only by 2,194 bulbs (radius
     0.035 m): 1,806 hang from 43 festoon strings across the street (warm white, 30% of
     the strings in patterns of coloured bulbs), 388 sit on the theatre's marquee and
     sign. Among the bulbs, 4 big panels (rectangle area emitters, one-sided): the
     marquee's lit ceiling, two billboards on the left facades and a screen on the
     building closing the street, emitting 2374.9, 1758.23, 1662.02 RGB together. It
     loads bulbs.xml's files (generated/bulbs_*.ply and the fragment
     generated/bulbs_lights.xml). The meshes are written by lightcuts_scenes
     (lightcuts_scenes.ensure_for(this file) or `python scenes/make_scenes.py
     bulbs_panels`: not committed). Total emitted power 5097.54, 3558.79, 2295.97 RGB
     (pi * L * area over the bulbs). Intended VPLs: area_vpls=8 per area emitter (the
     panels' light is then coarse: their emitter leaves or more VPLs sample it). Written
     by lightcuts_scenes.bulbs.bulbs_xml (scenes/make_scenes.py, option xml). -->
<scene version="3.0.0">
    <default name="res_x" value="320"/>
    <default name="res_y" value="240"/>
    <default name="spp" value="1"/>

    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="70"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="1.0, 1.7, 5.0" target="-0.8, 3.2, -30.0" up="0, 1, 0"/>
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

    <bsdf type="roughplastic" id="road">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.08"/>
        <float name="int_ior" value="1.33"/>
        <rgb name="diffuse_reflectance" value="0.04, 0.04, 0.045"/>
    </bsdf>
    <bsdf type="diffuse" id="markings"><rgb name="reflectance" value="0.65, 0.65, 0.6"/></bsdf>
    <bsdf type="diffuse" id="sidewalk"><rgb name="reflectance" value="0.32, 0.31, 0.3"/></bsdf>
    <bsdf type="diffuse" id="facade_a"><rgb name="reflectance" value="0.45, 0.24, 0.17"/></bsdf>
    <bsdf type="diffuse" id="facade_b"><rgb name="reflectance" value="0.62, 0.57, 0.48"/></bsdf>
    <bsdf type="diffuse" id="theatre"><rgb name="reflectance" value="0.55, 0.5, 0.42"/></bsdf>
    <bsdf type="diffuse" id="trim"><rgb name="reflectance" value="0.7, 0.68, 0.62"/></bsdf>
    <bsdf type="roughplastic" id="glass">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.05"/>
        <rgb name="diffuse_reflectance" value="0.02, 0.02, 0.025"/>
    </bsdf>
    <bsdf type="diffuse" id="awning_a"><rgb name="reflectance" value="0.5, 0.08, 0.07"/></bsdf>
    <bsdf type="diffuse" id="awning_b"><rgb name="reflectance" value="0.1, 0.3, 0.15"/></bsdf>
    <bsdf type="roughconductor" id="metal">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.25"/>
        <string name="material" value="Cr"/>
    </bsdf>
    <bsdf type="diffuse" id="wood"><rgb name="reflectance" value="0.4, 0.25, 0.13"/></bsdf>
    <bsdf type="roughplastic" id="paint">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.15"/>
        <rgb name="diffuse_reflectance" value="0.45, 0.04, 0.04"/>
    </bsdf>
    <bsdf type="diffuse" id="tyres"><rgb name="reflectance" value="0.03, 0.03, 0.03"/></bsdf>
    <bsdf type="diffuse" id="wire"><rgb name="reflectance" value="0.03, 0.03, 0.03"/></bsdf>
    <bsdf type="diffuse" id="bulb"><rgb name="reflectance" value="0, 0, 0"/></bsdf>

    <shape type="ply"><string name="filename" value="generated/bulbs_road.ply"/><ref id="road"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_markings.ply"/><ref id="markings"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_sidewalk.ply"/><ref id="sidewalk"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_facade_a.ply"/><ref id="facade_a"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_facade_b.ply"/><ref id="facade_b"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_theatre.ply"/><ref id="theatre"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_trim.ply"/><ref id="trim"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_glass.ply"/><ref id="glass"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_awning_a.ply"/><ref id="awning_a"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_awning_b.ply"/><ref id="awning_b"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_metal.ply"/><ref id="metal"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_wood.ply"/><ref id="wood"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_paint.ply"/><ref id="paint"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_tyres.ply"/><ref id="tyres"/></shape>
    <shape type="ply"><string name="filename" value="generated/bulbs_wire.ply"/><ref id="wire"/></shape>

    <include filename="generated/bulbs_lights.xml"/>

    <shape type="rectangle" id="panel_marquee">
        <transform name="to_world"><matrix value="0 4.48 0 5.1 0 0 -1 3.495 -1.38 0 0 -14 0 0 0 1"/></transform>
        <ref id="bulb"/>
        <emitter type="area"><rgb name="radiance" value="12, 10.5, 8"/></emitter>
    </shape>
    <shape type="rectangle" id="panel_billboard_near">
        <transform name="to_world"><matrix value="0 -0 1 -6.3 0 0.8 0 7.1 -2 0 0 -10 0 0 0 1"/></transform>
        <ref id="bulb"/>
        <emitter type="area"><rgb name="radiance" value="13, 18, 25"/></emitter>
    </shape>
    <shape type="rectangle" id="panel_billboard_far">
        <transform name="to_world"><matrix value="0 -0 1 -6.3 0 0.8 0 7.1 -2 0 0 -28 0 0 0 1"/></transform>
        <ref id="bulb"/>
        <emitter type="area"><rgb name="radiance" value="25, 12, 20"/></emitter>
    </shape>
    <shape type="rectangle" id="panel_screen">
        <transform name="to_world"><matrix value="3 0 0 0 0 1.2 0 5.2 0 0 1 -43.95 0 0 0 1"/></transform>
        <ref id="bulb"/>
        <emitter type="area"><rgb name="radiance" value="15, 7.5, 3"/></emitter>
    </shape>
</scene>
