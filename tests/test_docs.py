"""The plugin reference (docs/reference.md) is the docstrings' parameter tables (never out
of date)."""
import os

from conftest import ROOT
from lightcuts_mi.docs import BEGIN, END, markdown


def test_docs_reference_plugin_reference_matches_docstrings():
    text = open(os.path.join(ROOT, "docs", "reference.md"), encoding="utf-8").read()
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    section = text[text.index(BEGIN) + len(BEGIN):text.index(END)].strip()
    assert section == markdown().strip(), "run: python -m lightcuts_mi.docs --write"


def test_docs_write_rewrites_only_the_section(tmp_path):
    """``python -m lightcuts_mi.docs --write`` replaces what is between the markers and
    keeps the rest of the file."""
    from lightcuts_mi.docs import write

    ref = tmp_path / "reference.md"
    ref.write_text(f"# head\n\n{BEGIN}\nstale\n{END}\n\ntail\n", encoding="utf-8")
    assert write(str(ref))
    text = ref.read_text(encoding="utf-8")
    assert text.startswith(f"# head\n\n{BEGIN}\n") and text.endswith(f"{END}\n\ntail\n")
    assert "stale" not in text and markdown().strip() in text
    assert not write(str(ref))                    # a second run changes nothing


def test_docstring_tables_are_the_schemas():
    """Each integrator's docstring holds its schema's table in Mitsuba's pluginparameters
    format, with every parameter and its default; the command line knows the same names."""
    from lightcuts_mi.cli import integrator_parameters
    from lightcuts_mi.integrators.lightcuts import LightcutsIntegrator
    from lightcuts_mi.integrators.vpl import VPLIntegrator

    for cls in (VPLIntegrator, LightcutsIntegrator):
        table = cls.SCHEMA.table()
        assert table.startswith(".. pluginparameters::") and table in cls.__doc__
        for p in cls.SCHEMA.params:
            assert f" * - {p.name}\n" in table
        assert table.count("(Default: ") == len(cls.SCHEMA.params)
        assert integrator_parameters(cls.PLUGIN_NAME) == cls.SCHEMA.names()
    assert "max_cut_size" in LightcutsIntegrator.SCHEMA.names()
    assert "max_cut_size" not in VPLIntegrator.SCHEMA.names()


def test_schema_reads_defaults_and_refuses_bad_values_by_name():
    import mitsuba as mi
    import pytest
    from lightcuts_mi.integrators.lightcuts import LightcutsIntegrator

    S = LightcutsIntegrator.SCHEMA
    v = S.read(mi.Properties())
    assert v["max_cut_size"] == 1000 and v["cut_size"] == 1 and v["coherence"] == "none"
    p = mi.Properties()
    p["error_bound"] = "total"
    assert S.read(p)["max_cut_size"] == 4000          # a default that depends on another
    for name, bad, msg in (("cut_size", 0, "cut_size' must be >= 1"),
                           ("estimator", "mc", "estimator': unknown value 'mc'; accepted: "
                            "auto, bounded, stochastic"),
                           ("area_vpls", -1, "area_vpls' must be >= 0")):
        p = mi.Properties()
        p[name] = bad
        with pytest.raises(ValueError, match=msg):
            S.read(p)


def _anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    import re

    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_readme_and_docs_links_resolve():
    """Every relative link of the README and docs/*.md names a file of the checkout and,
    with ``#anchor``, one of its headings; the README stays a five-minute read."""
    import re

    docs = os.path.join(ROOT, "docs")
    files = [os.path.join(ROOT, "README.md")] + [
        os.path.join(docs, f) for f in sorted(os.listdir(docs)) if f.endswith(".md")]
    readme = open(files[0], encoding="utf-8").read()
    assert len(readme.splitlines()) <= 300
    checked = 0
    for path in files:
        text = open(path, encoding="utf-8").read()
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue                                     # (http:, https:, mailto:)
            name, _, anchor = target.partition("#")
            dest = os.path.normpath(os.path.join(os.path.dirname(path), name)) if name else path
            assert os.path.exists(dest), f"{os.path.relpath(path, ROOT)}: {target}"
            if anchor and dest.endswith(".md"):
                heads = re.findall(r"^#+ (.+)$", open(dest, encoding="utf-8").read(), re.M)
                assert anchor in {_anchor(h) for h in heads}, \
                    f"{os.path.relpath(path, ROOT)}: {target}"
            checked += 1
    assert checked > 20
