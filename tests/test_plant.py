"""The plant core (flutter_sim.plant, no ROS): the same settings and seed give the same samples
however a driver batches the steps (the node integrates in real-time batches of 1 to 1000
samples, an offline run in one call), a schedule of setting changes applies at its sample
whatever the batching, and a set of unchanged settings is a no-op."""

import numpy as np
import pytest

from flutter_sim.plant import Plant
from flutter_sim.ros.parameters import defaults

#: a forced, noisy case: every input path of the plant (noise, chirp excitation through the
#: actuator, Dryden turbulence) is active
FORCED = dict(defaults(), noise_std=1e-4, noise_seed=7, excitation_type="chirp_linear",
              turbulence_model="dryden", record=False)


@pytest.fixture(scope="module")
def plant_model():
    return Plant(FORCED, warm=False).model


def _run(model, settings, batches, schedule=None):
    plant = Plant(settings, model=model, warm=False)
    if schedule:
        plant.schedule(schedule)
    for n in batches:
        plant.integrate(n)
    plant.anchor(0)
    got = plant.take(sum(batches), flush=True)
    table = np.concatenate([b[0] for b in got.blocks])
    first = np.concatenate([b[1] + np.arange(len(b[0])) for b in got.blocks])
    return plant, table, first, got


def test_batching_does_not_change_the_samples(plant_model):
    # 0.5 s at 2 kHz: one request, and irregular requests (1 .. 400 samples) as a real-time
    # loop makes; the plant's fixed chunks (Plant.chunk) make the Simulator calls the same, so
    # the samples agree to round-off (1e-12 of each column's range; without the chunks the
    # exact integrator's round-off differs by ~5e-11 here).
    _, one, idx1, out1 = _run(plant_model, FORCED, [1000])
    _, many, idx2, out2 = _run(plant_model, FORCED, [1, 2, 37, 997 - 960, 123, 400, 400])
    assert one.shape == (1000, many.shape[1]) and np.array_equal(idx1, np.arange(1000))
    scale = np.maximum(np.abs(one).max(axis=0), 1e-300)
    assert np.all(np.abs(one - many) <= 1e-12 * scale)
    # the decimated stream (what root_pitch carries) likewise
    n = min(len(out1.outputs), len(out2.outputs))
    assert n >= 190   # 400 Hz for 0.5 s less the filter's half length
    assert np.all(np.abs(out1.outputs[:n] - out2.outputs[:n])
                  <= 1e-12 * np.maximum(np.abs(out1.outputs[:n]).max(axis=0), 1e-300))
    assert np.std(one[:, 0]) > 0   # the pitch moves: a comparison of zeros proves nothing


def test_schedule_applies_at_its_sample(plant_model):
    # an airspeed step scheduled at 0.1 s: the airspeed input column steps exactly at sample
    # 200 (2 kHz) however the batches fall, and matches an apply() between batches at 200
    settings = dict(defaults(), record=False)
    sched = [(0.1, {"airspeed": 120.0})]
    a, ta, _, _ = _run(plant_model, settings, [150, 150, 100], schedule=sched)
    _, tb, _, _ = _run(plant_model, settings, [400], schedule=sched)
    col = a.channels.index("root_pitch.position")
    speed = len(a.channels) + 3   # inputs.airspeed_m_s
    assert np.all(ta[:200, speed] == 130.0) and np.all(ta[200:, speed] == 120.0)
    c = Plant(settings, model=plant_model, warm=False)
    c.integrate(200)
    assert c.apply({"airspeed": 120.0}) == {"airspeed": 120.0}
    c.integrate(200)
    c.anchor(0)
    tc = np.concatenate([b[0] for b in c.take(400, flush=True).blocks])
    assert np.max(np.abs(ta - tb)) <= 1e-15 and np.max(np.abs(ta - tc)) <= 1e-15
    assert np.std(ta[:, col]) > 0
    with pytest.raises(ValueError, match="initial_pitch_deg"):
        c.schedule([(1.0, {"initial_pitch_deg": 0.2})])


