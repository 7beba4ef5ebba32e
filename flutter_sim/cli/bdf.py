"""``flutter-sim bdf``: Nastran decks and mode tables (docs/nastran.md).

    flutter-sim bdf export --config F --out fin.bdf [--speeds 5:150:5]
        the fin as a SOL 145 deck (structure, CAERO1/PAERO1, SPLINE1/SET1, MKAERO1, FLFACT,
        FLUTTER, EIGRL), SI units
    flutter-sim bdf check DECK
        read a deck as the fin model does: support, mass, first frequencies
    flutter-sim bdf config --bdf DECK --base F --out G.yaml [--planform caero1|structure]
        a fin config naming the deck (structure.source bdf), the other sections from F
    flutter-sim bdf modes-table --config F --out T.csv [--dofs t3|6dof] [--frequencies-hz a,b,..]
        the fin's direct-basis modes as a mode table at its FE nodes (optionally with other
        frequencies, e.g. a GVT's)
Bad decks and tables exit 2 with the file, line and card.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("bdf", help="Nastran decks in and out, mode tables",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="bdf_command", metavar="ACTION")
    sub.required = True
    e = sub.add_parser("export", help="write the fin as a SOL 145 deck")
    options.add_config(e)
    e.add_argument("--out", required=True, metavar="fin.bdf")
    e.add_argument("--speeds", default="5:150:5", metavar="LO:HI:STEP",
                   help="FLFACT velocities [m/s] (default 5:150:5)")
    e.add_argument("--density", type=float, default=1.225, help="AERO RHOREF [kg/m^3]")
    c = sub.add_parser("check", help="read a deck as the fin model does")
    c.add_argument("deck")
    c.add_argument("--modes", type=int, default=6)
    g = sub.add_parser("config", help="a fin config naming a deck")
    g.add_argument("--bdf", required=True, metavar="DECK")
    options.add_config(g)
    g.add_argument("--out", required=True, metavar="G.yaml")
    g.add_argument("--planform", choices=("caero1", "structure"), default="caero1",
                   help="the lattice planform: the deck's CAERO1 (default) or the structure's "
                        "root and tip edges")
    t = sub.add_parser("modes-table", help="write the fin's modes as a mode table")
    options.add_config(t)
    t.add_argument("--out", required=True, metavar="T.csv")
    t.add_argument("--dofs", choices=("t3", "6dof"), default="t3")
    t.add_argument("--frequencies-hz", metavar="F1,F2,..",
                   help="frequencies written instead of the model's (as many as modes.count)")
    return p


def _speeds(text: str):
    import numpy as np

    try:
        lo, hi, step = (float(v) for v in text.split(":"))
    except ValueError:
        raise ValueError(f"--speeds {text!r}: expected LO:HI:STEP in m/s") from None
    if not (0 < lo < hi and step > 0):
        raise ValueError(f"--speeds {text!r}: needs 0 < LO < HI and STEP > 0")
    return np.arange(lo, hi + 1e-9 * hi, step)


def run(args) -> int:
    from flutter_sim.config import load_fin_config

    if args.bdf_command == "export":
        from flutter_sim.structure.bdf import write_fin_deck

        if not args.density > 0:
            raise ValueError(f"--density {args.density!r}: must be > 0")
        cfg = load_fin_config(args.config)
        out = write_fin_deck(cfg, args.out, velocities_m_s=_speeds(args.speeds),
                             air_density_kg_m3=args.density)
        print(f"wrote {out} (SOL 145, SI units)")
        return 0
    if args.bdf_command == "check":
        from flutter_sim.structure.bdf import read_fin_deck
        from flutter_sim.structure.modes import natural_frequencies_hz

        deck = read_fin_deck(args.deck)
        fin = deck.fin
        n = min(args.modes, fin.n_reduced)
        f = natural_frequencies_hz(fin, k_alpha=fin.k_alpha, n_modes=n)
        print(f"{args.deck}: units {deck.units}, {len(fin.nodes)} nodes, {len(fin.elements)} "
              f"8-node elements, support {fin.support_kind}"
              + (f" (hinge x = {fin.hinge_x:.6g} m, k_alpha = {fin.k_alpha:.6g} N m/rad)"
                 if fin.pitch_index is not None else "")
              + f", mass {fin.total_mass:.6g} kg")
        print("lattice planform: " + (f"CAERO1 {deck.planform}" if deck.planform else
                                      f"none in the deck; the structure's {deck.structure_planform}"))
        print("frequencies [Hz]: " + ", ".join(f"{x:.6g}" for x in f))
        return 0
    if args.bdf_command == "config":
        import yaml

        from flutter_sim.config import config_to_mapping
        from flutter_sim.structure.bdf import read_fin_deck

        deck = read_fin_deck(args.bdf)
        base = load_fin_config(args.config)
        pf = deck.planform if args.planform == "caero1" else deck.structure_planform
        if pf is None:
            raise ValueError(f"--planform caero1: {args.bdf} has no CAERO1; use --planform "
                             f"structure")
        d = config_to_mapping(base)
        for k in ("thickness", "material", "mesh"):
            d.pop(k, None)
        d["planform"] = config_to_mapping(pf)
        fin = deck.fin
        d["support"] = {"kind": "clamped" if fin.pitch_index is None else fin.support_kind,
                        "hinge_x_m": float(fin.hinge_x), "segment_half_width_m": 0.0}
        if deck.hinge_spring_nm_per_rad is not None:
            d["hinge"] = {"k_alpha_nm_per_rad": deck.hinge_spring_nm_per_rad}
        if deck.caero_boxes is not None and args.planform == "caero1":
            d["aero"]["chordwise_boxes"], d["aero"]["spanwise_boxes"] = deck.caero_boxes
        d["structure"] = {"source": "bdf", "path": str(Path(args.bdf).resolve())}
        d.pop("sensors", None)
        tip_le, span = float(pf.tip_leading_edge_x_m), float(pf.span_m)
        d["sensors"] = {"leading_edge": {"x_m": tip_le, "y_m": span},
                        "trailing_edge": {"x_m": tip_le + float(pf.tip_chord_m), "y_m": span}}
        out = Path(args.out)
        out.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
        load_fin_config(out)  # the written config is a valid one
        print(f"wrote {out} (structure.source bdf: {args.bdf}; sensors at the tip edges)")
        return 0
    # modes-table
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.imported_modes import write_mode_table
    from flutter_sim.structure.modes import modal_basis

    cfg = load_fin_config(args.config)
    fin = build_fin_model(cfg)
    basis = modal_basis(fin, "direct", cfg.modes.count)
    freqs = None
    if args.frequencies_hz:
        try:
            freqs = [float(v) for v in args.frequencies_hz.split(",")]
        except ValueError:
            raise ValueError(f"--frequencies-hz {args.frequencies_hz!r}: expected numbers "
                             f"separated by commas") from None
        if len(freqs) != basis.n_modes or min(freqs) <= 0:
            raise ValueError(f"--frequencies-hz: {len(freqs)} values for {basis.n_modes} modes "
                             f"(modes.count); each must be > 0")
    out = write_mode_table(args.out, fin, basis, dofs=args.dofs, frequencies_hz=freqs)
    print(f"wrote {out} ({basis.n_modes} modes at {len(fin.nodes)} points, dofs {args.dofs})")
    return 0
