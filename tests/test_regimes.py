"""Regime classifier (flutter_sim.analysis.regimes) on signals whose regime is known from outside.

Synthetic signals: decaying and growing sines (analytic), steady one- and two-tone periodic
signals, and two standard chaotic signals: the Lorenz (1963) system x(t) at sigma = 10,
rho = 28, beta = 8/3 (E. N. Lorenz, "Deterministic nonperiodic flow", J. Atmos. Sci. 20 (1963)
130-141) and a carrier whose cycle amplitudes follow the logistic map at r = 3.9 (chaotic; its
Lyapunov exponent is ~0.5, e.g. Strogatz, "Nonlinear Dynamics and Chaos", sec. 10.5). The 0-1
test limits are those of Gottwald & Melbourne (2009): K -> 0 for regular, K -> 1 for chaotic
dynamics. The words follow Lee & Kim (1995), Figs. 5-9 (see shared/reference/lee_kim_1995.yaml).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flutter_sim.analysis.regimes import (REGIMES, RegimeEstimate, RegimeMonitor, RegimeThresholds,
                                 classify_response, large_amplitude_growth_rate, zero_one_test)

FS = 2000.0                 # sample rate [Hz]
F0 = 114.0                  # near the fin's flutter frequency [Hz]
W0 = 2 * np.pi * F0
T = np.arange(0.0, 1.5, 1.0 / FS)


def lorenz_x(duration=60.0, n=24000):
    def rhs(_t, y):
        return [10.0 * (y[1] - y[0]), y[0] * (28.0 - y[2]) - y[1], y[0] * y[1] - 8.0 / 3.0 * y[2]]
    t = np.linspace(0.0, duration, n)
    sol = solve_ivp(rhs, (0.0, duration), [1.0, 1.0, 1.0], t_eval=t, rtol=1e-9, atol=1e-9)
    return t, sol.y[0]


def logistic_carrier(t, r=3.9, a0=0.3123):
    cycles = (t * F0).astype(int)
    a = np.empty(cycles.max() + 1)
    a[0] = a0
    for i in range(1, a.size):
        a[i] = r * a[i - 1] * (1.0 - a[i - 1])
    return (0.5 + a[cycles]) * np.sin(W0 * t)


# ----------------------------------------------------------------------------- the 0-1 test

def test_zero_one_test_limits():
    # logistic map at r = 4 (fully chaotic) -> K ~ 1; a period-3 orbit and a constant -> K ~ 0
    x = np.empty(600)
    x[0] = 0.2137
    for i in range(1, x.size):
        x[i] = 3.99 * x[i - 1] * (1 - x[i - 1])
    assert zero_one_test(x) > 0.9
    assert abs(zero_one_test(np.tile([0.1, 0.7, 0.4], 200))) < 0.1
    assert zero_one_test(np.full(100, 0.3)) == 0.0
    with pytest.raises(ValueError, match="16"):
        zero_one_test(np.ones(5))


# ----------------------------------------------------------------------------- batch

def test_decaying_sine_is_damped_with_its_decay_rate():
    x = 0.1 * np.exp(-6.0 * T) * np.cos(W0 * T)
    est = classify_response(T, x)
    assert est.regime == "damped"
    assert est.growth_rate_1_s == pytest.approx(-6.0, rel=0.02)
    assert est.frequency_hz == pytest.approx(F0, rel=0.01)
    assert 0.5 < est.confidence <= 1.0


def test_sustained_small_oscillation_counts_as_damped():
    # the paper (Fig. 9): sustained small oscillations are damped stable motion. Here the motion
    # decays from 0.1 to a steady 1 % ripple.
    x = 0.1 * np.exp(-20.0 * T) * np.cos(W0 * T) + 0.001 * np.cos(W0 * T)
    est = classify_response(T, x)
    assert est.regime == "damped"
    # the same steady ripple with freeplay s = 0.004: below half the gap -> damped as well
    est2 = classify_response(T, 0.001 * np.cos(W0 * T), freeplay_rad=0.004, initial_pitch_rad=0.002)
    assert est2.regime == "damped"


def test_steady_sine_is_lco_with_its_amplitude_and_frequency():
    x = 0.02 * np.sin(W0 * T + 0.4)
    est = classify_response(T, x, initial_pitch_rad=0.1)
    assert est.regime == "lco"
    assert est.amplitude_rad == pytest.approx(0.02, rel=0.005)
    assert est.frequency_hz == pytest.approx(F0, rel=0.005)
    assert abs(est.growth_rate_1_s) < 0.5
    assert est.statistics["period_extrema"] == 2  # one max and one min per cycle


def test_two_tone_periodic_is_lco():
    x = np.sin(W0 * T) + 0.5 * np.sin(3 * W0 * T + 0.3)
    est = classify_response(T, x)
    assert est.regime == "lco"
    assert est.frequency_hz == pytest.approx(F0, rel=0.01)


def test_lorenz_is_chaotic():
    t, x = lorenz_x()
    est = classify_response(t, x)
    assert est.regime == "chaotic"
    assert est.statistics["k_01"] > 0.8


def test_logistic_driven_carrier_is_chaotic():
    est = classify_response(T, logistic_carrier(T))
    assert est.regime == "chaotic"
    assert est.statistics["k_01"] > 0.8


def test_growing_sine_is_divergent():
    x = 1e-3 * np.exp(5.0 * T) * np.sin(W0 * T)
    est = classify_response(T, x)
    assert est.regime == "divergent"
    assert est.growth_rate_1_s == pytest.approx(5.0, rel=0.02)


def test_divergence_flag_and_nonfinite_values_win():
    x = 0.01 * np.sin(W0 * T)
    assert classify_response(T, x, diverged=True).regime == "divergent"
    y = x.copy()
    y[-10:] = np.inf
    est = classify_response(T, y)
    assert est.regime == "divergent" and est.confidence == 1.0


def test_no_motion_is_damped():
    assert classify_response(T, np.zeros_like(T)).regime == "damped"
    # drift to a resting offset inside the freeplay, no oscillation: damped
    x = 0.002 * (1 - np.exp(-30 * T))
    assert classify_response(T, x, freeplay_rad=0.002).regime == "damped"


def test_bad_input_raises():
    with pytest.raises(ValueError, match="samples"):
        classify_response(T[:10], np.zeros(11))
    with pytest.raises(ValueError, match="increasing"):
        classify_response(T[::-1], np.zeros_like(T))
    with pytest.raises(ValueError, match="freeplay"):
        classify_response(T, np.zeros_like(T), freeplay_rad=-1.0)
    with pytest.raises(ValueError, match="decay_ratio"):
        RegimeThresholds(decay_ratio=2.0)


def test_estimate_fields():
    est = classify_response(T, 0.01 * np.sin(W0 * T))
    assert isinstance(est, RegimeEstimate) and est.regime in REGIMES
    d = est.to_dict()
    # the monitor's settled fields (issue 15) extend the record; the window call is not settled
    assert set(d) == {"regime", "amplitude_rad", "frequency_hz", "growth_rate_1_s", "confidence",
                      "statistics", "settled", "settled_regime", "forced", "unforced_regime"}
    assert not d["settled"] and not d["forced"]


# ----------------------------------------------------------------------------- sliding window

def _feed(monitor, x, block=200):
    return [monitor.update(x[i:i + block]) for i in range(0, x.size, block)]


T3 = np.arange(0.0, 3.0, 1.0 / FS)


def _published(out):
    return [e.regime for e in out if e is not None]


def test_monitor_tracks_each_regime_block_by_block():
    mon = RegimeMonitor(FS, window_s=0.5)
    out = _feed(mon, 0.02 * np.sin(W0 * T3))
    # no call before a settled window (0.5 s settle + 0.5 s window) and the dwell (3 updates)
    assert all(e is None for e in out[:7])
    assert set(_published(out)) == {"lco"}

    mon.reset()
    out = _feed(mon, 0.1 * np.exp(-3.0 * T3) * np.cos(W0 * T3))
    assert set(_published(out)) == {"damped"}

    mon.reset()
    out = _feed(mon, logistic_carrier(np.arange(0.0, 4.0, 1 / FS)))
    calls = _published(out)
    assert calls and set(calls) == {"chaotic"}


def test_monitor_calls_divergent_only_on_a_halt():
    """A growing envelope while the run goes on is a sustained motion (lco, flagged growing);
    divergent comes with the halt, at once, and latches until reset."""
    mon = RegimeMonitor(FS, window_s=0.5)
    x = 1e-3 * np.exp(2.0 * T3) * np.sin(W0 * T3)
    out = _feed(mon, x)
    assert set(_published(out)) == {"lco"}
    assert out[-1].statistics["growing"] == 1.0
    assert out[-1].statistics["window_regime"] == REGIMES.index("divergent")
    est = mon.update(x[-10:], diverged=True)
    assert est.regime == "divergent" and est.confidence == 1.0
    assert mon.update(np.zeros(600)).regime == "divergent"
    mon.reset()
    assert mon.update(np.zeros(10)) is None
    # a halt before any call is divergent at once
    assert RegimeMonitor(FS).update(np.zeros(10), diverged=True).regime == "divergent"


def test_monitor_does_not_call_chaos_on_few_turning_points():
    # a slow, irregular wander: 10 Hz carrier with logistic amplitudes, ~10 cycles per window
    t = np.arange(0.0, 4.0, 1 / FS)
    cycles = (t * 10.0).astype(int)
    a = np.empty(cycles.max() + 1)
    a[0] = 0.3123
    for i in range(1, a.size):
        a[i] = 3.9 * a[i - 1] * (1.0 - a[i - 1])
    x = a[cycles] * np.sin(2 * np.pi * 10.0 * t)
    mon = RegimeMonitor(FS, window_s=0.5)
    for e in _feed(mon, x):
        if mon.window is not None:
            assert mon.window.statistics["extrema"] < 32
        assert e is None or e.regime != "chaotic"


def test_monitor_holds_its_call_across_short_episodes():
    """A quiet stretch shorter than the majority of the history does not flip a call; a
    lasting change does, after the dwell."""
    x = 0.02 * np.sin(W0 * T3)
    x[int(1.6 * FS):int(1.9 * FS)] *= 0.001
    mon = RegimeMonitor(FS, window_s=0.5)
    assert set(_published(_feed(mon, x))) == {"lco"}
    mon = RegimeMonitor(FS, window_s=0.5)
    y = np.concatenate([x, 1e-6 * np.sin(W0 * T3)])
    calls = _published(_feed(mon, y))
    assert calls[0] == "lco" and calls[-1] == "damped"
    assert sum(a != b for a, b in zip(calls, calls[1:])) == 1


def test_monitor_waits_a_window_after_a_change():
    mon = RegimeMonitor(FS, window_s=0.5)
    _feed(mon, 0.02 * np.sin(W0 * T3))
    assert mon.last.regime == "lco"
    mon.mark_change()
    quiet = _feed(mon, 1e-7 * np.sin(W0 * T3[: int(0.5 * FS)]))
    assert {e.regime for e in quiet} == {"lco"}          # the old call stands for a window
    later = _feed(mon, 1e-7 * np.sin(W0 * T3[: int(1.5 * FS)]))
    assert later[-1].regime == "damped"


def test_monitor_window_matches_batch_on_the_same_samples():
    x = logistic_carrier(T3)
    mon = RegimeMonitor(FS, window_s=0.5, initial_pitch_rad=1.5)
    for i in range(0, x.size, 137):
        mon.update(x[i:i + 137])
    n = mon.samples_in_window
    batch = classify_response(T3[:n], x[-n:], settle_fraction=0.0, initial_pitch_rad=1.5)
    assert mon.window.regime == batch.regime
    assert mon.window.statistics["k_01"] == pytest.approx(batch.statistics["k_01"])


def test_monitor_bad_arguments():
    with pytest.raises(ValueError, match="sample_rate_hz"):
        RegimeMonitor(0.0)
    with pytest.raises(ValueError, match="samples"):
        RegimeMonitor(100.0, window_s=0.05)


# ----------------------------------------------------------------------------- model responses

def _section_response(airspeed, gap_ratio, alpha0=np.radians(1.0), duration=10.0):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import typical_section as ts

    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, simulate

    sec = ts.TypicalSection()
    model = ts.typical_section_model(sec)
    s = gap_ratio * alpha0
    blk = simulate(model, FlightCondition(airspeed), Freeplay(sec.k_alpha, s), duration_s=duration,
                   sample_rate_hz=200.0, initial_pitch_rad=alpha0, amplitude_bound_rad=50 * alpha0)
    return blk, s, alpha0


def test_typical_section_responses():
    # linear flutter of this section: 54.3 m/s (test_flutter.py). Below it the linear section
    # decays, above it diverges; with pitch freeplay it settles on a limit cycle below the linear
    # flutter speed (Conner, Tang, Dowell & Virgin, J. Fluids Struct. 11 (1997) 89-109).
    for u, gap, expected in ((45.0, 0.0, "damped"), (60.0, 0.0, "divergent"), (40.0, 0.2, "lco")):
        blk, s, a0 = _section_response(u, gap)
        est = classify_response(blk.time_s, blk.pitch_rad, freeplay_rad=s, diverged=blk.diverged,
                                initial_pitch_rad=a0)
        assert est.regime == expected, (u, gap, est)


@pytest.fixture(scope="module")
def fin_model():
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    return build_aeroelastic_model(load_fin_config(), "fm")


def _fin_response(model, airspeed, gap_ratio, duration=1.0):
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, simulate

    a0 = np.radians(0.1)                       # the paper's initial rigid pitch
    s = gap_ratio * a0
    blk = simulate(model, FlightCondition(airspeed), Freeplay(model.basis.k_alpha, s),
                   duration_s=duration, sample_rate_hz=2000.0, initial_pitch_rad=a0,
                   amplitude_bound_rad=50 * a0)
    return blk, s, a0


@pytest.mark.parametrize("airspeed, gap_ratio, expected", [
    (135.0, 0.0, "damped"),      # Fig. 5: damped out at 135 m/s
    (145.0, 0.0, "divergent"),   # Fig. 5: divergent oscillation at 145 m/s
    (130.0, 0.05, "lco"),        # Fig. 6: a typical limit cycle at 130 m/s
    (155.0, 1.0, "chaotic"),     # Fig. 8: chaos over a broad speed band, bounded by the freeplay
])
def test_fin_responses_in_the_papers_regimes(fin_model, airspeed, gap_ratio, expected):
    blk, s, a0 = _fin_response(fin_model, airspeed, gap_ratio)
    est = classify_response(blk.time_s, blk.pitch_rad, freeplay_rad=s, diverged=blk.diverged,
                            initial_pitch_rad=a0)
    assert est.regime == expected, est
    if expected == "lco":
        # the limit cycle runs at the flutter mode's frequency (Table 2: 113.6 Hz) within 10 %
        assert est.frequency_hz == pytest.approx(113.6, rel=0.1)


def test_monitor_on_the_fin_lco(fin_model):
    blk, s, a0 = _fin_response(fin_model, 130.0, 0.05, duration=2.0)
    mon = RegimeMonitor(2000.0, window_s=0.5, freeplay_rad=s, initial_pitch_rad=a0)
    calls = [mon.update(blk.pitch_rad[i:i + 200]) for i in range(0, len(blk), 200)]
    assert [e.regime for e in calls[-4:]] == ["lco"] * 4


def _live_calls(model, airspeed, gap_ratio, duration, block):
    """(sim time, published regime) at each change, fed as the node feeds it; the run halts at
    the node's amplitude bound (10 deg)."""
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator

    a0 = np.radians(0.1)
    s = gap_ratio * a0
    sim = Simulator(model, FlightCondition(airspeed), Freeplay(model.basis.k_alpha, s), FS,
                    initial_pitch_rad=a0, amplitude_bound_rad=np.radians(10.0))
    mon = RegimeMonitor(FS, window_s=0.5, freeplay_rad=s)
    calls, t, halted_at = [], 0.0, None
    while t < duration and halted_at is None:
        b = sim.advance(block)
        t += len(b) / FS
        est = mon.update(b.pitch_rad, diverged=b.diverged)
        if b.diverged:
            halted_at = t
        if est is not None and (not calls or calls[-1][1] != est.regime):
            calls.append((t, est.regime))
    return calls, halted_at


