"""Roger rational function approximation (Eq. 8 of Lee & Kim 1995) and its state space.

Acceptance (issue 3): 6 FM modes of the default fin, k from 0 to at least 1.5, overall relative
fit error ||Q_fit - Q||_F / ||Q||_F (all fitted k and entries together) below 1 %; all lags
inside their bounds. Issue 10: in all three bases the state-space flutter point of the
config's fit lies within 0.1 % (speed) and 0.2 % (frequency) of p-k, with no spurious unstable
pole from 1 m/s to 1.5 U_f (dynamics/statespace.py, flutter.py).
"""

from types import SimpleNamespace

import numpy as np
import pytest

from flutter_sim import config
from flutter_sim.aero import rfa
from flutter_sim.aero.gaf import generalized_aerodynamic_forces
from flutter_sim.dynamics import statespace
from flutter_sim.dynamics.model import AeroelasticModel
from flutter_sim.structure.fin import build_fin_model
from flutter_sim.structure.modes import modal_basis

RHO = 1.225  # sea level; the paper gives no density (shared/reference/lee_kim_1995.yaml)


def _synthetic(lags, ks, n=3, seed=1):
    """Data that *is* of Roger form with known real coefficients."""
    rng = np.random.default_rng(seed)
    coeff = rng.normal(size=(3 + len(lags), n, n))
    q = np.einsum("kj,jab->kab", rfa.roger_basis(ks, np.asarray(lags)), coeff)
    return coeff, SimpleNamespace(reduced_frequencies=ks, matrices=q, reference_half_chord_m=0.078)


def test_exact_roger_data_recovered_coefficients_and_lags():
    ks = np.concatenate([[0.0], np.geomspace(0.02, 3.0, 30)])
    true_lags = [0.15, 0.6, 1.8]
    coeff, gaf = _synthetic(true_lags, ks)
    fit = rfa.rational_function_fit(gaf, lag_count=3, lag_bounds=(0.05, 3.0), match_steady=True,
                                    initial_lags=[0.1, 0.5, 2.5])
    assert fit.relative_error_overall < 1e-6
    np.testing.assert_allclose(fit.lags, true_lags, rtol=1e-3)
    np.testing.assert_allclose(fit.coefficients, coeff, rtol=1e-3, atol=1e-3)


def test_steady_match_is_exact_and_lag_terms_vanish_at_zero():
    ks = np.concatenate([[0.0], np.geomspace(0.05, 2.0, 12)])
    _, gaf = _synthetic([0.3, 1.2], ks)
    noisy = gaf.matrices + 0.05 * np.random.default_rng(3).normal(size=gaf.matrices.shape)
    data = SimpleNamespace(reduced_frequencies=ks, matrices=noisy, reference_half_chord_m=0.078)
    fit = rfa.rational_function_fit(data, lag_count=2, match_steady=True)
    # Eq. (8): Q(0) = A1 exactly (the lag fractions are 0 at k = 0)
    np.testing.assert_allclose(fit.evaluate([0.0])[0], noisy[0].real, atol=1e-12)
    np.testing.assert_allclose(fit.coefficients[0], noisy[0].real, atol=1e-12)
    free = rfa.rational_function_fit(data, lag_count=2, match_steady=False)
    assert abs(free.evaluate([0.0])[0] - noisy[0].real).max() > 1e-4


def test_bad_arguments_are_named():
    ks = np.array([0.0, 0.1, 0.5])
    _, gaf = _synthetic([0.5], ks)
    with pytest.raises(ValueError, match="lag_bounds"):
        rfa.rational_function_fit(gaf, 1, lag_bounds=(1.0, 0.5))
    with pytest.raises(ValueError, match="cannot"):
        rfa.rational_function_fit(gaf, 5)
    nozero = SimpleNamespace(reduced_frequencies=ks[1:], matrices=gaf.matrices[1:],
                             reference_half_chord_m=0.078)
    with pytest.raises(ValueError, match="k = 0"):
        rfa.rational_function_fit(nozero, 0, match_steady=True)


