"""Aero chain speed: DLM at the config's ~20 reduced frequencies + Roger fit for the default fin,
the chain through its disk memo (system.aero_model) cold and on a hit (key, one npz read, the
shape check), the cached start (config -> whole model with the aero part from the cache, as the
node builds it: system.build_aeroelastic_model; it includes the structure's eigenproblem, which
the cache does not hold), and the model cold and warm for a fixed and a matched Mach number. Prints
one JSON object; times are also given as ratios to a reference numpy operation (a 400 x 400 LU
solve) and to bench/_calibration.py's reference, timed in the same process, so they compare
across machines. Targets: cold chain < 5 s, cached start < 0.5 s.

Run: .venv/bin/python bench/bench_aero.py
"""

from __future__ import annotations

import json
import tempfile
import time

import numpy as np
from _calibration import calibration   # bench/ is this script's directory


def _best(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    from flutter_sim import config
    from flutter_sim.aero.chain import FIXED_FIT_SETTINGS, fit_settings
    from flutter_sim.aero.gaf import generalized_aerodynamic_forces
    from flutter_sim.aero.rfa import rational_function_fit
    from flutter_sim.system import aero_model, build_aeroelastic_model, structure_model

    rng = np.random.default_rng(0)
    a = rng.normal(size=(400, 400)) + 400 * np.eye(400)
    rhs = rng.normal(size=(400, 8))
    reference = _best(lambda: np.linalg.solve(a, rhs), 20)

    cfg = config.load_fin_config()
    fin, basis, structure = structure_model(cfg, "fm", cfg.modes.count)
    r = cfg.rfa
    t0 = time.perf_counter()
    gaf = generalized_aerodynamic_forces(fin, basis, cfg.aero)
    t_dlm = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = rational_function_fit(gaf, **fit_settings(r))
    t_rfa = time.perf_counter() - t0

    def chain(tmp):
        return aero_model(structure, cfg.aero, cfg.rfa, FIXED_FIT_SETTINGS, fin=fin, basis=basis,
                          cache_dir=tmp)

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        chain(tmp)  # cold: builds and stores
        t_cold = time.perf_counter() - t0
        t_hit = _best(lambda: chain(tmp), 20)  # the boundary alone: key, one npz read, check
        t_warm = _best(lambda: build_aeroelastic_model(config.load_fin_config(), "fm",
                                                       cache_dir=tmp), 5)

    models = {}
    for name, over in (("fixed_mach", {}), ("matched_mach", {"aero.mach": "matched"})):
        with tempfile.TemporaryDirectory() as tmp:
            def model():
                build_aeroelastic_model(config.load_fin_config().replace(**over), "fm",
                                        cache_dir=tmp)
            t0 = time.perf_counter()
            model()
            models[f"model_{name}_cold_s"] = time.perf_counter() - t0
            models[f"model_{name}_warm_s"] = _best(model, 5)
    cal = calibration()

    out = {
        "calibration": cal,   # this machine's speed now (bench/_calibration.py)
        "benchmark": "aero",
        "boxes": cfg.aero.chordwise_boxes * cfg.aero.spanwise_boxes,
        "reflection_plane": cfg.aero.reflection_plane,
        "reduced_frequencies": len(cfg.aero.reduced_frequencies),
        "n_modes": basis.n_modes,
        "dlm_gaf_s": t_dlm,
        "rfa_s": t_rfa,
        "dlm_plus_rfa_s": t_dlm + t_rfa,
        "cold_chain_s": t_cold,
        "cache_hit_s": t_hit,
        "cached_start_s": t_warm,
        "reference_solve400_s": reference,
        "dlm_plus_rfa_over_reference": (t_dlm + t_rfa) / reference,
        "cached_start_over_reference": t_warm / reference,
        "cold_chain_over_calibration": t_cold / cal["reference_s"],
        "cache_hit_over_calibration": t_hit / cal["reference_s"],
        "cached_start_over_calibration": t_warm / cal["reference_s"],
        **models,
        **{k[:-2] + "_over_calibration": v / cal["reference_s"] for k, v in models.items()},
        "rfa_error_overall": fit.relative_error_overall,
        "targets_met": {"dlm_plus_rfa_under_5_s": t_dlm + t_rfa < 5.0,
                        "cached_start_under_0_5_s": t_warm < 0.5},
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
