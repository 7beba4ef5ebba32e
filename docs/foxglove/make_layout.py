"""Write docs/foxglove/flutter_sim.json, the Foxglove layout for sim_node's topics in the root
namespace (flutter_sim/ros/layout.py builds it; ``flutter-sim layout --namespace NS`` writes
the one of a namespaced fin):

    python docs/foxglove/make_layout.py [SENSOR ...]   (default: leading_edge trailing_edge)
"""

from __future__ import annotations

import sys
from pathlib import Path

from flutter_sim.ros.layout import DEFAULT_SENSORS
from flutter_sim.ros.layout import layout_json as _layout_json

HERE = Path(__file__).resolve().parent


def layout_json(sensors: list[str]) -> str:
    return _layout_json(sensors, "/")


if __name__ == "__main__":
    sensors = sys.argv[1:] or list(DEFAULT_SENSORS)
    (HERE / "flutter_sim.json").write_text(layout_json(sensors))
    print(HERE / "flutter_sim.json")
