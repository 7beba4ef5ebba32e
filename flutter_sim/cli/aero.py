"""``flutter-sim aero [--config F] [--k LIST] [--basis direct|nominal|fm] [--json]``:
generalized aerodynamic forces Q(k) of the fin (Eq. 7, F = q Q(k) xi) and its steady lift
slope dCL/dalpha [1/rad] (rigid pitch about the hinge, based on the planform area) with the
centre of pressure x_cp [m] (from the root leading edge), and the gust column Q_hg(k)
(F = q Q_hg w_g / U, a vertical gust referred to x_g; aero/gust.py)."""

from __future__ import annotations

import argparse
import json

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("aero", help="DLM aerodynamic forces Q(k), lift slope, centre of pressure",
                              description=__doc__)
    options.add_config(p)
    p.add_argument("--k", metavar="LIST",
                   help="comma-separated reduced frequencies k = omega b / U (default: aero.reduced_frequencies)")
    options.add_basis(p, help="modal basis of Q(k)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--no-cache", action="store_true", dest="no_cache",
                   help="accepted for old scripts: this command computes Q(k) directly and "
                   "reads no cache (the model's chain is cached: flutter-sim rfa)")
    return p


def _parse_k(text: str) -> list[float]:
    try:
        ks = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError as exc:
        raise ValueError(f"--k {text!r}: not a comma-separated list of numbers") from exc
    if not ks or any(not (k >= 0.0) or k != k for k in ks):
        raise ValueError(f"--k {text!r}: needs reduced frequencies >= 0")
    return ks


def run(args) -> int:
    import numpy as np

    from flutter_sim.aero import dlm
    from flutter_sim.aero.gaf import generalized_aerodynamic_forces
    from flutter_sim.aero.lattice import lattice_from_config
    from flutter_sim.config import load_fin_config
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import modal_basis

    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    # a matched-Mach config: the table at its lowest Mach number (Mach 0 by default)
    aero = cfg.aero.at_mach(cfg.aero.mach_table[0]) if cfg.aero.matched else cfg.aero
    ks = _parse_k(args.k) if args.k else list(aero.reduced_frequencies)
    lat = lattice_from_config(cfg.planform, aero)
    loads = dlm.steady_incidence_loads(lat, dlm.pressure_influence_from_config(lat, aero, [0.0])[0])
    fin = build_fin_model(cfg)
    basis = modal_basis(fin, args.basis, cfg.modes.count)
    gaf = generalized_aerodynamic_forces(fin, basis, aero, reduced_frequencies=ks)
    out = {
        "basis": args.basis, "n_modes": basis.n_modes, "boxes": lat.size,
        "reflection_plane": cfg.aero.reflection_plane, "mach": aero.mach,
        "kernel": cfg.aero.kernel, "reference_half_chord_m": cfg.aero.reference_half_chord_m,
        "planform_area_m2": lat.total_area,
        "lift_slope_per_rad": loads["lift_slope_per_rad"], "x_cp_m": loads["x_cp_m"],
        "y_cp_m": loads["y_cp_m"], "hinge_x_m": fin.hinge_x,
        "reduced_frequencies": [float(k) for k in gaf.reduced_frequencies],
        "Q_real": gaf.matrices.real.tolist(), "Q_imag": gaf.matrices.imag.tolist(),
        "gust_reference_x_m": gaf.gust_reference_x_m,
        "Q_gust_real": gaf.gust.real.tolist(), "Q_gust_imag": gaf.gust.imag.tolist(),
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"fin aerodynamics: {lat.size} DLM boxes ({cfg.aero.chordwise_boxes} x {cfg.aero.spanwise_boxes}), "
          f"M = {aero.mach}, kernel {cfg.aero.kernel}, reflection plane "
          f"{'on' if cfg.aero.reflection_plane else 'off'}")
    print(f"steady lift slope dCL/dalpha = {loads['lift_slope_per_rad']:.4f} /rad "
          f"(S = {lat.total_area:.5f} m^2)")
    print(f"centre of pressure x_cp = {loads['x_cp_m']:.5f} m, y_cp = {loads['y_cp_m']:.5f} m "
          f"(hinge at x = {fin.hinge_x:.4f} m)")
    np.set_printoptions(precision=4, suppress=True, linewidth=160)
    for k, q in zip(gaf.reduced_frequencies, gaf.matrices):
        print(f"\nQ(k = {k:g}), {args.basis} basis, F = q Q xi:")
        print(q)
    print(f"\ngust column Q_hg(k), F = q Q_hg w_g / U, gust referred to x_g = "
          f"{gaf.gust_reference_x_m:g} m (one row per k, one column per mode):")
    for k, g in zip(gaf.reduced_frequencies, gaf.gust):
        print(f"k = {k:<6g}", g)
    return 0
