"""``flutter-sim flutter [--config F] [--method vg|pk|eig] [--basis fm|direct|nominal]
[--mach M] [--density RHO] [--modes N] [--matched [--speed-of-sound A]] [--json] [--plot F.png]``:
the linear flutter point of the fin beside the paper's Table 2 (V-g 140.5 m/s, 113.6 Hz,
k = 0.397); with the config's ``references``, the flutter speed index and frequency ratio too
(flutter_sim/analysis/speed_index.py). ``--matched``: the flutter point at the Mach number of its own
speed, M = U_f / a, from the config's Mach tables (aero.mach_table), with the Mach-0 point
beside it.

``flutter-sim flutter --at U [--density RHO] [--damping ZETA] [--json]``: the linear truth at
one condition (flutter_sim.analysis.flutter.ground_truth), the same numbers the node's ground_truth topic
carries: frequency and damping ratio of each aeroelastic mode outside the freeplay gap (with
k_alpha) and inside it (k_alpha = 0), the state-space flutter point and the margin U_f - U."""

from __future__ import annotations

import argparse
import json
import math

from flutter_sim.cli import options

#: Lee & Kim (1995) Table 2
PAPER_TABLE2 = {"vg": {"speed_m_s": 140.5, "frequency_hz": 113.6, "reduced_frequency": 0.397},
                "time_direct": {"speed_m_s": 141.0, "frequency_hz": 114.0},
                "time_fm": {"speed_m_s": 141.0, "frequency_hz": 114.0},
                "time_nominal": {"speed_m_s": 168.0}}


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("flutter", help="linear flutter speed (V-g, p-k, state-space poles)",
                              description=__doc__)
    options.add_config(p)
    p.add_argument("--method", choices=("vg", "pk", "eig"), default="vg",
                   help="vg: k-method V-g; pk: p-k with mode tracking; eig: poles of the Eq. (18) "
                        "state space (default vg)")
    options.add_basis(p, help="modal basis of the model")
    options.add_density(p)
    options.add_mach(p)
    options.add_modes(p)
    p.add_argument("--speed-min", type=float, default=2.5, metavar="U",
                   help="bottom of the airspeed scan of pk and eig [m/s] (default 2.5); raise it "
                        "when the modes' reduced frequencies at low speed exceed the tabulated k")
    options.add_speed_max(p, 400.0, "pk and eig")
    p.add_argument("--matched", action="store_true",
                   help="iterate to the matched-Mach flutter point M = U_f / a (Mach tables of "
                        "aero.mach_table, Roger fits interpolated between them)")
    p.add_argument("--speed-of-sound", type=float, default=None, metavar="A", dest="speed_of_sound",
                   help="a [m/s] for --matched (default aero.speed_of_sound_m_s)")
    p.add_argument("--at", type=float, metavar="U",
                   help="the modes and flutter margin at airspeed U [m/s] instead (state-space "
                        "poles; ignores --method and --plot)")
    p.add_argument("--damping", type=float, metavar="ZETA",
                   help="modal damping ratio for --at (default: the config's)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="F.png", help="V-g/V-f diagram (vg, pk) or root locus (eig)")
    return p


def run(args) -> int:
    import numpy as np

    from flutter_sim.config import load_fin_config
    from flutter_sim.analysis.flutter import linear_flutter
    from flutter_sim.system import build_aeroelastic_model

    if not (math.isfinite(args.density) and args.density > 0.0):
        raise ValueError(f"--density {args.density!r}: must be > 0")
    if args.modes is not None and args.modes < 1:
        raise ValueError(f"--modes {args.modes!r}: must be >= 1")
    if not (math.isfinite(args.speed_max) and args.speed_max > 10.0):
        raise ValueError(f"--speed-max {args.speed_max!r}: must be > 10 m/s")
    cfg = options.config_at_mach(load_fin_config(args.config), args.mach)
    if args.speed_of_sound is not None and not (math.isfinite(args.speed_of_sound)
                                                and args.speed_of_sound > 0.0):
        raise ValueError(f"--speed-of-sound {args.speed_of_sound!r}: must be > 0 m/s")
    args.basis = basis = options.resolve_basis(args, cfg)
    if args.matched:
        if args.mach is not None:
            raise ValueError("--matched and --mach exclude each other")
        if args.at is not None:
            raise ValueError("--matched and --at exclude each other")
        return _matched(args, cfg, build_aeroelastic_model)
    model = build_aeroelastic_model(cfg, basis, n_modes=args.modes)
    if args.at is not None:
        return _run_at(args, model, np)
    solver_options = {}
    if args.method in ("pk", "eig"):
        # 2.5 m/s steps; the crossing is refined (pk: Brent to 1e-3 m/s, eig: bisection to 0.01)
        if not (math.isfinite(args.speed_min) and 0.0 < args.speed_min < args.speed_max):
            raise ValueError(f"--speed-min {args.speed_min!r}: must be > 0 and below --speed-max")
        solver_options["airspeeds"] = np.arange(args.speed_min, args.speed_max + 1e-9, 2.5)
    result = linear_flutter(model, args.method, air_density_kg_m3=args.density, **solver_options)
    figure = None
    if args.plot:
        from flutter_sim.plots.flutter import plot_flutter

        figure = str(plot_flutter(result, args.plot))
    out = result.to_dict()
    out.update(basis=basis, modes=int(model.n_modes), mach=float(cfg.aero.mach))
    if cfg.references is not None:
        from flutter_sim.analysis.speed_index import reduced_flutter_results

        out.update(reduced_flutter_results(cfg.references, cfg.planform, model.fin.total_mass,
                                           model.basis.frequencies_hz, result.speed_m_s,
                                           result.frequency_hz, args.density))
    else:
        out["paper_table2"] = PAPER_TABLE2
    if figure:
        out["plot"] = figure
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    if not result.found:
        print(f"no flutter found ({args.method}, basis {basis}) up to the scanned speed")
        return 0
    paper = cfg.references is None
    print(f"linear flutter ({args.method}, basis {basis}, {model.n_modes} modes, "
          f"M = {cfg.aero.mach:g}, rho = {args.density:g} kg/m^3)")
    print(f"  speed      {result.speed_m_s:9.2f} m/s" + ("   (paper V-g 140.5, time 141.0)" * paper))
    print(f"  frequency  {result.frequency_hz:9.2f} Hz" + ("    (paper V-g 113.6, time 114.0)" * paper))
    print(f"  k = wb/U   {result.reduced_frequency:9.4f}" + ("       (paper V-g 0.397)" * paper))
    if not paper:
        print(f"  FSI        {out['flutter_speed_index']:9.4f}       U_f / (b_s omega_alpha sqrt(mu)), "
              f"mu = {out['mass_ratio']:.3f}")
        print(f"  w_f / w_a  {out['frequency_ratio']:9.4f}")
    if figure:
        print(f"  plot: {figure}")
    return 0


def _scan(args):
    import numpy as np

    return {} if args.method == "vg" else {"airspeeds": np.arange(2.5, args.speed_max + 1e-9, 2.5)}


def _matched(args, cfg, build_aeroelastic_model) -> int:
    from flutter_sim.analysis.flutter import linear_flutter, matched_flutter

    if not cfg.aero.matched:
        cfg = cfg.replace(**{"aero.mach": "matched"})
    if args.speed_of_sound is not None:
        cfg = cfg.replace(**{"aero.speed_of_sound_m_s": args.speed_of_sound})
    model = build_aeroelastic_model(cfg, args.basis, n_modes=args.modes)
    m0 = model.at_mach(0.0) if model.mach_table.machs[0] == 0.0 else None
    r = matched_flutter(model, args.method, args.density, **_scan(args))
    out = r.to_dict()
    out.update(basis=args.basis, modes=int(model.n_modes), mach_table=list(cfg.aero.mach_table))
    if m0 is not None:
        zero = linear_flutter(m0, args.method, args.density, gaf=m0.gaf, **_scan(args))
        out["mach0"] = zero.to_dict()
        out["speed_shift_from_mach0"] = r.result.speed_m_s / zero.speed_m_s - 1.0
        out["frequency_shift_from_mach0"] = r.result.frequency_hz / zero.frequency_hz - 1.0
    if args.plot:
        from flutter_sim.plots.flutter import plot_flutter

        out["plot"] = str(plot_flutter(r.result, args.plot))
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    res = r.result
    print(f"matched-Mach flutter ({args.method}, basis {args.basis}, a = {r.speed_of_sound_m_s:g} m/s, "
          f"rho = {args.density:g} kg/m^3, Mach tables {list(cfg.aero.mach_table)})")
    print(f"  speed      {res.speed_m_s:9.2f} m/s   at M = {r.mach:.4f} ({r.iterations} iterations)")
    print(f"  frequency  {res.frequency_hz:9.2f} Hz")
    if m0 is not None:
        print(f"  Mach 0     {out['mach0']['speed_m_s']:9.2f} m/s, {out['mach0']['frequency_hz']:.2f} Hz: "
              f"shift {100 * out['speed_shift_from_mach0']:+.2f} % in speed, "
              f"{100 * out['frequency_shift_from_mach0']:+.2f} % in frequency")
    if args.plot:
        print(f"  plot: {out['plot']}")
    return 0


def _run_at(args, model, np) -> int:
    from flutter_sim.analysis.flutter import ground_truth

    if not (math.isfinite(args.at) and 0.0 <= args.at <= args.speed_max):
        raise ValueError(f"--at {args.at!r}: must be in [0, --speed-max {args.speed_max:g}] m/s")
    zeta = model.modal_damping_ratio if args.damping is None else args.damping
    if not (math.isfinite(zeta) and 0.0 <= zeta < 1.0):
        raise ValueError(f"--damping {args.damping!r}: must be in [0, 1)")
    truth = ground_truth(model, args.at, args.density, zeta,
                         airspeeds=np.arange(2.5, args.speed_max + 1e-9, 2.5))
    out = truth.to_dict()
    out.update(basis=args.basis, modes=int(model.n_modes))
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"linear modes at U = {args.at:g} m/s, rho = {args.density:g} kg/m^3, zeta = {zeta:g} "
          f"(basis {args.basis}, state-space poles)")
    print("  mode   outside the gap (k_alpha)     inside the gap (k_alpha = 0)")
    for i, (c, o) in enumerate(zip(truth.modes_gap_closed, truth.modes_gap_open), start=1):
        mark = "  <- flutter mode" if i - 1 == truth.flutter_mode else ""
        print(f"  {i:4d}   {c.frequency_hz:9.2f} Hz  zeta {c.damping_ratio:+.5f}   "
              f"{o.frequency_hz:9.2f} Hz  zeta {o.damping_ratio:+.5f}{mark}")
    if math.isfinite(truth.flutter_speed_m_s):
        print(f"  flutter {truth.flutter_speed_m_s:.2f} m/s at {truth.flutter_frequency_hz:.2f} Hz; "
              f"margin U_f - U = {truth.margin_m_s:+.2f} m/s")
    else:
        print(f"  no flutter up to {args.speed_max:g} m/s")
    return 0
