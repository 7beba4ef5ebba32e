"""The estimates convention: what a flutter monitor publishes on ``flutter_monitor/estimates``
and what ``flutter-sim score`` grades.

Type std_msgs/Float64MultiArray, one or more rows per message: dim[0].label = "estimate"
(rows), dim[1].label = the column names joined by commas (the same self-describing layout as
sample_block). A monitor may publish any subset of the columns (in any order) as long as
``stamp_s`` is there; missing values are NaN. Columns:

    stamp_s                  ROS time [s] of the last sample the row is about
    airspeed_m_s             airspeed of the test point [m/s]
    point                    index of the test point (0 = first), as the monitor counts them
    frequency_hz             critical mode frequency [Hz]
    frequency_sd_hz          its standard deviation [Hz]
    damping_ratio            critical mode damping ratio zeta [-]
    damping_sd               its standard deviation [-]
    partner_frequency_hz     the other mode of the binary flutter mechanism [Hz]
    partner_damping_ratio    its damping ratio [-]
    flutter_speed_m_s        predicted flutter speed U_f [m/s] (the graded one)
    flutter_speed_lo_m_s     lower end of its interval [m/s]
    flutter_speed_hi_m_s     upper end [m/s] (inf: unbounded)
    damping_flutter_speed_m_s, ..._lo_m_s, ..._hi_m_s   the damping extrapolation's U_f
    lco_alarm                1 while the monitor calls an LCO / flutter onset, else 0
    final                    1 on a point's final estimate (the one graded), else 0

Why Float64MultiArray and not DiagnosticArray key/values: the values are numbers, and a
numeric array is plotted as is by Foxglove and PlotJuggler (``.data[5]``), costs no string
formatting or parsing, and is read back exactly; the column label keeps it self-describing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ESTIMATE_COLUMNS", "ESTIMATES_TOPIC", "estimates_table", "decode_estimates"]

ESTIMATES_TOPIC = "/flutter_monitor/estimates"
ESTIMATE_COLUMNS = ("stamp_s", "airspeed_m_s", "point", "frequency_hz", "frequency_sd_hz",
                    "damping_ratio", "damping_sd", "partner_frequency_hz",
                    "partner_damping_ratio", "flutter_speed_m_s", "flutter_speed_lo_m_s",
                    "flutter_speed_hi_m_s", "damping_flutter_speed_m_s",
                    "damping_flutter_speed_lo_m_s", "damping_flutter_speed_hi_m_s",
                    "lco_alarm", "final")


def estimates_table(rows: list) -> tuple:
    """(table (rows, columns), (dim[0] label, dim[1] label)) of estimate rows (dicts over
    ESTIMATE_COLUMNS): what the Float64MultiArray carries."""
    table = np.array([[r.get(c, np.nan) for c in ESTIMATE_COLUMNS] for r in rows], dtype=float)
    return (table.reshape(len(rows), len(ESTIMATE_COLUMNS)),
            ("estimate", ",".join(ESTIMATE_COLUMNS)))


def decode_estimates(data: np.ndarray, column_label: str) -> list:
    """Rows (dicts) of one received message: data (rows * columns,), dim[1].label."""
    cols = column_label.split(",")
    table = np.asarray(data, dtype=float).reshape(-1, len(cols))
    return [dict(zip(cols, map(float, row))) for row in table]
