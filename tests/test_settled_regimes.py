"""The one settled classifier (flutter_sim.analysis.regimes.classify_record / classify_case)
against the dynamics, and the consumers that must agree with it (issue 15).

Independent references written here: a Benettin two-trajectory estimate of lambda_1 (two
exact trajectories 1e-9 rad apart, renormalised every 0.05 s; Benettin et al. 1976), the
linear system's eigenvalues (its largest real part is lambda_1 of a damped linear case), the
sequence of the pitch maxima (a period-P orbit repeats it after P maxima), and a log-decrement
decay rate.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flutter_sim.analysis.regimes import (REGIMES, RegimeMonitor, classify_case, classify_record,
                                          divergence_bound_rad)

ALPHA0 = math.radians(0.1)


def _maxima(x):
    i = np.nonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]))[0] + 1
    return x[i]


def _linear_real_part(model, u):
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    ss = aeroelastic_state_space(model, u, 1.225)
    return float(np.max(np.linalg.eigvals(linearized_matrix(ss, model.basis.k_alpha)).real))


def _benettin(model, u, s, duration_s, transient_s, d0=1e-9, every=100):
    """lambda_1 [1/s] from two exact trajectories (separation renormalised every `every` steps)."""
    from flutter_sim.analysis.conditions import model_at_flight_mach
    from flutter_sim.dynamics.exact import ExactIntegrator
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.statespace import aeroelastic_state_space

    ss = aeroelastic_state_space(model_at_flight_mach(model, u), u, 1.225)
    integ = ExactIntegrator(ss, Freeplay(model.basis.k_alpha, s), 5e-4)
    x = np.zeros(ss.n_states)
    x[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(ALPHA0)
    k_tr = int(round(transient_s / 5e-4))
    x = integ.run(x, k_tr).states[-1]
    rng = np.random.default_rng(1)
    dx = rng.standard_normal(x.size)
    y = x + d0 * dx / np.linalg.norm(dx)
    total, t = 0.0, 0.0
    for _ in range(int(round((duration_s - transient_s) / (every * 5e-4)))):
        x = integ.run(x, every).states[-1]
        y = integ.run(y, every).states[-1]
        d = np.linalg.norm(y - x)
        total += math.log(d / d0)
        t += every * 5e-4
        y = x + (y - x) * (d0 / d)
    return total / t


# ----------------------------------------------------------------------- the rules

def test_period_two_cycle_is_lco_with_its_period_not_damped(fm_model):
    # gap ratio 0.5 at 140 m/s: a sustained small oscillation whose maxima alternate between
    # two values (the old rules called such sustained small motion damped)
    for duration in (8.0, 16.0):
        call, t, x = classify_case(fm_model, 140.0, 0.5 * ALPHA0, ALPHA0, duration,
                                   return_record=True)
        m = _maxima(x[x.size // 2:])
        m = m[m > x[x.size // 2:].mean()]
        p2p = float(np.ptp(x[x.size // 2:]))
        assert np.percentile(np.abs(m[2:] - m[:-2]), 90) < 0.05 * p2p      # repeats after 2
        assert np.percentile(np.abs(m[1:] - m[:-1]), 90) > 0.05 * p2p      # not after 1
        assert call.regime == "lco" and call.settled and call.period_loops == 2
        f = call.frequency_hz
        assert call.period_s == pytest.approx(2.0 / f, rel=0.05)
        # lambda_1 of a limit cycle is 0: within its interval
        assert abs(call.lyapunov_1_s) <= call.lyapunov_ci_1_s


def test_positive_lambda_is_chaotic_never_damped(fm_model):
    # 130 m/s, gap 0.5: a sustained 0.017-0.02 deg, ~101 Hz oscillation that never repeats;
    # main's rules called it damped
    call = classify_case(fm_model, 130.0, 0.5 * ALPHA0, ALPHA0, 16.0)
    lam_b = _benettin(fm_model, 130.0, 0.5 * ALPHA0, 16.0, 8.0)
    assert 3.0 < lam_b < 9.0                      # the issue: lambda_1 ~ 5-6 1/s
    assert call.lyapunov_1_s - call.lyapunov_ci_1_s > 0.0
    assert abs(call.lyapunov_1_s - lam_b) < call.lyapunov_ci_1_s + 0.3 * lam_b
    assert call.regime == "chaotic"
    assert 0.01 < math.degrees(call.amplitude_rad) < 0.03


def test_damped_case_decays_at_the_linear_rate(fm_model):
    # linear hinge at 120 m/s: damped, decay rate = -max Re(eig) (from lambda_1), and a log
    # decrement of the record's peaks gives the same rate
    call, t, x = classify_case(fm_model, 120.0, 0.0, ALPHA0, 4.0, return_record=True)
    ref = _linear_real_part(fm_model, 120.0)
    assert call.regime == "damped" and call.settled
    assert call.decay_rate_1_s == pytest.approx(-ref, rel=0.01)
    seg = (t > 1.0) & (t < 3.0)
    ts, xs = t[seg], x[seg]
    i = np.nonzero((xs[1:-1] > xs[:-2]) & (xs[1:-1] >= xs[2:]) & (xs[1:-1] > 0))[0] + 1
    # log decrement: ln of successive positive peaks against their times
    rate = -np.polyfit(ts[i], np.log(xs[i]), 1)[0]
    assert rate == pytest.approx(-ref, rel=0.1)


def test_lyapunov_headline_and_interval(fm_model):
    from flutter_sim.analysis.lyapunov import freeplay_case_exponents

    # damped: the fitted lambda_1 at the command's default 8 s equals max Re(eig) within 1 %
    # (measured 0.01-0.12 % at 100-135 m/s; bench/bench_regimes.py)
    for u in (100.0, 130.0):
        r = freeplay_case_exponents(fm_model, u, 0.0, 8.0)
        assert r.lambda1_1_s == pytest.approx(_linear_real_part(fm_model, u), rel=0.01)
        assert r.sign() == -1
    # LCO (Fig. 6, gap 0.05 at 130 m/s): |lambda_1| within its interval of 0
    r = freeplay_case_exponents(fm_model, 130.0, 0.05 * ALPHA0, 8.0)
    assert math.isfinite(r.ci_1_s) and abs(r.lambda1_1_s) <= r.ci_1_s and r.sign() == 0
    assert r.ci_1_s < 1.0           # and the interval is narrow: 0.21 1/s measured
    # chaotic: the 8 s interval covers the 60 s estimate (the bench checks six such cases)
    short = freeplay_case_exponents(fm_model, 150.0, 1.0 * ALPHA0, 8.0)
    long = freeplay_case_exponents(fm_model, 150.0, 1.0 * ALPHA0, 60.0)
    lo, hi = short.interval_1_s
    assert lo <= long.lambda1_1_s <= hi and short.sign() == 1
    assert long.ci_1_s < short.ci_1_s


def test_lyapunov_command_warns_and_runs_to_a_target_interval(capsys):
    from flutter_sim.cli import main

    assert main(["lyapunov", "--airspeed", "130", "--gap-ratio", "0.05", "--duration", "2",
                 "--json"]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert "warning" in cap.err and out["warning"]
    assert list(out)[0] == "system" and out["lambda1_1_s"] == out["fitted_largest_1_s"]
    lo, hi = out["lambda1_interval_1_s"]
    assert lo < 0.0 < hi
    assert main(["lyapunov", "--airspeed", "150", "--gap-ratio", "1", "--duration", "2",
                 "--ci", "8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ci_target_reached"] and out["lambda1_ci95_half_width_1_s"] <= 8.0
    assert out["duration_s"] > 2.0
    assert main(["lyapunov", "--airspeed", "150", "--ci", "-1"]) == 2


def test_forced_runs_are_forced_with_the_unforced_call():
    t = np.arange(4000) / 2000.0
    x = 1e-3 * np.sin(2 * np.pi * 100 * t) * (1 + 0.3 * np.sin(2 * np.pi * 3.1 * t))
    call = classify_record(t, x, forced=True, unforced="damped", linear=True)
    assert call.regime == "forced" and call.unforced_regime == "damped"
    assert classify_record(t, np.full(t.size, np.inf)).regime == "divergent"
    with pytest.raises(ValueError):
        classify_record(t[:8], x[:8])
    assert divergence_bound_rad(ALPHA0, 0.2 * ALPHA0) == pytest.approx(50 * ALPHA0)
    assert divergence_bound_rad(0.0, 0.0) == pytest.approx(50 * ALPHA0)


@pytest.mark.parametrize("airspeed", [100.0, 120.0, 135.0])
def test_linear_fin_in_von_karman_turbulence_is_forced_never_chaotic(airspeed, capsys):
    from flutter_sim.cli import main

    assert main(["simulate", "--airspeed", str(airspeed), "--freeplay-deg", "0",
                 "--turbulence", "von_karman", "--sigma", "1", "--length", "10",
                 "--duration", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["regime"] == "forced" and out["forced"]
    # below U_f (140.4 m/s) the quiet linear fin decays
    assert out["unforced_regime"] == "damped"


# ----------------------------------------------------------------------- the live monitor

@pytest.mark.parametrize("airspeed,gap", [(130.0, 0.5), (140.0, 0.5), (125.0, 1.0)])
def test_monitor_converges_to_the_settled_call(fm_model, airspeed, gap):
    from flutter_sim.analysis.conditions import outer_region_growth_rate

    call, t, x = classify_case(fm_model, airspeed, gap * ALPHA0, ALPHA0, 12.0,
                               return_record=True)
    mon = RegimeMonitor(2000.0, 0.5, gap * ALPHA0, initial_pitch_rad=ALPHA0,
                        outer_growth_1_s=outer_region_growth_rate(fm_model, airspeed))
    mon.set_reference(call)
    ests = [mon.update(x[k:k + 200]) for k in range(0, x.size, 200)]
    settled = [i for i, e in enumerate(ests) if e is not None and e.settled]
    assert settled, "never settled"
    # once settled it stays settled with the batch call's word
    first = settled[0]
    assert all(ests[i].settled and ests[i].regime == call.regime for i in range(first, len(ests)))
    assert first * 0.1 <= 11.0
    assert ests[-1].regime == call.regime and ests[-1].confidence == pytest.approx(call.confidence)
    # forced: the word is forced, the unforced call from the reference
    mon.set_forced(True)
    e = mon.update(x[-200:])
    assert e.regime == "forced" and e.forced and e.unforced_regime == call.regime
    assert e.regime in REGIMES


# ----------------------------------------------------------------------- one call everywhere

SUBSET = [(120.0, 0.0), (130.0, 0.05), (130.0, 0.5), (135.0, 0.05), (140.0, 0.5),
          (145.0, 0.2), (150.0, 1.0), (155.0, 0.2), (125.0, 1.0), (160.0, 0.0)]


def _bag_of(path, t, x, params):
    from flutter_sim.bag.recorder import BagRecorder
    from flutter_sim.ros import messages as m

    rec = BagRecorder(path)
    rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
    rec.add_topic("/run_events", "std_msgs/msg/String", m.message_definition("std_msgs/msg/String"))
    stamps = np.round(t * 1e9).astype(np.int64)
    rec.write("/run_events", int(stamps[0]), m.encode_string_msg(json.dumps(
        {"event": "start", "time_s": 0.0, "parameters": params})))
    rec.write_block("/root_pitch", stamps, m.joint_state_template().encode_block(stamps, position=x))
    rec.close()


def test_simulate_sweep_and_bag_analysis_agree(fm_model, tmp_path, capsys):
    from flutter_sim.analysis.sweep import SweepSettings, run_case
    from flutter_sim.bag.analyze import analyze_bag
    from flutter_sim.cli import main

    duration = 4.0
    words = set()
    for u, g in SUBSET:
        csv = tmp_path / f"run_{u:g}_{g:g}.csv"
        assert main(["simulate", "--airspeed", str(u), "--freeplay-deg", str(0.1 * g),
                     "--duration", str(duration), "--out", str(csv), "--json"]) == 0
        sim = json.loads(capsys.readouterr().out)
        case = run_case(fm_model, u, g, SweepSettings(duration_s=duration, max_duration_s=None))
        data = np.loadtxt(csv, delimiter=",", skiprows=1)
        bag = tmp_path / f"bag_{u:g}_{g:g}"
        _bag_of(bag, data[:, 0], data[:, 1], {"airspeed": u, "freeplay_deg": 0.1 * g,
                                              "initial_pitch_deg": 0.1})
        seg = analyze_bag(bag, model=fm_model)["segments"][0]
        assert sim["regime"] == case.regime == seg["regime"], (u, g, sim["regime"],
                                                               case.regime, seg["regime"])
        if sim["regime"] == "lco" and sim["period_loops"]:
            assert sim["period_loops"] == case.period_loops == seg["period_loops"]
        words.add(sim["regime"])
    assert {"damped", "lco", "chaotic", "divergent"} <= words


def test_section_rules_on_closed_form_signals():
    # period-3 orbit: the maxima of cos(w t) + 0.6 cos(w t / 3) repeat after 3 loops
    fs = 4000.0
    t = np.arange(int(6 * fs)) / fs
    w = 2 * np.pi * 90.0
    x3 = 1e-3 * (np.cos(w * t) + 0.6 * np.cos(w * t / 3.0))
    c3 = classify_record(t, x3, freeplay_rad=1e-4, lyapunov=(0.0, 0.3))
    assert c3.regime == "lco" and c3.period_loops == 3
    assert c3.period_s == pytest.approx(3.0 / 90.0, rel=0.01)      # 3 loops of 90 Hz
    # a torus: two incommensurate frequencies, lambda_1 = 0: never returns to the section
    xq = 1e-3 * (np.cos(w * t) + 0.5 * np.cos(w * math.sqrt(2.0) / 7.0 * t))
    cq = classify_record(t, xq, freeplay_rad=1e-4, lyapunov=(0.0, 0.3))
    assert cq.regime == "quasi_periodic" and cq.period_loops == 0
    # the same torus without a Lyapunov estimate: the 0-1 test gives K ~ 0, not chaos
    assert classify_record(t, xq, freeplay_rad=1e-4).regime == "quasi_periodic"
    # a decaying oscillation with lambda_1 > 0 beyond its interval is not damped
    xd = 1e-3 * np.exp(-3.0 * t) * np.cos(w * t)
    assert classify_record(t, xd, freeplay_rad=1e-4, lyapunov=(-3.0, 0.1)).regime == "damped"
    assert classify_record(t, xd, freeplay_rad=1e-4, lyapunov=(5.0, 1.0)).regime == "chaotic"
