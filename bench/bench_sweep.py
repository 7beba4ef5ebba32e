"""Fig. 9 regime map speed: 15 airspeeds (125:160:2.5 m/s) x 11 gap ratios (0:1:0.1) at 2 kHz
from the paper's 0.1 deg rigid pitch, each case run until settled (at least 1 s, at most 8 s:
SweepSettings defaults), on local worker processes (default: all cores). Prints one JSON
object: wall time, cases per second, the simulated time per case (mean, max) and why the runs
stopped, the ratio of the wall time to a serial estimate (the mean single-case time of a
reference set of cases run in this process, times the number of cases; the reference set is
every 8th case of the grid): ratio < 1 means the pool beats running the cases one by one
(1 / workers is the ideal), and the ratio of the settled map's wall time to the same map of
fixed 1 s records (max_duration_s=None, the pre-settling sweep) run in this process.
Target: the whole settled map in under 60 s on a 2-core machine. Also the cost of one
RegimeMonitor.update (the node's 10 Hz call) on a 0.5 s window of a chaotic fin record.

Run: .venv/bin/python bench/bench_sweep.py [--workers N]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from _calibration import calibration   # bench/ is this script's directory


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()

    from flutter_sim.config import load_fin_config
    from flutter_sim.analysis.sweep import SweepSettings, regime_counts, regime_map, run_case
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm")
    settings = SweepSettings()
    airspeeds = np.arange(125.0, 160.0 + 1e-9, 2.5)
    gaps = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 10)

    # reference: every 8th case of the same grid, serially in this process (the cost of a case
    # grows with the number of freeplay corner crossings, so a spread over the map is needed)
    grid = [(float(u), float(g)) for g in gaps for u in airspeeds]
    reference_cases = grid[::8]
    t0 = time.perf_counter()
    for u, g in reference_cases:
        run_case(model, u, g, settings)
    single = (time.perf_counter() - t0) / len(reference_cases)

    # the node's sliding-window classifier on a chaotic fin record (Fig. 8 kind): 0.5 s window at
    # 2 kHz, 200-sample blocks (10 Hz); its budget is the 100 ms between calls
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, simulate
    from flutter_sim.analysis.regimes import RegimeMonitor

    a0 = settings.alpha0_rad
    rec = simulate(model, FlightCondition(150.0), Freeplay(model.basis.k_alpha, a0), duration_s=2.0,
                   sample_rate_hz=2000.0, initial_pitch_rad=a0, amplitude_bound_rad=50 * a0)
    mon = RegimeMonitor(2000.0, window_s=0.5, freeplay_rad=a0)
    calls = 0
    t0 = time.perf_counter()
    for i in range(0, len(rec), 200):
        mon.update(rec.pitch_rad[i:i + 200])
        calls += 1
    monitor_ms = 1e3 * (time.perf_counter() - t0) / calls

    t0 = time.perf_counter()
    result = regime_map(model, airspeeds, gaps, settings, workers=args.workers, progress=False)
    wall = time.perf_counter() - t0
    n = len(result.cases)
    t0 = time.perf_counter()
    fixed = regime_map(model, airspeeds, gaps, SweepSettings(max_duration_s=None),
                       workers=args.workers, progress=False)
    wall_fixed = time.perf_counter() - t0
    simulated = np.array([c.simulated_s for c in result.cases])
    stops: dict[str, int] = {}
    for c in result.cases:
        stops[c.stop] = stops.get(c.stop, 0) + 1
    out = {
        "calibration": calibration(),   # this machine's speed now (bench/_calibration.py)
        "benchmark": "fig9_regime_map",
        "airspeeds": int(airspeeds.size),
        "gap_ratios": int(gaps.size),
        "cases": n,
        "duration_s_per_case": settings.duration_s,
        "max_duration_s_per_case": settings.max_duration_s,
        "simulated_s_mean": round(float(simulated.mean()), 3),
        "simulated_s_max": round(float(simulated.max()), 3),
        "stops": stops,
        "workers": args.workers or os.cpu_count(),
        "wall_s": round(wall, 3),
        "cases_per_s": round(n / wall, 3),
        "reference_cases": len(reference_cases),
        "reference_single_case_s": round(single, 4),
        "ratio_wall_to_serial_estimate": round(wall / (single * n), 3),
        "target_wall_s": 60.0,
        "meets_target": wall < 60.0,
        "regime_counts": regime_counts(result),
        "fixed_1s_wall_s": round(wall_fixed, 3),
        "fixed_1s_regime_counts": regime_counts(fixed),
        "ratio_settled_to_fixed_wall": round(wall / wall_fixed, 3),
        "regime_monitor_update_ms": round(monitor_ms, 3),
        "regime_monitor_fraction_of_10hz_budget": round(monitor_ms / 100.0, 5),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
