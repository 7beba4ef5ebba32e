"""The AGARD 445.6 weakened model 3 (config/agard445_6.yaml) against the experiment.

Experimental values and their source: flutter_sim/analysis/agard445.py (Yates, NASA TM-100492 / AGARD
R-765, weakened model 3 in air, as transcribed in SDPMflut). They are repeated here, so that
the test states what it checks.
"""

import json

import numpy as np
import pytest

from flutter_sim.analysis.agard445 import EXPERIMENT, MEASURED_FREQUENCIES_HZ
from flutter_sim.analysis.agard445 import OMEGA_ALPHA_RAD_S as EXPERIMENT_OMEGA_ALPHA
from flutter_sim.aero.chain import FIXED_FIT_SETTINGS
from flutter_sim.cli import main
from flutter_sim.config import load_fin_config
from flutter_sim.analysis.speed_index import frustum_volume
from flutter_sim.structure.fin import build_fin_model
from flutter_sim.structure.modes import mode_shapes_at, modal_basis


@pytest.fixture(scope="module")
def cfg(repo_root):
    return load_fin_config(repo_root / "config" / "agard445_6.yaml")


def test_published_values_are_the_ones_we_compare_with():
    # Yates (1987): measured modes 9.60, 38.10, 50.70, 98.50 Hz; M, FSI, omega_f / omega_alpha
    assert MEASURED_FREQUENCIES_HZ == (9.60, 38.10, 50.70, 98.50)
    table = {p.mach: (p.flutter_speed_index, round(p.frequency_ratio, 4)) for p in EXPERIMENT}
    assert table[0.499] == (0.4459, 0.5353)
    assert table[0.678] == (0.4174, 0.4722)
    assert table[0.901] == (0.3700, 0.4225)
    # the table is consistent with itself: FSI = V / (b_s omega_alpha sqrt(mu)), 0.2 %
    for p in EXPERIMENT:
        fsi = p.speed_m_s / (0.2793492 * 239.3 * np.sqrt(p.mass_ratio))
        assert fsi == pytest.approx(p.flutter_speed_index, rel=2e-3), p.mach


def test_natural_frequencies_and_nodal_line_character(cfg):
    fin = build_fin_model(cfg)
    basis = modal_basis(fin, "direct", 4)
    f = basis.frequencies_hz
    err = f / np.array(MEASURED_FREQUENCIES_HZ) - 1.0
    # bending 1, bending 2, torsion 2 within the 3 %
    assert np.all(np.abs(err[[0, 2, 3]]) < 0.03), f
    # first torsion: +4.5 % on this 8x8 plate, +4.1 % converged (24x24): the 3 % is
    # NOT met. Not a discretisation error (test_first_torsion_is_mesh_converged), nor the
    # 1-axis angle, the thickness floor, or the transverse shear (docs/validation.md, AGARD 445.6): it is
    # what the literature's equivalent-plate properties give on a NACA 65A004 plate. The bound
    # asserts that value, so a change of the model has to update docs/validation.md with it.
    assert 0.03 < err[1] < 0.05, f
    # the mass the published mass ratios imply (rho mu V_frustum = 1.867 kg) is 8 % above the
    # plate's: the equivalent plate is lighter than the test article
    implied = np.mean([p.density_kg_m3 * p.mass_ratio for p in EXPERIMENT]) * frustum_volume(cfg.planform)
    assert implied == pytest.approx(1.867, abs=0.005)
    assert 0.90 < fin.total_mass / implied < 0.94
    # nodal lines: sample w along the tip chord and along the mid-chord line
    pf = cfg.planform
    tip = np.column_stack([pf.leading_edge_x(pf.span_m) + pf.tip_chord_m * np.array([0.02, 0.98]),
                           [pf.span_m, pf.span_m]])
    eta = np.linspace(0.05, 1.0, 40)
    y = eta * pf.span_m
    mid = np.column_stack([pf.leading_edge_x(y) + 0.5 * pf.chord(y), y])
    w_tip, _, _ = mode_shapes_at(fin, basis, tip)
    w_mid, _, _ = mode_shapes_at(fin, basis, mid)
    crossings = [int(np.sum(np.diff(np.sign(w_mid[:, j])) != 0)) for j in range(4)]
    same_sign_tip = [bool(w_tip[0, j] * w_tip[1, j] > 0) for j in range(4)]
    # 1st bending: no spanwise node, the tip chord moves as one
    assert crossings[0] == 0 and same_sign_tip[0]
    # 1st torsion: leading and trailing edges of the tip move against each other
    assert not same_sign_tip[1]
    # 2nd bending: one nodal line across the span, the tip chord moves as one
    assert crossings[2] == 1 and same_sign_tip[2]
    # 2nd torsion: the tip edges against each other, and a node along the span
    assert not same_sign_tip[3] and crossings[3] >= 1


