"""Sphinx configuration of the flutter_sim documentation (``make docs``).

Sphinx, because rosdoc2 (what the ROS 2 index builds package docs with) is Sphinx: a ROS user
gets the same kind of site, and the pages stay Markdown through myst-parser, so they read on a
repository browser too. API pages come from the docstrings (sphinx.ext.autodoc). The build runs
with -W: a warning fails it.
"""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))   # the package of this checkout, not an installed one

project = "flutter_sim"
author = "flutter_sim maintainers"
copyright = "flutter_sim maintainers"

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax", "sphinx.ext.viewcode"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# Markdown: heading anchors so that [Time](node.md#time) links resolve in the site as on a
# repository browser; $...$ maths.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath", "colon_fence"]

# autodoc: members in source order, with their docstrings; the package's docstrings are plain
# text with ``literal`` markup, read as reStructuredText.
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_class_signature = "separated"

html_theme = "sphinx_rtd_theme"
html_title = "flutter_sim"


# -- the package's docstrings -----------------------------------------------------------------
# They are written as plain text for a terminal (``help()``): maths with bars (|x|, |s|),
# asterisks (a*b, x*), and indented continuation or formula lines without the blank line that
# reStructuredText wants around a block. Read literally as reST, each of those is a markup
# error. So before autodoc parses a docstring, this makes it say in reST what it says as text:
# a bar or asterisk outside ``literals`` is escaped, and a change of indentation gets its blank
# line. Real reST (``literals``, bullet lists, :math: roles) passes through unchanged.
import re as _re

_BULLET = _re.compile(r"^(\s*)([-*+]|\d+[.)])\s")


def _escape_text(part: str) -> str:
    part = part.replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*")
    # a name ending in an underscore is a reST hyperlink reference (alpha_): keep it a name
    return _re.sub(r"(\w)_(?=\W|$)", r"\1\\_", part)


def _escape_line(line: str, in_literal: bool) -> tuple[str, bool]:
    """The line with its text outside ``literals`` escaped; whether a literal is still open at
    its end (a literal may run over a line break)."""
    parts = line.split("``")
    out = []
    for i, p in enumerate(parts):
        if i:
            out.append("``")
            in_literal = not in_literal
        if in_literal:
            out.append(p)
        else:
            m = _BULLET.match(p) if i == 0 else None
            out.append(p[:m.end()] + _escape_text(p[m.end():]) if m else _escape_text(p))
    return "".join(out), in_literal


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def plain_docstring_to_rst(app, what, name, obj, options, lines):
    out, prev, item, in_literal = [], "", None, False   # item: (bullet, text) indent of a list item

    def blank():
        if out and out[-1].strip():
            out.append("")

    for line in lines:
        if not line.strip() or in_literal:   # a literal's second line: part of the same text
            text, in_literal = _escape_line(line, in_literal)
            out.append(text)
            prev = line if line.strip() else ""
            continue
        ind, m = _indent(line), _BULLET.match(line)
        if m:
            # a list starts after a blank line; the next item of the same list needs none
            if not (item and ind == item[0] and prev.strip()):
                blank()
            item = (ind, m.end())
        elif item is not None:
            if ind == item[1] and prev.strip() and _indent(prev) in item:
                pass                      # the item's own text, continued
            elif ind <= item[0]:
                blank()                   # the list ends
                item = None
            elif ind != _indent(prev):
                blank()                   # a block inside the item, or back to its text
        elif prev.strip() and ind != _indent(prev):
            blank()                       # a block (formula, table) or its end
        text, in_literal = _escape_line(line, in_literal)
        if _re.match(r"\s*[/-]\S", text):
            text = text.replace(text.lstrip()[0], "\\" + text.lstrip()[0], 1)  # not an option list
        out.append(text)
        prev = line
    lines[:] = out


def setup(app):
    app.connect("autodoc-process-docstring", plain_docstring_to_rst)
