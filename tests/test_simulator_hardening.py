"""Simulator-level hardening (issue 17): no input or parameter sequence a driver can send
crashes the Simulator, leaves it half changed, or makes it emit non-finite samples; an
overflow is a numerical fault, not divergence; the input bounds are the fin's.

Each test here failed on main before the fix (named in each docstring)."""

import math

import numpy as np
import pytest

from flutter_sim.dynamics.actuator import Actuator
from flutter_sim.dynamics.input_bounds import input_bounds
from flutter_sim.dynamics.nonlinearity import Freeplay
from flutter_sim.dynamics.simulator import FlightCondition, Simulator

BOUND = math.radians(10.0)       # the node's amplitude bound
K_ALPHA = 120.0                  # root pitch stiffness [N m/rad], Lee & Kim 1995 Table 1


def _sim(model, airspeed, actuator=None):
    return Simulator(model, FlightCondition(airspeed, 1.225),
                     Freeplay(float(model.basis.k_alpha), math.radians(0.005)), 2000.0,
                     math.radians(0.1), 0.0, BOUND, actuator=actuator)


def _all_finite(block) -> bool:
    cols = [block.time_s, block.pitch_rad, block.pitch_rate_rad_s, block.hinge_moment_nm,
            block.command_rad, block.actuator_rad, block.disturbance_nm, block.airspeed_m_s,
            block.gust_m_s]
    for sb in block.sensors.values():
        cols += [sb.displacement_m, sb.normal_accel_m_s2, sb.rate_x_rad_s, sb.rate_y_rad_s]
    return all(np.isfinite(np.asarray(c, dtype=float)).all() for c in cols)


def test_bounds_are_the_fins():
    """k_alpha alpha_max: the moment that holds the root spring alone at the bound."""
    class _Basis:
        k_alpha = K_ALPHA

    class _Model:
        basis = _Basis()
        speed_of_sound_m_s = None
        matched = False

    b = input_bounds(_Model(), BOUND)
    assert b.hinge_moment_nm == pytest.approx(K_ALPHA * BOUND, rel=1e-12)   # 20.94 N m
    assert b.pitch_command_rad == BOUND
    assert b.gust_velocity_max_m_s(130.0) == pytest.approx(130.0 * math.tan(BOUND))
    assert b.gust_velocity_max_m_s(0.0) == 0.0
    reason = b.check("hinge_moment_disturbance", 1e308)
    assert "hinge_moment_disturbance" in reason and "1e+308" in reason
    assert "pitch_command" in b.check("pitch_command", float("nan"))
    assert b.check("airspeed", 130.0) is None and "airspeed" in b.check("airspeed", -1.0)
    value, warning = b.clamp("pitch_command", -1e308)
    assert value == -BOUND and "pitch_command" in warning and "-1e+308" in warning
    assert b.clamp("pitch_command", 0.01) == (0.01, None)


def test_airspeed_zero_with_turbulence_then_back(fm_model):
    """main: ValueError 'a gust input needs an airspeed > 0' at set_condition(0)."""
    sim = _sim(fm_model, 130.0)
    sim.set_turbulence("von_karman", 1.0, 50.0, seed=3)
    assert _all_finite(sim.advance(400))
    n_states = sim.plant.n_states
    sim.set_condition(FlightCondition(0.0, 1.225))
    assert sim.plant.n_states == n_states          # the same states, carried over
    i0 = sim.plant.state_index("gust_filter_0")
    frozen = sim.state[i0:i0 + 3].copy()
    block = sim.advance(400)
    assert len(block) == 400 and _all_finite(block) and not block.numerical_fault
    # at U = 0 nothing is convected: the turbulence filter is frozen, no gust is seen
    np.testing.assert_array_equal(sim.state[i0:i0 + 3], frozen)
    assert np.ptp(block.gust_m_s) == 0.0 and abs(block.gust_m_s[0]) < 1e-12   # round-off of y
    sim.set_condition(FlightCondition(10.0, 1.225))
    block = sim.advance(400)
    assert len(block) == 400 and _all_finite(block)
    assert np.any(sim.state[i0:i0 + 3] != frozen)  # and it moves again


