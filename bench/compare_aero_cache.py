"""The aero cache's hit alone (the FinModel and ModalBasis given: key, file reads, decode, check)
and the whole warm model build (system.build_aeroelastic_model), best of N, for a fixed and a
matched Mach number, on this tree or the tree before the memo stood at one boundary (commit
db7f9db: its aero_chain_with_gust / mach_tables), with bench/_calibration.py's reference.
Prints one JSON line.

Run: .venv/bin/python bench/compare_aero_cache.py
     git archive db7f9db | tar -x -C /tmp/before && \\
         PYTHONPATH=/tmp/before .venv/bin/python bench/compare_aero_cache.py
"""

from __future__ import annotations

import json
import tempfile
import time

from _calibration import calibration   # bench/ is this script's directory


def _best(fn, n):
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _hit(cfg, d):
    """The cache hit alone, through the entry point the tree has."""
    import flutter_sim.system as system

    if hasattr(system, "aero_model"):
        from flutter_sim.aero.chain import FIXED_FIT_SETTINGS

        fin, basis, inputs = system.structure_model(cfg, "fm", 6)
        return lambda: system.aero_model(inputs, cfg.aero, cfg.rfa, FIXED_FIT_SETTINGS, fin=fin,
                                         basis=basis, cache_dir=d)
    from flutter_sim.aero import chain
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import modal_basis

    fin = build_fin_model(cfg)
    basis = modal_basis(fin, "fm", 6, fm_factor=cfg.fictitious_mass.factor,
                        fm_reference=cfg.fictitious_mass.reference)
    if cfg.aero.matched:
        return lambda: chain.mach_tables(cfg, "fm", 6, cache_dir=d, fin=fin, basis=basis)
    return lambda: chain.aero_chain_with_gust(cfg, "fm", 6, cache_dir=d, fin=fin, basis=basis)


def main() -> int:
    import flutter_sim.system as system
    from flutter_sim import config

    out = {"tree": "one boundary" if hasattr(system, "aero_model") else "before"}
    for name, over in (("fixed", {}), ("matched", {"aero.mach": "matched"})):
        cfg = config.load_fin_config().replace(**over)
        with tempfile.TemporaryDirectory() as d:
            system.build_aeroelastic_model(cfg, "fm", cache_dir=d)   # fills the cache
            out[f"{name}_hit_s"] = _best(_hit(cfg, d), 30)
            out[f"{name}_warm_model_s"] = _best(lambda: system.build_aeroelastic_model(
                config.load_fin_config().replace(**over), "fm", cache_dir=d), 15)
    cal = calibration()
    out["calibration"] = cal
    out.update({k[:-2] + "_over_calibration": v / cal["reference_s"]
                for k, v in list(out.items()) if k.endswith("_s")})
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
