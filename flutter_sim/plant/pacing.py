"""Pacing of the plant (:mod:`flutter_sim.plant.core`) in real time: which samples are due,
against which clock, and how far behind.

Two ways to pace (the node picks one from ``use_sim_time``):

* ``wall``: sim time advances at ``real_time_factor`` times the steady wall clock. An anchor
  pair (wall time, sample index) gives the samples due, ``floor((now - anchor_wall) * factor
  * fs)`` after the anchor, so no drift accumulates however the ticks fall.
* ``external``: lockstep with the ROS clock that ``/clock`` drives (``use_sim_time``): sample
  i is due when the clock reaches the episode's stamp of sample i; the factor plays no part.

Stamps (:class:`StampBase`): sample i of an episode is stamped ``base_ns + (i - base_index) /
fs``; the node sets the base at the node clock's time when an episode starts (or when the
time source changes), so that at factor 1 the stamps track the wall clock.

Falling behind is accounted continuously: the debt (samples due but not yet integrated, in
wall seconds at the requested factor), the achieved factor over a sliding window, and
episodes of falling behind (debt above ``BEHIND_START_S``, ended when it stays below
``BEHIND_END_S`` for ``CAUGHT_UP_HOLD_S``). In wall pacing a debt of more than
``DROP_DEBT_S`` is dropped (the sim clock slips against the wall clock; the slip is counted);
in external pacing nothing is dropped: the clock owns time, the node catches up.

No rclpy import: the node passes the times in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = ["Pacer", "StampBase", "BehindEvent", "StartGate", "MAX_BATCH_S", "MAX_BATCH_SAMPLES"]

MAX_BATCH_S = 0.1          # wall-clock worth of samples per integration call, at most ...
MAX_BATCH_SAMPLES = 1000   # ... and never more than this, so callbacks stay responsive
BEHIND_START_S = 0.08      # debt [wall s] that starts an episode of falling behind
BEHIND_END_S = 0.02        # ... and below which, held for CAUGHT_UP_HOLD_S, it ends
CAUGHT_UP_HOLD_S = 1.0
DROP_DEBT_S = 0.1          # wall pacing: a larger debt is dropped (the sim clock slips)
WINDOW_S = 2.0             # sliding window of the achieved factor [wall s]


class StartGate:
    """When a run's clock first starts (a stream that starts before its readers have matched
    loses its first samples): once every sample topic has a reader, plus SETTLE_ALL_S for the
    match to settle on the reader's side; once some have had one for SETTLE_SOME_S (a reader
    of root_pitch alone); or grace_s [s] after ``now`` whatever the readers."""

    SETTLE_ALL_S, SETTLE_SOME_S = 0.3, 0.5

    def __init__(self, now: float, grace_s: float) -> None:
        self.end = now + float(grace_s)
        self.all_since = self.any_since = None

    def ready(self, now: float, readers: list[bool]) -> bool:
        """readers: per sample topic, whether it has a reader now [steady s]."""
        if self.all_since is None and all(readers):
            self.all_since = now
        if self.any_since is None and any(readers):
            self.any_since = now
        return (now >= self.end
                or (self.all_since is not None and now - self.all_since >= self.SETTLE_ALL_S)
                or (self.any_since is not None and now - self.any_since >= self.SETTLE_SOME_S))


@dataclass(frozen=True)
class BehindEvent:
    """A change of the falling-behind state: kind "falling_behind" or "caught_up";
    achieved_factor over the window (start) or over the episode (end); requested factor;
    debt_s [wall s]; slipped_s: sim time dropped in this episode (wall pacing)."""

    kind: str
    achieved_factor: float
    requested_factor: float
    debt_s: float
    slipped_s: float
    duration_s: float = 0.0

    def message(self) -> str:
        if self.kind == "falling_behind":
            return (f"falling behind: achieved real-time factor {self.achieved_factor:.3g} since "
                    f"it last kept up, requested {self.requested_factor:g} "
                    f"({self.debt_s:.2f} s behind)")
        return (f"caught up after {self.duration_s:.1f} s: achieved factor "
                f"{self.achieved_factor:.3g} during it (requested {self.requested_factor:g}); "
                f"{self.slipped_s:.2f} s of sim time slipped against the clock")


class StampBase:
    """Header stamps of an episode: stamp(i) = base_ns + round((i - base_index) * 1e9 / fs)."""

    def __init__(self, fs: int, base_ns: int, base_index: int = 0) -> None:
        self.fs = int(fs)
        self.base_ns = int(base_ns)
        self.base_index = int(base_index)

    def stamp(self, index):
        """Stamp [ns] of a sample index (int) or of an array of them (int64 array)."""
        if isinstance(index, (int, np.integer)):   # the same integer arithmetic, in Python:
            # a tick stamps a few scalars, and numpy's per-call cost was 4 % of the loop
            return self.base_ns + ((int(index) - self.base_index) * 1_000_000_000
                                   + self.fs // 2) // self.fs
        i = np.asarray(index, dtype=np.int64) - self.base_index
        out = self.base_ns + (i * 1_000_000_000 + self.fs // 2) // self.fs
        return int(out) if np.ndim(index) == 0 else out

    def index_at(self, t_ns: int) -> int:
        """The last sample index whose stamp is <= t_ns."""
        return self.base_index + math.floor((int(t_ns) - self.base_ns) * self.fs / 1e9)


class Pacer:
    """Samples due at a tick, and the falling-behind accounting of one episode.

    fs: samples per sim second; factor: requested real-time factor (wall pacing).
    """

    def __init__(self, fs: int, factor: float, now_wall: float, external: bool = False) -> None:
        self.fs = int(fs)
        self.factor = float(factor)
        self.external = bool(external)
        self.integrated = 0        # samples integrated in this episode
        self.started = False
        self.anchor(now_wall)
        self.history: deque = deque()          # (wall, integrated) for the achieved factor
        self.behind = False
        self.behind_since = 0.0
        self.behind_samples0 = 0
        self.low_since: float | None = None
        self.slipped_s = 0.0                   # this episode of falling behind
        self.total_slipped_s = 0.0             # the whole episode
        self.debt_s = 0.0
        self.behind_episodes = 0
        self._kept_up: tuple[float, int] | None = None

    # -- anchoring ---------------------------------------------------------------------------
    def anchor(self, now_wall: float, index: int | None = None) -> None:
        self.anchor_wall = now_wall
        self.anchor_index = self.integrated if index is None else int(index)

    def start(self, now_wall: float, index: int = 0) -> None:
        self.started = True
        self.anchor(now_wall, index)
        self.history.clear()
        self.history.append((now_wall, self.integrated))

    def set_factor(self, factor: float, now_wall: float, due_index: int) -> None:
        self.factor = float(factor)
        self.anchor(now_wall, due_index)

    def limit(self) -> int:
        """The largest batch of one integration call [samples]."""
        f = 1.0 if self.external else self.factor
        return max(1, min(int(MAX_BATCH_S * f * self.fs), MAX_BATCH_SAMPLES))

    # -- the samples due -----------------------------------------------------------------------
    def due_wall(self, now_wall: float) -> int:
        """Wall pacing: the number of samples due (indices below it) at now_wall."""
        return self.anchor_index + int(math.floor((now_wall - self.anchor_wall) * self.factor
                                                  * self.fs)) + 1

    def account(self, now_wall: float, due: int,
                published: int | None = None) -> tuple[int, BehindEvent | None, bool]:
        """Update the accounting with the samples due and those sent (published; default:
        integrated); in wall pacing drop a debt beyond DROP_DEBT_S. Returns the (possibly
        lowered) due count, a state change if any, and whether a debt was dropped."""
        rate = (1.0 if self.external else self.factor) * self.fs   # samples per wall second
        done = self.integrated if published is None else min(self.integrated, published)
        debt = max(due - done, 0) / rate
        self.history.append((now_wall, self.integrated))
        while len(self.history) > 2 and now_wall - self.history[1][0] >= WINDOW_S:
            self.history.popleft()
        event = None
        if debt <= BEHIND_END_S or self._kept_up is None:
            self._kept_up = (now_wall, self.integrated)
        if not self.behind and debt > BEHIND_START_S:
            self.behind = True
            self.behind_episodes += 1
            # the figure: the factor achieved since the node last kept up, i.e. while this
            # debt built up (a window reaching back into good times would understate it)
            w0, s0 = self._kept_up
            slow = (self.integrated - s0) / self.fs / max(now_wall - w0, 1e-9)
            self.behind_since = w0
            self.behind_samples0 = s0
            self.slipped_s = 0.0
            self.low_since = None
            event = BehindEvent("falling_behind", slow, self.factor, debt, 0.0)
        elif self.behind:
            if debt < BEHIND_END_S:
                self.low_since = now_wall if self.low_since is None else self.low_since
                if now_wall - self.low_since >= CAUGHT_UP_HOLD_S:
                    self.behind = False
                    wall = max(now_wall - self.behind_since, 1e-9)
                    got = (self.integrated - self.behind_samples0) / self.fs / wall
                    event = BehindEvent("caught_up", got, self.factor, debt, self.slipped_s,
                                        now_wall - self.behind_since)
            else:
                self.low_since = None
        dropped = False
        if not self.external and debt > DROP_DEBT_S:
            keep = done + 1
            self.slipped_s += (due - keep) / self.fs
            self.total_slipped_s += (due - keep) / self.fs
            self.anchor(now_wall, keep - 1)
            due, debt, dropped = keep, 0.0, True
        self.debt_s = debt
        return due, event, dropped

    def achieved_factor(self, now_wall: float) -> float:
        """Sim seconds integrated per wall second over the last WINDOW_S (or since start)."""
        if not self.history:
            return 0.0
        w0, s0 = self.history[0]
        wall = now_wall - w0
        return (self.integrated - s0) / self.fs / wall if wall > 1e-3 else 0.0

    def advanced(self, n: int) -> None:
        self.integrated += int(n)
