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
        "publish_clock", "dds_profile"}
NOT_PARAMETERS = {"namespace", "params_file", "dds_profile"}
NODE_PARAMETERS = set(PARAMETERS) | {"use_sim_time"}
# the Jazzy launch / launch_ros names these files use (docs.ros.org, Jazzy API)
JAZZY_API = {
    "launch": {"LaunchDescription"},
    "launch.actions": {"DeclareLaunchArgument", "IncludeLaunchDescription",
                       "SetEnvironmentVariable", "OpaqueFunction"},
    "launch.substitutions": {"LaunchConfiguration", "PathJoinSubstitution"},
    "launch.launch_description_sources": {"PythonLaunchDescriptionSource"},
    "launch_ros.actions": {"Node"},
    "launch_ros.parameter_descriptions": {"ParameterValue"},
    "launch_ros.substitutions": {"FindPackageShare"},
    # the package's own helper (warns on unknown arguments)
    "flutter_sim.ros.launch_arguments": {"warn_unknown_arguments"},
}
PY_LAUNCH = sorted(p.name for p in LAUNCH.glob("*.launch.py"))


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


@pytest.mark.parametrize("name", PY_LAUNCH)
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
    assert set(params) <= NODE_PARAMETERS and set(params) == ARGS - NOT_PARAMETERS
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
    assert names <= NODE_PARAMETERS and names == ARGS - NOT_PARAMETERS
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


# -- unknown arguments (issue 17): flutter_sim/ros/launch_arguments.py -----------------------

def test_unknown_argument_warning_names_the_nearest_declared_one():
    from flutter_sim.ros.launch_arguments import unknown_argument_warnings

    got = unknown_argument_warnings(["airspeeed:=140", "record:=false", "foo", "zzz:=1"], ARGS)
    assert len(got) == 2
    assert "'airspeeed'" in got[0] and "airspeeed:=140" in got[0] and "did you mean 'airspeed'" in got[0]
    assert "'zzz'" in got[1] and "declared arguments are" in got[1] and "airspeed" in got[1]
    assert unknown_argument_warnings(["use_sim_tme:=true"], ARGS)[0].endswith(
        "did you mean 'use_sim_time'?")
    assert unknown_argument_warnings([f"{a}:=x" for a in ARGS], ARGS) == []


def _first_action_call(tree):
    """The first element of the LaunchDescription([...]) list (or of the ``actions`` list)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "LaunchDescription":
            lst = node.args[0]
            if isinstance(lst, ast.List) and lst.elts and isinstance(lst.elts[0], ast.Call):
                return lst.elts[0]
        if (isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "actions"
                and isinstance(node.value, ast.List)):
            return node.value.elts[0]
    return None


def _table_names(tree, table: str) -> set:
    """First elements (the names) of the tuples of a module-level list ``table``."""
    value = [n.value for n in tree.body if isinstance(n, ast.Assign)
             and getattr(n.targets[0], "id", "") == table][0]
    return {e.elts[0].value for e in value.elts}


@pytest.mark.parametrize("name", PY_LAUNCH)
def test_each_python_launch_file_checks_its_arguments_first(name):
    """Every launch file's first action is the check, with exactly the names it declares
    (a new launch file, like the plant branch's four fins, must call it too)."""
    tree = _tree(name)
    first = _first_action_call(tree)
    assert first is not None and getattr(first.func, "id", "") in (
        "warn_unknown_arguments", "DeclareLaunchArgument"), name
    if name == "check_arguments.launch.py":       # the XML files' helper: checks in _check
        assert "warn_unknown_arguments(names)" in (LAUNCH / name).read_text()
        return
    assert first.func.id == "warn_unknown_arguments", name
    declared = {c.args[0].value for c in ast.walk(tree) if isinstance(c, ast.Call)
                and getattr(c.func, "id", "") == "DeclareLaunchArgument"
                and isinstance(c.args[0], ast.Constant)}
    if "ARGUMENTS" in (LAUNCH / name).read_text():   # declared from the ARGUMENTS table
        declared |= _table_names(tree, "ARGUMENTS")
    arg = first.args[0]
    if isinstance(arg, ast.Name):               # a module-level tuple of names
        table = [n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == arg.id][0]
        names = {e.value for e in table.elts}
    else:                                       # [a[0] for a in ARGUMENTS]
        assert isinstance(arg, ast.ListComp), (name, ast.dump(arg))
        names = _table_names(tree, arg.generators[0].iter.id)
    assert names == declared, (name, names, declared)


def test_xml_launch_file_checks_its_arguments_and_sets_the_dds_profile():
    root = ET.parse(LAUNCH / "sim_node.launch.xml").getroot()
    children = [c for c in root if c.tag != "arg"]
    inc = children[0]
    assert inc.tag == "include" and inc.get("file").endswith("/launch/check_arguments.launch.py")
    declared = inc.find("arg")
    assert declared.get("name") == "declared" and set(declared.get("value").split(",")) == ARGS
    envs = {e.get("name"): e.get("value") for e in root.findall("set_env")}
    assert envs == {"FASTRTPS_DEFAULT_PROFILES_FILE": "$(var dds_profile)",
                    "FASTDDS_DEFAULT_PROFILES_FILE": "$(var dds_profile)"}
    assert (REPO / "config" / "fastdds_localhost.xml").is_file()