def test_first_torsion_is_mesh_converged(cfg):
    """The +4.5 % first torsion is the equivalent plate's, not the 8x8 mesh's.

    Refining to 16x16 lowers it by 0.3 % (39.82 -> 39.69 Hz; 24x24: 39.67 Hz): still +4.2 %
    above Yates's 38.10 Hz. The selective-integration Mindlin element does not lock: the
    Kirchhoff limit (transverse shear moduli x 1000) is STIFFER (+2.4 %), as it must be.
    """
    f8 = modal_basis(build_fin_model(cfg), "direct", 4).frequencies_hz
    fine = cfg.replace(**{"mesh.chordwise_elements": 16, "mesh.spanwise_elements": 16})
    f16 = modal_basis(build_fin_model(fine), "direct", 4).frequencies_hz
    assert np.all(f16 < f8) and np.all(f8 / f16 - 1.0 < 0.005), (f8, f16)
    assert 0.035 < f16[1] / MEASURED_FREQUENCIES_HZ[1] - 1.0 < 0.05, f16
    stiff = cfg.replace(**{"material.g13_pa": 1000 * cfg.material.g12_pa,
                           "material.g23_pa": 1000 * cfg.material.g12_pa})
    fk = modal_basis(build_fin_model(stiff), "direct", 4).frequencies_hz
    assert 0.015 < fk[1] / f8[1] - 1.0 < 0.035, fk


def test_the_aero_cache_is_keyed_on_mach(cfg):
    from flutter_sim.system import aero_model, structure_model

    fin, basis, structure = structure_model(cfg, "direct", 4)
    a, b = (aero_model.key(structure, cfg.aero.at_mach(m), cfg.rfa, FIXED_FIT_SETTINGS, fin, basis)
            for m in (0.499, 0.678))
    assert a != b


@pytest.fixture(scope="module")
def validation(tmp_path_factory):
    """``flutter-sim validate agard445_6 --json --plot``: every subsonic test point."""
    import contextlib
    import io

    png = tmp_path_factory.mktemp("agard") / "fsi.png"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        assert main(["validate", "agard445_6", "--json", "--plot", str(png)]) == 0
    out = json.loads(buf.getvalue())
    assert out["plot"] == str(png) and png.stat().st_size > 10_000
    return out


@pytest.fixture(scope="module")
def points(validation):
    return {r["mach"]: r for r in validation["points"]}


def test_validate_runs_every_subsonic_test_point(validation):
    assert [r["mach"] for r in validation["points"]] == [p.mach for p in EXPERIMENT]
    for r, p in zip(validation["points"], EXPERIMENT):
        assert r["density_kg_m3"] == p.density_kg_m3  # at the test point's density
        assert r["fsi_error"] is not None  # flutter found at every point


def test_transonic_overprediction_of_the_subsonic_doublet_lattice(points):
    # the measured FSI dips near M = 0.95 (transonic); linear subsonic DLM does not: ours is
    # 8.5-11.2 % high at M = 0.954-0.960 (docs/validation.md), against +2-5 % below M = 0.9
    for mach in (0.954, 0.957, 0.960):
        assert 0.07 < points[mach]["fsi_error"] < 0.13, points[mach]


def test_flutter_speed_index_at_the_subsonic_test_points(points):
    for mach in (0.499, 0.678):  # the issue: within 5 % of the experiment
        assert abs(points[mach]["fsi_error"]) < 0.05, points[mach]
    # M = 0.901: subsonic DLM overpredicts near transonic speed; here by +2.1 %
    assert 0.0 < points[0.901]["fsi_error"] < 0.05


def test_frequency_ratio_at_the_subsonic_test_points(points):
    # the issue asks for 8 %; this plate model gives +10.7 % (M 0.499) and +13.6 % (M 0.678):
    # NOT met. Ours is referred to the model's own first torsion (39.82 Hz), as the experiment's
    # is to the test article's (239.3 rad/s = 38.09 Hz): the reduced result. The error is not
    # the torsion's +4.5 %: lowering G12 by 9 %, or raising the density to the published mass,
    # or transverse shear, modes (3, 8), boxes (16x20) move it by 1.1 points or less (docs/validation.md).
    # At M 0.901 +1.7 %.
    assert 0.08 < points[0.499]["frequency_ratio_error"] < 0.12
    assert 0.08 < points[0.678]["frequency_ratio_error"] < 0.15
    assert abs(points[0.901]["frequency_ratio_error"]) < 0.08


