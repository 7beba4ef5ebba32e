"""Linear flutter solvers (flutter_sim.analysis.flutter) against published results.

Typical section (tests/typical_section.py): the Hodges & Pierce example (a = -1/5, e = -1/10,
mu = 20, r^2 = 6/25, sigma = 2/5), for which Hodges & Pierce, "Introduction to Structural
Dynamics and Aeroelasticity" (2nd ed., 2011), sec. 5.4, report U_F / (b omega_alpha) ~ 2.17
with Theodorsen's C(k) and a flutter frequency omega / omega_alpha ~ 0.65. With R. T. Jones'
C(k) the generalized forces are exactly of Roger's form, so V-g, p-k and the state-space poles
must then give the same point.

The fin (Lee & Kim 1995, Table 2): V-g 140.5 m/s, 113.6 Hz, k = 0.397 (6 modes).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import typical_section as ts  # noqa: E402

from flutter_sim.analysis.flutter import (FlutterResult, linear_flutter, linear_stiffness,  # noqa: E402
                                 pk_flutter, state_space_flutter, vg_flutter)

K_TABLE = np.array([0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7,
                    0.8, 1.0, 1.2, 1.5, 2.0, 3.0])
SEC = ts.TypicalSection()
B_OMEGA = SEC.b * SEC.omega_alpha


@dataclasses.dataclass(frozen=True)
class _Gaf:
    reduced_frequencies: np.ndarray
    matrices: np.ndarray
    reference_half_chord_m: float
    mach: float = 0.0


def section_problem(c_function):
    model = ts.typical_section_model(SEC)
    q = ts.typical_section_gaf(K_TABLE, SEC, c_function)
    return model, _Gaf(K_TABLE, q, SEC.b)


@pytest.fixture(scope="module")
def theodorsen():
    model, gaf = section_problem(ts.theodorsen_c)
    return {m: linear_flutter(model, m, gaf=gaf) for m in ("vg", "pk")}


@pytest.fixture(scope="module")
def jones():
    model, gaf = section_problem(ts.jones_c)
    return {m: linear_flutter(model, m, gaf=gaf) for m in ("vg", "pk", "eig")}


def test_typical_section_matches_hodges_pierce(theodorsen):
    for method, r in theodorsen.items():
        assert r.found, method
        assert r.speed_m_s / B_OMEGA == pytest.approx(ts.HODGES_PIERCE_FLUTTER_SPEED_RATIO, rel=0.015)
        assert 2 * np.pi * r.frequency_hz / SEC.omega_alpha == pytest.approx(0.65, rel=0.03)
        # k = omega b / U is consistent with the speed and frequency reported
        assert r.reduced_frequency == pytest.approx(2 * np.pi * r.frequency_hz * SEC.b / r.speed_m_s,
                                                    rel=1e-6)


def test_vg_and_pk_agree_with_theodorsen(theodorsen):
    assert theodorsen["pk"].speed_m_s == pytest.approx(theodorsen["vg"].speed_m_s, rel=1e-4)
    assert theodorsen["pk"].frequency_hz == pytest.approx(theodorsen["vg"].frequency_hz, rel=1e-4)


def test_three_methods_agree_on_the_exact_roger_form(jones):
    u = jones["vg"].speed_m_s
    assert jones["pk"].speed_m_s == pytest.approx(u, rel=1e-4)
    # the state-space scan bisects to 0.01 m/s
    assert abs(jones["eig"].speed_m_s - u) < 0.02
    assert jones["eig"].frequency_hz == pytest.approx(jones["vg"].frequency_hz, rel=1e-3)
    assert jones["eig"].speed_m_s / B_OMEGA == pytest.approx(ts.HODGES_PIERCE_FLUTTER_SPEED_RATIO,
                                                             rel=0.015)


def test_eig_poles_cross_the_imaginary_axis_at_the_flutter_point(jones):
    r = jones["eig"]
    us, mr = r.curves["airspeed_m_s"], r.curves["max_real_1_s"]
    assert np.all(mr[us < r.speed_m_s - 0.02] <= 0.0)
    assert np.all(mr[us > r.speed_m_s + 0.5] > 0.0)   # above it: flutter, not a hump
    assert r.curves["poles"].shape == (us.size, ts.typical_section_model(SEC).n_states)


def test_vg_curves_cross_zero_damping_at_the_flutter_speed(theodorsen):
    r = theodorsen["vg"]
    g = r.curves["damping_g"][:, r.mode]
    u = r.curves["airspeed_m_s"][:, r.mode]
    i = int(np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0][0])
    assert u[i] <= r.speed_m_s * 1.001 and u[i + 1] >= r.speed_m_s * 0.999
    assert r.curves["frequency_hz"].shape == r.curves["damping_g"].shape


def test_flutter_point_does_not_depend_on_the_coordinates():
    # xi = T eta: GM -> T^T GM T, K -> T^T K T, Q -> T^T Q T. A physical result is invariant.
    model, gaf = section_problem(ts.theodorsen_c)
    mass = np.asarray(model.basis.generalized_mass)
    kk = linear_stiffness(model.basis)
    t = np.array([[0.3, 1.2], [0.05, -0.7]])
    q2 = np.einsum("ji,kjl,lm->kim", t, gaf.matrices, t)
    r1 = vg_flutter(mass, kk, K_TABLE, gaf.matrices, SEC.b)
    r2 = vg_flutter(t.T @ mass @ t, t.T @ kk @ t, K_TABLE, q2, SEC.b)
    assert r2.speed_m_s == pytest.approx(r1.speed_m_s, rel=1e-6)
    r3 = pk_flutter(t.T @ mass @ t, t.T @ kk @ t, K_TABLE, q2, SEC.b)
    assert r3.speed_m_s == pytest.approx(r1.speed_m_s, rel=1e-4)


def test_structural_damping_raises_the_flutter_speed():
    base = ts.typical_section_model(SEC)
    damped = dataclasses.replace(base, modal_damping_ratio=0.02)
    _, gaf = section_problem(ts.jones_c)
    u0 = linear_flutter(base, "vg", gaf=gaf).speed_m_s
    for method in ("vg", "pk", "eig"):
        u1 = linear_flutter(damped, method, gaf=gaf).speed_m_s
        assert u1 > u0 * 1.002, method
    # zeta on the basic modes is a damping matrix, g_s = 2 zeta is its V-g equivalent only
    # near the flutter frequency: the methods agree to a few per cent
    us = [linear_flutter(damped, m, gaf=gaf).speed_m_s for m in ("vg", "pk", "eig")]
    assert max(us) / min(us) < 1.05


def test_density_scaling_of_the_flutter_point():
    # heavier air on the same structure lowers the mass ratio mu = m / (pi rho b^2), and the
    # flutter speed ratio falls with mu (Hodges & Pierce 2011, sec. 5.4, the mu trend)
    model, gaf = section_problem(ts.theodorsen_c)
    u_sl = linear_flutter(model, "vg", gaf=gaf, air_density_kg_m3=1.225).speed_m_s
    u_hi = linear_flutter(model, "vg", gaf=gaf, air_density_kg_m3=2.0).speed_m_s
    assert u_hi < u_sl


def test_no_flutter_in_vacuo_like_air():
    # vanishing aerodynamic loads: the structure alone never flutters
    model, gaf = section_problem(ts.theodorsen_c)
    r = vg_flutter(np.asarray(model.basis.generalized_mass), linear_stiffness(model.basis),
                   K_TABLE, 1e-9 * gaf.matrices, SEC.b)
    assert not r.found and math.isnan(r.speed_m_s)
    assert r.to_dict()["speed_m_s"] is None


def test_bad_input_raises():
    model, gaf = section_problem(ts.theodorsen_c)
    with pytest.raises(ValueError, match="method"):
        linear_flutter(model, "xyz", gaf=gaf)
    with pytest.raises(ValueError, match="density"):
        linear_flutter(model, "vg", gaf=gaf, air_density_kg_m3=-1.0)
    with pytest.raises(ValueError, match="increasing"):
        vg_flutter(np.eye(2), np.eye(2), K_TABLE[::-1], gaf.matrices, SEC.b)
    with pytest.raises(ValueError, match="gaf"):
        linear_flutter(model, "pk")
    with pytest.raises(ValueError, match="airspeeds"):
        state_space_flutter(model, airspeeds=[3.0, 2.0])
    assert isinstance(linear_flutter(model, "eig", airspeeds=np.linspace(1, 80, 40)), FlutterResult)


# ----------------------------------------------------------------------------- the fin

PAPER_SPEED, PAPER_FREQ = 140.5, 113.6      # Lee & Kim (1995) Table 2, V-g
FIN_SPEEDS = np.arange(100.0, 200.0, 2.5)


@pytest.fixture(scope="module")
def fin_models():
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    cfg = load_fin_config()
    return {b: build_aeroelastic_model(cfg, b) for b in ("direct", "fm", "nominal")}


@pytest.mark.parametrize("basis", ["direct", "fm"])
@pytest.mark.parametrize("method", ["vg", "pk", "eig"])
def test_fin_flutter_matches_table2(fin_models, basis, method):
    r = linear_flutter(fin_models[basis], method, airspeeds=None if method == "vg" else FIN_SPEEDS)
    assert r.found
    assert r.speed_m_s == pytest.approx(PAPER_SPEED, rel=0.02)
    assert r.frequency_hz == pytest.approx(PAPER_FREQ, rel=0.03)
    if method == "vg":
        assert r.reduced_frequency == pytest.approx(0.397, rel=0.03)


def test_fin_methods_agree_and_nominal_basis_overestimates(fin_models):
    fm = fin_models["fm"]
    vg = linear_flutter(fm, "vg")
    pk = linear_flutter(fm, "pk", airspeeds=FIN_SPEEDS)
    eig = linear_flutter(fm, "eig", airspeeds=FIN_SPEEDS)
    assert pk.speed_m_s == pytest.approx(vg.speed_m_s, rel=1e-4)   # same equation at g = 0
    # eig integrates the Roger fit (0.03 % fit error over k <= 1.5): within 0.1 % of the
    # tabulated-Q methods (issue 10; the fit over k <= 3 was 0.7 % above)
    assert eig.speed_m_s == pytest.approx(vg.speed_m_s, rel=1e-3)
    # Table 2: the nominal basis (k_alpha = 0 modes, no FM) overestimates, the paper 168 m/s
    nominal = linear_flutter(fin_models["nominal"], "vg")
    assert nominal.speed_m_s > 1.1 * vg.speed_m_s
    assert nominal.speed_m_s == pytest.approx(168.0, rel=0.03)


def test_flutter_command_json_and_plots(tmp_path, capsys):
    import json

    from flutter_sim.cli import main

    for method in ("vg", "eig"):
        png = tmp_path / f"{method}.png"
        assert main(["flutter", "--method", method, "--basis", "direct", "--json",
                     "--speed-max", "200", "--plot", str(png)]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["method"] == method and out["basis"] == "direct"
        assert out["speed_m_s"] == pytest.approx(PAPER_SPEED, rel=0.02)
        assert set(out) >= {"speed_m_s", "frequency_hz", "reduced_frequency"}
        assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["flutter", "--density", "-1"]) == 2
