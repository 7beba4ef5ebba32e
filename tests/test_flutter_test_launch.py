"""launch/flutter_test.launch.py and docs/foxglove/flutter_test.json, checked without
``launch`` (as tests/test_launch_files.py does): the launch file uses only the Jazzy launch
API, starts sim_node and flutter_monitor (console scripts of setup.py) with parameters the
monitor declares, and its default card exists; the layout is the one its generator writes and
every estimates path points at a column of the convention."""

import ast
import json
import re
import sys
from pathlib import Path

import pytest
import yaml

from flutter_sim.monitor.estimates import ESTIMATE_COLUMNS

REPO = Path(__file__).resolve().parents[1]
JAZZY_API = {
    "launch": {"LaunchDescription"},
    "launch.actions": {"DeclareLaunchArgument", "SetEnvironmentVariable"},
    "flutter_sim.ros.launch_arguments": {"warn_unknown_arguments"},
    "launch.substitutions": {"LaunchConfiguration", "PathJoinSubstitution"},
    "launch_ros.actions": {"Node"},
    "launch_ros.parameter_descriptions": {"ParameterValue"},
    "launch_ros.substitutions": {"FindPackageShare"},
}
MONITOR_PARAMETERS = {"air_density", "record_dir", "sample_block_topic"}


def test_launch_file_starts_plant_and_monitor():
    src = (REPO / "launch" / "flutter_test.launch.py").read_text()
    tree = ast.parse(src)
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom):
            assert {a.name for a in n.names} <= JAZZY_API[n.module], n.module
    scripts = set(re.findall(r'"([\w-]+) = flutter_sim[\w.]*:\w+"', (REPO / "setup.py").read_text()))
    nodes = {}
    for n in ast.walk(tree):
        if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Node":
            kw = {k.arg: k.value for k in n.keywords}
            params = {k.value for d in ast.walk(kw["parameters"]) if isinstance(d, ast.Dict)
                      for k in d.keys}
            nodes[kw["executable"].value] = params
    assert set(nodes) == {"sim_node", "flutter_monitor"} and set(nodes) <= scripts
    assert nodes["flutter_monitor"] <= MONITOR_PARAMETERS
    from flutter_sim.ros.parameters import PARAMETERS

    # every sim_node parameter the launch sets is one sim_node declares (test_card included)
    assert "test_card" in nodes["sim_node"] and nodes["sim_node"] <= set(PARAMETERS)
    src_mon = (REPO / "flutter_sim" / "ros" / "monitor_node.py").read_text()
    for p in MONITOR_PARAMETERS:
        assert f'declare_parameter("{p}"' in src_mon
    # the default card the plant flies is the package's config/test_cards/default.yaml
    assert '"config", "test_cards"' in src and '"default.yaml"' in src
    assert (REPO / "config" / "test_cards" / "default.yaml").is_file()


def _paths(node):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "topicPath") and isinstance(v, str) and v.startswith("/"):
                yield v
            else:
                yield from _paths(v)
    elif isinstance(node, list):
        for v in node:
            yield from _paths(v)


def test_layout_is_generated_and_names_estimate_columns():
    pytest.importorskip("foxglove.layouts")
    layout = REPO / "docs" / "foxglove" / "flutter_test.json"
    sys.path.insert(0, str(layout.parent))
    try:
        import make_flutter_test_layout
    finally:
        sys.path.pop(0)
    sensors = list(yaml.safe_load((REPO / "config" / "fin.yaml").read_text())["sensors"])
    assert layout.read_text() == make_flutter_test_layout.layout_json(sensors)
    est = [p for p in _paths(json.loads(layout.read_text()))
           if p.startswith("/flutter_monitor/estimates")]
    assert len(est) >= 5
    for p in est:
        i = int(re.fullmatch(r"/flutter_monitor/estimates\.data\[(\d+)\]", p).group(1))
        assert i < len(ESTIMATE_COLUMNS)
