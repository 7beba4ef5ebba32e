"""``flutter-sim sweep --airspeeds 120:160:2.5 --gap-ratios 0,0.1,...,1 [--alpha0-deg 0.1]
[--duration 1.0] [--max-duration 8.0] [--scheduler ADDR] [--workers N] [--divergence] --out DIR``:
the paper's Fig. 9 regime map (airspeed x gap ratio s/alpha0) or, with --divergence, Fig. 10
(divergent flutter speed against gap ratio, by bisection in airspeed over the --airspeeds span).
Each case runs at least --duration and on until its motion has settled, at most --max-duration
(flutter_sim.analysis.sweep.run_case). Writes CSV, JSON and PNG into DIR. Ranges: start:stop:step, stop
included."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("sweep", help="regime map (Fig. 9) or divergence speeds (Fig. 10)",
                              description=__doc__)
    options.add_config(p)
    options.add_basis(p, help="modal basis of the model")
    p.add_argument("--airspeeds", default="120:160:2.5", metavar="RANGE",
                   help="airspeeds [m/s]: start:stop:step or a comma list (default 120:160:2.5); "
                        "with --divergence, its lowest and highest values bracket the bisection")
    p.add_argument("--gap-ratios", default="0:1:0.1", metavar="LIST",
                   help="gap ratios s/alpha0: comma list or start:stop:step (default 0:1:0.1)")
    options.add_alpha0(p)
    p.add_argument("--duration", type=float, default=1.0, metavar="S",
                   help="shortest simulated time per case [s] (default 1.0)")
    p.add_argument("--max-duration", type=float, default=8.0, metavar="S",
                   help="longest simulated time per case while the motion has not settled [s] "
                        "(default 8.0; a value <= --duration classifies fixed-length records)")
    options.add_sample_rate(p)
    options.add_density(p)
    p.add_argument("--divergence", action="store_true",
                   help="Fig. 10: divergent flutter speed per gap ratio by bisection")
    p.add_argument("--tolerance", type=float, default=0.5, metavar="M_S",
                   help="bisection tolerance of --divergence [m/s] (default 0.5)")
    p.add_argument("--escape", action="store_true",
                   help="Fig. 10 from escapes (flutter_sim.analysis.escape): over the --airspeeds grid "
                        "above U_f, the escape time of --initial-conditions rigid pitches "
                        "within --record; writes escape.csv/json/png")
    p.add_argument("--initial-conditions", type=int, default=5, metavar="N",
                   help="--escape: initial pitches alpha0 (1 + spread d), d in [-1, 1] (default 5)")
    p.add_argument("--spread", type=float, default=0.02, metavar="F",
                   help="--escape: relative spread of the initial pitches (default 0.02)")
    p.add_argument("--record", type=float, default=8.0, metavar="S",
                   help="--escape: record length per initial condition [s] (default 8)")
    p.add_argument("--lyapunov-map", action="store_true",
                   help="also draw the map coloured by the largest Lyapunov exponent "
                        "(regime_map_lyapunov.png)")
    options.add_parallel(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    return p


def run(args) -> int:
    from flutter_sim.config import load_fin_config
    from flutter_sim.analysis.flutter import linear_flutter
    from flutter_sim.plots.maps import plot_divergence, plot_regime_map
    from flutter_sim.analysis.sweep import (SweepSettings, divergence_speeds, parse_range, parse_values,
                                   regime_counts, regime_map, write_divergence_csv,
                                   write_divergence_json, write_map_csv, write_map_json)
    from flutter_sim.system import build_aeroelastic_model

    airspeeds = parse_range(args.airspeeds)
    gaps = parse_values(args.gap_ratios)
    if not (math.isfinite(args.alpha0_deg) and args.alpha0_deg > 0.0):
        raise ValueError(f"--alpha0-deg {args.alpha0_deg!r}: must be > 0")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers!r}: must be >= 1")
    if not (math.isfinite(args.max_duration) and args.max_duration > 0.0):
        raise ValueError(f"--max-duration {args.max_duration!r}: must be > 0")
    settings = SweepSettings(alpha0_rad=math.radians(args.alpha0_deg), duration_s=args.duration,
                             sample_rate_hz=args.sample_rate, air_density_kg_m3=args.density,
                             max_duration_s=args.max_duration)
    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    model = build_aeroelastic_model(cfg, args.basis)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    common = dict(workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    if args.escape:
        from flutter_sim.analysis.escape import escape_map, write_escape_csv, write_escape_json
        from flutter_sim.plots.nonlinear import plot_escape

        u_lin = linear_flutter(model, "eig", air_density_kg_m3=args.density,
                               airspeeds=[u for u in _grid(min(airspeeds), max(airspeeds))]).speed_m_s
        esc = escape_map(model, gaps, airspeeds, record_s=args.record,
                         n_initial=args.initial_conditions, spread=args.spread,
                         alpha0_rad=settings.alpha0_rad, air_density_kg_m3=args.density,
                         sample_rate_hz=args.sample_rate, linear_flutter_speed_m_s=u_lin, **common)
        files = [write_escape_csv(esc, out / "escape.csv"), write_escape_json(esc, out / "escape.json"),
                 plot_escape(esc, out / "escape.png")]
        sp = esc.speeds()
        summary = {"kind": "escape", "basis": args.basis, "gap_ratios": [float(g) for g in gaps],
                   "linear_flutter_speed_m_s": u_lin if math.isfinite(u_lin) else None,
                   **{f"{k}_escape_speed_m_s": [float(v) if math.isfinite(v) else None for v in vals]
                      for k, vals in sp.items()}}
    elif args.divergence:
        lo, hi = float(min(airspeeds)), float(max(airspeeds))
        if not lo < hi:
            raise ValueError(f"--airspeeds {args.airspeeds!r}: --divergence needs two distinct speeds")
        u_lin = linear_flutter(model, "eig", air_density_kg_m3=args.density,
                               airspeeds=[u for u in _grid(lo, hi)]).speed_m_s
        curve = divergence_speeds(model, gaps, (lo, hi), settings, tolerance_m_s=args.tolerance,
                                  linear_flutter_speed_m_s=u_lin, **common)
        files = [write_divergence_csv(curve, out / "divergence.csv"),
                 write_divergence_json(curve, out / "divergence.json"),
                 plot_divergence(curve, out / "divergence.png")]
        summary = {"kind": "divergence", "basis": args.basis,
                   "gap_ratios": [float(g) for g in curve.gap_ratios],
                   "divergence_speeds_m_s": [float(u) if math.isfinite(u) else None
                                             for u in curve.speeds_m_s],
                   "linear_flutter_speed_m_s": u_lin if math.isfinite(u_lin) else None}
    else:
        result = regime_map(model, airspeeds, gaps, settings, **common)
        files = [write_map_csv(result, out / "regime_map.csv"),
                 write_map_json(result, out / "regime_map.json"),
                 plot_regime_map(result, out / "regime_map.png")]
        if args.lyapunov_map:
            from flutter_sim.plots.nonlinear import plot_lyapunov_map

            files.append(plot_lyapunov_map(result, out / "regime_map_lyapunov.png"))
        stops: dict[str, int] = {}
        for c in result.cases:
            stops[c.stop] = stops.get(c.stop, 0) + 1
        summary = {"kind": "regime_map", "basis": args.basis, "cases": len(result.cases),
                   "counts": regime_counts(result), "stops": stops,
                   "simulated_s_mean": round(sum(c.simulated_s for c in result.cases)
                                             / len(result.cases), 4)}
    summary["files"] = [str(f) for f in files]
    json.dump(summary, sys.stdout, indent=1)
    print()
    return 0


def _grid(lo: float, hi: float):
    """The state-space scan for the linear flutter line: 1 m/s steps over a wide span."""
    import numpy as np

    return np.arange(max(1.0, 0.5 * lo), 1.5 * hi + 1.0, 1.0)
