"""The Foxglove layout of sim_node's topics (a bag, or ``flutter-sim view``), built with
foxglove-sdk's layout types; ``flutter-sim layout`` writes it, docs/foxglove/flutter_sim.json is
the root-namespace one (docs/foxglove/make_layout.py).

  left, top     root pitch alpha [rad] and pitch rate [rad/s] (root_pitch, header stamps)
  left, bottom  normal acceleration at the tip sensors [m/s^2] (tip_accel/*)
  right, top    the regime the node publishes (damped | lco | chaotic | divergent) over time
  right, 2nd    /diagnostics summary (regime level, recording errors)
  right, 3rd    ground_truth: the linear modes' frequencies and damping ratios (with and without
                k_alpha) and the flutter margin U_f - U, as a key/value table
  right, bottom run_events (parameter changes, restarts, divergence), raw

namespace: the node's namespace (``fin1`` or ``/fin1``; default the root): every relative
topic of the node moves under it; /diagnostics stays global (ROS convention).
"""

from __future__ import annotations

import json

__all__ = ["layout", "layout_json", "DEFAULT_SENSORS"]

DEFAULT_SENSORS = ("leading_edge", "trailing_edge")


def _prefix(namespace: str) -> str:
    ns = "/" + str(namespace).strip("/")
    return "" if ns == "/" else ns


def layout(sensors, namespace: str = "/"):
    import foxglove.layouts as fl

    ns = _prefix(namespace)
    pitch = fl.PlotPanel(title="root pitch", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f"{ns}/root_pitch.position[0]", label="alpha [rad]",
                      timestamp_method="headerStamp"),
        fl.PlotSeries(value=f"{ns}/root_pitch.velocity[0]", label="alpha rate [rad/s]",
                      timestamp_method="headerStamp", use_right_y_axis=True),
    ], show_legend=True))
    accel = fl.PlotPanel(title="tip normal acceleration", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f"{ns}/tip_accel/{s}.linear_acceleration.z", label=f"{s} [m/s^2]",
                      timestamp_method="headerStamp") for s in sensors], show_legend=True))
    regime = fl.StateTransitionsPanel(title="regime", config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value=f"{ns}/regime.data", label="regime",
                                  timestamp_method="receiveTime")]))
    diagnostics = fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig(
        topic_to_render="/diagnostics", sort_by_level=True))
    truth = fl.TablePanel(title="ground truth: linear modes and flutter margin",
                          config=fl.TableConfig(topic_path=f"{ns}/ground_truth.status[0].values"))
    events = fl.RawMessagesPanel(title="run_events",
                                 config=fl.RawMessagesConfig(topic_path=f"{ns}/run_events.data"))
    left = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=pitch), fl.SplitItem(proportion=1, content=accel)])
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=regime), fl.SplitItem(proportion=1, content=diagnostics),
        fl.SplitItem(proportion=1, content=truth), fl.SplitItem(proportion=1, content=events)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=left), fl.SplitItem(proportion=1, content=right)]))


def layout_json(sensors, namespace: str = "/") -> str:
    return json.dumps(json.loads(layout(list(sensors), namespace).to_json()), indent=2) + "\n"
