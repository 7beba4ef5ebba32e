"""Inputs of the plant: actuator command (ZOH), hinge disturbance, excitation, airspeed ramp,
rate feedback. Real physics on the default fin (FM basis, 6 modes, 4 lags), exact integrator."""

import math

import numpy as np
import pytest

from flutter_sim.config import load_fin_config
from flutter_sim.dynamics.actuator import Actuator
from flutter_sim.dynamics.augment import HingeDisturbance, plant_state_space
from flutter_sim.dynamics.control import closed_loop_onset_speed
from flutter_sim.dynamics.exact import ExactIntegrator
from flutter_sim.dynamics.excitation import (Doublet, Impulse, LinearChirp, LogChirp, Multisine,
                                             Sine, make_excitation)
from flutter_sim.dynamics.nonlinearity import Freeplay, Linear
from flutter_sim.dynamics.simulator import FlightCondition, Simulator
from flutter_sim.dynamics.statespace import aeroelastic_state_space
from flutter_sim.analysis.flutter import AeroInterpolant, state_space_flutter
from flutter_sim.system import build_aeroelastic_model

RATE_HZ = 2000.0
H = 1.0 / RATE_HZ
FREQS_HZ = (20.0, 60.0, 150.0, 220.0, 300.0)


@pytest.fixture(scope="module")
def model():
    return build_aeroelastic_model(load_fin_config(), "fm")


def _reference_response(model, act, u_inf, f_hz):
    """alpha / delta_c(i w) from the tabulated Q(k) (cubic spline between tabulated k; no RFA):
    (-w^2 GM + i w GC + GK0 + k_a p p^T - q Q(k)) xi = k_a p delta (the hinge moment
    k_a (alpha - delta) with delta moved to the right), alpha = p xi, times the actuator's own
    transfer function and the zero-order hold's (1 - e^{-i w h}) / (i w h) (the sampled
    command held over each period; images of the hold above Nyquist are neglected)."""
    basis, gaf = model.basis, model.gaf
    aero = AeroInterpolant(gaf.reduced_frequencies, gaf.matrices)
    p = np.asarray(basis.pitch_row, dtype=float)
    ka = float(basis.k_alpha)
    gm, gk = basis.generalized_mass, basis.generalized_stiffness + ka * np.outer(p, p)
    q = 0.5 * 1.225 * u_inf ** 2
    b = gaf.reference_half_chord_m
    out = []
    for f in f_hz:
        w = 2.0 * math.pi * f
        dyn = -w * w * gm + gk - q * aero(w * b / u_inf)
        alpha_delta = p @ np.linalg.solve(dyn, ka * p)
        zoh = (1.0 - np.exp(-1j * w * H)) / (1j * w * H)
        out.append(alpha_delta * complex(act.transfer_function(1j * w)) * zoh)
    return np.array(out)


def _dtft(x, f_hz):
    k = np.arange(x.size)
    return np.array([np.sum(x * np.exp(-2j * math.pi * f * H * k)) for f in f_hz])


def test_step_and_chirp_give_the_frequency_response_of_the_state_space(model):
    """Acceptance: a step and a chirp on the command, linear case (s = 0, U = 120 m/s), give
    alpha / delta_c within 2 % in gain and 2 deg in phase at 5 frequencies in 20-300 Hz of the
    independent reference above. Where the tolerance comes from: the state space integrates
    Roger's fit of Q(k), whose error is 0.72 % overall (docs/validation.md), and the difference to the
    tabulated Q(k) shows most where the response is resonant; the hold's images, neglected in
    the reference, are below 0.2 % (hold sinc x actuator roll-off at 1700 Hz and above). The
    integrator itself is exact for a ZOH input (round-off)."""
    act = Actuator(bandwidth_hz=400.0, order=2, damping_ratio=0.7)
    want = _reference_response(model, act, 120.0, FREQS_HZ)
    amp = np.deg2rad(0.01)
    n_tail = int(0.6 * RATE_HZ)       # the response decays (the slowest mode at 120 m/s: ~0.1 s)
    chirp = LinearChirp(amp, 5.0, 400.0, start_s=0.0, duration_s=1.5)
    n = int(1.5 * RATE_HZ) + n_tail
    t = H * np.arange(n)
    for kind in ("step", "chirp"):
        sim = Simulator(model, FlightCondition(120.0), Linear(model.basis.k_alpha),
                        sample_rate_hz=RATE_HZ, initial_pitch_rad=0.0, actuator=act)
        if kind == "step":
            cmd = np.full(n, amp)
            blk = sim.advance(n, command=cmd)
            # the difference sequences are finite (the step becomes one impulse)
            got = _dtft(np.diff(blk.pitch_rad, prepend=0.0), FREQS_HZ) / _dtft(
                np.diff(blk.command_rad, prepend=0.0), FREQS_HZ)
        else:
            sim.set_excitation(chirp)
            blk = sim.advance(n)
            got = _dtft(blk.pitch_rad, FREQS_HZ) / _dtft(blk.command_rad, FREQS_HZ)
        assert np.allclose(blk.command_rad, cmd if kind == "step" else chirp.value(t))
        gain = np.abs(got) / np.abs(want) - 1.0
        phase = np.rad2deg(np.angle(got / want))
        assert np.abs(gain).max() < 0.02, (kind, gain)
        assert np.abs(phase).max() < 2.0, (kind, phase)


