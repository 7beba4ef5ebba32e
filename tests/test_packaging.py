"""Packaging: the licence the package states is there in full, and every third-party module the
package imports is declared as a dependency (setup.py for pip, package.xml for rosdep)."""

import ast
import re
import sys
from importlib.metadata import packages_distributions
from pathlib import Path
from xml.etree import ElementTree

REPO = Path(__file__).resolve().parents[1]


def test_license_is_the_apache_2_text():
    text = (REPO / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION" in text
    assert "END OF TERMS AND CONDITIONS" in text and len(text) > 10_000
    pkg = ElementTree.parse(REPO / "package.xml").getroot()
    assert pkg.findtext("license") == "Apache-2.0"
    assert 'license="Apache-2.0"' in (REPO / "setup.py").read_text()


def _imported_top_level_modules() -> set[str]:
    names = set()
    for path in (REPO / "flutter_sim").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"flutter_sim", "__future__"}


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_imported_module_is_declared():
    setup = (REPO / "setup.py").read_text()
    block = re.search(r"install_requires=\[(.*?)\n\s*\],", setup, re.S).group(1)
    # extras count as declared: pyNastran is one (setup.py: its numpy < 2 pin keeps it out of
    # install_requires, and the Makefile installs it without its dependencies)
    extras = re.search(r"extras_require=\{(.*?)\},", setup, re.S)
    block += extras.group(1) if extras else ""
    required = {_normal(re.split(r"[<>=\[ ]", r)[0]) for r in re.findall(r'"([^"]+)"', block)}
    pkg = ElementTree.parse(REPO / "package.xml").getroot()
    ros_deps = {e.text for e in pkg.findall("exec_depend")}
    dists = packages_distributions()
    missing = []
    for module in sorted(_imported_top_level_modules()):
        owners = {_normal(d) for d in dists.get(module, [])}
        if module in ros_deps:                 # a ROS package (rclpy, std_msgs, ...)
            continue
        if not owners & required:
            missing.append((module, sorted(owners)))
    assert missing == [], f"imported but not declared in setup.py or package.xml: {missing}"