@pytest.mark.parametrize("airspeed, calls_expected", [
    (120.0, ["damped"]),                 # below the LCO band of gap ratio 0.05
    (130.0, ["lco"]),                    # the case: was damped -> chaotic -> lco in 0.5 s
    (140.0, ["lco"]),                    # the case: grows into a large bounded LCO, WARN
    (145.0, ["lco", "divergent"]),       # grows until the halt at 10 deg: divergent only then
])
@pytest.mark.parametrize("block", [200, 4000])   # the node at factor 1 and at factor 20
def test_live_regime_does_not_flap_on_fin_runs(fin_model, airspeed, calls_expected, block):
    calls, halted_at = _live_calls(fin_model, airspeed, 0.05, 8.0, block)
    if block == 4000 and airspeed == 145.0:
        calls_expected = calls_expected[-1:]   # 3 s to the halt: fewer than 3 windows of 2 s
    assert [r for _, r in calls] == calls_expected, calls
    # nothing before a settled window (0.5 s settle + 0.5 s window)
    assert calls[0][0] >= 1.0
    if "divergent" in calls_expected:
        assert halted_at is not None and calls[-1][0] == halted_at
    else:
        assert halted_at is None


def test_live_regime_in_the_chaotic_band_holds_its_call(fin_model):
    """Gap ratio 0.2 at 145-150 m/s (Fig. 7, jumps between the corners; the band of
    test_fin_jumps_at_gap_ratio_0p2_are_chaotic on the refit over k <= 1.5, which moved U_f from
    141.4 to 140.4 m/s): chaos amplifies round-off, so the speeds vote. Chaotic is
    the call for most of the time at two of the three; the quiet stretches between jumps flip it
    at most twice in 6 s, never sooner than 0.6 s (the majority of the ten last updates)."""
    votes = 0
    for u in (145.0, 147.5, 150.0):
        calls, halted_at = _live_calls(fin_model, u, 0.2, 6.0, 200)
        assert halted_at is None and calls and calls[0][0] >= 1.0
        times = [t for t, _ in calls] + [6.0]
        spans = {}
        for (t0, r), t1 in zip(calls, times[1:]):
            spans[r] = spans.get(r, 0.0) + t1 - t0
        votes += max(spans, key=spans.get) == "chaotic"
        assert len(calls) <= 3, (u, calls)
        assert all(b - a >= 0.6 - 1e-9 for a, b in zip(times[:-2], times[1:-1])), (u, calls)
        assert "divergent" not in spans
    assert votes >= 2


