"""The node's ``ground_truth`` topic: the linear ground truth at the plant's current condition
(:meth:`flutter_sim.plant.Plant.ground_truth`), computed off the real-time loop in a worker
thread on each change of condition (at most every MIN_PERIOD_S), sent when computed and
repeated every PERIOD_S."""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor

from flutter_sim.ros import status

__all__ = ["TruthPublisher", "PERIOD_S", "MIN_PERIOD_S"]

PERIOD_S, MIN_PERIOD_S = 1.0, 0.25   # repeat period; at most one computation this often [s]


class TruthPublisher:
    """plant: the Plant; send(array): publish a DiagnosticArray; name: the node's name;
    now_ns(): the stamp of the message."""

    def __init__(self, plant, send, name: str, now_ns) -> None:
        self.plant, self.send, self.name, self.now_ns = plant, send, name, now_ns
        self.worker = ThreadPoolExecutor(1, thread_name_prefix="ground_truth")
        self.key, self.truth, self.sent, self.job = None, None, -math.inf, None

    def due_now(self) -> None:
        """Send now, and at the next poll (a new episode)."""
        self.sent = -math.inf
        self.poll()

    def prepare(self) -> bool:
        """Compute the truth of the current condition without sending it; True once it is
        computed. Before the clock starts: a thread that computes it (the flutter sweep,
        ~60 ms of CPU) shares the GIL with the loop, and four fins on two cores that
        started together each fell behind once in their first second while it ran (ticks of
        25-60 ms wall on 3-6 ms of CPU; none without it). The discovery wait is idle time."""
        if self.job is None and self.plant.truth_key() != self.key:
            self._submit(self.plant.truth_key())
        return self.job is None or self.job.done()

    def _submit(self, key: tuple) -> None:
        self.job = self.worker.submit(lambda: (self.plant.ground_truth(key), key))

    def poll(self) -> None:
        now = time.monotonic()
        if self.job is not None:
            if not self.job.done():
                return
            self.truth, self.key = self.job.result()
            # every truth computed goes out, also one whose condition a ramp has left since
            # (it names its own airspeed); before, the next change's job replaced it unsent,
            # and a ramp's intermediate truths went out only when a poll fell between steps
            self.job = None
            self._send(now)
        key = self.plant.truth_key()
        if key != self.key:
            if now - self.sent >= MIN_PERIOD_S:
                self._submit(key)
            return
        if now - self.sent >= PERIOD_S:
            self._send(now)

    def _send(self, now: float) -> None:
        self.sent = now
        self.send(status.truth_array(self.name, self.truth, self.now_ns()))
