"""The documentation says what the code declares, and the README stays a front door.

- the generated reference pages (sim_node parameters, the CLI, the fin config schema, the API
  pages) equal what docs/generate.py renders from today's code: a changed parameter, option or
  config key without a rerun of the generator fails here;
- independently of the renderer, every declared parameter (with its default, range and
  read-only flag, as the rclpy descriptor carries them), every CLI option and every key of the
  packaged fin.yaml stands on its page;
- the README is at most 20 KB, keeps the two commands, its relative links resolve, and every
  number in it also stands in a docs page (where the command that regenerates it is).

The Sphinx build itself (0 warnings, -W) is `make docs`: it takes 25-90 s on a shared 2-core
machine, too long for the suite.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("docs_generate", DOCS / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _table_rows(text: str) -> dict[str, list[str]]:
    """First cell (backticks stripped) -> the cells, of every Markdown table row."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            rows[cells[0].strip("`")] = cells
    return rows


def test_generated_pages_are_current():
    gen = _generator()
    bad = gen.stale()
    assert not bad, ("generated docs pages differ from the code; rerun `python docs/generate.py`"
                     f" and commit: {bad}")


def test_parameter_page_holds_every_declared_parameter():
    """Each parameter's row against its rclpy descriptor (what `ros2 param describe` shows)."""
    from flutter_sim.ros.parameters import PARAMETERS, descriptor

    specs = {s.name: s for s in (PARAMETERS.values() if hasattr(PARAMETERS, "values")
                                 else PARAMETERS)}
    rows = _table_rows((DOCS / "reference/parameters.md").read_text())
    assert set(rows) == set(specs), set(rows) ^ set(specs)
    for name, spec in specs.items():
        d = descriptor(spec)
        cells = rows[name]
        assert (cells[5] == "read-only") == d.read_only, (name, cells[5])
        default = cells[2].strip("`")
        if isinstance(spec.default, bool):
            assert default == str(spec.default).lower(), name
        elif isinstance(spec.default, (int, float)):
            assert float(default) == spec.default, (name, default)
        else:
            assert default in (spec.default, '""' if spec.default == "" else None), name
        ranges = list(d.floating_point_range) + list(d.integer_range)
        if ranges:
            lo, hi = (float(x) for x in cells[4].split(" to "))
            assert (lo, hi) == (ranges[0].from_value, ranges[0].to_value), (name, cells[4])
        if d.additional_constraints:
            for choice in d.additional_constraints.split(": ", 1)[1].split(", "):
                assert f"`{choice}`" in cells[4], (name, choice)


def test_cli_page_holds_every_subcommand_and_option():
    import argparse

    from flutter_sim.cli import build_parser

    text = (DOCS / "reference/cli.md").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sections = re.split(r"^## ", text, flags=re.M)
    by_name = {s.split("`", 2)[1]: s for s in sections[1:]}
    assert set(by_name) == {f"flutter-sim {n}" for n in sub.choices}
    for name, child in sub.choices.items():
        section = by_name[f"flutter-sim {name}"]
        for action in child._actions:
            for opt in action.option_strings:
                if opt not in ("-h", "--help"):
                    assert f"`{opt}`" in section, (name, opt)


def test_config_page_holds_every_key_of_the_packaged_fin():
    import yaml

    from flutter_sim.config import default_fin_config_path

    text = (DOCS / "reference/config.md").read_text()
    sections = {s.split("`", 2)[1].split(".")[0]: s
                for s in re.split(r"^## ", text, flags=re.M)[1:]}
    packaged = yaml.safe_load(default_fin_config_path().read_text())
    for section, keys in packaged.items():
        assert section in sections, section
        if section == "sensors":
            keys = {k for sensor in keys.values() for k in sensor}
        for key in keys:
            assert f"| `{key}` |" in sections[section], (section, key)


def test_readme_is_a_front_door():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.encode("utf-8")) <= 20 * 1024, len(readme.encode("utf-8"))
    for command in ("make run", "make test"):
        assert command in readme
    for target, anchor in re.findall(r"\]\(([^)#\s]+)(?:#([^)]*))?\)", readme):
        if "://" in target:
            continue
        assert (ROOT / target).exists(), target
        if anchor:
            headings = re.findall(r"^#+ (.+)$", (ROOT / target).read_text(encoding="utf-8"), re.M)
            assert anchor in {_slug(h) for h in headings}, (target, anchor)


def _slug(heading: str) -> str:
    """A heading's anchor as GitHub (and MyST's heading anchors) spell it: lower case,
    punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_every_readme_number_stands_in_the_docs():
    """A number of the README (two digits or more, or with a decimal point) must also stand
    in a page under docs/, where its command is; one-digit counts and names are left out."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    pages = "\n".join(p.read_text(encoding="utf-8") for p in DOCS.rglob("*.md"))
    prose = re.sub(r"\]\([^)]*\)|`[^`]*`|<[^>]*>", " ", readme)   # links, code names
    numbers = set(re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?![\w.])", prose))
    missing = sorted(n for n in numbers if (len(n) >= 2 or "." in n) and n not in pages)
    assert not missing, f"README numbers not in any docs page: {missing}"


@pytest.mark.parametrize("page", ["plant", "regimes", "turbulence", "nastran", "monitor",
                                  "hardening"])
def test_branch_pages_have_a_place(page):
    """The pages other branches bring exist (as stubs until merged) and are in the toctree."""
    assert (DOCS / f"{page}.md").is_file()
    assert re.search(rf"^{page}$", (DOCS / "index.md").read_text(), re.M)
