"""Ground truth at a condition (flutter_sim.analysis.flutter.ground_truth): the linear aeroelastic modes a
flutter monitor should find, checked against the simulated response and the paper.

Log decrement: the excitation that isolates the flutter mode is an initial state along that
mode's own eigenvector (a "modal pluck": x0 = Re v, scaled to 0.1 deg of root pitch). In the
linear case (no freeplay) the response is then that one damped sinusoid, whatever the other
modes' damping, so the logarithmic decrement of the pitch peaks measures its damping alone.
The estimate is the classic one: delta = ln(A_k / A_{k+1}) fitted over all positive peaks
(least squares of ln A_k against k), zeta = delta / sqrt(4 pi^2 + delta^2).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flutter_sim.dynamics.nonlinearity import Linear
from flutter_sim.dynamics.simulator import FlightCondition, Simulator
from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix
from flutter_sim.analysis.flutter import aeroelastic_modes, ground_truth, state_space_flutter
from flutter_sim.analysis.regimes import _extrema

RHO = 1.225
FS = 2000.0
#: Lee & Kim (1995) Table 1: FM column (with k_alpha) and direct k_alpha = 0 column [Hz]
TABLE1_FM = [77.0538, 132.1264, 391.6763, 450.5857, 700.9638]
TABLE1_FREE = [0.0, 100.8044, 391.0574, 434.0840, 700.4392]


@pytest.fixture(scope="module")
def model():
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    return build_aeroelastic_model(load_fin_config(), "fm")


@pytest.fixture(scope="module")
def flutter_point(model):
    return state_space_flutter(model, RHO, airspeeds=np.arange(100.0, 200.0, 2.5), damping_ratio=0.0)


def log_decrement(t, alpha):
    """(zeta from the logarithmic decrement of the positive peaks of alpha(t), the mean
    frequency of those peaks [Hz], their number)."""
    idx, val = _extrema(alpha)
    pos = val > 0.0
    peaks, times = val[pos], t[idx[pos]]
    k = np.arange(peaks.size)
    delta = -np.polyfit(k, np.log(peaks), 1)[0]
    freq = (peaks.size - 1) / (times[-1] - times[0])
    return delta / math.sqrt(4.0 * math.pi ** 2 + delta ** 2), freq, peaks.size


def modal_pluck(model, u, zeta, truth):
    """Initial state along the flutter mode's eigenvector, 0.1 deg root pitch."""
    ss = aeroelastic_state_space(model, u, RHO, zeta)
    lam, vec = np.linalg.eig(linearized_matrix(ss, model.basis.k_alpha))
    mode = truth.modes_gap_closed[truth.flutter_mode]
    target = complex(mode.pole_real_1_s, mode.pole_imag_rad_s)
    j = int(np.argmin(np.abs(lam - target)))
    x0 = vec[:, j] / (ss.pitch_output @ vec[:, j])   # alpha(0) = 1, real
    return (x0.real * math.radians(0.1)), ss


@pytest.mark.parametrize("airspeed, zeta", [(100.0, 0.0), (130.0, 0.0), (145.0, 0.0), (130.0, 0.01)])
def test_damping_equals_log_decrement_of_the_simulated_response(model, flutter_point, airspeed, zeta):
    truth = ground_truth(model, airspeed, RHO, zeta,
                         flutter=flutter_point if zeta == 0.0 else None,
                         airspeeds=np.arange(100.0, 250.0, 2.5))
    x0, ss = modal_pluck(model, airspeed, zeta, truth)
    sim = Simulator(model, FlightCondition(airspeed, RHO), Linear(model.basis.k_alpha), FS,
                    structural_damping=zeta, amplitude_bound_rad=1.0)
    sim.set_state(x0)
    block = sim.advance(int(0.5 * FS))
    zeta_ld, f_est, n_peaks = log_decrement(block.time_s, block.pitch_rad)
    mode = truth.modes_gap_closed[truth.flutter_mode]
    assert n_peaks > 40
    # the tolerance: within 5 % of the topic's damping
    assert zeta_ld == pytest.approx(mode.damping_ratio, rel=0.05)
    # and the peaks' spacing gives the mode's frequency
    assert f_est == pytest.approx(mode.frequency_hz, rel=0.005)
    # the flutter mode grows above U_f and decays below
    assert (mode.damping_ratio < 0.0) == (airspeed > truth.flutter_speed_m_s)
    assert truth.margin_m_s == pytest.approx(truth.flutter_speed_m_s - airspeed)


