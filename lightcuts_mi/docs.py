"""Render the integrators' XML parameter tables (from their schemas) as Markdown.

    python -m lightcuts_mi.docs            # print the tables
    python -m lightcuts_mi.docs --write    # rewrite them in docs/reference.md

The plugin reference, ``docs/reference.md``, holds this output between its
``<!-- BEGIN PLUGIN REFERENCE -->`` and ``<!-- END PLUGIN REFERENCE -->`` markers;
``--write`` replaces what is between them, and ``tests/test_docs.py`` keeps the two in sync.
"""
from __future__ import annotations

import os
import re

BEGIN, END = "<!-- BEGIN PLUGIN REFERENCE -->", "<!-- END PLUGIN REFERENCE -->"
#: the plugin reference in the repository (the checkout this package is imported from)
REFERENCE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         "docs", "reference.md")


def integrator_docs() -> dict:
    """name -> (summary line, :class:`~lightcuts_mi.props.Schema`) of each integrator."""
    from .integrators.lightcuts import LightcutsIntegrator
    from .integrators.vpl import VPLIntegrator

    return {c.PLUGIN_NAME: (c.__doc__.strip().splitlines()[0], c.SCHEMA)
            for c in (VPLIntegrator, LightcutsIntegrator)}


def markdown() -> str:
    """The plugin reference's generated section: each integrator's parameter table."""
    parts = []
    for name, (summary, schema) in integrator_docs().items():
        parts.append(f"### `{name}`\n\n{summary}\n")
        parts.append("| name | type | default | meaning |")
        parts.append("|---|---|---|---|")
        for p in schema.params:
            cells = (p.name, _TYPES[p.kind], p.shown_default, p.doc)
            parts.append("| " + " | ".join(re.sub(r"\s+", " ", c).replace("|", "\\|")
                                           for c in cells) + " |")
        parts.append("")
    return "\n".join(parts)


_TYPES = {bool: "bool", int: "int", float: "float", str: "string"}


def section(text: str) -> str:
    """The generated section of a plugin reference's text: what is between the markers."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"no {BEGIN} ... {END} section")
    return text[text.index(BEGIN) + len(BEGIN):text.index(END)].strip()


def write(path: str = REFERENCE) -> bool:
    """Replace the section between the markers in ``path`` with :func:`markdown`; True if
    the file changed."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    section(text)                                   # the markers are there
    head, tail = text[:text.index(BEGIN)], text[text.index(END):]
    new = f"{head}{BEGIN}\n{markdown().strip()}\n{tail}"
    if new == text:
        return False
    with open(path, "w", encoding="utf-8") as f:
        f.write(new)
    return True


def main(argv=None) -> int:
    import argparse
    import sys

    import mitsuba as mi

    import lightcuts_mi  # noqa: F401  (libLLVM, registration)

    ap = argparse.ArgumentParser(prog="python -m lightcuts_mi.docs", description=(
        "Print the integrators' parameter tables as Markdown, or rewrite them in the "
        "plugin reference between its BEGIN/END PLUGIN REFERENCE markers."))
    ap.add_argument("--write", nargs="?", const=REFERENCE, metavar="FILE",
                    help=f"rewrite the section in FILE (default: {REFERENCE})")
    args = ap.parse_args(argv)
    if mi.variant() is None:
        mi.set_variant("llvm_ad_rgb")
    if args.write is None:
        print(markdown())
        return 0
    try:
        changed = write(args.write)
    except (OSError, ValueError) as e:
        print(f"lightcuts_mi.docs: error: {args.write}: {e}", file=sys.stderr)
        return 2
    print(f"{args.write}: {'rewritten' if changed else 'up to date'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