def test_airspeed_zero_during_a_gust(fm_model):
    """main: ValueError 'a gust input needs an airspeed > 0' once a gust was fired."""
    sim = _sim(fm_model, 130.0)
    sim.fire_gust(1.0, 1.0)
    sim.advance(5)
    sim.set_condition(FlightCondition(0.0, 1.225))
    block = sim.advance(400)
    assert len(block) == 400 and _all_finite(block)
    sim.set_condition(FlightCondition(10.0, 1.225))
    assert _all_finite(sim.advance(400))


def test_refused_gust_leaves_the_simulator_as_it_was(fm_model):
    """main: the refused fire_gust at 0 m/s left the gust augmentation half installed, and the
    next airspeed change died with 'matmul: ... size 38 is different from 44'."""
    sim = _sim(fm_model, 0.0)
    before = (sim.plant.n_states, sim.state.copy(), sim.turbulence)
    with pytest.raises(ValueError, match="airspeed > 0"):
        sim.fire_gust(1.0, 1.0)
    assert sim.plant.n_states == before[0]
    np.testing.assert_array_equal(sim.state, before[1])
    sim.set_condition(FlightCondition(10.0, 1.225))
    block = sim.advance(200)
    assert len(block) == 200 and _all_finite(block)


def test_huge_hinge_disturbance_is_clamped_not_overflowed(fm_model):
    """main: 1e308 N m overflowed in one sample: NaN accelerations in the block and the stop
    reported as divergence although alpha was 0.024 deg."""
    sim = _sim(fm_model, 130.0)
    applied = sim.set_hinge_disturbance(1e308)
    assert applied == pytest.approx(K_ALPHA * BOUND, rel=1e-9)
    block = sim.advance(4000)
    assert _all_finite(block) and not block.numerical_fault
    np.testing.assert_array_equal(block.disturbance_nm, applied)
    if block.diverged:   # a real excursion to the bound: the last samples approach it
        assert np.abs(block.pitch_rad).max() > 0.5 * BOUND
    # per-sample arrays are bounded likewise
    sim.reset(0.0)
    block = sim.advance(100, disturbance=np.full(100, -1e308))
    assert _all_finite(block) and np.all(block.disturbance_nm >= -K_ALPHA * BOUND * (1 + 1e-12))


def test_huge_pitch_command_is_clamped(fm_model):
    """main: pitch_command 1e308 overflowed to NaN (no position limit) like the disturbance."""
    sim = _sim(fm_model, 130.0, actuator=Actuator())
    assert sim.set_command(1e308) == BOUND
    assert sim.set_command(-1e308) == -BOUND
    block = sim.advance(2000)
    assert _all_finite(block) and not block.numerical_fault
    assert np.all(np.abs(block.command_rad) <= BOUND)
    with pytest.raises(ValueError, match="finite"):
        sim.set_command(float("inf"))


def test_overflow_is_a_numerical_fault_not_divergence(fm_model):
    """A state that overflows (velocities 1e307, alpha 0): main reported it as divergence
    with non-finite accelerations in the block."""
    sim = _sim(fm_model, 130.0)
    x = np.zeros(sim.plant.n_states)
    x[: sim.ss.n_modes] = 1e307           # modal velocities; alpha (a displacement) stays 0
    sim.set_state(x)
    block = sim.advance(100)
    assert block.numerical_fault and not block.diverged
    assert sim.fault and not sim.diverged and sim.stopped
    assert _all_finite(block)
    assert len(sim.advance(10)) == 0      # stopped until reset, like divergence
    sim.reset(math.radians(0.1))
    assert not sim.fault and len(sim.advance(10)) == 10


def test_real_divergence_is_still_divergence(fm_model):
    """Above the flutter speed (~ 136 m/s linear) with no freeplay cap the run reaches the
    bound: diverged, not a fault, finite to the end."""
    sim = Simulator(fm_model, FlightCondition(300.0, 1.225), None, 2000.0, math.radians(0.1),
                    0.0, BOUND)
    block = sim.advance(20000)
    assert block.diverged and not block.numerical_fault and _all_finite(block)
    assert np.abs(block.pitch_rad).max() > 0.5 * BOUND
