"""Generalized aerodynamic forces of the fin (Eqs. 5, 7), their convergence and CLI (the disk
memo of the chain: tests/test_aero_cache.py).

References: Lee & Kim (1995) Table 2, V-g flutter 140.5 m/s, 113.6 Hz, k = 0.397 (7 x 7 DLM
boxes, M = 0); shared/reference/fin_planform.yaml: with the reconstructed planform and the root
reflection plane an independent chain lands within 0.5 % of 140.5 m/s, without it about 6 % low.
"""

import json

import numpy as np
import pytest

from flutter_sim import config
from flutter_sim.analysis import flutter
from flutter_sim.aero import dlm
from flutter_sim.aero.gaf import (fe_aerodynamic_matrices, generalized_aerodynamic_forces,
                                  generalized_matrices)
from flutter_sim.aero.lattice import lattice_from_config
from flutter_sim.structure.fin import build_fin_model
from flutter_sim.structure.modes import modal_basis

RHO = 1.225


@pytest.fixture(scope="module")
def fin_cfg():
    cfg = config.load_fin_config()
    fin = build_fin_model(cfg)
    return cfg, fin, modal_basis(fin, "fm", 6)


def test_modal_gaf_is_phi_t_q_phi_and_rigid_pitch_lift_matches_the_lattice(fin_cfg):
    cfg, fin, basis = fin_cfg
    ks = [0.0, 0.4]
    q_fe = fe_aerodynamic_matrices(fin, cfg.aero, ks)
    q_hh = generalized_matrices(fin, basis.shapes_full, cfg.aero, ks)
    phi = basis.shapes_full
    np.testing.assert_allclose(np.einsum("ia,kij,jb->kab", phi, q_fe, phi), q_hh,
                               rtol=1e-10, atol=1e-10 * np.abs(q_hh).max())
    # steady rigid pitch: the nodal lift (plunge work) equals the lattice's own lift per q
    lat = lattice_from_config(cfg.planform, cfg.aero)
    loads = dlm.steady_incidence_loads(lat, dlm.pressure_influence_from_config(lat, cfg.aero, [0.0])[0])
    plunge = np.zeros(fin.n_full)
    plunge[0::3] = 1.0
    lift = plunge @ (q_fe[0] @ fin.rigid_field(1.0))
    assert lift.real == pytest.approx(loads["lift_slope_per_rad"] * lat.total_area, rel=1e-9)
    # the nose-up hinge moment of the same load is lift x (x_h - x_cp)
    moment = fin.rigid_field(1.0) @ (q_fe[0] @ fin.rigid_field(1.0))
    assert moment.real == pytest.approx(lift.real * (fin.hinge_x - loads["x_cp_m"]), rel=1e-9)


def test_q_converges_under_box_refinement(fin_cfg):
    """7x7 -> 14x14 -> 21x21 boxes: the change of Q_hh (Frobenius, relative) drops from
    about 5.4 % to about 2.0 %, i.e. like 1/N in the boxes per side."""
    cfg, fin, basis = fin_cfg
    ks = [0.0, 0.4]
    q = {n: generalized_matrices(fin, basis.shapes_full, cfg.aero, ks,
                                 lattice=lattice_from_config(cfg.planform, cfg.aero, n, n))
         for n in (7, 14, 21)}
    for i in range(len(ks)):
        d1 = np.linalg.norm(q[14][i] - q[7][i]) / np.linalg.norm(q[14][i])
        d2 = np.linalg.norm(q[21][i] - q[14][i]) / np.linalg.norm(q[21][i])
        assert 0.03 < d1 < 0.08
        assert d2 < 0.03
        assert d1 / d2 > 2.0  # 1/N: (1/7 - 1/14) / (1/14 - 1/21) = 3


@pytest.mark.parametrize("basis_name", ["fm", "direct"])
def test_vg_flutter_with_and_without_the_reflection_plane(fin_cfg, basis_name):
    cfg, fin, _ = fin_cfg
    basis = modal_basis(fin, basis_name, 6)
    speeds = {}
    for image in (True, False):
        aero = cfg.replace(**{"aero.reflection_plane": image}).aero
        gaf = generalized_aerodynamic_forces(fin, basis, aero)
        r = flutter.vg_flutter(basis.generalized_mass, flutter.linear_stiffness(basis),
                               gaf.reduced_frequencies, gaf.matrices, gaf.reference_half_chord_m,
                               RHO)
        speeds[image] = r
    with_image = speeds[True]
    assert with_image.speed_m_s == pytest.approx(140.5, rel=0.005)
    assert with_image.frequency_hz == pytest.approx(113.6, rel=0.02)
    assert with_image.reduced_frequency == pytest.approx(0.397, rel=0.02)
    assert speeds[False].speed_m_s / 140.5 == pytest.approx(0.94, abs=0.015)


def test_cli_aero_prints_lift_slope_and_centre_of_pressure(capsys):
    from flutter_sim.cli import main

    assert main(["aero", "--k", "0,0.4", "--basis", "fm", "--json", "--no-cache"]) == 0
    out = json.loads(capsys.readouterr().out)
    cla, xcp = out["lift_slope_per_rad"], out["x_cp_m"]
    # a low-aspect-ratio plate (A = 1.28 alone, 2.56 with its wall image): above the slender-wing
    # pi A / 2 = 2.0 of the fin alone, below the 2-D 2 pi; x_cp ahead of the mid-chord hinge
    assert 2.0 < cla < 2 * np.pi
    assert 0.0 < xcp < 0.078
    assert np.asarray(out["reduced_frequencies"]).tolist() == [0.0, 0.4]
    q = np.asarray(out["Q_real"]) + 1j * np.asarray(out["Q_imag"])
    assert q.shape == (2, 6, 6)
