"""``flutter-sim modes [--config F] [--k-alpha X] [--basis direct|nominal|fm] [--modes N]
[--json] [--plot FILE.png]``: natural frequencies of the fin beside the paper's Table 1."""

from __future__ import annotations

import argparse
import json

from flutter_sim.cli import options

#: Lee & Kim (1995) Table 1 [Hz], 4x4 mesh: (basis, k_alpha [N m/rad]) -> modes 1..6
PAPER_TABLE1 = {
    ("direct", 120.0): (77.0538, 131.9821, 391.6683, 450.1578, 700.9876, 957.5791),
    ("direct", 0.0): (0.0, 100.8044, 391.0574, 434.0840, 700.4392, 949.0727),
    ("fm", 120.0): (77.0538, 132.1264, 391.6763, 450.5857, 700.9638, 2745.346),
}
_COLUMN_NAMES = {("direct", 120.0): "direct, k_alpha = 120", ("direct", 0.0): "direct, k_alpha = 0",
                 ("fm", 120.0): "FM"}


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("modes", help="natural frequencies and mode shapes of the fin",
                              description=__doc__)
    options.add_config(p)
    p.add_argument("--k-alpha", type=float, metavar="X", dest="k_alpha",
                   help="hinge spring of the basic case [N m/rad] (default: hinge.k_alpha_nm_per_rad)")
    p.add_argument("--basis", choices=("direct", "nominal", "fm"), default="direct",
                   help="direct: modes of the k_alpha model; nominal: of the k_alpha = 0 model; "
                        "fm: fictitious-mass modes transformed to the basic case (default direct)")
    options.add_modes(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--plot", metavar="FILE.png", help="draw the first six mode shapes")
    return p


def paper_column(basis: str, k_alpha: float, cfg) -> tuple[float, ...] | None:
    """Table 1's column for this case, or None when the paper has none (other k_alpha, mesh,
    or support; a deck's fin)."""
    if cfg.mesh is None:
        return None
    if (cfg.mesh.chordwise_elements, cfg.mesh.spanwise_elements) != (4, 4):
        return None
    if cfg.support.kind != "point":
        return None
    if (cfg.mesh.spanwise_grading, cfg.mesh.chordwise_grading) != (1.0, 1.0):
        return None  # Table 1 belongs to the uniform mesh
    return PAPER_TABLE1.get((basis, float(k_alpha)))


def run(args) -> int:
    from flutter_sim.config import load_fin_config
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import modal_basis

    cfg = load_fin_config(args.config)
    if args.k_alpha is not None and not args.k_alpha >= 0.0:
        raise ValueError(f"--k-alpha {args.k_alpha!r}: must be >= 0")
    if args.modes is not None and args.modes < 1:
        raise ValueError(f"--modes {args.modes!r}: must be >= 1")
    fin = build_fin_model(cfg)
    k_alpha = cfg.hinge.k_alpha_nm_per_rad if args.k_alpha is None else args.k_alpha
    if fin.pitch_index is None:
        k_alpha = 0.0
    n_modes = cfg.modes.count if args.modes is None else args.modes
    basis = modal_basis(fin, args.basis, n_modes, k_alpha=k_alpha)
    freqs = [float(f) for f in basis.frequencies_hz]
    paper = paper_column(args.basis, k_alpha, cfg)

    figure = None
    if args.plot:
        from flutter_sim.plots.modes import plot_mode_shapes

        shown = basis if basis.n_modes >= 6 else modal_basis(
            fin, args.basis, min(6, fin.n_reduced), k_alpha=k_alpha)
        figure = str(plot_mode_shapes(fin, shown, args.plot))

    if args.json:
        out = {
            "basis": args.basis,
            "k_alpha": float(k_alpha),
            "frequencies_hz": freqs,
            "source_frequencies_hz": [float(f) for f in basis.source_frequencies_hz],
            "mesh": ([cfg.mesh.chordwise_elements, cfg.mesh.spanwise_elements]
                     if cfg.mesh is not None else None),
            "support": cfg.support.kind,
            "dof": {"full": fin.n_full, "reduced": fin.n_reduced},
            "fin_mass_kg": fin.total_mass,
            "paper_table1_hz": list(paper) if paper is not None else None,
        }
        if args.basis == "fm":
            out["fictitious_inertia_kg_m2"] = basis.fictitious_inertia
        if figure:
            out["plot"] = figure
        print(json.dumps(out, indent=2))
        return 0

    mesh = (f"{cfg.mesh.chordwise_elements}x{cfg.mesh.spanwise_elements} mesh" if cfg.mesh
            is not None else f"deck {cfg.structure.path} ({len(fin.elements)} elements)")
    print(f"fin modes: basis {args.basis}, k_alpha = {k_alpha:g} N m/rad, {mesh}, "
          f"{cfg.support.kind} support, {fin.n_reduced} DOF, mass {1e3 * fin.total_mass:.1f} g")
    if paper is None:
        print(f"{'mode':>4} {'f Hz':>12}")
        for i, f in enumerate(freqs, 1):
            print(f"{i:4d} {f:12.4f}")
    else:
        print(f"{'mode':>4} {'f Hz':>12} {'Table 1 Hz':>12} {'diff %':>8}   "
              f"(Lee & Kim 1995, {_COLUMN_NAMES[(args.basis, float(k_alpha))]})")
        for i, f in enumerate(freqs, 1):
            if i <= len(paper):
                ref = paper[i - 1]
                diff = f"{100.0 * (f / ref - 1.0):8.3f}" if ref != 0.0 else f"{'-':>8}"
                print(f"{i:4d} {f:12.4f} {ref:12.4f} {diff}")
            else:
                print(f"{i:4d} {f:12.4f}")
    if figure:
        print(f"wrote {figure}")
    return 0