@pytest.fixture(scope="module")
def fin_chain(tmp_path_factory):
    cfg = config.load_fin_config()
    fin = build_fin_model(cfg)
    basis = modal_basis(fin, "fm", 6)
    gaf = generalized_aerodynamic_forces(fin, basis, cfg.aero)
    return cfg, fin, basis, gaf


def test_fin_fit_error_below_one_percent_with_lags_in_bounds(fin_chain):
    cfg, _, basis, gaf = fin_chain
    assert gaf.reduced_frequencies[0] == 0.0 and gaf.reduced_frequencies.max() >= 1.5
    r = cfg.rfa
    fit = rfa.rational_function_fit(gaf, r.lag_count, r.lag_bounds, k_max=r.k_max,
                                    match_steady=r.match_steady)
    assert fit.n_modes == 6 and fit.lag_count == 4
    assert fit.reduced_frequencies.max() >= 1.5
    lo, hi = r.lag_bounds
    assert np.all(fit.lags >= lo) and np.all(fit.lags <= hi)
    assert np.all(np.diff(fit.lags) > 0)
    # the norm: Frobenius over all fitted k and all entries, relative to the data's
    assert fit.relative_error_overall < 0.01
    sel = gaf.reduced_frequencies <= r.k_max
    direct = (np.linalg.norm(fit.evaluate(gaf.reduced_frequencies[sel]) - gaf.matrices[sel])
              / np.linalg.norm(gaf.matrices[sel]))
    assert direct == pytest.approx(fit.relative_error_overall, rel=1e-9)
    assert fit.relative_error_entries.shape == (6, 6)
    # separated lags keep the coefficients of the size of the data (no cancelling giants)
    assert np.abs(fit.coefficients).max() < 10 * np.abs(gaf.matrices).max()


def test_unseparated_lags_coalesce_and_blow_up_coefficients(fin_chain):
    """Why min_lag_ratio exists: without it, lags pile up at the bound with huge A_m."""
    _, _, _, gaf = fin_chain
    fit = rfa.rational_function_fit(gaf, 4, (0.05, 3.0), k_max=3.0, min_lag_ratio=1.0)
    assert np.abs(fit.coefficients).max() > 1e3 * np.abs(gaf.matrices).max()


def test_apparent_mass_keeps_mass_hat_positive_definite(fin_chain):
    cfg, _, basis, gaf = fin_chain
    r = cfg.rfa
    fit = rfa.rational_function_fit(gaf, r.lag_count, r.lag_bounds, k_max=r.k_max)
    # Eq. (15c): M_hat = GM - q (b/U)^2 A3 = GM - (rho b^2 / 2) A3, the same at every U
    m_hat = basis.generalized_mass - 0.5 * RHO * fit.reference_half_chord_m ** 2 * fit.coefficients[2]
    assert np.linalg.eigvalsh(0.5 * (m_hat + m_hat.T)).min() > 0.5


# Table 2 of Lee & Kim (1995): V-g 140.5 m/s (direct and FM modes span the basic case);
# the nominal modes (k_alpha = 0, no FM) represent the hinge spring poorly: 168 m/s.
# Issue 10: the state space the time simulation integrates must flutter where p-k does (the
# tabulated Q(k), no fit): speed within 0.1 %, frequency within 0.2 %, in every basis; and it
# must have no unstable pole that p-k does not have, from 1 m/s to 1.5 U_f.
SPEED_REL, FREQ_REL = 1e-3, 2e-3


@pytest.fixture(scope="module")
def config_models():
    """The product's models (the config's fit, through the aero cache), one per basis."""
    from flutter_sim.system import build_aeroelastic_model

    cfg = config.load_fin_config()
    return {b: build_aeroelastic_model(cfg, b) for b in ("fm", "direct", "nominal")}


