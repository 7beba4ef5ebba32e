"""The live regime monitor's slow work off the stepping thread: a real-time driver (the node)
steps the plant in one thread and must not wait for

* the settled batch call of the record (:func:`flutter_sim.analysis.regimes.classify_record`,
  1-10 ms every second: RegimeMonitor's ``settle_runner``), nor for
* the quiet twin of each new condition (:meth:`flutter_sim.plant.Plant.reference_job`, the
  settled label with its lambda_1: 0.5-1 s of CPU), which the monitor takes as its reference
  (its lambda_1 feeds the settled call; a forced run reports the twin's word as
  ``unforced_regime``).

One worker thread does both, in order. Results come back through :meth:`RegimeWorker.poll`,
called by the stepping thread, so the monitor is only ever touched from there (the settled
call's result is queued by the monitor itself and taken at its next update).

With :meth:`RegimeWorker.use_process` (the node) the twins run instead in one helper process
at nice 10 with its own copy of the model (built from the same fin config: the aero cache
makes it the same model; one BLAS thread, so a chaotic twin's lambda_1 differs in round-off,
within its interval): a thread of the node would share the GIL and, four fins on two
cores, take the CPU the loops need (measured: every fin fell behind once when its twin ran;
a low-priority *thread* cannot help, it would hold the GIL while descheduled). The helper
is spawned from the worker thread when use_process is called (before the node's clock starts:
the spawn took 15-21 ms of the stepping thread when the first twin started it, and four fins
fell behind together at that moment) and dies with its parent.

No rclpy import.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor

__all__ = ["RegimeWorker", "TWIN_AFTER_S"]

#: a condition's twin starts once it has held this long [sim s]: changes a few seconds apart
#: (a scripted sweep, a ramp of calls) cost no twins, and the settled call needs 8 s of record
#: anyway (the twin, under a second of wall time, is in by then)
TWIN_AFTER_S = 4.0


_MODEL = None   # the helper process's model (set by _helper_init)
#: the helper's niceness: the loops of the node (and of other fins) first; 19 starved it
#: (30-100 s a twin beside a busy core, measured), 10 leaves a nice-0 loop ~90 % of a
#: contended core (CFS weights 1024 : 110, not measured)
HELPER_NICE = 10


def _helper_init(fin_path: str, basis: str) -> None:
    """In the helper process: niceness HELPER_NICE, die with the parent (Linux prctl
    PR_SET_PDEATHSIG), then the model from the fin config (the node's own build)."""
    global _MODEL
    os.setpriority(os.PRIO_PROCESS, 0, HELPER_NICE)
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))
    except OSError:
        pass
    from threadpoolctl import threadpool_limits

    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    # one BLAS thread: the helper takes at most one core from the loops. (Not a speed fix: a
    # twin that took 30-100 s at nice 19 did so with or without it, beside a CPU burner.)
    # Round-off then differs from the node's own threads; a chaotic twin's lambda_1 moves
    # within its interval (tests/test_regime_worker.py)
    threadpool_limits(limits=1)
    _MODEL = build_aeroelastic_model(load_fin_config(fin_path), basis=basis)


def _helper_twin(args: tuple, kwargs: dict):
    from flutter_sim.analysis.regimes import settled_label

    return settled_label(_MODEL, *args, **kwargs)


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
        self._helper_spec: tuple[str, str] | None = None
        self._helper: ProcessPoolExecutor | None = None
        self._helper_started: Future | None = None

    def use_process(self, fin_path: str, basis: str) -> None:
        """Run the twins in a nice-10 helper process that builds its model from fin_path with
        basis (the plant's own: Plant.fin_path, Plant.basis). The helper is spawned now, from
        the worker thread (the caller's thread never waits for the spawn)."""
        self._helper_spec = (str(fin_path), str(basis))
        self._helper_started = self.pool.submit(self._start_helper)

    def _start_helper(self) -> None:
        """(worker thread) Spawn the helper: a first submit starts its process; renice it at
        once, so that its imports (a second of CPU, before _helper_init runs) are at
        HELPER_NICE already."""
        import multiprocessing

        helper = ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn"), initializer=_helper_init,
            initargs=self._helper_spec)
        helper.submit(os.getpid)   # spawns the process; its result is not needed
        for pid in list(getattr(helper, "_processes", {}) or {}):
            try:
                os.setpriority(os.PRIO_PROCESS, pid, HELPER_NICE)
            except OSError:
                pass
        self._helper = helper

    def _submit_twin(self, job) -> Future:
        if self._helper_spec is not None and self._helper is None:
            try:   # spawned at use_process, long before a first twin (TWIN_AFTER_S)
                self._helper_started.result(timeout=10.0)
            except Exception:   # noqa: BLE001 - no helper (spawn failed): threads
                self._helper_spec = None
        if self._helper_spec is None or self._helper is None:
            return self.pool.submit(job)
        try:
            return self._helper.submit(_helper_twin, tuple(job.args[1:]), dict(job.keywords))
        except Exception:   # noqa: BLE001 - a broken helper (killed, out of memory): threads
            self._helper_spec = None
            return self.pool.submit(job)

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
                self._twin = (monitor, token, self._submit_twin(job))

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
        started = self._helper_started
        if started is not None and not started.cancelled():
            try:   # a spawn under way finishes first, so that its helper is shut down too
                started.result(timeout=5.0)
            except Exception:   # noqa: BLE001 - no helper then
                pass
        if self._helper is not None:
            self._helper.shutdown(wait=False, cancel_futures=True)