def test_unchanged_settings_are_a_no_op(plant_model):
    plant = Plant(dict(defaults(), record=False), model=plant_model, warm=False)
    assert plant.apply(dict(plant.p)) == {}
    assert plant.restart_pending is None
    assert plant.apply({"airspeed": 131.0, "freeplay_deg": 0.005}) == {"airspeed": 131.0}
    assert plant.apply({"initial_pitch_deg": 0.2}) == {"initial_pitch_deg": 0.2}
    assert plant.restart_pending == "restart"


def test_forced_hook():
    from flutter_sim.plant.core import Plant as P   # the flag the regime monitor will take

    free = P(dict(defaults(), record=False), warm=False)
    assert not free.forced
    free.set_command(0.001)
    assert free.forced


def test_an_output_and_its_sample_block_row_keep_one_stamp_across_a_re_stamp():
    """A slip re-stamp (the plant fell behind, the samples not yet sent take a later stamp
    base) between two takes: an output whose filter needed samples integrated after the
    first take, though its index was due then, must carry the stamp its sample_block row got
    (docs/plant.md; before, they differed by the slip: 0.2-1.8 ms in the node)."""
    from flutter_sim.plant.outputs import INPUT_COLUMNS, OutputQueue
    from flutter_sim.plant.pacing import StampBase

    fs, m, nc = 2000, 5, 3
    q = OutputQueue(nc, fs, m)
    rng = np.random.default_rng(1)
    rows = lambda n: rng.normal(size=(n, nc + len(INPUT_COLUMNS)))   # noqa: E731
    a = StampBase(fs, 10**9, 0)
    # a stall: 200 samples due, only 200 integrated, so the outputs within the filter's
    # half length of the end are not computable yet
    q.push(rows(200))
    out_idx = list(q.out_index)
    taken, first = q.take(200, a)
    out_idx = out_idx[:len(first.output_stamps_ns)]
    assert taken <= 200
    b = StampBase(fs, 10**9 + 7_300_000, taken)   # a forward slip of 7.3 ms at the next sample
    q.push(rows(400))
    out_idx += list(q.out_index)
    _, second = q.take(600, b, flush=True)
    out_st = []
    raw = {}
    for got in (first, second):
        out_st += list(got.output_stamps_ns)
        for rws, i0, st in got.blocks:
            raw.update(zip(range(i0, i0 + len(rws)), st))
    assert len(out_st) == len(out_idx) >= 100
    mismatched = [(int(i), int(s), int(raw[i])) for i, s in zip(out_idx, out_st) if raw[i] != s]
    assert mismatched == []
    # the last sample of a take is an output's (publish_clock steps /clock by output samples;
    # a take that stopped one sample short of a waiting output broke that in a fresh clone)
    assert first.now_ns == first.output_stamps_ns[-1]
    # the slip is there: stamps after it are on the new base
    assert raw[599] == b.stamp(599) and raw[0] == a.stamp(0)


def test_the_simulator_steps_on_one_blas_thread(plant_model):
    """Flat out the plant integrates 1000 samples a call; with OpenBLAS's default threads its
    products started a second thread that then spun (the node's process at 1.86 cores for the
    speed of one). Every Simulator call of the plant runs with one BLAS thread, and the
    process's own setting is back after it."""
    from threadpoolctl import ThreadpoolController

    ctl = ThreadpoolController()
    blas = [lib for lib in ctl.info() if lib["user_api"] == "blas"]
    if not blas:
        pytest.fail("no BLAS library loaded: numpy always loads one")
    before = [lib["num_threads"] for lib in blas]
    plant = Plant(dict(FORCED, real_time_factor=100.0), model=plant_model, warm=False)
    seen = []
    advance = plant.sim.advance

    def spy(*args, **kwargs):
        seen.append([lib["num_threads"] for lib in ThreadpoolController().info()
                     if lib["user_api"] == "blas"])
        return advance(*args, **kwargs)

    plant.sim.advance = spy
    plant.integrate(2000)
    assert seen and all(all(n == 1 for n in s) for s in seen), seen
    assert [lib["num_threads"] for lib in ctl.info() if lib["user_api"] == "blas"] == before