def test_corners_follow_the_actuator_to_round_off(model):
    """Acceptance: with freeplay, every corner of a commanded run (chirp + disturbance) lies
    at alpha = delta +- s to 1e-12 rad. Checked twice: the located state's switching value, and
    independently alpha - delta of the state propagated to the crossing time with expm of its
    region from the sample before (a different computation of the same point)."""
    import scipy.linalg
    s = np.deg2rad(0.005)
    ss = aeroelastic_state_space(model, 130.0, 1.225)
    act = Actuator(bandwidth_hz=150.0, order=2, damping_ratio=0.6)
    plant = plant_state_space(ss, (act, HingeDisturbance()))
    held = plant.held()
    nl = Freeplay(model.basis.k_alpha, s)
    integ = ExactIntegrator(held, nl, H)
    assert integ.method == "modal"
    n = 1000
    t = H * np.arange(n)
    u = np.zeros((n, 2))
    u[:, 0] = LinearChirp(np.deg2rad(0.02), 20.0, 200.0, duration_s=0.5).value(t)
    u[:, 1] = 2e-3 * np.sin(2 * math.pi * 37.0 * t)
    x0 = np.zeros(held.n_states)
    x0[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(np.deg2rad(0.05))
    run = integ.run(x0, n, 0.5, record_crossings=True, inputs=u)
    assert not run.diverged and len(run.crossings) > 50
    assert max(abs(abs(c.alpha_rad) - s) for c in run.crossings) < 1e-12
    # the command really moved the corners: delta at the crossings spans many gaps
    states = np.vstack([x0[None, :], run.states])
    states[0, -2:] = u[0]
    d_row = np.zeros(held.n_states)
    d_row[plant.state_index("actuator_rad")] = 1.0
    regions = nl.regions
    worst = 0.0
    deltas = []
    firsts = [c for prev, c in zip(run.crossings[:-1], run.crossings[1:]) if prev.step < c.step]
    for c in firsts[::5]:                  # first crossing of its step: one region from t_k
        r = c.region_from
        a_r = held.a - regions[r].slope * np.outer(held.hinge_input, held.pitch_output)
        aug = np.zeros((held.n_states + 1,) * 2)
        aug[:-1, :-1] = a_r
        aug[:-1, -1] = -regions[r].intercept * held.hinge_input
        x = states[c.step].copy()
        x[-2:] = u[c.step]
        y = scipy.linalg.expm(aug * c.tau_s) @ np.append(x, 1.0)
        worst = max(worst, abs(abs(float(held.pitch_output @ y[:-1])) - s))
        deltas.append(float(d_row @ y[:-1]))
    assert worst < 1e-12
    assert np.ptp(deltas) > 4 * s


def test_modal_and_leaf_paths_agree_with_held_inputs(model):
    """The two paths of the exact integrator, each with its own handling of the input jumps
    (kernel cut at the jump vs a state jump at the step start), give the same run."""
    ss = aeroelastic_state_space(model, 130.0, 1.225)
    held = plant_state_space(ss, (Actuator(order=1), HingeDisturbance())).held()
    nl = Freeplay(model.basis.k_alpha, np.deg2rad(0.005))
    n = 400
    t = H * np.arange(n)
    u = np.column_stack([Doublet(np.deg2rad(0.03), 0.02, 0.05).value(t),
                         Impulse(0.05, 2e-3, 0.1).value(t)])
    x0 = np.zeros(held.n_states)
    runs = [ExactIntegrator(held, nl, H, method=m).run(x0, n, 0.5, record_crossings=True,
                                                       inputs=u) for m in ("auto", "leaves")]
    assert len(runs[0].crossings) == len(runs[1].crossings) > 10
    a0, a1 = (r.states @ held.amplitude_output for r in runs)
    assert np.abs(a0 - a1).max() < 1e-10 * np.abs(a0).max()
    assert np.array_equal(runs[0].states[:, -2:], u)


def _envelope_minimum_speed(blk):
    """Airspeed at the minimum of the pitch envelope: the positive peaks of alpha, their log
    fitted by a parabola in airspeed around the lowest peak (+-2 m/s)."""
    a = blk.pitch_rad
    i = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]) & (a[1:-1] > 0.0)) + 1
    u, la = blk.airspeed_m_s[i], np.log(a[i])
    # smooth over a few cycles (other modes beat on the flutter mode)
    k = 15
    la_s = np.convolve(la, np.ones(k) / k, mode="same")
    j = int(np.argmin(la_s[k:-k])) + k
    sel = np.abs(u - u[j]) < 2.0
    c2, c1, _ = np.polyfit(u[sel], la[sel], 2)
    assert c2 > 0.0
    return -c1 / (2.0 * c2)