@pytest.mark.parametrize("name, table2_m_s", [("fm", 140.5), ("direct", 140.5), ("nominal", 168.0)])
def test_state_space_flutters_on_the_pk_point_without_spurious_poles(name, table2_m_s, config_models):
    from flutter_sim.analysis import flutter

    model = config_models[name]
    pk0 = flutter.linear_flutter(model, "pk", RHO, airspeeds=np.arange(2.5, 400.0, 2.5))
    assert pk0.speed_m_s == pytest.approx(table2_m_s, rel=0.02)
    u_f = pk0.speed_m_s
    # one grid for both, from 1 m/s (k of mode 1 ~ 38) to 1.5 U_f
    us = np.concatenate([np.arange(1.0, 20.0, 1.0), np.arange(20.0, 1.5 * u_f + 1.0, 2.5)])
    pk = flutter.linear_flutter(model, "pk", RHO, airspeeds=us)
    ss = flutter.linear_flutter(model, "eig", RHO, airspeeds=us)
    assert ss.speed_m_s == pytest.approx(pk.speed_m_s, rel=SPEED_REL)
    assert ss.frequency_hz == pytest.approx(pk.frequency_hz, rel=FREQ_REL)
    # poles: none unstable below U_f; above it, only the modes p-k finds unstable, at their
    # frequencies. p-k is only trusted where its k lies inside the DLM table (k <= 3; at 1 m/s
    # mode 1 sits at k ~ 38, beyond any table): there the state space must be stable by itself.
    g, f_pk, k_pk = (pk.curves[c] for c in ("damping_g", "frequency_hz", "reduced_frequency"))
    k_table = float(model.gaf.reduced_frequencies.max())
    for i, (u, poles) in enumerate(zip(us, ss.curves["poles"])):
        rhp = poles[(poles.real > 1e-9 * np.abs(poles).max()) & (poles.imag >= 0.0)]
        pk_unstable = (g[i] > 0.0) & (k_pk[i] <= k_table)
        if u < pk.speed_m_s:
            assert rhp.size == 0, f"{name}: spurious unstable pole {rhp} at {u} m/s < U_f"
            continue
        assert rhp.size == int(pk_unstable.sum()), (name, u, rhp, f_pk[i][pk_unstable])
        for p in rhp:
            f = p.imag / (2 * np.pi)
            assert np.min(np.abs(f_pk[i][pk_unstable] - f)) < 0.02 * f, (name, u, f, f_pk[i])


def test_weights_pull_the_fit_towards_the_weighted_frequencies(fin_chain):
    _, _, _, gaf = fin_chain
    ks = gaf.reduced_frequencies
    sel = np.argmin(abs(ks - 0.4))  # near the flutter point, k = 0.397 (Table 2)
    w = np.ones(ks.size)
    w[sel] = 1e4
    plain = rfa.rational_function_fit(gaf, 2, (0.05, 3.0), k_max=3.0)
    weighted = rfa.rational_function_fit(gaf, 2, (0.05, 3.0), k_max=3.0, weights=w[:, None, None])

    def err(fit):
        return np.linalg.norm(fit.evaluate([ks[sel]])[0] - gaf.matrices[sel])

    assert err(weighted) < 0.5 * err(plain)
    with pytest.raises(ValueError, match="weights"):
        rfa.rational_function_fit(gaf, 2, weights=-w[:, None, None])


def test_cli_rfa_reports_lags_errors_and_plots(tmp_path, capsys):
    import json

    from flutter_sim.cli import main

    png = tmp_path / "rfa.png"
    assert main(["rfa", "--json", "--no-cache", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_modes"] == 6 and len(out["lags"]) == 4
    assert out["relative_error_overall"] < 0.01
    assert "Frobenius" in out["error_norm"] or "_F" in out["error_norm"]
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    err_png = tmp_path / "rfa_error.png"
    assert out["error_plot"] == str(err_png) and err_png.read_bytes()[:4] == b"\x89PNG"
    # the config's fit is accurate where the flutter point is (issue 10: 0.46 % over k <= 3)
    assert out["flutter_reduced_frequency"] == pytest.approx(0.3995, rel=0.01)
    assert out["relative_error_at_flutter_k"] < 1e-3
