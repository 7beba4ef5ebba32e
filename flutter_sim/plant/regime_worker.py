"""The live regime monitor's slow work off the stepping thread: a real-time driver (the node)
steps the plant in one thread and must not wait for

* the settled batch call of the record (:func:`flutter_sim.analysis.regimes.classify_record`,
  1-10 ms every second: RegimeMonitor's ``settle_runner``), nor for
* the quiet twin of each new condition (:meth:`flutter_sim.plant.Plant.reference_job`, the
  settled label with its lambda_1: 0.5-3 s of CPU), which the monitor takes as its reference
  (its lambda_1 feeds the settled call; a forced run reports the twin's word as
  ``unforced_regime``).

One worker thread does both, in order. Results come back through :meth:`RegimeWorker.poll`,
called by the stepping thread, so the monitor is only ever touched from there (the settled
call's result is queued by the monitor itself and taken at its next update).

No rclpy import.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

__all__ = ["RegimeWorker", "TWIN_AFTER_S"]

#: a condition's twin starts once it has held this long [sim s]: a burst of changes (a
#: scripted sweep, a ramp of calls) costs no twins, and the settled call needs 8 s anyway
TWIN_AFTER_S = 1.0


class RegimeWorker:
    """One worker thread for a plant's regime monitor. ``runner`` is the monitor's
    settle_runner (pass it to :class:`flutter_sim.plant.Plant`); :meth:`poll` (from the
    stepping thread) starts the quiet twin of a new condition and hands a finished one to the
    plant. ``reference``: False to never run the twin (its CPU is then saved)."""

    def __init__(self, reference: bool = True, name: str = "regime") -> None:
        self.pool = ThreadPoolExecutor(1, thread_name_prefix=name)
        self.reference = bool(reference)
        self._twin: tuple[object, int, Future] | None = None   # (plant's monitor, token, job)
        self._asked: tuple[object, int] | None = None
        self.references = 0          # twins taken by a monitor (a figure for tests and bench)

    def runner(self, job, done) -> None:
        """RegimeMonitor settle_runner: job() on the worker, then done(result or the error)."""
        def run():
            try:
                out = job()
            except Exception as exc:   # noqa: BLE001 - the monitor drops a failed call
                out = exc
            done(out)

        self.pool.submit(run)

    def poll(self, plant) -> None:
        """Start the twin of the plant's current condition once per condition, when it has held
        TWIN_AFTER_S; give a finished one to the plant's monitor (ignored by it if the
        condition has changed since)."""
        if not self.reference:
            return
        if self._twin is not None and self._twin[2].done():
            monitor, token, job = self._twin
            self._twin = None
            if monitor is plant.monitor and job.exception() is None:
                self.references += bool(plant.take_reference(token, job.result()))
        monitor = plant.monitor
        key = (monitor, monitor.condition_token)
        if (self._twin is None and key != self._asked and not plant.halted
                and monitor.since_change_s >= TWIN_AFTER_S):
            token, job = plant.reference_job()
            self._asked = key
            if job is not None:
                self._twin = (monitor, token, self.pool.submit(job))

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
