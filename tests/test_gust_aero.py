"""The gust column Q_hg(k) of the fin, its Roger fit on the motion lags, and its cache.

Acceptance (issue 9): the Roger fit of Q_hg with the lag roots of Q_hh (Karpel's / Roger's gust
formulation), within 2 % per mode in the Frobenius norm over k <= k_max. Sears' 2-D limit is
tests/test_sears.py.
"""

import numpy as np
import pytest

from flutter_sim import config, system
from flutter_sim.aero import rfa
from flutter_sim.aero.chain import FIXED_FIT_SETTINGS
from flutter_sim.aero.gaf import fe_aerodynamic_matrices, generalized_matrices_with_gust


def _aero(cfg, d):
    """The model's aero chain (system.aero_model, the disk memo) in the cache directory d."""
    fin, basis, structure = system.structure_model(cfg, "fm", 6)
    out = system.aero_model(structure, cfg.aero, cfg.rfa, FIXED_FIT_SETTINGS, fin=fin,
                            basis=basis, cache_dir=d)
    return fin, basis, out.gaf, out.rfa, out.gust_rfa


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    cfg = config.load_fin_config()
    d = tmp_path_factory.mktemp("aero")
    fin, basis, gaf, fit, gfit = _aero(cfg, d)
    return cfg, fin, basis, gaf, fit, gfit, d


def test_steady_gust_is_a_uniform_incidence(chain):
    """k = 0: a gust angle w_g / U acts as a nose-up rigid pitch of the same angle (the pitch's
    normalwash is dw/dx = -alpha); checked through the FE-DOF path of Eq. (5), independently."""
    cfg, fin, basis, gaf, *_ = chain
    q0 = fe_aerodynamic_matrices(fin, cfg.aero, [0.0])[0]
    u = fin.expand(fin.rigid_pitch(1.0))
    np.testing.assert_allclose(gaf.gust[0], basis.shapes_full.T @ (q0 @ u),
                               rtol=1e-9, atol=1e-12 * np.abs(gaf.gust[0]).max())


def test_gust_reference_point_is_a_pure_delay(chain):
    cfg, fin, basis, gaf, *_ = chain
    ks = np.array([0.3, 1.0])
    _, moved = generalized_matrices_with_gust(fin, basis.shapes_full, cfg.aero, ks,
                                              gust_reference_x_m=0.05)
    sel = np.searchsorted(gaf.reduced_frequencies, ks)
    b = cfg.aero.reference_half_chord_m
    np.testing.assert_allclose(moved, gaf.gust[sel] * np.exp(1j * ks * 0.05 / b)[:, None],
                               rtol=1e-10)


def test_gust_column_fit_on_the_motion_lags_within_two_percent_per_mode(chain):
    cfg, _, _, gaf, fit, gfit, _ = chain
    np.testing.assert_array_equal(gfit.lags, fit.lags)  # shared lag states
    assert gfit.coefficients.shape == (3 + fit.lag_count, 6)
    sel = gaf.reduced_frequencies <= cfg.rfa.k_max * (1 + 1e-12)
    data = gaf.gust[sel]
    diff = gfit.evaluate(gaf.reduced_frequencies[sel]) - data
    per_mode = np.linalg.norm(diff, axis=0) / np.linalg.norm(data, axis=0)
    np.testing.assert_allclose(per_mode, gfit.relative_error_entries, rtol=1e-9)
    assert per_mode.max() < 0.02, per_mode
    assert gfit.relative_error_overall < 0.01
    # the steady term is matched exactly, and D3 (needs w_g'') is what keeps it within 2 %:
    np.testing.assert_allclose(gfit.evaluate([0.0])[0], gaf.gust[0].real, rtol=1e-12)
    no_d3 = rfa._solve(gaf.reduced_frequencies[sel], data, fit.lags, None,
                       np.ones(data.shape))[0]
    no_d3[2] = 0.0
    worse = np.linalg.norm(rfa.roger_basis(gaf.reduced_frequencies[sel], fit.lags) @ no_d3 - data,
                           axis=0) / np.linalg.norm(data, axis=0)
    assert worse.max() > per_mode.max()


def test_gust_terms_are_cached_with_the_chain(chain):
    cfg, fin, basis, gaf, fit, gfit, d = chain
    # one entry holds the whole chain: Q_hh and Q_hg, the motion fit and the gust fit
    assert [p.name.split("-")[0] for p in d.glob("*.npz")] == ["aero"]
    _, _, gaf2, _, gfit2 = _aero(cfg, d)
    np.testing.assert_array_equal(gaf2.gust, gaf.gust)
    np.testing.assert_array_equal(gfit2.coefficients, gfit.coefficients)
    # a corrupt entry is rebuilt, not trusted
    next(d.glob("aero-*.npz")).write_bytes(b"junk")
    _, _, _, _, gfit3 = _aero(cfg, d)
    np.testing.assert_allclose(gfit3.coefficients, gfit.coefficients, rtol=1e-9, atol=1e-12)


def test_cli_aero_and_rfa_report_the_gust_column(capsys):
    import json

    from flutter_sim.cli import main

    assert main(["aero", "--k", "0,0.4", "--json", "--no-cache"]) == 0
    out = json.loads(capsys.readouterr().out)
    g = np.asarray(out["Q_gust_real"]) + 1j * np.asarray(out["Q_gust_imag"])
    assert g.shape == (2, 6) and np.all(np.abs(g[1]) > 0)
    assert main(["rfa", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["gust"]["relative_error_modes"]) == 6
    assert max(out["gust"]["relative_error_modes"]) < 0.02
    assert main(["rfa"]) == 0
    assert "gust column Q_hg on the same lags" in capsys.readouterr().out
