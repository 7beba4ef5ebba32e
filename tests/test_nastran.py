"""Nastran decks in and out (structure/bdf.py) and imported modes (structure/imported_modes.py).

Round trip: the default fin exported to a SOL 145 deck (pyNastran reads it back, every card
the issue names present) and read as a fin: first 6 frequencies within 1e-6, p-k flutter speed
within 0.01 % (issue 18). An independent CQUAD4 deck written here by hand: a simply supported
rectangular plate against the Kirchhoff closed form (Leissa, NASA SP-160, 1969, Eq. 4.20:
omega_mn = pi^2 ((m/a)^2 + (n/b)^2) sqrt(D / (rho h))), within 1 %. Imported modes: the default
fin's direct-basis modes written to the CSV table and imported through the plate spline give
the same flutter speed and frequency within 0.1 % (p-k, V-g, state space). Bad decks exit 2
with the card and line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from flutter_sim.cli import main
from flutter_sim.config import config_to_mapping, load_fin_config

E, NU, RHO = 70e9, 0.3, 2700.0


def _ss_plate_deck(path: Path, a=0.6, b=0.4, h=0.004, nx=12, ny=8, element="CQUAD4",
                   units="SI", extra=""):
    """A simply supported a x b plate of CQUAD4 (or CTRIA3) elements, free-field cards. Hard
    simple support: w held on every edge, and the rotation along the edge (R1 on x = 0, a;
    R2 on y = 0, b). units MM-T-S writes mm, tonne, MPa."""
    s_len, s_e, s_rho = (1.0, 1.0, 1.0) if units == "SI" else (1e3, 1e-6, 1e-12)
    lines = [f"$ UNITS: {units}", "SOL 103", "CEND", "SPC = 1", "BEGIN BULK"]
    gid = lambda i, j: 1 + i + j * (nx + 1)  # noqa: E731
    for j in range(ny + 1):
        for i in range(nx + 1):
            lines.append(f"GRID,{gid(i, j)},,{a * i / nx * s_len!r},{b * j / ny * s_len!r},0.0")
    e = 1
    for j in range(ny):
        for i in range(nx):
            g = [gid(i, j), gid(i + 1, j), gid(i + 1, j + 1), gid(i, j + 1)]
            if element == "CQUAD4":
                lines.append(f"CQUAD4,{e},1,{g[0]},{g[1]},{g[2]},{g[3]}")
                e += 1
            else:
                lines.append(f"CTRIA3,{e},1,{g[0]},{g[1]},{g[2]}")
                lines.append(f"CTRIA3,{e + 1},1,{g[0]},{g[2]},{g[3]}")
                e += 2
    lines.append(f"PSHELL,1,1,{h * s_len!r},1,,1")
    lines.append(f"MAT1,1,{E * s_e!r},,{NU!r},{RHO * s_rho!r}")
    x_edges = sorted({gid(0, j) for j in range(ny + 1)} | {gid(nx, j) for j in range(ny + 1)})
    y_edges = sorted({gid(i, 0) for i in range(nx + 1)} | {gid(i, ny) for i in range(nx + 1)})
    for comp, gs in (("34", x_edges), ("35", y_edges)):
        for k in range(0, len(gs), 6):
            lines.append(f"SPC1,1,{comp}," + ",".join(str(g) for g in gs[k:k + 6]))
    lines.append(extra)
    lines.append("ENDDATA")
    path.write_text("\n".join(x for x in lines if x) + "\n")
    return path


def _ss_closed_form(a=0.6, b=0.4, h=0.004, n=4):
    d = E * h**3 / (12 * (1 - NU**2))
    om = sorted(math.pi**2 * ((m / a) ** 2 + (k / b) ** 2) * math.sqrt(d / (RHO * h))
                for m in range(1, 6) for k in range(1, 6))
    return np.array(om[:n]) / (2 * math.pi)


@pytest.mark.parametrize("element,units", [("CQUAD4", "SI"), ("CQUAD4", "MM-T-S"),
                                           ("CTRIA3", "SI")])
def test_simply_supported_plate_deck_against_closed_form(tmp_path, element, units):
    from flutter_sim.structure.bdf import read_fin_deck
    from flutter_sim.structure.modes import natural_frequencies_hz

    deck = read_fin_deck(_ss_plate_deck(tmp_path / "plate.bdf", element=element, units=units))
    assert deck.fin.pitch_index is None and deck.fin.support_kind == "clamped"
    assert deck.fin.total_mass == pytest.approx(RHO * 0.004 * 0.6 * 0.4, rel=1e-9)
    f = natural_frequencies_hz(deck.fin, n_modes=4)
    ref = _ss_closed_form()
    # Kirchhoff closed form; the Mindlin plate (a/h = 100) sits a little below it
    assert np.all(np.abs(f / ref - 1) < 0.01), (f, ref)


def test_default_fin_round_trip(tmp_path):
    from flutter_sim.analysis.flutter import linear_flutter
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import natural_frequencies_hz
    from flutter_sim.structure.nastran import bdf_module
    from flutter_sim.system import build_aeroelastic_model

    out = tmp_path / "fin.bdf"
    assert main(["bdf", "export", "--out", str(out)]) == 0
    # pyNastran reads the deck back, with every card of a SOL 145 run
    model = bdf_module().read_bdf(str(out), debug=None)
    counts = model.card_count
    for card in ("GRID", "CQUAD8", "PSHELL", "MAT1", "RBE2", "CELAS2", "CAERO1", "PAERO1",
                 "SPLINE1", "SET1", "AERO", "MKAERO1", "FLFACT", "FLUTTER", "EIGRL"):
        assert counts.get(card, 0) >= 1, card
    assert counts["CQUAD8"] == 16 and model.sol == 145
    cfg_path = tmp_path / "fin_bdf.yaml"
    assert main(["bdf", "config", "--bdf", str(out), "--out", str(cfg_path)]) == 0
    plate = load_fin_config()
    deck_cfg = load_fin_config(cfg_path)
    assert deck_cfg.structure_source == "bdf" and deck_cfg.planform == plate.planform
    f0 = natural_frequencies_hz(build_fin_model(plate))
    f1 = natural_frequencies_hz(build_fin_model(deck_cfg))
    assert np.all(np.abs(f1 / f0 - 1) < 1e-6), (f0, f1)
    speeds = np.arange(60.0, 180.0, 2.5)
    r0 = linear_flutter(build_aeroelastic_model(plate, "fm", cache_dir=tmp_path / "c0"), "pk",
                        airspeeds=speeds)
    r1 = linear_flutter(build_aeroelastic_model(deck_cfg, "fm", cache_dir=tmp_path / "c1"), "pk",
                        airspeeds=speeds)
    assert r0.found and r1.found
    assert abs(r1.speed_m_s / r0.speed_m_s - 1) < 1e-4, (r0.speed_m_s, r1.speed_m_s)


def _table_config(tmp_path, table: Path) -> Path:
    d = config_to_mapping(load_fin_config())
    for k in ("thickness", "material", "mesh"):
        d.pop(k)
    d["structure"] = {"source": "mode_table", "path": table.name}
    p = tmp_path / "table_fin.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_imported_modes_give_the_fins_flutter(tmp_path):
    from flutter_sim.analysis.flutter import linear_flutter
    from flutter_sim.structure.imported_modes import read_mode_table
    from flutter_sim.system import build_aeroelastic_model

    table = tmp_path / "modes.csv"
    assert main(["bdf", "modes-table", "--out", str(table)]) == 0
    native = build_aeroelastic_model(load_fin_config(), "direct", cache_dir=tmp_path / "c0")
    t = read_mode_table(table)
    assert t.n_modes == 6 and t.pitch_rad is not None and len(t.point_ids) == 65
    imported_cfg = load_fin_config(_table_config(tmp_path, table))
    imported = build_aeroelastic_model(imported_cfg, "direct", cache_dir=tmp_path / "c1")
    assert np.allclose(imported.basis.frequencies_hz, native.basis.frequencies_hz, rtol=1e-9)
    speeds = np.arange(60.0, 180.0, 2.5)
    for method in ("pk", "vg", "eig"):
        r0 = linear_flutter(native, method, airspeeds=speeds)
        r1 = linear_flutter(imported, method, airspeeds=speeds)
        assert r0.found and r1.found
        # the spline through the 65 nodes stands in for the element shape functions
        assert abs(r1.speed_m_s / r0.speed_m_s - 1) < 1e-3, (method, r0.speed_m_s, r1.speed_m_s)
        assert abs(r1.frequency_hz / r0.frequency_hz - 1) < 1e-3, method
    # the 6-DOF form carries the same deflections (and R1, R2 as the slopes)
    t6 = tmp_path / "modes6.csv"
    assert main(["bdf", "modes-table", "--out", str(t6), "--dofs", "6dof"]) == 0
    m6 = read_mode_table(t6)
    assert np.allclose(m6.t3, t.t3, rtol=0, atol=1e-15) and m6.rotations.shape == (65, 6, 2)


def _bad(tmp_path, capsys, text: str, name="bad.bdf"):
    p = tmp_path / name
    p.write_text(text)
    rc = main(["bdf", "check", str(p)])
    err = capsys.readouterr().err
    return rc, err, p


_GOOD_HEAD = "$ UNITS: SI\nBEGIN BULK\n"
_GOOD = ("GRID,1,,0.0,0.0,0.0\nGRID,2,,1.0,0.0,0.0\nGRID,3,,1.0,1.0,0.0\nGRID,4,,0.0,1.0,0.0\n"
         "CQUAD4,10,1,1,2,3,4\nPSHELL,1,1,0.01,1,,1\nMAT1,1,7.0e10,,0.3,2700.0\n"
         "SPC1,1,345,1,2\n")


def test_bad_decks_exit_2_naming_card_and_line(tmp_path, capsys):
    rc, err, p = _bad(tmp_path, capsys, _GOOD_HEAD + _GOOD + "CBAR,20,2,1,2,0.0,0.0,1.0\n")
    assert rc == 2 and f"{p}:11: card CBAR is not supported" in err, err
    rc, err, p = _bad(tmp_path, capsys, _GOOD_HEAD + _GOOD.replace("CQUAD4,10,1,", "CQUAD4,10,7,"))
    assert rc == 2 and f"{p}:7: CQUAD4 10: property 7 is not in the deck" in err, err
    rc, err, p = _bad(tmp_path, capsys, _GOOD_HEAD + _GOOD.replace("GRID,3,,1.0,1.0,0.0",
                                                                   "GRID,3,,1.0,1.0,0.01"))
    assert rc == 2 and f"{p}:5: GRID 3: z = 0.01 m" in err and "off the fin's plane" in err, err
    rc, err, p = _bad(tmp_path, capsys, "BEGIN BULK\n" + _GOOD)
    assert rc == 2 and "states no units" in err and "$ UNITS: SI" in err, err
    rc, err, p = _bad(tmp_path, capsys, _GOOD_HEAD + _GOOD.replace("PSHELL,1,1,0.01,1,,1",
                                                                   "PSHELL,1,1,0.01,5,,1"))
    assert rc == 2 and f"{p}:8: PSHELL 1: material 5 is not in the deck" in err, err
    # the good deck itself reads (a 1 m square clamped on one edge)
    rc, err, p = _bad(tmp_path, capsys, _GOOD_HEAD + _GOOD)
    assert rc == 0, err


def test_bad_mode_table_and_config_exit_2(tmp_path, capsys):
    table = tmp_path / "modes.csv"
    assert main(["bdf", "modes-table", "--out", str(table)]) == 0
    text = table.read_text()
    table.write_text(text.replace("# units: SI (m, rad, Hz, kg)\n", ""))
    cfg = _table_config(tmp_path, table)
    rc = main(["flutter", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert rc == 2 and "units 'not stated'" in err, err
    table.write_text(text)
    d = yaml.safe_load(cfg.read_text())
    d["support"]["kind"] = "clamped"
    cfg.write_text(yaml.safe_dump(d))
    rc = main(["flutter", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert rc == 2 and "support.kind" in err and "pitch_rad" in err, err
    d["material"] = {"density_kg_m3": 1.0}
    cfg.write_text(yaml.safe_dump(d))
    rc = main(["flutter", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert rc == 2 and "material: does not apply with structure.source 'mode_table'" in err, err


@pytest.mark.parametrize("changes", [
    {"support.kind": "segment"},
    {"support.kind": "clamped"},
    {"material": {"kind": "orthotropic", "e1_pa": 3.1511e+9, "e2_pa": 0.4162e+9,
                  "g12_pa": 0.4392e+9, "g13_pa": 0.3e+9, "g23_pa": 0.2e+9, "nu12": 0.31,
                  "axis_angle_deg": 46.85, "density_kg_m3": 381.98}},
], ids=["segment-RBE2", "clamped-SPC1", "MAT8-CORD2R"])
def test_round_trip_of_other_fins(tmp_path, changes):
    """Segment support (RBE2 with several dependents), clamped root (SPC1 345) and an
    orthotropic lamina at an angle (MAT8 with a CORD2R as MCID): the deck gives the plate's
    frequencies within 1e-6."""
    from flutter_sim.structure.bdf import read_fin_deck, write_fin_deck
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import natural_frequencies_hz

    cfg = load_fin_config().replace(**changes)
    fin = build_fin_model(cfg)
    deck = read_fin_deck(write_fin_deck(cfg, tmp_path / "fin.bdf"))
    assert deck.fin.support_kind == fin.support_kind
    assert deck.fin.total_mass == pytest.approx(fin.total_mass, rel=1e-9)
    f0 = natural_frequencies_hz(fin)
    f1 = natural_frequencies_hz(deck.fin, k_alpha=fin.k_alpha if fin.pitch_index is not None
                                else 0.0)
    assert np.all(np.abs(f1 / f0 - 1) < 1e-6), (f0, f1)


def test_pcomp_nsm_and_conm2(tmp_path):
    """A PCOMP of two MAT1 plies of half the thickness is the PSHELL plate (same D, shear,
    density); PSHELL NSM and a CONM2 add their mass: total mass rho h A + nsm A + m."""
    from flutter_sim.structure.bdf import read_fin_deck
    from flutter_sim.structure.modes import natural_frequencies_hz

    base = read_fin_deck(_ss_plate_deck(tmp_path / "a.bdf"))
    text = (tmp_path / "a.bdf").read_text()
    lam = text.replace("PSHELL,1,1,0.004,1,,1", "PCOMP,1\n,1,0.002,0.0,,1,0.002,0.0")
    (tmp_path / "b.bdf").write_text(lam)
    comp = read_fin_deck(tmp_path / "b.bdf")
    fa, fb = natural_frequencies_hz(base.fin, n_modes=4), natural_frequencies_hz(comp.fin, n_modes=4)
    assert np.allclose(fb, fa, rtol=1e-9)
    heavy = text.replace("PSHELL,1,1,0.004,1,,1", "PSHELL,1,1,0.004,1,,1,,1.5").replace(
        "ENDDATA", "CONM2,500,50,,0.25\nENDDATA")
    (tmp_path / "c.bdf").write_text(heavy)
    m = read_fin_deck(tmp_path / "c.bdf").fin.total_mass
    assert m == pytest.approx(RHO * 0.004 * 0.24 + 1.5 * 0.24 + 0.25, rel=1e-9)


def test_imported_modes_simulate_like_the_fin(tmp_path):
    """Time simulation with root freeplay: the default fin's own direct basis and the same modes
    imported from the table, from rest under a held hinge moment of 0.3 N m at 120 m/s (gap
    0.05 deg): the pitch histories agree within 1 % of their peak (the spline moves flutter by
    0.05 %)."""
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator
    from flutter_sim.system import build_aeroelastic_model

    table = tmp_path / "modes.csv"
    assert main(["bdf", "modes-table", "--out", str(table)]) == 0
    runs = []
    for cfg in (load_fin_config(), load_fin_config(_table_config(tmp_path, table))):
        model = build_aeroelastic_model(cfg, "direct", cache_dir=tmp_path / "c")
        sim = Simulator(model, FlightCondition(120.0, 1.225), Freeplay(120.0, np.deg2rad(0.05)),
                        2000.0, 0.0, None, 0.5)
        sim.set_hinge_disturbance(0.3)
        runs.append(sim.advance(800).pitch_rad)
    peak = np.max(np.abs(runs[0]))
    assert peak > np.deg2rad(0.05)  # through the gap onto the spring
    assert np.max(np.abs(runs[1] - runs[0])) < 0.01 * peak


def test_agard445_on_the_gvt_mode_table():
    """config/agard445_6_gvt.yaml (the plate's mode shapes with Yates's measured 9.60, 38.10,
    50.70, 98.50 Hz, through the mode table and the spline) at M = 0.499: the same p-k flutter
    point as the measured frequencies put directly on the plate's own shapes and GAF (within
    0.5 %: the spline's share), the flutter speed within 2 % of the measured 172.5 m/s (Yates
    1987), and a frequency ratio above the plate's: its reference (first torsion) falls from the
    plate's 39.8 Hz to 38.10 Hz while the bending-torsion flutter frequency falls less."""
    from flutter_sim.analysis.agard445 import EXPERIMENT, MEASURED_FREQUENCIES_HZ
    from flutter_sim.analysis.flutter import linear_flutter, pk_flutter
    from flutter_sim.system import build_aeroelastic_model

    repo = Path(__file__).resolve().parents[1]
    p = EXPERIMENT[0]
    speeds = np.arange(50.0, 700.0, 2.5)
    plate_cfg = load_fin_config(repo / "config" / "agard445_6.yaml").replace(**{"aero.mach": p.mach})
    gvt_cfg = load_fin_config(repo / "config" / "agard445_6_gvt.yaml").replace(
        **{"aero.mach": p.mach})
    plate = build_aeroelastic_model(plate_cfg, "direct")
    gvt = build_aeroelastic_model(gvt_cfg, "direct")
    assert np.allclose(gvt.basis.frequencies_hz, MEASURED_FREQUENCIES_HZ, rtol=1e-12)
    m = np.asarray(plate.basis.generalized_mass)
    k = np.diag(np.diag(m) * (2 * np.pi * np.array(MEASURED_FREQUENCIES_HZ)) ** 2)
    g = plate.gaf
    direct = pk_flutter(m, k, g.reduced_frequencies, g.matrices, g.reference_half_chord_m,
                        p.density_kg_m3, airspeeds=speeds)
    r = linear_flutter(gvt, "pk", air_density_kg_m3=p.density_kg_m3, airspeeds=speeds)
    rp = linear_flutter(plate, "pk", air_density_kg_m3=p.density_kg_m3, airspeeds=speeds)
    assert abs(r.speed_m_s / direct.speed_m_s - 1) < 0.005, (r.speed_m_s, direct.speed_m_s)
    assert abs(r.frequency_hz / direct.frequency_hz - 1) < 0.005
    assert abs(r.speed_m_s / p.speed_m_s - 1) < 0.02, r.speed_m_s
    ratio_gvt = r.frequency_hz / MEASURED_FREQUENCIES_HZ[1]
    ratio_plate = rp.frequency_hz / plate.basis.frequencies_hz[1]
    assert ratio_gvt > ratio_plate
    assert rp.frequency_hz / r.frequency_hz < plate.basis.frequencies_hz[1] / MEASURED_FREQUENCIES_HZ[1]
