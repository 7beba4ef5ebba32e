"""Write docs/foxglove/flutter_test.json, the Foxglove layout of a flutter test rehearsal
(launch/flutter_test.launch.py: sim_node flying a test card + flutter_monitor), with
foxglove-sdk's layout types, like make_layout.py:
  left, top     root pitch alpha [rad] (root_pitch) and the tip accelerations (tip_accel/*)
  left, bottom  the monitor's critical-mode damping ratio and frequency
                (/flutter_monitor/estimates: columns of flutter_sim/monitor/estimates.py)
  right, top    predicted flutter speed and its interval [m/s], and the LCO/onset alarm
  right, 2nd    ground_truth: the linear modes and the flutter margin (key/value table)
  right, bottom run_events (card and point start/end, divergence), raw

    python docs/foxglove/make_flutter_test_layout.py [SENSOR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
from flutter_sim.monitor.estimates import ESTIMATE_COLUMNS, ESTIMATES_TOPIC  # noqa: E402


def _col(name: str) -> str:
    """Plot path of an estimates column (one row per message: data[i] is column i)."""
    return f"{ESTIMATES_TOPIC}.data[{ESTIMATE_COLUMNS.index(name)}]"


def layout(sensors: list[str]) -> fl.Layout:
    pitch = fl.PlotPanel(title="root pitch and tip accelerations", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value="/root_pitch.position[0]", label="alpha [rad]",
                      timestamp_method="headerStamp"),
        *[fl.PlotSeries(value=f"/tip_accel/{s}.linear_acceleration.z", label=f"{s} [m/s^2]",
                        timestamp_method="headerStamp", use_right_y_axis=True) for s in sensors],
    ], show_legend=True))
    damping = fl.PlotPanel(title="critical mode (monitor)", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=_col("damping_ratio"), label="damping ratio zeta",
                      timestamp_method="receiveTime"),
        fl.PlotSeries(value=_col("frequency_hz"), label="frequency [Hz]",
                      timestamp_method="receiveTime", use_right_y_axis=True),
    ], show_legend=True))
    margin = fl.PlotPanel(title="predicted flutter speed [m/s] and onset alarm",
                          config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=_col("flutter_speed_m_s"), label="U_f (ZW margin)",
                      timestamp_method="receiveTime"),
        fl.PlotSeries(value=_col("flutter_speed_lo_m_s"), label="interval low",
                      timestamp_method="receiveTime"),
        fl.PlotSeries(value=_col("flutter_speed_hi_m_s"), label="interval high",
                      timestamp_method="receiveTime"),
        fl.PlotSeries(value=_col("lco_alarm"), label="LCO/onset alarm",
                      timestamp_method="receiveTime", use_right_y_axis=True),
    ], show_legend=True))
    truth = fl.TablePanel(title="ground truth: linear modes and flutter margin",
                          config=fl.TableConfig(topic_path="/ground_truth.status[0].values"))
    events = fl.RawMessagesPanel(title="run_events")
    left = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=pitch), fl.SplitItem(proportion=1, content=damping)])
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=margin), fl.SplitItem(proportion=1, content=truth),
        fl.SplitItem(proportion=1, content=events)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=2, content=right)]))


def layout_json(sensors: list[str]) -> str:
    return json.dumps(json.loads(layout(sensors).to_json()), indent=2) + "\n"


if __name__ == "__main__":
    sensors = sys.argv[1:] or ["leading_edge", "trailing_edge"]
    (HERE / "flutter_test.json").write_text(layout_json(sensors))
    print(HERE / "flutter_test.json")
