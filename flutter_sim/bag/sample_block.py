"""The sample_block column layout (ROS-free), as ros/publishing.py's Streams builds it:
``stamp_sec,stamp_nanosec,sim_time_s``, root pitch position/velocity/effort, per tip sensor
its normal acceleration and rates, then the inputs applied over each sample."""

from __future__ import annotations

from flutter_sim.plant.outputs import INPUT_COLUMNS   # the plant's rows: channels, then inputs

__all__ = ["INPUT_COLUMNS", "sample_block_columns"]


def sample_block_columns(sensor_names) -> list:
    cols = ["stamp_sec", "stamp_nanosec", "sim_time_s", "root_pitch.position",
            "root_pitch.velocity", "root_pitch.effort"]
    for s in sensor_names:
        cols += [f"tip_accel/{s}.linear_acceleration.z", f"tip_accel/{s}.angular_velocity.x",
                 f"tip_accel/{s}.angular_velocity.y"]
    return cols + list(INPUT_COLUMNS)