def _ramp_run(model, u0, u1, gain_s=None, act=None):
    sim = Simulator(model, FlightCondition(u0), Linear(model.basis.k_alpha),
                    sample_rate_hz=RATE_HZ, initial_pitch_rad=np.deg2rad(0.05), actuator=act,
                    amplitude_bound_rad=0.5)
    sim.set_airspeed_target(u1, 0.5)
    n = int(round((u1 - u0) / 0.5 * RATE_HZ))
    if gain_s is None:
        return sim.advance(n)
    blocks = []
    for _ in range(n):                     # the control law, one sample at a time
        b = sim.advance(1)
        sim.set_command(-gain_s * float(b.pitch_rate_rad_s[0]))
        blocks.append(b)
    cat = {name: np.concatenate([getattr(b, name) for b in blocks])
           for name in ("pitch_rad", "airspeed_m_s")}
    return type("Block", (), cat)


def test_airspeed_ramp_shows_the_onset_at_the_flutter_speed(model):
    """Acceptance: a ramp through U_f at 0.5 m/s per s: the envelope minimum lies within 1 m/s
    of the state-space flutter speed (140.39 m/s on the refit, docs/validation.md, Table 2)."""
    uf = state_space_flutter(model).speed_m_s
    blk = _ramp_run(model, uf - 5.0, uf + 4.0)
    assert blk.airspeed_m_s[0] == pytest.approx(uf - 5.0 + 0.0, abs=0.1)
    assert np.all(np.diff(blk.airspeed_m_s) >= 0.0)
    assert np.abs(np.diff(blk.airspeed_m_s)).max() <= 0.1 + 1e-9
    onset = _envelope_minimum_speed(blk)
    assert abs(onset - uf) < 1.0, (onset, uf)


def test_rate_feedback_moves_the_onset_as_the_eigenvalues_predict(model):
    """Acceptance: delta_c = -g alpha_dot applied per sample in the Simulator (one sample of
    delay, ZOH, a 500 Hz actuator) moves the onset of growth in a ramp at 0.5 m/s per s by the
    shift of the closed-loop eigenvalues (dynamics/control.py), within 1 m/s."""
    act = Actuator(bandwidth_hz=500.0, order=2, damping_ratio=0.7)
    g = 2e-5
    grid = np.arange(130.0, 160.0, 1.0)
    u_open = closed_loop_onset_speed(model, act, 0.0, grid, RATE_HZ)
    u_closed = closed_loop_onset_speed(model, act, g, grid, RATE_HZ)
    assert u_closed - u_open > 3.0        # the law is worth testing: it moves the onset
    onset = _envelope_minimum_speed(_ramp_run(model, u_closed - 4.0, u_closed + 3.5, g, act))
    measured_shift = onset - u_open
    assert abs(measured_shift - (u_closed - u_open)) < 1.0, (onset, u_open, u_closed)


