"""The settled classifier over the Fig. 9 map and 120-165 m/s: 10 airspeeds (120:165:5 m/s) x
6 gap ratios (0, 0.05, 0.2, 0.5, 0.8, 1.0) = 60 cases of the paper's start (0.1 deg rigid
pitch, 2 kHz, FM basis), each called by flutter_sim.analysis.regimes.classify_case at
T = 8 s, 2T and 4T (lambda_1 with its 95 % interval over each record's last half), on
``--workers`` processes (default 2: the shared machine's budget).

Checks (issue 15's acceptance, printed, not asserted):
* the call is the same at T, 2T, 4T, except cases that visibly escape (a longer record leaves
  the amplitude bound), which are named;
* every case whose motion is sustained and returns to the Poincare section is lco with its
  period (the table shows period and loops);
* no case whose lambda_1 is > 0 beyond its interval is damped;
* lambda_1 at the lyapunov command's default 8 s covers (its interval) the 60 s estimate on
  six chaotic cases, and damped linear cases (100-135 m/s) match the linear eigenvalue's real
  part.

Writes docs/figures/regimes/regime_grid.csv (one row per case and record length) and
docs/figures/regimes/lyapunov_intervals.csv, prints a table and one JSON summary with the
machine calibration (bench/_calibration.py) and the wall time as a ratio to it.

Run: .venv/bin/python bench/bench_regimes.py [--workers N] [--quick]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _calibration import calibration   # bench/ is this script's directory

SPEEDS = tuple(float(u) for u in np.arange(120.0, 165.1, 5.0))
GAPS = (0.0, 0.05, 0.2, 0.5, 0.8, 1.0)
T = 8.0
CHAOTIC_FOR_CI = ((145.0, 0.2), (150.0, 0.2), (150.0, 1.0), (145.0, 0.5), (155.0, 0.8),
                  (150.0, 0.8))
OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "regimes"

_MODEL = None


def _model():
    global _MODEL
    if _MODEL is None:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        from flutter_sim.config import load_fin_config
        from flutter_sim.system import build_aeroelastic_model

        _MODEL = build_aeroelastic_model(load_fin_config(), "fm")
    return _MODEL


def _case(args):
    from flutter_sim.analysis.regimes import classify_case

    u, g, durations = args
    a0 = math.radians(0.1)
    out = []
    for d in durations:
        t0 = time.perf_counter()
        c = classify_case(_model(), u, g * a0, a0, d)
        out.append((d, c, time.perf_counter() - t0))
    return u, g, out


def _lyapunov_pair(args):
    from flutter_sim.analysis.lyapunov import freeplay_case_exponents

    u, g = args
    a0 = math.radians(0.1)
    short = freeplay_case_exponents(_model(), u, g * a0, 8.0)   # the command's default
    long = freeplay_case_exponents(_model(), u, g * a0, 60.0)
    return u, g, short, long


def _linear_real_part(u):
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    m = _model()
    ss = aeroelastic_state_space(m, u, 1.225)
    return float(np.max(np.linalg.eigvals(linearized_matrix(ss, m.basis.k_alpha)).real))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="12 cases, T and 2T only")
    args = parser.parse_args()
    cal = calibration()
    speeds, gaps, durations = SPEEDS, GAPS, (T, 2 * T, 4 * T)
    if args.quick:
        speeds, gaps, durations = SPEEDS[::3], GAPS[::2], (T, 2 * T)
    tasks = [(u, g, durations) for g in gaps for u in speeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(_case, tasks))
        lyap = list(pool.map(_lyapunov_pair, CHAOTIC_FOR_CI))
    wall = time.perf_counter() - t0

    OUT.mkdir(parents=True, exist_ok=True)
    rows, unstable, escapes, lco_no_period, damped_positive = [], [], [], [], []
    counts: dict[str, int] = {}
    print(f"{'U m/s':>6} {'gap':>5} | " + " | ".join(f"{'T=%g s' % d:>34}" for d in durations))
    for u, g, calls in results:
        words = [c.regime for _, c, _ in calls]
        cells = []
        for d, c, cpu in calls:
            rows.append({"airspeed_m_s": u, "gap_ratio": g, "record_s": d, "regime": c.regime,
                         "settled": c.settled, "period_loops": c.period_loops,
                         "period_s": c.period_s, "amplitude_deg": math.degrees(c.amplitude_rad),
                         "decay_rate_1_s": c.decay_rate_1_s, "lambda1_1_s": c.lyapunov_1_s,
                         "lambda1_ci95_1_s": c.lyapunov_ci_1_s,
                         "escape_time_s": c.escape_time_s, "reason": c.reason, "cpu_s": cpu})
            tag = c.regime
            if c.regime == "lco":
                tag += f" P{c.period_loops}" if c.period_loops else " (growing)"
            if math.isfinite(c.lyapunov_1_s):
                tag += f" l={c.lyapunov_1_s:.3g}+-{c.lyapunov_ci_1_s:.2g}"
            cells.append(f"{tag:>34}")
            if c.regime == "damped" and c.lyapunov_1_s - c.lyapunov_ci_1_s > 0.0:
                damped_positive.append((u, g, d))
            if c.regime == "lco" and c.settled and not c.period_loops:
                lco_no_period.append((u, g, d))
        final = calls[-1][1]
        counts[final.regime] = counts.get(final.regime, 0) + 1
        print(f"{u:6.1f} {g:5.2f} | " + " | ".join(cells))
        if len(set(words)) > 1:
            esc = [(d, c.escape_time_s) for d, c, _ in calls if c.regime == "divergent"
                   and math.isfinite(c.escape_time_s)]
            later_escape = (esc and words[-1] == "divergent"
                            and all(w == "divergent" for w in words[words.index("divergent"):]))
            if later_escape:
                escapes.append({"airspeed_m_s": u, "gap_ratio": g, "escape_time_s": esc[0][1],
                                "calls": words})
            else:
                unstable.append({"airspeed_m_s": u, "gap_ratio": g, "calls": words})
    with open(OUT / "regime_grid.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    lrows = []
    for u, g, short, long in lyap:
        lo, hi = short.interval_1_s
        lrows.append({"airspeed_m_s": u, "gap_ratio": g, "lambda1_8s_1_s": short.lambda1_1_s,
                      "ci95_8s_1_s": short.ci_1_s, "lambda1_60s_1_s": long.lambda1_1_s,
                      "ci95_60s_1_s": long.ci_1_s,
                      "covers": bool(lo <= long.lambda1_1_s <= hi)})
    lin = []
    for u in (100.0, 110.0, 120.0, 125.0, 130.0, 135.0):
        from flutter_sim.analysis.lyapunov import freeplay_case_exponents

        r = freeplay_case_exponents(_model(), u, 0.0, 8.0)
        ref = _linear_real_part(u)
        lin.append({"airspeed_m_s": u, "lambda1_8s_1_s": r.lambda1_1_s, "ci95_1_s": r.ci_1_s,
                    "linear_real_part_1_s": ref,
                    "relative_error": abs(r.lambda1_1_s - ref) / abs(ref)})
    with open(OUT / "lyapunov_intervals.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(lrows[0]))
        w.writeheader()
        w.writerows(lrows)
    print()
    for r in lrows:
        print(f"chaotic U = {r['airspeed_m_s']:g}, gap {r['gap_ratio']:g}: lambda_1(8 s) = "
              f"{r['lambda1_8s_1_s']:.3g} +- {r['ci95_8s_1_s']:.2g}, lambda_1(60 s) = "
              f"{r['lambda1_60s_1_s']:.3g} +- {r['ci95_60s_1_s']:.2g}: covered {r['covers']}")
    for r in lin:
        print(f"linear U = {r['airspeed_m_s']:g}: lambda_1(8 s) = {r['lambda1_8s_1_s']:.5g}, "
              f"Re(eig) = {r['linear_real_part_1_s']:.5g}, error {100 * r['relative_error']:.2f} %")
    # the live monitor's cost with the settled call (the node calls update at ~10 Hz with
    # ~200 samples): a chaotic 16 s record, blocks of 200 samples
    from flutter_sim.analysis.regimes import RegimeMonitor, classify_case

    call, _, x = classify_case(_model(), 150.0, math.radians(0.1), math.radians(0.1), 16.0,
                               return_record=True)
    mon = RegimeMonitor(2000.0, 0.5, math.radians(0.1), initial_pitch_rad=math.radians(0.1))
    mon.set_reference(call)
    costs = []
    for k in range(0, x.size, 200):
        c0 = time.perf_counter()
        mon.update(x[k:k + 200])
        costs.append(time.perf_counter() - c0)
    costs = np.array(costs)
    monitor = {"updates": int(costs.size), "mean_ms": 1e3 * float(costs.mean()),
               "max_ms": 1e3 * float(costs.max()),
               "mean_over_reference": float(costs.mean()) / cal["reference_s"],
               "settled_regime": mon.last.regime if mon.last else None,
               "batch_regime": call.regime}
    print(f"monitor update: mean {monitor['mean_ms']:.2f} ms, max {monitor['max_ms']:.2f} ms "
          f"(settled {monitor['settled_regime']}, batch {call.regime})")
    summary = {"cases": len(results), "monitor": monitor, "record_lengths_s": list(durations),
               "final_counts": counts, "label_changes": unstable, "named_escapes": escapes,
               "settled_lco_without_period": lco_no_period,
               "damped_with_positive_lambda1": damped_positive,
               "lyapunov_ci_covers_60s": [r["covers"] for r in lrows],
               "linear_relative_errors": [r["relative_error"] for r in lin],
               "wall_s": wall, "workers": args.workers, "calibration": cal,
               "wall_over_reference": wall / cal["reference_s"]}
    print(json.dumps(summary, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