def test_fin_jumps_at_gap_ratio_0p2_are_chaotic(fin_model):
    # Fig. 7 (s/alpha0 = 0.2): the jump phenomenon at 150 m/s, classified as chaos. Chaos
    # amplifies round-off and a window can fall between two jumps, so 145-150 m/s vote. (With
    # the refit over k <= 1.5, U_f 141.4 -> 140.4 m/s, 1 s records at gap 0.2 jump from
    # 141.25 m/s and diverge from 152.5 m/s; the vote was 147.5-152.5 m/s before.)
    calls = []
    for u in (145.0, 147.5, 150.0):
        blk, s, a0 = _fin_response(fin_model, u, 0.2)
        calls.append(classify_response(blk.time_s, blk.pitch_rad, freeplay_rad=s,
                                       diverged=blk.diverged, initial_pitch_rad=a0).regime)
    assert calls.count("chaotic") >= 2, calls
    assert "divergent" not in calls


def test_divergence_flag_keeps_the_statistics_of_the_record():
    # a run stopped at the amplitude bound: the growth rate is still measured
    x = 1e-3 * np.exp(5.0 * T) * np.sin(W0 * T)
    est = classify_response(T, x, diverged=True)
    assert est.regime == "divergent" and est.confidence == 1.0
    assert est.growth_rate_1_s == pytest.approx(5.0, rel=0.02)
    assert est.statistics["diverged_flag"] == 1.0