def test_actuator_limits_timeout_and_disturbance(model):
    act = Actuator(bandwidth_hz=100.0, order=1, rate_limit_rad_s=0.2, position_limit_rad=0.01,
                   command_timeout_s=0.05, timeout_action="zero")
    sim = Simulator(model, FlightCondition(100.0), Freeplay(model.basis.k_alpha, 1e-4),
                    sample_rate_hz=RATE_HZ, actuator=act)
    sim.set_command(0.05)                           # beyond the position limit
    blk = sim.advance(200)
    step = 0.2 * H
    assert np.allclose(np.diff(blk.command_rad[:50]), step)            # rate limited
    assert blk.command_rad.max() == pytest.approx(0.01)                # position limited
    # the timeout: 0.05 s after the last command the command returns to 0 at the rate limit
    assert blk.command_rad[99] == pytest.approx(0.01)
    assert blk.command_rad[101] < 0.01 and blk.command_rad[-1] < blk.command_rad[101]
    # first order: delta follows its ZOH command exactly, delta_{k+1} = e^{-wh} delta_k + ...
    w = act.omega_rad_s
    e = math.exp(-w * H)
    pred = e * blk.actuator_rad[:-1] + (1.0 - e) * blk.command_rad[:-1]
    assert np.abs(pred - blk.actuator_rad[1:]).max() < 1e-12
    # hinge moment is f(alpha - delta)
    f = Freeplay(model.basis.k_alpha, 1e-4).restoring_moment(blk.pitch_rad - blk.actuator_rad)
    assert np.allclose(blk.hinge_moment_nm, f, rtol=0, atol=1e-15)
    sim.set_hinge_disturbance(0.01)
    assert np.all(sim.advance(5).disturbance_nm == 0.01)
    with pytest.raises(ValueError, match="actuator"):
        Simulator(model, FlightCondition(100.0)).set_command(0.1)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        Actuator(bandwidth_hz=-1.0)
    with pytest.raises(ValueError, match="timeout_action"):
        Actuator(timeout_action="drop")


def test_disturbance_response_without_actuator_is_the_static_hinge_law(model):
    """A constant hinge moment M_d in vacuo-free, well-damped air at 60 m/s settles on the
    static deflection alpha = M_d / K_alpha,eff of the linear system (the state space's own
    static solution), reached by the exact integrator with the held input."""
    sim = Simulator(model, FlightCondition(60.0), Linear(model.basis.k_alpha),
                    sample_rate_hz=RATE_HZ, structural_damping=0.05)
    sim.set_hinge_disturbance(0.02)
    blk = sim.advance(4000)
    ss = sim.ss
    a = ss.a - model.basis.k_alpha * np.outer(ss.hinge_input, ss.pitch_output)
    x_static = np.linalg.solve(a, -ss.hinge_input * 0.02)
    assert blk.pitch_rad[-1] == pytest.approx(float(ss.pitch_output @ x_static), rel=1e-4)


def test_excitation_signals_and_validation():
    t = np.linspace(0.0, 2.0, 4001)
    assert np.abs(Sine(0.1, 5.0).value(t)).max() == pytest.approx(0.1, rel=1e-3)
    lc = LinearChirp(0.1, 10.0, 50.0, start_s=0.5, duration_s=1.0)
    v = lc.value(t)
    assert np.all(v[t < 0.5] == 0.0) and np.all(v[t >= 1.5] == 0.0)
    # (f0 + f1) / 2 x T = 30 cycles over the sweep: 60 sign changes
    on = (t >= 0.5) & (t < 1.5)
    assert abs(int(np.count_nonzero(np.diff(np.sign(v[on][1:])) != 0)) - 60) <= 1
    lg = LogChirp(0.1, 10.0, 100.0, duration_s=1.0)
    assert lg.value(np.array([0.0]))[0] == 0.0
    ms = Multisine(0.1, (10.0, 20.0, 30.0, 40.0))
    tt = np.linspace(0.0, 1.0, 20001)[:-1]
    assert np.sqrt(np.mean(ms.value(tt) ** 2)) == pytest.approx(0.1 / math.sqrt(2), rel=1e-3)
    d = Doublet(0.1, start_s=0.1, duration_s=0.2).value(np.array([0.15, 0.25, 0.35]))
    assert d.tolist() == [0.1, -0.1, 0.0]
    assert Impulse(0.2, width_s=1e-3, start_s=0.5).value(np.array([0.5, 0.5005, 0.502])).tolist() \
        == [0.2, 0.2, 0.0]
    assert isinstance(make_excitation("chirp", 0.1, 1.0, 2.0, 0.0, 1.0), LinearChirp)
    with pytest.raises(ValueError, match="f0_hz"):
        LinearChirp(0.1, -1.0, 5.0)
    with pytest.raises(ValueError, match="duration_s"):
        LinearChirp(0.1, 1.0, 5.0, duration_s=math.inf)
    with pytest.raises(ValueError, match="frequencies_hz"):
        Multisine(0.1, ())
    with pytest.raises(ValueError, match="needs f1_hz"):
        make_excitation("chirp", 0.1, 1.0, None, 0.0, 1.0)


