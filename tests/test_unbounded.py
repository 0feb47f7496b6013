"""A BSDF without an error bound: its points are never left with an unbounded error."""
import os
import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from conftest import SCENES
from lightcuts_mi.scene_io import load_scene


class _Phong(mi.BSDF):
    """A glossy lobe the bounds know nothing of: ``k cos^n(angle(wo, mirror(wi))) cos_o``."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        self.k = props.get("k", 2.0)
        self.n = props.get("exponent", 40.0)
        self.m_flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [self.m_flags]

    def _f(self, si, wo, active):
        r = mi.reflect(si.wi)
        c = dr.maximum(dr.dot(r, wo), 0.0)
        ok = active & (mi.Frame3f.cos_theta(si.wi) > 0) & (mi.Frame3f.cos_theta(wo) > 0)
        return dr.select(ok, self.k * dr.power(c, self.n) * mi.Frame3f.cos_theta(wo), 0.0)

    def eval(self, ctx, si, wo, active=True):
        return mi.Color3f(self._f(si, wo, active))

    def sample(self, ctx, si, sample1, sample2, active=True):
        bs = dr.zeros(mi.BSDFSample3f)
        return bs, mi.Color3f(0.0)

    def pdf(self, ctx, si, wo, active=True):
        return mi.Float(0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), mi.Float(0.0)

    def to_string(self):
        return "TestPhong[]"


mi.register_bsdf("test_phong", lambda props: _Phong(props))


@pytest.mark.parametrize("coherence, engine", [("none", "wavefront"), ("spatial", "wavefront"),
                                               ("none", "loop")])
def test_unbounded_bsdf_points_are_exact_at_max_cut_size(tmp_path, coherence, engine):
    xml = open(os.path.join(SCENES, "cbox_area.xml")).read()
    assert "<bsdf" in xml
    # every material of the Cornell box becomes the unknown glossy lobe
    for name in ("white", "red", "green", "lightmat"):
        tag = f'<bsdf type="diffuse" id="{name}">'
        assert tag in xml
        xml = xml.replace(tag, f'<bsdf type="test_phong" id="{name}"><float name="exponent" '
                          f'value="40"/></bsdf><bsdf type="diffuse" id="unused_{name}">')
    path = tmp_path / "cbox_phong.xml"
    path.write_text(xml)
    scene = load_scene(str(path), res=(16, 16))
    params = {"area_vpls": 2048, "indirect_vpls": 0}
    bf = np.array(mi.load_dict({"type": "vpl", **params}).render(scene, seed=0, spp=1))
    integ = mi.load_dict({"type": "lightcuts", "max_cut_size": 400, "coherence": coherence,
                          "cut_engine": engine, **params})
    with pytest.warns(UserWarning, match=r"no error bound is known for the BSDF.*\(\d+ points\)"):
        img = np.array(integ.render(scene, seed=0, spp=1))
    s = integ.stats
    assert sum(s["unbounded_points"].values()) > 0 and s["exact_points"] > 0
    lit = bf.mean(2) > 1e-3 * bf.mean()
    rel = np.abs(img.mean(2) - bf.mean(2))[lit] / bf.mean(2)[lit]
    # a point either refined down to single lights (exact) or was summed exactly
    assert rel.max() < 1e-4, rel.max()
