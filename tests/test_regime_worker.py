"""The live regime monitor's slow work off the stepping thread (flutter_sim.plant.regime_worker,
issue 15/20): the settled batch call on a worker gives the same settled call as inline, a
call of a record that has changed since is dropped, and the quiet twin of each condition
reaches the monitor as its reference (the twin of an old condition never does)."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from flutter_sim.analysis.regimes import RegimeMonitor, classify_case, settled_label
from flutter_sim.plant import Plant
from flutter_sim.plant.regime_worker import TWIN_AFTER_S, RegimeWorker
from flutter_sim.ros.parameters import PARAMETERS

ALPHA0 = math.radians(0.1)


def _settings(**kw):
    p = {n: s.default for n, s in PARAMETERS.items()}
    p.update(kw)
    return p


def test_settled_call_on_a_worker_equals_the_inline_one(fm_model):
    # an LCO case of the Fig. 9 map (gap ratio 0.5 at 130 m/s): settles within 12 s
    s = 0.5 * ALPHA0
    call, t, x = classify_case(fm_model, 130.0, s, ALPHA0, 12.0, return_record=True)
    inline = RegimeMonitor(2000.0, 0.5, s, initial_pitch_rad=ALPHA0)
    worker = RegimeWorker(reference=False)
    jobs = []

    def runner(job, done):       # the worker, but the test waits for each call to finish
        ev = threading.Event()
        worker.runner(job, lambda out: (done(out), ev.set()))
        jobs.append(ev)

    async_mon = RegimeMonitor(2000.0, 0.5, s, initial_pitch_rad=ALPHA0, settle_runner=runner)
    a = b = None
    for k in range(0, x.size, 200):
        a = inline.update(x[k:k + 200])
        b = async_mon.update(x[k:k + 200])
        for ev in jobs:
            assert ev.wait(10.0)
    worker.close()
    assert jobs, "the worker ran no settled call"
    assert inline.settled and async_mon.settled
    assert a.regime == b.regime == inline.settled_call.regime
    # the worker's calls lag by one update at most: the same record's call, the same word
    assert async_mon.settled_call.regime == inline.settled_call.regime


def test_a_settled_call_of_an_earlier_record_is_dropped():
    held = []

    mon = RegimeMonitor(2000.0, 0.5, 0.0, settle_runner=lambda job, done: held.append((job, done)),
                        settle_record_s=1.0, record_s=2.0)
    t = np.arange(4000) / 2000.0
    mon.update(1e-3 * np.sin(2 * math.pi * 20.0 * t))
    assert len(held) == 1
    job, done = held[0]
    mon.mark_change()            # a parameter change: a new record
    done(job())
    mon.update(np.zeros(10))
    assert mon.settled_call is None


def test_the_quiet_twin_reaches_the_monitor_and_a_stale_one_does_not(fm_model):
    worker = RegimeWorker()
    plant = Plant(_settings(freeplay_deg=0.05), model=fm_model, settle_runner=worker.runner)
    first_token = plant.monitor.condition_token
    worker.poll(plant)
    assert worker._twin is None             # no twin before the condition has held TWIN_AFTER_S
    for _ in range(int(TWIN_AFTER_S * 10) + 1):
        plant.integrate(200)
        plant.classify()
    worker.poll(plant)                      # the twin of 130 m/s starts
    assert worker._twin is not None
    plant.apply({"airspeed": 140.0})        # a live change before it ends
    assert plant.monitor.condition_token != first_token
    deadline = time.monotonic() + 120.0
    while plant.monitor._reference is None and time.monotonic() < deadline:
        plant.integrate(200)
        plant.classify()
        worker.poll(plant)
        time.sleep(0.01)
    worker.close()
    ref = plant.monitor._reference
    assert ref is not None, "no reference within 60 s"
    assert worker.references == 1           # the 130 m/s twin was dropped, the 140 m/s one taken
    from flutter_sim.plant.core import TWIN_S

    want = settled_label(fm_model, 140.0, 1.225, math.radians(0.05), ALPHA0,
                         structural_damping=0.0, sample_rate_hz=2000.0, duration_s=TWIN_S)
    assert ref.regime == want.regime
    assert ref.lyapunov_1_s == pytest.approx(want.lyapunov_1_s, rel=1e-9, abs=1e-12)


def test_the_twin_in_the_helper_process_is_the_threads_twin(fm_model, tmp_path):
    """use_process (the node's mode): the twin runs in a nice-10 helper process on its own
    model, built from the same fin config; its call is the in-process one's."""
    from flutter_sim.config import default_fin_config_path

    worker = RegimeWorker()
    plant = Plant(_settings(freeplay_deg=0.05), settle_runner=worker.runner)
    worker.use_process(default_fin_config_path(), plant.basis)
    token, job = plant.reference_job()
    try:
        got = worker._submit_twin(job).result(timeout=120.0)
        assert worker._helper is not None, "the helper process did not start"
        pid = next(iter(worker._helper._processes))
        with open(f"/proc/{pid}/stat") as fh:
            nice = int(fh.read().rsplit(")", 1)[1].split()[16])
    finally:
        worker.close()
    want = job()
    assert got.regime == want.regime
    # the helper runs one BLAS thread (HELPER_NICE's note): round-off differs, and this case is
    # chaotic, so the two lambda_1 estimates differ, within their 95 % intervals
    assert abs(got.lyapunov_1_s - want.lyapunov_1_s) <= got.lyapunov_ci_1_s + want.lyapunov_ci_1_s
    assert nice == 10
