"""Exact (production) vs reference (DOP853) integrator on the fin, same case, same output rate.

Prints one JSON object. Per case: wall time of both over the same simulated window, their
ratio (reference / exact; target >= 100), the exact integrator's simulated seconds per wall
second over a longer run (target >= 50), the number of corner crossings, and the largest
pitch difference between the two [rad]. The exact integrator's production path ("modal":
eigenvector coordinates per region) is also timed against its fallback ("leaves": matrix
exponentials and Taylor leaves) on the same window, with their largest pitch difference. Model: the default config, FM basis, 6 modes, 4 lags
(36 states), 2000 Hz output, rigid pitch alpha0 = 0.1 deg (the paper's runs). The modal path's
compiled (numba) kernels are loaded, or compiled when their cache is empty, by one short
warm-up run before any timing; that one-off cost is reported as "jit_warmup_s" (a start-up
cost, like the integrator set-up, not a per-run one). The exact window run takes milliseconds,
so one preemption on a shared machine would swamp it: its wall time is the median of
EXACT_REPEATS runs (the reference, seconds long, runs once).

The case "inputs_chirp_130_gap0.05" runs the LCO case with an actuator (100 Hz, 2nd order)
and a chirp on its command (0.01 deg, 20-300 Hz over the window) plus a sinusoidal hinge
disturbance, through the held-input (ZOH) path: its wall time as a ratio to the same case
without inputs, and to the reference integrator on the same held system (DOP853 restarted at
each sample, the input being a state that jumps there).

    .venv/bin/python bench/bench_integrators.py [--window 0.5] [--long 4.0]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from flutter_sim.config import load_fin_config
from flutter_sim.dynamics.exact import ExactIntegrator
from flutter_sim.dynamics.nonlinearity import Freeplay
from flutter_sim.dynamics.reference import integrate_reference
from flutter_sim.dynamics.statespace import aeroelastic_state_space
from flutter_sim.system import build_aeroelastic_model
from _calibration import calibration   # bench/ is this script's directory

RATE_HZ = 2000.0
EXACT_REPEATS = 5      # the exact window run lasts milliseconds: median of repeats vs preemption
ALPHA0 = np.deg2rad(0.1)
CASES = (  # (name, airspeed m/s, gap ratio s/alpha0)
    ("linear_140", 140.0, 0.0),
    ("lco_130_gap0.05", 130.0, 0.05),
    ("bounded_145_gap0.2", 145.0, 0.2),
    ("chaotic_150_gap1.0", 150.0, 1.0),
)


def _run_case(model, airspeed, gap_ratio, window_s, long_s):
    ss = aeroelastic_state_space(model, airspeed, 1.225)
    nl = Freeplay(model.basis.k_alpha, gap_ratio * ALPHA0)
    h = 1.0 / RATE_HZ
    x0 = np.zeros(ss.n_states)
    n = ss.n_modes
    x0[n:2 * n] = model.rigid_pitch_coordinates(ALPHA0)
    n_win = int(round(window_s * RATE_HZ))
    t0 = time.perf_counter()
    integ = ExactIntegrator(ss, nl, h)
    setup = time.perf_counter() - t0
    walls = []
    for _ in range(EXACT_REPEATS):
        t0 = time.perf_counter()
        ex = integ.run(x0, n_win, 0.5, record_crossings=True)
        walls.append(time.perf_counter() - t0)
    exact_wall = float(np.median(walls))
    t0 = time.perf_counter()
    ref = integrate_reference(ss, nl, x0, 0.0, h * np.arange(1, n_win + 1), 0.5)
    ref_wall = time.perf_counter() - t0
    leaves = ExactIntegrator(ss, nl, h, method="leaves")
    t0 = time.perf_counter()
    lv = leaves.run(x0, n_win, 0.5, record_crossings=True)
    leaves_wall = time.perf_counter() - t0
    kl = min(ex.states.shape[0], lv.states.shape[0])
    diff_lv = (float(np.abs((ex.states[:kl] - lv.states[:kl]) @ ss.pitch_output).max())
               if kl else 0.0)
    k = min(ex.states.shape[0], ref.states.shape[0])
    diff = float(np.abs((ex.states[:k] - ref.states[:k]) @ ss.pitch_output).max()) if k else 0.0
    n_long = int(round(long_s * RATE_HZ))
    t0 = time.perf_counter()
    long = integ.run(x0, n_long, 0.5, record_crossings=True)
    long_wall = time.perf_counter() - t0
    sim_long = long.states.shape[0] / RATE_HZ
    return {
        "airspeed_m_s": airspeed, "gap_ratio": gap_ratio, "n_states": ss.n_states,
        "substeps": integ.k_sub, "setup_s": setup, "method": integ.method,
        "window_s": window_s, "exact_wall_s": exact_wall, "exact_wall_runs_s": walls,
        "reference_wall_s": ref_wall,
        "ratio_reference_over_exact": ref_wall / exact_wall if exact_wall > 0 else None,
        "max_pitch_difference_rad": diff, "crossings_in_window": len(ex.crossings),
        "leaves_wall_s": leaves_wall,
        "speedup_over_leaves": leaves_wall / exact_wall if exact_wall > 0 else None,
        "max_pitch_difference_to_leaves_rad": diff_lv,
        "long_simulated_s": sim_long, "long_wall_s": long_wall,
        "exact_simulated_s_per_wall_s": sim_long / long_wall if long_wall > 0 else None,
        "long_crossings_per_simulated_s": len(long.crossings) / sim_long if sim_long else 0.0,
        "diverged": bool(long.diverged),
    }


def _inputs_case(model, window_s):
    """The LCO case with a commanded chirp and a disturbance (see the module docstring)."""
    from flutter_sim.dynamics.actuator import Actuator
    from flutter_sim.dynamics.augment import HingeDisturbance, plant_state_space
    from flutter_sim.dynamics.excitation import LinearChirp

    name, airspeed, gap_ratio = CASES[1]
    ss = aeroelastic_state_space(model, airspeed, 1.225)
    nl = Freeplay(model.basis.k_alpha, gap_ratio * ALPHA0)
    held = plant_state_space(ss, (Actuator(100.0, 2, 0.7), HingeDisturbance())).held()
    h = 1.0 / RATE_HZ
    n_win = int(round(window_s * RATE_HZ))
    t = h * np.arange(n_win)
    u = np.zeros((n_win, 2))
    u[:, 0] = LinearChirp(np.deg2rad(0.01), 20.0, 300.0, duration_s=window_s).value(t)
    u[:, 1] = 1e-3 * np.sin(2.0 * np.pi * 37.0 * t)
    x0 = np.zeros(held.n_states)
    x0[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(ALPHA0)
    x0_plain = x0[:ss.n_states].copy()
    integ = ExactIntegrator(held, nl, h)
    plain = ExactIntegrator(ss, nl, h)
    integ.run(x0, 10, 0.5, inputs=u[:10])                     # kernels loaded
    walls, plain_walls = [], []
    for _ in range(EXACT_REPEATS):
        t0 = time.perf_counter()
        ex = integ.run(x0, n_win, 0.5, record_crossings=True, inputs=u)
        walls.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plain.run(x0_plain, n_win, 0.5, record_crossings=True)
        plain_walls.append(time.perf_counter() - t0)
    exact_wall, plain_wall = float(np.median(walls)), float(np.median(plain_walls))
    t0 = time.perf_counter()
    x = x0.copy()
    ref_states = []
    for i in range(n_win):                                     # DOP853, restarted per sample
        x[-2:] = u[i]
        r = integrate_reference(held, nl, x, i * h, np.array([(i + 1) * h]), 0.5)
        x = r.states[-1].copy()
        ref_states.append(x)
    ref_wall = time.perf_counter() - t0
    ref_states = np.array(ref_states)
    diff = float(np.abs((ex.states - ref_states) @ held.amplitude_output).max())
    return {
        "airspeed_m_s": airspeed, "gap_ratio": gap_ratio, "n_states": held.n_states,
        "method": integ.method, "window_s": window_s, "exact_wall_s": exact_wall,
        "no_input_wall_s": plain_wall, "ratio_over_no_input": exact_wall / plain_wall,
        "reference_wall_s": ref_wall, "ratio_reference_over_exact": ref_wall / exact_wall,
        "crossings_in_window": len(ex.crossings), "max_pitch_difference_rad": diff,
    }


TURBULENT_CASE = ("turbulent_freeplay_130_gap0.1", 130.0, 0.1)  # von Karman 1 m/s, L 50 m, seed 3


def _run_turbulent_case(model, airspeed, gap_ratio, window_s):
    """Freeplay under von Karman turbulence: the held white noise changes every sample. The
    exact integrator takes the plant with its held inputs; the reference integrates the same
    held-state system sample by sample (its input set at each sample), at the same output rate."""
    from flutter_sim.dynamics.gust_input import GUST_NOISE
    from flutter_sim.dynamics.gusts import noise_stream
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator

    h = 1.0 / RATE_HZ
    nl = Freeplay(model.basis.k_alpha, gap_ratio * ALPHA0)
    sim = Simulator(model, FlightCondition(airspeed, 1.225), nl, RATE_HZ, ALPHA0)
    sim.set_turbulence("von_karman", 1.0, 50.0, 3)
    plant = sim.plant
    held = plant.held()
    n_win = int(round(window_s * RATE_HZ))
    u = np.zeros((n_win, plant.n_inputs))
    u[:, plant.input_index(GUST_NOISE)] = noise_stream(3).standard_normal(n_win) / np.sqrt(h)
    x0 = np.concatenate([sim.state, u[0]])
    integ = ExactIntegrator(held, nl, h)
    integ.run(x0, 10, 0.5, inputs=u[:10])
    walls = []
    for _ in range(EXACT_REPEATS):
        t0 = time.perf_counter()
        ex = integ.run(x0, n_win, 0.5, record_crossings=True, inputs=u)
        walls.append(time.perf_counter() - t0)
    exact_wall = float(np.median(walls))
    t0 = time.perf_counter()
    x = x0.copy()
    ref_states = []
    for i in range(n_win):
        x[plant.n_states:] = u[i]
        r = integrate_reference(held, nl, x, i * h, [(i + 1) * h], 0.5, atol=1e-13 * ALPHA0)
        if r.diverged or r.states.shape[0] == 0:
            break
        x = r.states[-1].copy()
        ref_states.append(x.copy())
    ref_wall = time.perf_counter() - t0
    ref_states = np.array(ref_states)
    k = min(ex.states.shape[0], ref_states.shape[0])
    diff = float(np.abs((ex.states[:k] - ref_states[:k]) @ held.pitch_output).max()) if k else 0.0
    return {
        "airspeed_m_s": airspeed, "gap_ratio": gap_ratio, "n_states": held.n_states,
        "turbulence": "von_karman sigma 1 m/s, L 50 m, seed 3", "method": integ.method,
        "window_s": window_s, "exact_wall_s": exact_wall, "exact_wall_runs_s": walls,
        "reference_wall_s": ref_wall,
        "ratio_reference_over_exact": ref_wall / exact_wall if exact_wall > 0 else None,
        "max_pitch_difference_rad": diff, "crossings_in_window": len(ex.crossings),
        "exact_simulated_s_per_wall_s": window_s / exact_wall if exact_wall > 0 else None,
    }


def _warm_up(model):
    """One short freeplay run: loads (or compiles) the modal path's numba kernels [s]."""
    ss = aeroelastic_state_space(model, CASES[1][1], 1.225)
    nl = Freeplay(model.basis.k_alpha, CASES[1][2] * ALPHA0)
    x0 = np.zeros(ss.n_states)
    x0[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(ALPHA0)
    integ = ExactIntegrator(ss, nl, 1.0 / RATE_HZ)
    t0 = time.perf_counter()
    integ.run(x0, 10, 0.5, record_crossings=True)
    return time.perf_counter() - t0


def _tangent_map_cost(model, long_s):
    """Cost of the Lyapunov tangent map (flutter_sim.analysis.lyapunov.TangentMap: the exact trajectory
    plus e^{A_r t} on the tangent vectors between crossings and renormalisations) relative to
    plain exact integration of the same trajectory, for lambda_1 and for 6 exponents."""
    from flutter_sim.analysis.lyapunov import TangentMap

    out = {}
    for name, u, g in CASES[1:]:
        ss = aeroelastic_state_space(model, u, 1.225)
        nl = Freeplay(model.basis.k_alpha, g * ALPHA0)
        x0 = np.zeros(ss.n_states)
        x0[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(ALPHA0)
        tm = TangentMap(ss, nl, 1.0 / RATE_HZ)
        n_long = int(round(long_s * RATE_HZ))
        t0 = time.perf_counter()
        tm.integrator.run(x0, n_long, 0.5, record_crossings=True)
        plain = time.perf_counter() - t0
        walls = {}
        for k in (1, 6):
            t0 = time.perf_counter()
            res = tm.exponents(x0, long_s, n_exponents=k, transient_s=0.5 * long_s,
                               amplitude_bound_rad=0.5)
            walls[k] = time.perf_counter() - t0
        out[name] = {"plain_exact_wall_s": plain, "tangent_1_wall_s": walls[1],
                     "tangent_6_wall_s": walls[6], "crossings": res.crossings,
                     "ratio_tangent_1_over_plain": walls[1] / plain,
                     "ratio_tangent_6_over_plain": walls[6] / plain,
                     "largest_exponent_1_s": res.largest_1_s}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=0.5, help="simulated s for both [s]")
    parser.add_argument("--long", type=float, default=4.0, help="simulated s, exact only [s]")
    args = parser.parse_args(argv)
    model = build_aeroelastic_model(load_fin_config(), "fm")
    warm = _warm_up(model)
    cases = {name: _run_case(model, u, g, args.window, args.long) for name, u, g in CASES}
    ratios = [c["ratio_reference_over_exact"] for c in cases.values()]
    speeds = [c["exact_simulated_s_per_wall_s"] for c in cases.values()]
    with_inputs = _inputs_case(model, args.window)
    turbulent = _run_turbulent_case(model, *TURBULENT_CASE[1:], args.window)
    print(json.dumps({
        "benchmark": "integrators", "sample_rate_hz": RATE_HZ, "alpha0_rad": ALPHA0,
        "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
        "calibration": calibration(),   # this machine's speed now (bench/_calibration.py)
        "jit_warmup_s": warm,
        "cases": cases,
        "inputs_chirp_130_gap0.05": with_inputs,
        TURBULENT_CASE[0]: turbulent,
        "tangent_map": _tangent_map_cost(model, args.long),
        "min_ratio_reference_over_exact": min(ratios),
        "min_exact_simulated_s_per_wall_s": min(speeds),
        "targets": {"ratio": 100.0, "simulated_s_per_wall_s": 50.0},
    }, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