def test_in_vacuo_modes_are_table1(model):
    closed = aeroelastic_modes(model, 0.0, RHO, 0.0)
    opened = aeroelastic_modes(model, 0.0, RHO, 0.0, k_alpha=0.0)
    assert [m.frequency_hz for m in closed[:5]] == pytest.approx(TABLE1_FM, rel=1e-3)
    assert [m.frequency_hz for m in opened[1:5]] == pytest.approx(TABLE1_FREE[1:], rel=1e-3)
    assert opened[0].frequency_hz == pytest.approx(0.0, abs=0.01)   # the free hinge: rigid pitch
    assert all(abs(m.damping_ratio) < 1e-6 for m in closed)


def test_flutter_mode_is_neutral_at_the_flutter_speed(model, flutter_point):
    u_f = flutter_point.speed_m_s
    assert u_f == pytest.approx(141.0, rel=0.01)   # Table 2, time domain (FM)
    truth = ground_truth(model, u_f, RHO, 0.0, flutter=flutter_point)
    mode = truth.modes_gap_closed[truth.flutter_mode]
    assert abs(mode.damping_ratio) < 2e-5           # bisection to 0.01 m/s of a ~1e-3 per m/s slope
    assert mode.frequency_hz == pytest.approx(truth.flutter_frequency_hz, rel=1e-4)
    assert truth.margin_m_s == pytest.approx(0.0, abs=1e-9)


def test_inside_the_gap_the_free_hinge_diverges_statically(model):
    """With k_alpha = 0 the fin pitches about a hinge behind its aerodynamic centre: a real
    unstable pole (what drives the jumps between the freeplay corners)."""
    opened = aeroelastic_modes(model, 130.0, RHO, 0.0, k_alpha=0.0)
    assert opened[0].frequency_hz == 0.0
    assert opened[0].pole_real_1_s > 0.0 and opened[0].damping_ratio == pytest.approx(-1.0)
    # it grows with the dynamic pressure: s ~ U for a pure aerodynamic stiffness
    s140 = aeroelastic_modes(model, 140.0, RHO, 0.0, k_alpha=0.0)[0].pole_real_1_s
    assert s140 / opened[0].pole_real_1_s == pytest.approx(140.0 / 130.0, rel=0.05)


def test_key_values_are_labelled_and_complete(model, flutter_point):
    truth = ground_truth(model, 130.0, RHO, 0.0, flutter=flutter_point)
    kv = dict(truth.key_values())
    n = model.n_modes
    assert len(kv) == 7 + 2 * 3 * n
    assert kv["margin_m_s"] == pytest.approx(flutter_point.speed_m_s - 130.0)
    assert kv["flutter_mode"] == truth.flutter_mode + 1
    for label in ("gap_closed", "gap_open"):
        for i in range(1, n + 1):
            assert math.isfinite(kv[f"{label}/mode_{i}/frequency_hz"])
    with pytest.raises(ValueError, match="rho"):
        ground_truth(model, 130.0, 0.5, 0.0, flutter=flutter_point)


def test_flutter_at_command_prints_the_same_numbers(model, capsys):
    from flutter_sim.cli import main

    assert main(["flutter", "--at", "130", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    truth = ground_truth(model, 130.0, RHO, model.modal_damping_ratio,
                         airspeeds=np.arange(2.5, 400.0 + 1e-9, 2.5))
    assert out["flutter_speed_m_s"] == pytest.approx(truth.flutter_speed_m_s, abs=1e-9)
    assert out["margin_m_s"] == pytest.approx(truth.margin_m_s, abs=1e-9)
    got = [(m["frequency_hz"], m["damping_ratio"]) for m in out["modes_gap_closed"]]
    want = [(m.frequency_hz, m.damping_ratio) for m in truth.modes_gap_closed]
    assert np.allclose(got, want, rtol=1e-12)
    assert len(out["modes_gap_open"]) == model.n_modes
    assert main(["flutter", "--at", "nan"]) == 2
    assert main(["flutter", "--at", "130", "--damping", "1.5"]) == 2
