"""The flutter monitor's core against outside references, and the test cards.

- SSI-cov on a known 2-DOF system (frequencies and damping chosen here, its response to white
  noise simulated here with scipy, not the package's integrator): modes within 1 % / 10 %.
- The Zimmerman-Weissenburger margin: F = 0 exactly when one mode's decay rate is zero (the
  Routh boundary of the binary polynomial, by hand below), and the prediction from the
  model's own exact modes at 100-128 m/s lands on the state-space flutter speed.
- Test cards: the YAML schema (errors name the key), the schedule, the default card.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from flutter_sim.config.test_card import load_test_card, parse_test_card
from flutter_sim.monitor.margin import flutter_margin, predict_zw
from flutter_sim.monitor.ssi import ssi_cov, stable_modes

REPO = Path(__file__).resolve().parents[1]


def _two_dof_response(f_hz, zeta, fs, n, seed):
    """Accelerations of a 2-DOF modal system (mass-normalised, mode shapes chosen) under white
    force noise, by the exact zero-order-hold discretisation (scipy.signal.cont2discrete)."""
    w = 2 * np.pi * np.asarray(f_hz)
    phi = np.array([[1.0, 0.6], [0.8, -1.0]])         # physical = phi @ modal
    a = np.zeros((4, 4))
    a[:2, 2:] = np.eye(2)
    a[2:, :2] = -np.diag(w ** 2)
    a[2:, 2:] = -np.diag(2 * np.asarray(zeta) * w)
    b = np.zeros((4, 2))
    b[2:, :] = phi.T
    c = phi @ a[2:, :]                                 # accelerations phi q''
    d = phi @ phi.T
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), 1 / fs, method="zoh")
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 2))
    x = np.zeros(4)
    y = np.empty((n, 2))
    for k in range(n):
        y[k] = cd @ x + dd @ u[k]
        x = ad @ x + bd @ u[k]
    return y + 0.05 * y.std(axis=0) * rng.standard_normal(y.shape)   # 5 % sensor noise


def test_ssi_recovers_a_known_two_dof_system():
    f_true, z_true = (80.0, 120.0), (0.03, 0.01)
    fs = 500.0
    y = _two_dof_response(f_true, z_true, fs, 60_000, seed=7)     # 120 s
    modes = stable_modes(ssi_cov(y, 1 / fs, 40, 30, f_range_hz=(20, 240)))
    for f, z in zip(f_true, z_true):
        m = min(modes, key=lambda m: abs(m.frequency_hz - f))
        assert abs(m.frequency_hz - f) <= 0.01 * f, (m, f)      # 1 % (issue 16)
        assert abs(m.damping_ratio - z) <= 0.10 * z, (m, z)     # 10 %


def test_zw_margin_is_zero_at_a_neutral_mode_and_positive_below():
    # b2 = 0: F = [(w2^2-w1^2)/2 - b1^2/2]^2 - [-(w2^2-w1^2)/2 + b1^2/2]^2 = 0 by hand
    assert flutter_margin(80.0, 0.05, 115.0, 0.0) == pytest.approx(0.0, abs=1e-6 * 1e16)
    assert flutter_margin(80.0, 0.05, 115.0, 0.004) > 0.0
    assert flutter_margin(80.0, 0.05, 115.0, -0.004) < 0.0


@pytest.fixture(scope="module")
def model():
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    return build_aeroelastic_model(load_fin_config(None), "fm")


def test_zw_prediction_from_exact_modes_hits_the_flutter_speed(model):
    from flutter_sim.analysis.flutter import aeroelastic_modes, state_space_flutter

    u = np.arange(100.0, 128.0 + 1e-9, 4.0)
    modes = [aeroelastic_modes(model, x, 1.225)[:2] for x in u]
    pr = predict_zw(u, 1.225, [m[0].frequency_hz for m in modes], [m[0].damping_ratio for m in modes],
                    [m[1].frequency_hz for m in modes], [m[1].damping_ratio for m in modes])
    uf = state_space_flutter(model, 1.225, airspeeds=np.arange(5.0, 400.0 + 1e-9, 5.0)).speed_m_s
    assert uf == pytest.approx(140.4, abs=0.1)                  # README ground truth
    assert pr.speed_m_s == pytest.approx(uf, rel=0.005)         # quadratic in q: 0.5 %


def test_default_card_is_the_issue_card():
    card = load_test_card(REPO / "config" / "test_cards" / "default.yaml")
    u = [p.airspeed_m_s for p in card.points]
    assert u == [100.0 + 4 * i for i in range(10)] and max(u) <= 138.0
    assert all(p.dwell_s == 20.0 for p in card.points)
    e = card.points[0].excitation
    assert e.turbulence == ("von_karman", 1.0, 50.0) and e.kind == "multisine"
    steps = card.schedule()
    assert [s.time_s for s in steps] == [20.0 * i for i in range(10)]
    assert steps[3].turbulence[3] == card.seed + 3
    assert steps[3].excitation["start_s"] == 60.0
    lco = load_test_card(REPO / "config" / "test_cards" / "freeplay_lco.yaml")
    assert lco.freeplay_rad > 0 and lco.points[-1].airspeed_m_s > 140.4


@pytest.mark.parametrize("card, key", [
    ({"points": [{"airspeed_m_s": 100}]}, "dwell_s"),
    ({"points": [{"airspeed_m_s": -1, "dwell_s": 1}]}, "airspeed_m_s"),
    ({"points": [{"airspeed_m_s": 100, "dwell_s": 1, "excitation": {"kind": "sine"}}]}, "kind"),
    ({"points": [{"airspeed_m_s": 100, "dwell_s": 1, "excitation": {"kind": "chirp",
                                                                    "amplitude_deg": 0.1}}]}, "f0_hz"),
    ({"points": [{"airspeed_m_s": 100, "dwell_s": 1, "bogus": 1}]}, "bogus"),
    ({"sweep": {"from_m_s": 100, "to_m_s": 90, "step_m_s": 4}, "defaults": {"dwell_s": 1}}, "to_m_s"),
])
def test_card_errors_name_the_key(card, key):
    with pytest.raises(ValueError, match=key):
        parse_test_card({"test_card": card}, "card.yaml")


def test_bad_card_on_the_cli_exits_2(tmp_path, capsys):
    from flutter_sim.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("test_card:\n  points:\n    - {airspeed_m_s: 100, dwell_s: 0}\n")
    assert main(["simulate", "--test-card", str(bad)]) == 2
    assert "dwell_s" in capsys.readouterr().err
