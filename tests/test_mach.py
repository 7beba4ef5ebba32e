"""Matched Mach (issue 10): aero tables at several Mach numbers, the Roger fit interpolated
between them (common lags, A_i by a cubic spline in M), M = U / a.

References: a direct doublet-lattice run at the Mach number in question (PanelAero, the same
kernel as the tables): the interpolated Q at M = 0.41 must agree with it within 0.5 %, and the
matched flutter point must be the p-k point of a fixed-Mach model at its own Mach number.
The Mach-0 model stays the paper's.
"""

import json

import numpy as np
import pytest

from flutter_sim import config
from flutter_sim.aero.gaf import generalized_aerodynamic_forces
from flutter_sim.dynamics.simulator import FlightCondition, Simulator
from flutter_sim.dynamics.statespace import aeroelastic_state_space
from flutter_sim.analysis.flutter import linear_flutter, matched_flutter
from flutter_sim.system import build_aeroelastic_model

RHO = 1.225
SPEEDS = np.arange(100.0, 200.0, 2.5)


@pytest.fixture(scope="module")
def matched():
    """The default fin with aero.mach: matched (tables at 0, 0.1, .., 0.6), FM basis."""
    cfg = config.load_fin_config().replace(**{"aero.mach": "matched"})
    return cfg, build_aeroelastic_model(cfg, "fm")


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_interpolated_q_at_041_agrees_with_a_direct_dlm(matched):
    cfg, model = matched
    direct = generalized_aerodynamic_forces(model.fin, model.basis, cfg.aero.at_mach(0.41))
    ks = direct.reduced_frequencies
    sel = ks <= cfg.rfa.k_max                      # where the Roger fit is fitted
    q = direct.matrices[sel]
    table = model.at_mach(0.41)
    q_table = table.gaf.matrices[sel]              # the tabulated Q(k), interpolated in M
    q_fit = table.rfa.evaluate(ks[sel])            # the interpolated Roger fit
    for approx in (q_table, q_fit):
        assert _rel(approx, q) < 5e-3
        assert max(_rel(approx[i], q[i]) for i in range(q.shape[0])) < 5e-3
    # the interpolation is what gets there: the nearest table (0.4) alone is further off, and
    # Mach 0 is 8.8 % off
    assert _rel(model.at_mach(0.4).gaf.matrices[sel], q) > 2 * _rel(q_table, q)
    assert _rel(model.at_mach(0.0).gaf.matrices[sel], q) > 0.05


def test_mach_zero_is_the_papers_model_and_the_fits_share_lags(matched):
    cfg, model = matched
    plain = build_aeroelastic_model(config.load_fin_config(), "fm")
    assert model.mach == 0.0 and model.matched and not plain.matched
    np.testing.assert_allclose(model.rfa.lags, plain.rfa.lags, rtol=1e-12)
    np.testing.assert_allclose(model.rfa.coefficients, plain.rfa.coefficients, rtol=1e-9, atol=1e-12)
    for fit in model.mach_table.fits:
        np.testing.assert_array_equal(fit.lags, plain.rfa.lags)
        assert fit.relative_error_overall < 2e-3
    assert model.mach_at(140.0) == pytest.approx(140.0 / cfg.aero.speed_of_sound_m_s)
    assert plain.mach_at(140.0) == 0.0


def test_matched_flutter_point_is_the_fixed_mach_point_at_its_own_mach(matched):
    cfg, model = matched
    pk = matched_flutter(model, "pk", RHO, airspeeds=SPEEDS)
    a = cfg.aero.speed_of_sound_m_s
    assert pk.mach == pytest.approx(pk.result.speed_m_s / a, abs=0.01 / a)
    # compressibility raises the flutter speed: 140.42 m/s at M = 0, ~147.4 at M ~ 0.433
    zero = linear_flutter(model, "pk", RHO, airspeeds=SPEEDS)
    assert 0.03 < pk.result.speed_m_s / zero.speed_m_s - 1.0 < 0.07
    assert pk.result.frequency_hz < zero.frequency_hz
    # a model built at that fixed Mach number (a direct DLM table) flutters at the same speed
    fixed_cfg = config.load_fin_config().replace(**{"aero.mach": round(pk.mach, 4)})
    fixed = linear_flutter(build_aeroelastic_model(fixed_cfg, "fm"), "pk", RHO, airspeeds=SPEEDS)
    assert pk.result.speed_m_s == pytest.approx(fixed.speed_m_s, rel=1e-3)
    assert pk.result.frequency_hz == pytest.approx(fixed.frequency_hz, rel=2e-3)
    # the time model (interpolated Roger fit) flutters there too
    eig = matched_flutter(model, "eig", RHO, airspeeds=SPEEDS)
    assert eig.result.speed_m_s == pytest.approx(pk.result.speed_m_s, rel=1e-3)
    assert eig.result.frequency_hz == pytest.approx(pk.result.frequency_hz, rel=2e-3)


