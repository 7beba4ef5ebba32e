"""``flutter-sim rfa [--config F] [--basis direct|nominal|fm] [--json] [--plot F.png]``: Roger's
rational function approximation (Eq. 8) of the fin's Q(k): lag roots k_m, the overall fit error
||Q_fit - Q||_F / ||Q||_F over the fitted k, the per-entry errors and the error at the V-g
flutter reduced frequency (where it matters for the time model); optionally plots of every
Q_ij against k (data points and fit lines, F.png) and of every Q_ij's fit error against k
(F_error.png). The gust column Q_hg is fitted on the same lags (aero.rfa.gust_column_fit) and
its per-mode errors reported."""

from __future__ import annotations

import argparse
import json

from flutter_sim.cli import options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("rfa", help="Roger rational function fit of Q(k): lags and errors",
                              description=__doc__)
    options.add_config(p)
    options.add_basis(p, help="modal basis")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="F.png", help="draw Q_ij(k) data and fit, N x N panels, and "
                   "each Q_ij's fit error against k into F_error.png")
    p.add_argument("--no-cache", action="store_true", dest="no_cache",
                   help="do not read or write the on-disk cache")
    return p


def run(args) -> int:
    import numpy as np

    from flutter_sim.aero.chain import FIXED_FIT_SETTINGS
    from flutter_sim.analysis.flutter import AeroInterpolant, linear_stiffness, vg_flutter
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import aero_model, structure_model

    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    fin, basis, structure = structure_model(cfg, args.basis, cfg.modes.count)
    # the model's own chain (system.build_aeroelastic_model), through the same disk cache
    chain = aero_model(structure, cfg.aero, cfg.rfa, FIXED_FIT_SETTINGS, fin=fin, basis=basis,
                       cache_dir=False if args.no_cache else None)
    gaf, fit, gfit = chain.gaf, chain.rfa, chain.gust_rfa
    # the V-g flutter k of the tabulated Q(k): where the fit matters most for the time model
    vg = vg_flutter(basis.generalized_mass, linear_stiffness(basis), gaf.reduced_frequencies,
                    gaf.matrices, gaf.reference_half_chord_m)
    k_f = float(vg.reduced_frequency) if vg.found else None
    err_f = None
    if k_f is not None:
        q_f = AeroInterpolant(gaf.reduced_frequencies, gaf.matrices)(k_f)
        err_f = float(np.linalg.norm(fit.evaluate([k_f])[0] - q_f) / np.linalg.norm(q_f))
    out = {
        "basis": args.basis, "n_modes": fit.n_modes, "lag_count": fit.lag_count,
        "lags": [float(v) for v in fit.lags], "lag_bounds": list(fit.lag_bounds),
        "k_max": float(np.max(fit.reduced_frequencies)), "match_steady": fit.match_steady,
        "relative_error_overall": fit.relative_error_overall,
        "error_norm": "||Q_fit - Q||_F / ||Q||_F over all fitted k and entries",
        "relative_error_entries": fit.relative_error_entries.tolist(),
        "flutter_reduced_frequency": k_f,
        "relative_error_at_flutter_k": err_f,
    }
    out["gust"] = {"relative_error_overall": gfit.relative_error_overall,
                   "relative_error_modes": gfit.relative_error_entries.tolist(),
                   "coefficients": gfit.coefficients.tolist(),
                   "gust_reference_x_m": gfit.gust_reference_x_m,
                   "error_norm": "||Qg_fit - Qg||_F / ||Qg||_F over the fitted k, per mode"}
    if args.plot:
        from pathlib import Path

        from flutter_sim.plots.aero import plot_rfa_error, plot_rfa_fit

        out["plot"] = str(plot_rfa_fit(gaf, fit, args.plot))
        p = Path(args.plot)
        out["error_plot"] = str(plot_rfa_error(gaf, fit, p.with_name(p.stem + "_error" + p.suffix),
                                               flutter_k=k_f))
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"Roger fit (Eq. 8), {args.basis} basis, {fit.n_modes} modes, {fit.lag_count} lags, "
          f"k <= {out['k_max']:g}, steady match {'on' if fit.match_steady else 'off'}")
    print("lag roots k_m: " + ", ".join(f"{v:.4f}" for v in fit.lags)
          + f"   (bounds {fit.lag_bounds[0]:g} .. {fit.lag_bounds[1]:g})")
    print(f"overall error ||Q_fit - Q||_F / ||Q||_F = {100 * fit.relative_error_overall:.4f} %")
    if k_f is not None:
        print(f"error at the V-g flutter k = {k_f:.4f}: {100 * err_f:.4f} %")
    print("per-entry error ||Q_fit,ij - Q_ij||_2 / ||Q_ij||_2 [%]:")
    np.set_printoptions(precision=3, suppress=True, linewidth=160)
    print(100 * fit.relative_error_entries)
    print(f"gust column Q_hg on the same lags: overall {100 * gfit.relative_error_overall:.4f} %, "
          "per mode [%]:")
    print(100 * gfit.relative_error_entries)
    if args.plot:
        print(f"plots: {out['plot']}, {out['error_plot']}")
    return 0
