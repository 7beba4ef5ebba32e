"""docs/foxglove/flutter_sim.json: the Foxglove layout is what docs/foxglove/make_layout.py
writes (foxglove-sdk's layout types), and every message path in it names a topic sim_node
publishes and a field that its message type has."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / "docs" / "foxglove" / "flutter_sim.json"
TYPES = {"/root_pitch": ("sensor_msgs.msg", "JointState"), "/regime": ("std_msgs.msg", "String"),
         "/tip_accel/": ("sensor_msgs.msg", "Imu"), "/run_events": ("std_msgs.msg", "String")}


def _paths(node):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "topicToRender", "topicPath") and isinstance(v, str) and v.startswith("/"):
                yield v
            else:
                yield from _paths(v)
    elif isinstance(node, list):
        for v in node:
            yield from _paths(v)


def test_layout_is_the_generated_one():
    pytest.importorskip("foxglove.layouts")
    sys.path.insert(0, str(LAYOUT.parent))
    try:
        import make_layout
    finally:
        sys.path.pop(0)
    sensors = list(yaml.safe_load((REPO / "config" / "fin.yaml").read_text())["sensors"])
    assert LAYOUT.read_text() == make_layout.layout_json(sensors)


def test_layout_paths_name_the_node_topics_and_fields():
    import importlib

    layout = json.loads(LAYOUT.read_text())
    sensors = set(yaml.safe_load((REPO / "config" / "fin.yaml").read_text())["sensors"])
    paths = list(_paths(layout))
    assert any(p.startswith("/root_pitch.position") for p in paths)
    assert {p.split("/")[2].split(".")[0] for p in paths if p.startswith("/tip_accel/")} == sensors
    assert "/diagnostics" in paths and "/regime.data" in paths
    # the ground truth table: the key/values of the node's one ground-truth status
    assert "/ground_truth.status[0].values" in paths
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    assert hasattr(DiagnosticArray(), "status") and hasattr(DiagnosticStatus(), "values")
    for path in paths:
        if path in ("/diagnostics", "/ground_truth.status[0].values"):
            continue
        topic, _, fields = path.partition(".")
        key = "/tip_accel/" if topic.startswith("/tip_accel/") else topic
        module, name = TYPES[key]
        value = getattr(importlib.import_module(module), name)()
        for part in fields.split("."):
            m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
            value = getattr(value, m.group(1))       # AttributeError: no such field
            if m.group(2) is not None:
                assert hasattr(value, "__len__"), path   # an array field
                value = 0.0


def _panels(node):
    if isinstance(node, dict):
        if node.get("type") == "panel":
            yield node
        for v in node.values():
            yield from _panels(v)
    elif isinstance(node, list):
        for v in node:
            yield from _panels(v)


def test_every_panel_has_its_topic():
    """Issue 17: the run_events panel had no topic (an empty RawMessages config)."""
    layout = json.loads(LAYOUT.read_text())
    panels = list(_panels(layout))
    assert len(panels) == 6
    for panel in panels:
        assert list(_paths(panel["config"])), panel
    raw = [p for p in panels if p["panelType"] == "RawMessages"][0]
    assert raw["config"]["topicPath"] == "/run_events.data"


def test_layout_of_a_namespaced_fin(tmp_path):
    """``flutter-sim layout --namespace fin1``: every node topic under /fin1, /diagnostics
    global; the root-namespace one is the docs' file; a bad namespace is exit 2."""
    pytest.importorskip("foxglove.layouts")
    cli = Path(sys.executable).parent / "flutter-sim"
    out = tmp_path / "fin1.json"
    proc = subprocess.run([str(cli), "layout", "--namespace", "fin1", "-o", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    paths = list(_paths(json.loads(out.read_text())))
    assert len(paths) == len(list(_paths(json.loads(LAYOUT.read_text())))) == 8
    assert all(p.startswith("/fin1/") for p in paths if p != "/diagnostics"), paths
    assert "/fin1/run_events.data" in paths and "/diagnostics" in paths
    root = subprocess.run([str(cli), "layout"], capture_output=True, text=True, timeout=120)
    assert root.returncode == 0 and root.stdout == LAYOUT.read_text()
    bad = subprocess.run([str(cli), "layout", "--namespace", "fin 1"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "fin 1" in bad.stderr
