"""Lyapunov exponents from the exact tangent map (flutter_sim.analysis.lyapunov).

Outside references:
* Lorenz (sigma 10, rho 28, beta 8/3): lambda = 0.9056, 0, -14.5723 (Sprott, *Chaos and
  Time-Series Analysis*, Oxford 2003, Table A.1); the sum is -(sigma + 1 + beta) exactly.
* Sprott's piecewise-linear jerk x''' + A x'' + x' = |x| - 1 (Linz & Sprott, Phys. Lett. A 259,
  240 (1999); chaotic at A = 0.6): a continuous piecewise-linear flow with switching on x, like
  the freeplay. Two of its exponents are known in closed form on any bounded aperiodic orbit:
  the sum is the trace, -A (Liouville; the field is continuous, so no saltation term), and one is
  0 (the flow direction). The largest must be > 0.
* A linear system: the largest exponent is the largest real part of its eigenvalues.
* A limit cycle: its largest exponent is 0 (the flow direction; the others are negative).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flutter_sim.dynamics.nonlinearity import HingeNonlinearity, Region
from flutter_sim.analysis.lyapunov import TangentMap, freeplay_case_exponents, lorenz_exponents

ALPHA0 = math.radians(0.1)



def test_lorenz_exponents_match_the_published_values():
    r = lorenz_exponents(1000.0, n_exponents=3)
    lam1, lam2, lam3 = r.exponents_1_s
    assert lam1 == pytest.approx(0.9056, rel=0.02)
    assert abs(lam2) < 0.01
    assert lam3 == pytest.approx(-14.5723, rel=0.01)
    assert r.exponents_1_s.sum() == pytest.approx(-(10.0 + 1.0 + 8.0 / 3.0), rel=1e-6)


class _Law(HingeNonlinearity):
    def __init__(self, regions):
        self._regions = tuple(regions)

    @property
    def regions(self):
        return self._regions


def _sprott_jerk(a_damp=0.6):
    """x' = y, y' = z, z' = -A z - y + |x| - 1 as x' = a x - b f(p x) with f = 1 - |x|."""
    ss = SimpleNamespace(a=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, -a_damp]]),
                         hinge_input=np.array([0.0, 0.0, 1.0]),
                         pitch_output=np.array([1.0, 0.0, 0.0]),
                         pitch_rate_output=np.array([0.0, 1.0, 0.0]))
    law = _Law((Region(-math.inf, 0.0, 1.0, 1.0), Region(0.0, math.inf, -1.0, 1.0)))
    return ss, law


def test_piecewise_linear_jerk_has_its_closed_form_exponents():
    ss, law = _sprott_jerk(0.6)
    tm = TangentMap(ss, law, 0.05)
    r = tm.exponents(np.array([0.0, -0.5, 0.5]), 3000.0, n_exponents=3, transient_s=200.0,
                     renormalize_s=0.5)
    assert not r.diverged and r.crossings > 1000
    lam = r.exponents_1_s
    assert lam.sum() == pytest.approx(-0.6, abs=1e-6)      # Liouville: the trace
    assert lam[0] > 0.01                                   # chaotic
    assert np.min(np.abs(lam)) < 0.003                     # the flow direction
    # S = I for a continuous law: the fields agree at a crossing
    assert tm.saltation(np.array([0.0, 0.3, -0.2]), 0, 1) is None


def test_saltation_matrix_of_a_discontinuous_field():
    # f jumps at x = 0 (a relay): S = I + (f+ - f-) n^T / (n^T f-) maps the tangent of the
    # flow before the crossing onto the one after it, S f- = f+
    ss = SimpleNamespace(a=np.array([[0.0, 1.0], [-1.0, -0.1]]), hinge_input=np.array([0.0, 1.0]),
                         pitch_output=np.array([1.0, 0.0]), pitch_rate_output=np.array([0.0, 1.0]))
    law = _Law((Region(-math.inf, 0.0, 0.0, -1.0), Region(0.0, math.inf, 0.0, 1.0)))
    tm = TangentMap(ss, law, 0.01)
    x = np.array([0.0, 0.7])
    s = tm.saltation(x, 0, 1)
    np.testing.assert_allclose(s @ tm.flows[0].field(x), tm.flows[1].field(x), atol=1e-14)


def test_damped_case_exponent_is_the_largest_eigenvalue_real_part(fm_model):
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    for u in (120.0, 130.0):
        ss = aeroelastic_state_space(fm_model, u, 1.225)
        expected = float(np.max(np.linalg.eigvals(linearized_matrix(ss, fm_model.basis.k_alpha)).real))
        r = freeplay_case_exponents(fm_model, u, 0.0, 20.0)
        assert r.fitted_largest_1_s == pytest.approx(expected, rel=0.01)
        assert r.exponents_1_s[0] == pytest.approx(expected, rel=0.1)   # end point: wobbles


def test_limit_cycle_exponent_is_zero(fm_model):
    # gap ratio 0.05 at 130 m/s: the paper's Fig. 6 limit cycle (~110 Hz)
    from flutter_sim.analysis.regimes import classify_response
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, simulate

    s = 0.05 * ALPHA0
    blk = simulate(fm_model, FlightCondition(130.0, 1.225), Freeplay(fm_model.basis.k_alpha, s),
                   duration_s=8.0, initial_pitch_rad=ALPHA0, amplitude_bound_rad=50 * ALPHA0)
    est = classify_response(blk.time_s, blk.pitch_rad, freeplay_rad=s, initial_pitch_rad=ALPHA0)
    assert est.regime == "lco" and 80.0 < est.frequency_hz < 140.0
    r = freeplay_case_exponents(fm_model, 130.0, s, 8.0)
    assert r.crossings > 1000
    assert abs(r.fitted_largest_1_s) < 0.02 * est.frequency_hz


# the chaotic cases of Fig. 9 (docs/figures/fig9): one per gap ratio of the chaotic band, each
# voted over its neighbouring speeds (chaos is sensitive to round-off; a single case may land
# in a periodic window)
CHAOTIC = [(0.2, 150.0), (0.4, 150.0), (0.6, 150.0), (0.8, 150.0), (1.0, 150.0), (1.0, 152.5)]


@pytest.mark.parametrize("gap_ratio,airspeed", CHAOTIC)
def test_fig9_chaotic_cases_have_a_positive_largest_exponent(fm_model, gap_ratio, airspeed):
    votes = []
    for u in (airspeed - 1.0, airspeed, airspeed + 1.0):
        r = freeplay_case_exponents(fm_model, u, gap_ratio * ALPHA0, 3.0)
        votes.append(r.largest_1_s > 1.0 and not r.diverged)
    assert sum(votes) >= 2, votes


def test_bad_arguments_raise(fm_model):
    ss, law = _sprott_jerk()
    tm = TangentMap(ss, law, 0.05)
    for kw in ({"n_exponents": 0}, {"n_exponents": 4}, {"transient_s": 20.0},
               {"renormalize_s": 0.0}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            tm.exponents(np.zeros(3) + 0.1, 10.0, **kw)
    with pytest.raises(ValueError, match="duration_s"):
        tm.exponents(np.zeros(3), -1.0)


def test_section_peaks_of_a_sine_are_its_amplitude():
    from flutter_sim.analysis.bifurcation import section_peaks

    t = np.arange(0.0, 1.0, 1e-4)
    w = 2 * math.pi * 113.0
    tp, peaks = section_peaks(t, 0.3 * np.sin(w * t) + 0.01 * np.sin(23 * w * t),
                              0.3 * w * np.cos(w * t) + 0.23 * w * np.cos(23 * w * t),
                              min_prominence=0.1)
    assert peaks.size == 113                       # one per cycle: the ripple's maxima are gone
    np.testing.assert_allclose(peaks, peaks[0], rtol=1e-3)
    _, every = section_peaks(t, 0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t))
    np.testing.assert_allclose(every, 0.3, rtol=1e-7)    # cubic Hermite at 88 samples per cycle


def test_lyapunov_and_bifurcation_commands(tmp_path, capsys):
    import json

    from flutter_sim.cli import main

    assert main(["lyapunov", "--airspeed", "150", "--gap-ratio", "1.0", "--duration", "2",
                 "--json", "--plot", str(tmp_path / "l.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["largest_1_s"] > 1.0 and out["crossings"] > 100 and out["outer_growth_1_s"] > 0
    assert (tmp_path / "l.png").stat().st_size > 1000
    assert main(["lyapunov", "--airspeed", "-3"]) == 2
    assert main(["lyapunov"]) == 2
    png = tmp_path / "b.png"
    assert main(["bifurcation", "--gap-ratio", "0.2", "--airspeeds", "150,160", "--duration", "1",
                 "--workers", "1", "--no-progress", "--json", "--out", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["peak_counts"][0] > 20                  # bounded at 150 m/s: 0.5 s of ~110 Hz
    assert out["escape_time_s"][0] is None and out["escape_time_s"][1] > 0.0   # 160: escapes
    assert png.stat().st_size > 1000 and png.with_suffix(".csv").exists()
    assert main(["bifurcation", "--gap-ratio", "0.2", "--airspeeds", "150", "--out",
                 str(tmp_path / "b.txt")]) == 2
