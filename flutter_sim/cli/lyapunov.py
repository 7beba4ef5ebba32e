"""``flutter-sim lyapunov --airspeed U --gap-ratio G [--alpha0-deg A0] [--duration T]
[--transient S] [--exponents K] [--basis ...] [--config F] [--density RHO] [--json]
[--plot convergence.png] [--ci W [--max-duration T]]`` or ``flutter-sim lyapunov --lorenz``: the
largest Lyapunov exponents [1/s] of one case of the fin, from the exact integrator's tangent map (region matrix exponentials
and a saltation matrix at every located corner crossing; flutter_sim.analysis.lyapunov), or the Lorenz
check (sigma 10, rho 28, beta 8/3; published lambda_1 = 0.9056).

The headline lambda_1 is the fitted slope of the accumulated tangent growth with its 95 %
confidence interval from batch means (docs/regimes.md). ``--ci W`` runs on, doubling the
duration, until the interval's half-width is at most W [1/s] (up to --max-duration); without
it a warning says when the record is too short to give the sign of lambda_1."""

from __future__ import annotations

import argparse
import json
import math

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("lyapunov", help="largest Lyapunov exponents (exact tangent map)",
                              description=__doc__)
    p.add_argument("--airspeed", type=float, metavar="U", help="airspeed [m/s]")
    p.add_argument("--gap-ratio", type=float, default=0.0, metavar="G",
                   help="freeplay half-gap s / alpha0 (default 0: linear hinge)")
    options.add_alpha0(p)
    p.add_argument("--duration", type=float, default=8.0, metavar="T",
                   help="simulated time [s] (default 8: damped lambda_1 within 0.2 %% of the "
                        "linear eigenvalue, chaotic intervals covering the 60 s estimate)")
    p.add_argument("--transient", type=float, metavar="S",
                   help="time not averaged [s] (default half of --duration)")
    p.add_argument("--exponents", type=int, default=1, metavar="K",
                   help="how many exponents, largest first (default 1; up to the state count)")
    options.add_sample_rate(p)
    options.add_basis(p, help="modal basis")
    options.add_config(p)
    options.add_density(p)
    p.add_argument("--ci", type=float, metavar="W",
                   help="run until the 95 %% half-width of lambda_1 is <= W [1/s], doubling "
                        "--duration (up to --max-duration)")
    p.add_argument("--max-duration", type=float, default=128.0, metavar="T",
                   help="longest duration [s] --ci may run (default 128)")
    p.add_argument("--lorenz", action="store_true",
                   help="the Lorenz validation case instead of the fin")
    p.add_argument("--plot", metavar="F.png", help="running estimate of lambda_1 against time")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def run(args) -> int:
    import sys

    from flutter_sim.analysis.lyapunov import (exponents_to_precision, freeplay_case_exponents,
                                               lorenz_exponents)

    if args.lorenz:
        res = lorenz_exponents(1000.0, n_exponents=3)
        out = {"system": "lorenz", "sigma": 10.0, "rho": 28.0, "beta": 8.0 / 3.0,
               "published_1": 0.9056, **res.to_dict()}
        title = "Lorenz"
    else:
        if args.airspeed is None:
            raise ValueError("--airspeed is required (or --lorenz)")
        for name in ("airspeed", "gap_ratio", "alpha0_deg", "duration", "density"):
            v = getattr(args, name)
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"--{name.replace('_', '-')} {v!r}: must be finite and >= 0")
        if args.airspeed <= 0.0 or args.duration <= 0.0:
            raise ValueError(f"--airspeed {args.airspeed!r} and --duration {args.duration!r} "
                             f"must be > 0")
        from flutter_sim.config import load_fin_config
        from flutter_sim.analysis.conditions import outer_region_growth_rate
        from flutter_sim.system import build_aeroelastic_model

        cfg = load_fin_config(args.config)
        args.basis = options.resolve_basis(args, cfg)
        model = build_aeroelastic_model(cfg, args.basis)
        a0 = math.radians(args.alpha0_deg)
        if args.ci is not None and not (math.isfinite(args.ci) and args.ci > 0.0):
            raise ValueError(f"--ci {args.ci!r}: must be finite and > 0 [1/s]")
        if not (math.isfinite(args.max_duration) and args.max_duration >= args.duration):
            raise ValueError(f"--max-duration {args.max_duration!r}: must be >= --duration "
                             f"{args.duration!r}")
        if args.transient is not None and not 0.0 <= args.transient < args.duration:
            raise ValueError(f"--transient {args.transient!r}: must be in [0, --duration)")

        def run_for(duration):
            # the transient keeps its fraction of the record when --ci lengthens it
            tr = None if args.transient is None else args.transient * duration / args.duration
            return freeplay_case_exponents(model, args.airspeed, args.gap_ratio * a0, duration,
                                           alpha0_rad=a0, air_density_kg_m3=args.density,
                                           n_exponents=args.exponents, transient_s=tr,
                                           sample_rate_hz=args.sample_rate)

        reached = None
        if args.ci is None:
            res = run_for(args.duration)
        else:
            res, reached = exponents_to_precision(run_for, args.duration, args.ci,
                                                  args.max_duration)
        out = {"system": "fin", "basis": args.basis, "airspeed_m_s": args.airspeed,
               "gap_ratio": args.gap_ratio, "alpha0_deg": args.alpha0_deg,
               "outer_growth_1_s": outer_region_growth_rate(model, args.airspeed, args.density),
               "duration_s": res.averaging_s + res.transient_s, "ci_target_1_s": args.ci,
               "ci_target_reached": reached, **res.to_dict()}
        title = f"U = {args.airspeed:g} m/s, s/alpha0 = {args.gap_ratio:g}"
        warn = None
        if reached is False:
            warn = (f"the 95 % half-width {res.ci_1_s:.3g} 1/s is above --ci {args.ci:g} after "
                    f"{out['duration_s']:g} s (--max-duration {args.max_duration:g}); "
                    f"run longer for that precision")
        elif not math.isfinite(res.ci_1_s):
            warn = (f"{res.averaging_s:g} s averaged: too short for an interval (needs 4 "
                    f"batches of >= 0.1 s); use a longer --duration or --ci")
        elif res.sign() == 0 and abs(res.lambda1_1_s) > 0.0 and args.ci is None:
            warn = (f"the 95 % interval [{res.interval_1_s[0]:.3g}, {res.interval_1_s[1]:.3g}] "
                    f"1/s holds 0: lambda_1 is 0 to this record's precision (a limit cycle or "
                    f"a torus) or the record is too short to give its sign; --ci W runs until "
                    f"the half-width is W")
        out["warning"] = warn
        if warn:
            print(f"lyapunov: warning: {warn}", file=sys.stderr)
    if args.plot:
        from flutter_sim.plots.nonlinear import plot_lyapunov_convergence

        out["plot"] = str(plot_lyapunov_convergence(
            res, args.plot, f"{title}: lambda_1 = {res.lambda1_1_s:.4g} +- {res.ci_1_s:.2g}"))
    if args.json:
        print(json.dumps(out))
        return 0
    lo, hi = res.interval_1_s
    print(f"{title}: lambda_1 = {res.lambda1_1_s:.5g} 1/s, 95 % interval [{lo:.5g}, {hi:.5g}] "
          f"({res.batches} batch means)")
    print(f"averaged over {res.averaging_s:g} s after {res.transient_s:g} s; "
          f"{res.crossings} corner crossings"
          + (f"; ESCAPED (amplitude bound) at {res.escape_time_s:.3f} s" if res.diverged else ""))
    print("end-point exponents [1/s] " + ", ".join(f"{v:.5g}" for v in res.exponents_1_s))
    if args.plot:
        print(f"plot: {out['plot']}")
    return 0
