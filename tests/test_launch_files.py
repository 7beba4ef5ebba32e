"""The launch files (launch/), checked without ``launch`` (not installable here): the XML is
well formed and declares the same arguments as its Python twin; every executable they start
is a console script of setup.py; every parameter they set is one the node declares (or
rclpy's use_sim_time); the Python files parse and use only the Jazzy launch API names below.
That colcon installs them: tests/test_colcon.py."""

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from flutter_sim.ros.parameters import PARAMETERS

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / "launch"
ARGS = {"namespace", "params_file", "airspeed", "record", "record_dir", "use_sim_time",
        "publish_clock"}
NODE_PARAMETERS = set(PARAMETERS) | {"use_sim_time"}
# the Jazzy launch / launch_ros names these files use (docs.ros.org, Jazzy API)
JAZZY_API = {
    "launch": {"LaunchDescription"},
    "launch.actions": {"DeclareLaunchArgument", "IncludeLaunchDescription"},
    "launch.substitutions": {"LaunchConfiguration", "PathJoinSubstitution"},
    "launch.launch_description_sources": {"PythonLaunchDescriptionSource"},
    "launch_ros.actions": {"Node"},
    "launch_ros.parameter_descriptions": {"ParameterValue"},
    "launch_ros.substitutions": {"FindPackageShare"},
}


def _console_scripts() -> set:
    text = (REPO / "setup.py").read_text()
    return set(re.findall(r'"([\w-]+) = flutter_sim[\w.]*:\w+"', text))


def _tree(name):
    return ast.parse((LAUNCH / name).read_text(), filename=name)


def _imports(tree) -> dict:
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            out.setdefault(node.module, set()).update(a.name for a in node.names)
    return out


@pytest.mark.parametrize("name", ["sim_node.launch.py", "two_fins.launch.py",
                                  "four_fins.launch.py"])
def test_python_launch_files_use_the_jazzy_api(name):
    tree = _tree(name)
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs
    for module, names in _imports(tree).items():
        assert module in JAZZY_API and names <= JAZZY_API[module], (module, names)


def test_sim_node_launch_py_arguments_executable_and_parameters():
    tree = _tree("sim_node.launch.py")
    src = (LAUNCH / "sim_node.launch.py").read_text()
    args = {elt.elts[0].value for n in ast.walk(tree) if isinstance(n, ast.Assign)
            and getattr(n.targets[0], "id", "") == "ARGUMENTS" for elt in n.value.elts}
    assert args == ARGS
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, "id", "") == "Node"]
    assert len(calls) == 1
    kw = {k.arg: k.value for k in calls[0].keywords}
    assert kw["package"].value == "flutter_sim"
    assert kw["executable"].value in _console_scripts()
    params = [k.value for d in ast.walk(kw["parameters"]) if isinstance(d, ast.Dict)
              for k in d.keys]
    assert set(params) <= NODE_PARAMETERS and set(params) == ARGS - {"namespace", "params_file"}
    assert "sim_node.yaml" in src and (REPO / "config" / "sim_node.yaml").is_file()


def test_xml_twin_is_well_formed_and_matches():
    root = ET.parse(LAUNCH / "sim_node.launch.xml").getroot()
    assert root.tag == "launch"
    assert {a.get("name") for a in root.findall("arg")} == ARGS
    nodes = root.findall("node")
    assert len(nodes) == 1
    node = nodes[0]
    assert node.get("pkg") == "flutter_sim" and node.get("exec") in _console_scripts()
    params = node.findall("param")
    assert any(p.get("from") == "$(var params_file)" for p in params)
    names = {p.get("name") for p in params if p.get("name")}
    assert names <= NODE_PARAMETERS and names == ARGS - {"namespace", "params_file"}
    # every $(var x) refers to a declared argument
    used = set(re.findall(r"\$\(var (\w+)\)", (LAUNCH / "sim_node.launch.xml").read_text()))
    assert used <= ARGS


def test_two_fins_are_namespaced_and_only_one_clock():
    src = (LAUNCH / "two_fins.launch.py").read_text()
    assert '("fin1", "airspeed1"), ("fin2", "airspeed2")' in src
    assert '"publish_clock": "false"' in src
    assert "sim_node.launch.py" in src and (LAUNCH / "sim_node.launch.py").is_file()


def test_four_fins_are_namespaced_and_none_publishes_clock():
    # four sim_node processes (fin1 .. fin4), each through sim_node.launch.py with its own
    # namespace and airspeed argument; no /clock (four clock sources would make it jump)
    tree = _tree("four_fins.launch.py")
    fins = [n for n in tree.body if isinstance(n, ast.Assign)
            and getattr(n.targets[0], "id", "") == "FINS"][0]
    rows = [tuple(e.value for e in elt.elts) for elt in fins.value.elts]
    assert [r[0] for r in rows] == ["fin1", "fin2", "fin3", "fin4"]
    assert len({r[1] for r in rows}) == 4 and all(float(r[2]) > 0 for r in rows)
    src = (LAUNCH / "four_fins.launch.py").read_text()
    assert '"publish_clock": "false"' in src and "sim_node.launch.py" in src