def test_cli_simulate_takes_inputs_from_csv_and_generator(tmp_path, capsys):
    import json

    from flutter_sim.cli import main
    csv = tmp_path / "cmd.csv"
    csv.write_text("time_s,command_rad,disturbance_nm\n0.0,0.0,0.0\n0.01,0.001,0.002\n")
    out = tmp_path / "run.csv"
    assert main(["simulate", "--airspeed", "100", "--freeplay-deg", "0.01", "--duration", "0.05",
                 "--command-csv", str(csv), "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["inputs"]["max_abs_command_rad"] == pytest.approx(0.001)
    data = np.genfromtxt(out, delimiter=",", names=True)
    t = data["time_s"]
    assert np.all(data["command_rad"][t < 0.01 - 1e-9] == 0.0)
    assert np.all(data["command_rad"][t >= 0.01 - 1e-9] == 0.001)
    assert np.all(data["disturbance_nm"][t >= 0.01 - 1e-9] == 0.002)
    assert data["actuator_rad"][-1] > 0.0
    assert main(["simulate", "--airspeed", "100", "--duration", "0.05", "--excitation", "chirp",
                 "--exc-f0-hz", "10", "--exc-f1-hz", "100", "--exc-duration-s", "0.04",
                 "--airspeed-rate", "100", "--airspeed-target", "102", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["inputs"]["excitation"]["kind"] == "chirp"
    assert res["inputs"]["airspeed_end_m_s"] == pytest.approx(102.0)
    assert main(["simulate", "--airspeed", "100", "--excitation", "chirp", "--exc-f0-hz", "-1",
                 "--exc-f1-hz", "5", "--exc-duration-s", "1"]) == 2
    assert "f0_hz" in capsys.readouterr().err
    csv.write_text("time_s,command_rad\n0.0,0.0\n0.0,0.1\n")
    assert main(["simulate", "--airspeed", "100", "--command-csv", str(csv)]) == 2
    assert "time_s" in capsys.readouterr().err


@pytest.mark.parametrize("text, expected", [
    # (main: "time_s np.float64(0.0) (row 2) does not increase" -- a numpy repr, and a row
    # number that is neither the file's line nor numpy's own)
    ("time_s,command_rad\n0.0,0.0\n0.0,0.1\n", "line 3: time_s 0.0 does not increase"),
    ("time_s,command_rad\n0.0,0.0\n0.1,abc\n", "line 3: command_rad 'abc' is not a number"),
    ("time_s,command_rad\n0.0,0.0\n0.1\n", "line 3: 1 values, the header has 2"),
    ("time_s,command_rad\n0.0,nan\n", "line 2: command_rad 'nan' is not finite"),
    ("", "the file is empty"),
    ("time_s,command_rad\n", "no data rows after the header (line 1)"),
    ("time,command\n0,0\n", "line 1: header"),
    # main: accepted, the run overflowed and ended in "classify_response: need at least 8
    # samples, got 1"
    ("time_s,command_rad\n0.0,1e308\n", "line 2: command_rad 1e308: 1e+308 is outside the "
                                        "model's range"),
    ("time_s,command_rad,disturbance_nm\n0.0,0.0,-1e308\n",
     "line 2: disturbance_nm -1e308: -1e+308 is outside the model's range"),
])
def test_cli_command_csv_errors_name_the_line_and_value(tmp_path, capsys, text, expected):
    """One numbering (the file's lines, header = 1), the value as written, no numpy repr and
    no numpy warning (an empty file: main printed 'UserWarning: loadtxt: input contained no
    data')."""
    import warnings

    from flutter_sim.cli import main

    csv = tmp_path / "cmd.csv"
    csv.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(["simulate", "--airspeed", "100", "--duration", "0.01", "--command-csv",
                     str(csv)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert expected in err and "np.float64" not in err and "Traceback" not in err, err