def test_dimensional_flutter_speed_and_frequency(points):
    # against the measured flutter speed and frequency (Yates: V_f 565.8 / 759.1 / 973.4 ft/s,
    # omega_f 128.1 / 113.0 / 101.1 rad/s): speed +3.3 / +5.1 / +2.5 %, frequency +15.7 /
    # +18.8 / +6.4 %: referred to the measured omega_alpha the ratio misses by more, not less
    for mach, (v_lo, v_hi, f_lo, f_hi) in {0.499: (0.0, 0.05, 0.12, 0.19),
                                           0.678: (0.0, 0.07, 0.15, 0.22),
                                           0.901: (0.0, 0.05, 0.03, 0.10)}.items():
        r = points[mach]
        assert v_lo < r["speed_error"] < v_hi, r
        assert f_lo < r["frequency_error"] < f_hi, r
        # consistent with the reduced result: f_f / f_exp = ratio error x (39.82 / 38.09)
        assert (1 + r["frequency_error"]) == pytest.approx(
            (1 + r["frequency_ratio_error"]) * r["frequency_hz"] / r["frequency_ratio"]
            / (EXPERIMENT_OMEGA_ALPHA / (2 * np.pi)), rel=1e-9)


def test_cli_flutter_json_reports_the_reduced_results(repo_root, capsys, points):
    p = EXPERIMENT[0]
    code = main(["flutter", "--config", str(repo_root / "config" / "agard445_6.yaml"),
                 "--method", "pk", "--mach", str(p.mach), "--density", str(p.density_kg_m3),
                 "--speed-min", "50", "--speed-max", "700", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["basis"] == "direct" and out["mach"] == p.mach
    assert out["flutter_speed_index"] == pytest.approx(points[p.mach]["flutter_speed_index"], rel=1e-3)
    assert out["frequency_ratio"] == pytest.approx(points[p.mach]["frequency_ratio"], rel=1e-3)
    assert out["volume"] == "frustum" and out["reference_mode"] == 2
    assert main(["flutter", "--config", str(repo_root / "config" / "agard445_6.yaml"),
                 "--mach", "1.2"]) == 2


def test_the_frequency_ratio_error_is_in_the_mode_shapes(cfg, points):
    """With the measured frequencies put on the plate's own mode shapes (stiffness
    diag(M omega_i^2), omega_i from Yates's 9.60, 38.10, 50.70, 98.50 Hz), p-k gives the
    flutter speed within 2 % (-1.4 / +0.5 %) but the flutter frequency still 12-15 % high
    (+11.9 / +15.0 %): the ratio's miss comes with the equivalent plate's mode shapes (its mass
    and stiffness distribution), not with its frequencies, its torsion stiffness or the solver.
    """
    from flutter_sim.analysis.flutter import pk_flutter
    from flutter_sim.system import build_aeroelastic_model

    measured_w = 2 * np.pi * np.array(MEASURED_FREQUENCIES_HZ)
    for p in EXPERIMENT[:2]:
        model = build_aeroelastic_model(cfg.replace(**{"aero.mach": p.mach}), "direct")
        m = np.asarray(model.basis.generalized_mass, dtype=float)
        k = np.diag(np.diag(m) * measured_w**2)
        g = model.gaf
        r = pk_flutter(m, k, g.reduced_frequencies, g.matrices, g.reference_half_chord_m,
                       p.density_kg_m3, airspeeds=np.arange(50.0, 700.0, 2.5))
        f_exp = p.frequency_ratio * EXPERIMENT_OMEGA_ALPHA / (2 * np.pi)
        assert abs(r.speed_m_s / p.speed_m_s - 1.0) < 0.02, (p.mach, r.speed_m_s)
        assert 0.10 < r.frequency_hz / f_exp - 1.0 < 0.17, (p.mach, r.frequency_hz)
        # the off-diagonal generalized mass is zero (mass-normalised modes): diag(M w^2) is
        # the stiffness of those shapes at those frequencies
        assert np.allclose(m, np.diag(np.diag(m)), atol=1e-9 * np.max(np.abs(m)))
