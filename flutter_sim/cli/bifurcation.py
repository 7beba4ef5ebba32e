"""``flutter-sim bifurcation --gap-ratio G --airspeeds A:B:step [--duration T] [--transient S]
[--alpha0-deg A0] [--sample-rate HZ] [--workers N] [--scheduler ADDR] --out F.png [--json]``:
the peaks of the root pitch on the Poincare section alpha-dot = 0 against airspeed
(flutter_sim.analysis.bifurcation), the classic picture of the route to chaos; a CSV of the points is
written beside the PNG."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("bifurcation", help="section peaks of alpha against airspeed",
                              description=__doc__)
    p.add_argument("--gap-ratio", type=float, required=True, metavar="G",
                   help="freeplay half-gap s / alpha0")
    p.add_argument("--airspeeds", required=True, metavar="RANGE",
                   help="airspeeds [m/s]: start:stop:step or a comma list")
    p.add_argument("--duration", type=float, default=4.0, metavar="T",
                   help="simulated time per airspeed [s] (default 4)")
    p.add_argument("--transient", type=float, metavar="S",
                   help="time discarded before the section is sampled [s] (default T/2)")
    options.add_alpha0(p)
    options.add_sample_rate(p, 10000.0, "output sample rate the section is located on")
    p.add_argument("--min-prominence", type=float, default=0.1, metavar="F",
                   help="keep maxima at least F x the record's peak-to-peak range above their "
                        "neighbouring minima (default 0.1; 0: every maximum, high-mode ripples too)")
    options.add_basis(p, help="modal basis")
    options.add_config(p)
    options.add_density(p)
    options.add_parallel(p)
    p.add_argument("--out", required=True, metavar="F.png", help="the figure (PNG)")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def run(args) -> int:
    from flutter_sim.analysis.bifurcation import bifurcation_diagram, write_bifurcation_csv
    from flutter_sim.config import load_fin_config
    from flutter_sim.analysis.flutter import state_space_flutter
    from flutter_sim.plots.nonlinear import plot_bifurcation
    from flutter_sim.analysis.sweep import parse_range
    from flutter_sim.system import build_aeroelastic_model

    speeds = parse_range(args.airspeeds)
    if not (math.isfinite(args.alpha0_deg) and args.alpha0_deg > 0.0):
        raise ValueError(f"--alpha0-deg {args.alpha0_deg!r}: must be > 0")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers!r}: must be >= 1")
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise ValueError(f"--out {args.out!r}: must end in .png")
    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    model = build_aeroelastic_model(cfg, args.basis)
    diagram = bifurcation_diagram(model, args.gap_ratio, speeds, duration_s=args.duration,
                                  transient_s=args.transient,
                                  alpha0_rad=math.radians(args.alpha0_deg),
                                  sample_rate_hz=args.sample_rate,
                                  min_prominence=args.min_prominence,
                                  air_density_kg_m3=args.density, workers=args.workers,
                                  scheduler=args.scheduler, progress=not args.no_progress)
    import numpy as np

    u_f = state_space_flutter(model, air_density_kg_m3=args.density,
                              airspeeds=np.arange(100.0, 200.0, 2.0)).speed_m_s
    png = plot_bifurcation(diagram, out, u_f if math.isfinite(u_f) else None)
    csv_path = write_bifurcation_csv(diagram, out.with_suffix(".csv"))
    summary = {**diagram.to_dict(), "linear_flutter_speed_m_s": u_f if math.isfinite(u_f) else None,
               "files": [str(png), str(csv_path)]}
    if args.json:
        json.dump(summary, sys.stdout)
        print()
        return 0
    print(f"bifurcation diagram, s/alpha0 = {args.gap_ratio:g}, {len(speeds)} airspeeds: {png}")
    for u, k, e in zip(summary["airspeeds_m_s"], summary["peak_counts"], summary["escape_time_s"]):
        print(f"  {u:8.2f} m/s  {k:5d} section points" + (f"  escaped at {e:.3f} s" if e else ""))
    return 0
