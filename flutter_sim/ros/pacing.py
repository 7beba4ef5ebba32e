"""Moved to :mod:`flutter_sim.plant.pacing` (no ROS in it); kept so that old imports work."""

from flutter_sim.plant.pacing import *  # noqa: F401,F403
from flutter_sim.plant.pacing import (BEHIND_END_S, BEHIND_START_S, CAUGHT_UP_HOLD_S,  # noqa: F401
                                      DROP_DEBT_S, WINDOW_S)
