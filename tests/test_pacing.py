"""Pacing and the falling-behind accounting of the node (flutter_sim/ros/pacing.py, no ROS):
driven by a scripted wall clock and an integrator of scripted speed, the pacer reports each
episode of falling behind once, with the achieved factor the script implies, then its end;
and the samples due follow the requested factor exactly while the node keeps up."""

import numpy as np
import pytest

from flutter_sim.ros.pacing import BEHIND_START_S, DROP_DEBT_S, Pacer, StampBase

FS = 2000
TICK = 0.0025          # the node's tick at 400 Hz [s]


def _run(pacer, speeds, t0=0.0):
    """speeds: [(duration_s, sim seconds the integrator manages per wall second)]. Returns
    the events and the wall time at the end."""
    t, events = t0, []
    for duration, speed in speeds:
        end = t + duration
        while t < end - 1e-12:
            t += TICK
            due, ev, _ = pacer.account(t, pacer.due_wall(t), pacer.integrated)
            if ev is not None:
                events.append((t, ev))
            can = int(round(speed * FS * TICK))
            pacer.advanced(max(0, min(due - pacer.integrated, can)))
    return events, t


def test_keeping_up_reports_nothing_and_follows_the_factor():
    p = Pacer(FS, 2.0, 0.0)
    p.start(0.0)
    events, t = _run(p, [(3.0, 10.0)])
    assert events == []
    assert p.integrated == pytest.approx(2.0 * FS * t, abs=2)
    assert p.achieved_factor(t) == pytest.approx(2.0, rel=0.01)


def test_each_episode_of_falling_behind_is_reported_with_its_figure():
    """Factor 1 requested; the integrator manages 0.6 for 3 s, then 5 (catches up), then
    0.2 for 3 s, then 5 again: two episodes, each warned once at its start with the factor
    achieved while the debt built up (0.6, 0.2; whole samples per tick), ended with the factor achieved during it."""
    p = Pacer(FS, 1.0, 0.0)
    p.start(0.0)
    events, _ = _run(p, [(2.5, 5.0), (3.0, 0.6), (3.0, 5.0), (3.0, 0.2), (3.0, 5.0)])
    kinds = [e.kind for _, e in events]
    assert kinds == ["falling_behind", "caught_up", "falling_behind", "caught_up"]
    assert p.behind_episodes == 2
    (t1, b1), (t2, c1), (t3, b2), (t4, c2) = events
    # warned as soon as the debt passes BEHIND_START_S: with 0.6 that is after
    # BEHIND_START_S / 0.4 of wall time
    assert t1 - 2.5 == pytest.approx(BEHIND_START_S / 0.4, abs=0.05)
    assert b1.achieved_factor == pytest.approx(0.6, abs=0.05)
    assert b2.achieved_factor == pytest.approx(0.2, abs=0.05) and b2.requested_factor == 1.0
    # the episode's end: over the whole episode, slow then fast, above the slow figure
    assert c1.achieved_factor > b1.achieved_factor and c1.duration_s > 3.0
    # with wall pacing the debt never exceeds DROP_DEBT_S: the excess slips, counted
    assert b1.debt_s <= DROP_DEBT_S + TICK
    assert c2.slipped_s > 0.5 and p.total_slipped_s >= c2.slipped_s
    assert "achieved real-time factor 0.6" in b1.message() and "requested 1" in b1.message()


def test_external_clock_is_never_dropped():
    p = Pacer(FS, 1.0, 0.0, external=True)
    p.start(0.0)
    due, ev, dropped = p.account(1.0, 10 * FS, 0)     # the clock is 10 s ahead
    assert due == 10 * FS and not dropped and ev is not None and ev.kind == "falling_behind"


def test_stamps_of_an_episode():
    s = StampBase(FS, 1_797_000_000_000_000_000, 0)
    assert s.stamp(0) == 1_797_000_000_000_000_000
    assert s.stamp(3) - s.stamp(2) == 500_000
    assert s.index_at(s.stamp(7)) == 7 and s.index_at(s.stamp(7) - 1) == 6


def test_a_scalar_stamp_is_the_array_stamp():
    """stamp() of an int takes a Python path (speed); it must give the int64 path's bits, at a
    rate whose period is not a whole number of ns (3 kHz: 333333.33 ns), before the base
    (a negative offset: floor division both ways) and for numpy integer scalars."""
    for fs, base, base_index in ((FS, 1_797_000_000_000_000_000, 0), (3000, 17, 250),
                                 (7, -5, 3)):
        s = StampBase(fs, base, base_index)
        idx = np.array([0, 1, 2, base_index - 1, base_index, 12_345, 10**9], dtype=np.int64)
        arr = s.stamp(idx)
        assert [s.stamp(int(i)) for i in idx] == arr.tolist()
        assert [s.stamp(i) for i in idx] == arr.tolist()   # np.int64 scalars
        assert all(type(s.stamp(i)) is int for i in idx)
