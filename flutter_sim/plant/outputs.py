"""The plant's output queue: integrated samples in, the two streams out (no ROS).

* the **decimated** stream (``root_pitch``, ``tip_accel/*`` and ``inputs`` on the node): the
  sensor channels through the anti-aliasing FIR (:mod:`flutter_sim.dynamics.decimation`),
  one output per ``decimation`` samples, each with the inputs applied at its own sample;
* the **full-rate** stream (``sample_block``): every integrated sample, in chunks of
  ``block_len`` samples.

Each sample keeps one stamp on every stream: a stamp is fixed when the sample is taken
(:class:`flutter_sim.plant.pacing.StampBase` at that moment), so a re-stamp after a slip
applies only to samples not yet taken; a sample is taken with its output (a sample whose
output the filter cannot compute yet waits for it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flutter_sim.dynamics.decimation import Decimator, design_antialias

__all__ = ["OutputQueue", "Due", "sensor_channels", "BLOCK_S", "PASSBAND_FRACTION", "INPUT_COLUMNS"]

#: sim time per full-rate chunk (one sample_block message) [s]
BLOCK_S = 0.05
#: columns after the sensor channels: the inputs applied over each sample (held command after
#: the limits [rad], actuator position [rad], hinge disturbance [N m], airspeed [m/s], vertical
#: gust velocity [m/s])
INPUT_COLUMNS = ("inputs.command_rad", "inputs.actuator_rad", "inputs.disturbance_nm",
                 "inputs.airspeed_m_s", "inputs.gust_m_s")
#: anti-aliasing passband edge as a fraction of the output rate (140 Hz at 400 Hz: the flutter
#: mode, 114 Hz, and the second mode, 132 Hz in vacuo, pass; stopband from 260 Hz)
PASSBAND_FRACTION = 0.35


def sensor_channels(sensor_names) -> list[str]:
    """Names of the sensor channels of a row (then INPUT_COLUMNS): root pitch position [rad],
    velocity [rad/s], effort [N m], then per tip sensor the normal acceleration [m/s^2] and
    the rotation rates x, y [rad/s]."""
    out = ["root_pitch.position", "root_pitch.velocity", "root_pitch.effort"]
    for s in sensor_names:
        out += [f"tip_accel/{s}.linear_acceleration.z", f"tip_accel/{s}.angular_velocity.x",
                f"tip_accel/{s}.angular_velocity.y"]
    return out


@dataclass
class Due:
    """What became due at one take: ``outputs`` (k, channels + inputs) decimated rows with
    their ``output_stamps_ns`` (k,); ``blocks``: full-rate chunks as (rows (n, channels +
    inputs), first sample index, stamps_ns (n,)); ``now_ns``: the stamp of the last sample due
    (the log time of the chunks and of low-rate messages)."""

    outputs: np.ndarray
    output_stamps_ns: np.ndarray
    blocks: list = field(default_factory=list)
    now_ns: int | None = None


class OutputQueue:
    """Integrated rows in (:meth:`push`), due outputs and chunks out (:meth:`take`).

    n_channels: sensor channels per row (then ``INPUT_COLUMNS``); fs: sample rate [Hz];
    decimation: samples per output."""

    def __init__(self, n_channels: int, fs: int, decimation: int) -> None:
        self.n_channels = int(n_channels)
        self.fs = int(fs)
        self.decimation = int(decimation)
        self.filter = design_antialias(self.fs, self.decimation,
                                       PASSBAND_FRACTION * self.fs / self.decimation)
        self.block_len = max(1, int(round(BLOCK_S * self.fs)))
        self.clear()

    def clear(self) -> None:
        """Forget every sample (a new episode starts at index 0)."""
        width = self.n_channels + len(INPUT_COLUMNS)
        self.decimator = Decimator(self.filter, self.n_channels)
        self.raw = np.zeros((0, width))
        self.raw_first = 0
        self.raw_stamps = np.zeros(0, dtype=np.int64)
        self.out_rows = np.zeros((0, width))
        self.out_index = np.zeros(0, dtype=np.int64)
        self.in_hist = np.zeros((0, len(INPUT_COLUMNS)))
        self.in_first = 0
        self.now_ns: int | None = None

    @property
    def delay(self) -> int:
        """Samples needed beyond an output's index before it can be computed."""
        return self.filter.delay

    def push(self, rows: np.ndarray) -> None:
        """The next integrated rows, (n, channels + inputs)."""
        rows = np.asarray(rows, dtype=float)
        nc = self.n_channels
        self.raw = np.concatenate([self.raw, rows])
        self.in_hist = np.concatenate([self.in_hist, rows[:, nc:]])
        out, idx = self.decimator.push(rows[:, :nc])
        if idx.size:
            out = np.hstack([out, self.in_hist[idx - self.in_first]])
            self.out_rows = np.concatenate([self.out_rows, out])
            self.out_index = np.concatenate([self.out_index, idx])
        keep = max(self.decimator.next_out - self.in_first, 0)   # rows of later outputs
        self.in_hist = self.in_hist[keep:]
        self.in_first += keep

    def take(self, due: int, stamps, flush: bool = False,
             max_outputs: int | None = None) -> tuple[int, Due]:
        """The outputs with index < due (at most ``max_outputs``, so a backlog leaves at a
        bounded pace) and the full chunks below the samples due (all of them when ``flush``).
        stamps: the episode's StampBase. Returns the index below which every sample is now
        taken (<= due) and what was taken."""
        if not flush:
            # the samples whose output the filter cannot compute yet (it needs samples not yet
            # integrated: a stall) stay untaken with it, so that an output and its
            # sample_block row are stamped at the same take, from one stamp base (before,
            # after a slip re-stamp between the two, they were 0.2-1.8 ms apart); the take
            # ends at the last computed output's sample: the clock steps by output samples
            if due > self.decimator.next_out:
                due = max(self.decimator.next_out - self.decimation + 1, 0)
        n = int(np.searchsorted(self.out_index, due, side="left"))
        if max_outputs is not None and not flush and n > max_outputs:
            n = max_outputs
            due = int(self.out_index[n - 1]) + 1
        outputs = self.out_rows[:n]
        out_st = stamps.stamp(self.out_index[:n]) if n else np.zeros(0, dtype=np.int64)
        self.out_rows, self.out_index = self.out_rows[n:], self.out_index[n:]
        if due > 0:
            t = stamps.stamp(due - 1)
            self.now_ns = t if self.now_ns is None else max(self.now_ns, t)
        fixed = self.raw_first + self.raw_stamps.size
        upto = min(due, self.raw_first + self.raw.shape[0])
        if upto > fixed:
            self.raw_stamps = np.concatenate(
                [self.raw_stamps, stamps.stamp(np.arange(fixed, upto, dtype=np.int64))])
        blocks = []
        while True:
            avail = min(due, self.raw_first + self.raw.shape[0]) - self.raw_first
            if avail <= 0 or (avail < self.block_len and not flush):
                break
            k = min(avail, self.block_len)
            blocks.append((self.raw[:k], self.raw_first, self.raw_stamps[:k]))
            self.raw = self.raw[k:]
            self.raw_stamps = self.raw_stamps[k:]
            self.raw_first += k
        return due, Due(outputs, out_st, blocks, self.now_ns)
