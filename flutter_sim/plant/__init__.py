"""The plant: the fin's episode logic stepped in sim time, without ROS (flutter_sim.plant.core);
its output queue (outputs) and real-time pacing (pacing). ``sim_node`` is a thin adapter over it."""

from flutter_sim.plant.core import Plant
from flutter_sim.plant.outputs import INPUT_COLUMNS, Due, OutputQueue, sensor_channels

__all__ = ["Plant", "INPUT_COLUMNS", "Due", "OutputQueue",
           "sensor_channels"]