def test_simulator_uses_the_fit_at_the_conditions_mach(matched):
    cfg, model = matched
    u = 146.0
    m = model.mach_at(u)
    sim = Simulator(model, FlightCondition(u, RHO, mach=m), sample_rate_hz=2000.0,
                    initial_pitch_rad=1e-3)
    np.testing.assert_allclose(sim.ss.a, aeroelastic_state_space(model.at_mach(m), u, RHO).a)
    assert np.abs(sim.ss.a - aeroelastic_state_space(model, u, RHO).a).max() > 1e-3
    sim.advance(100)
    x = sim.state
    sim.set_condition(FlightCondition(150.0, RHO, mach=model.mach_at(150.0)))
    np.testing.assert_array_equal(sim.state, x)           # the state carries over
    with pytest.raises(ValueError, match="outside the aero tables"):
        sim.set_condition(FlightCondition(300.0, RHO, mach=model.mach_at(300.0)))  # M 0.88
    assert sim.condition.airspeed_m_s == 150.0            # the refused change left it alone
    plain = build_aeroelastic_model(config.load_fin_config(), "fm")
    with pytest.raises(ValueError, match="M = 0 only"):
        Simulator(plain, FlightCondition(u, RHO, mach=0.3))


def test_config_mach_word_and_table_are_validated():
    cfg = config.load_fin_config()
    assert not cfg.aero.matched and cfg.aero.mach == 0.0          # the paper's Mach 0 by default
    assert cfg.replace(**{"aero.mach": "matched"}).aero.matched
    with pytest.raises(config.ConfigError, match="aero.mach: 'fast' is neither a number nor 'matched'"):
        cfg.replace(**{"aero.mach": "fast"})
    with pytest.raises(config.ConfigError, match="aero.mach_table"):
        cfg.replace(**{"aero.mach_table": [0.0, 0.3, 0.2]})
    with pytest.raises(config.ConfigError, match="aero.speed_of_sound_m_s"):
        cfg.replace(**{"aero.speed_of_sound_m_s": -1.0})


def test_cli_flutter_matched(capsys):
    from flutter_sim.cli import main

    assert main(["flutter", "--matched", "--method", "pk", "--speed-max", "200", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mach"] == pytest.approx(out["speed_m_s"] / out["speed_of_sound_m_s"], abs=1e-4)
    assert out["mach0"]["speed_m_s"] == pytest.approx(140.42, abs=0.02)   # docs/validation.md, Table 2
    assert out["speed_shift_from_mach0"] == pytest.approx(out["speed_m_s"] / out["mach0"]["speed_m_s"] - 1)
    assert main(["flutter", "--matched", "--speed-of-sound", "0"]) == 2


def test_gust_column_per_mach_table_on_the_common_lags(matched):
    """Gusts at matched Mach: each table's Q_hg is fitted on the common lags (issue 9's 2 % per
    mode holds at every table), the D_i are interpolated in M like the A_i, and the Simulator
    applies the gust terms of the condition's Mach number."""
    import dataclasses

    cfg, model = matched
    for gfit in model.mach_table.gust_fits:
        np.testing.assert_array_equal(gfit.lags, model.rfa.lags)
        assert gfit.relative_error_entries.max() < 0.02      # 0.06-0.11 % measured
    direct = generalized_aerodynamic_forces(model.fin, model.basis, cfg.aero.at_mach(0.41))
    sel = direct.reduced_frequencies <= cfg.rfa.k_max
    g = direct.gust[sel]
    at = model.at_mach(0.41)
    fitted = at.gust_rfa.evaluate(direct.reduced_frequencies[sel])
    assert _rel(fitted, g) < 5e-3                                                   # 2e-4
    assert _rel(at.gaf.gust[sel], g) < 5e-3                                         # 2e-5
    assert _rel(model.at_mach(0.4).gaf.gust[sel], g) > 2 * _rel(at.gaf.gust[sel], g)
    assert _rel(model.at_mach(0.0).gaf.gust[sel], g) > 0.03                         # 4.7 %
    u = 146.0
    m = model.mach_at(u)

    def plant(mdl):
        sim = Simulator(mdl, FlightCondition(u, RHO, mach=m), sample_rate_hz=2000.0,
                        initial_pitch_rad=0.0)
        sim.set_turbulence("von_karman", 1.0, 50.0, 1)
        return sim.plant

    got = plant(model)
    np.testing.assert_allclose(got.a, plant(model.at_mach(m)).a, rtol=0, atol=0)
    mach0_gust = dataclasses.replace(model.at_mach(m), gust_rfa=model.gust_rfa, mach_table=None)
    assert np.abs(got.a - plant(mach0_gust).a).max() > 1e-3 * np.abs(got.a).max()