# ----------------------------------------------------------------------------- large-amplitude growth

def _first_order_envelope_peaks(sigma, cs, a_start, duration=8.0, window=0.25):
    """Window peaks of a carrier A(t) sin(w t) whose amplitude obeys dA/dt = sigma A + c s, the
    first-order describing-function law of a freeplay hinge at A >> s (growth rate
    sigma + c s / A); solution A(t) = (A0 + c s / sigma) e^(sigma t) - c s / sigma."""
    t = np.arange(0.0, duration, 1.0 / FS)
    a = (a_start + cs / sigma) * np.exp(sigma * t) - cs / sigma
    x = a * np.sin(W0 * t + 0.2)
    n = int(window * FS)
    k = t.size // n
    peaks = np.abs(x[: k * n]).reshape(k, n).max(axis=1)
    return peaks[k // 2:]                    # the second half, as the sweep uses it


def test_large_amplitude_growth_rate_recovers_the_linear_rate():
    # a growth that never stops (sigma > 0) and one that saturates at A* = c s / |sigma| (sigma
    # < 0) although the envelope still grows over the whole record
    s = 1e-3
    for sigma, cs, a_start in ((0.3, 20.0 * s, 0.004), (-0.2, 0.002, 0.004)):
        peaks = _first_order_envelope_peaks(sigma, cs, a_start)
        assert np.all(np.diff(peaks) > 0.0)  # growing all along in both cases
        est, se = large_amplitude_growth_rate(peaks, 0.25, s)
        assert est == pytest.approx(sigma, abs=0.02)
        assert se < 0.02
    # linear hinge: the mean rate of an exponential envelope
    peaks = _first_order_envelope_peaks(0.5, 0.0, 0.001)
    est, se = large_amplitude_growth_rate(peaks, 0.25, 0.0)
    assert est == pytest.approx(0.5, abs=0.01)
    for bad in ((peaks[:3], 0.25, 0.0), (np.r_[peaks, 0.0], 0.25, 0.0), (peaks, 0.0, 0.0),
                (peaks, 0.25, -1.0)):
        with pytest.raises(ValueError):
            large_amplitude_growth_rate(*bad)
