"""The node and ``flutter-sim simulate`` drive the same plant (issue 20): sim_node, run in
real time on the suite's DDS domain + 26 with sensor noise, a linear chirp on the actuator
and Dryden turbulence, records a bag; ``flutter-sim simulate`` (the console script, a second
process) with the same settings, given as its own options, writes the node's ``sample_block``
columns to an NPZ (``--npz``). Every column of the bag's ``sample_block`` equals the NPZ's to
1e-12 of the column's range: the two runs make the same Simulator calls (chunks that start at
multiples of Plant.chunk()), so the only room left is none; 1e-12 is the issue's bound."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from . import node_env, recorded_run, suite_domain

DOMAIN = suite_domain(32)
DURATION_S = 1.0
FS = 2000
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"


def test_node_and_simulate_give_the_same_samples(tmp_path):

    p, col = recorded_run(tmp_path, DOMAIN, {
        "duration_s": DURATION_S, "airspeed": 125.0, "modal_damping_ratio": 0.01,
        "noise_std": 1e-4, "noise_seed": 7, "excitation_type": "chirp_linear",
        "turbulence_model": "dryden", "turbulence_seed": 3})
    n = col["sim_time_s"].size
    assert n == int(DURATION_S * FS)

    # the node's parameters as simulate's options (the mapping a user would write)
    npz = tmp_path / "run.npz"
    cmd = [str(FLUTTER_SIM), "simulate", "--airspeed", repr(p["airspeed"]),
           "--density", repr(p["air_density"]), "--freeplay-deg", repr(p["freeplay_deg"]),
           "--alpha0-deg", repr(p["initial_pitch_deg"]), "--damping", repr(p["modal_damping_ratio"]),
           "--duration", repr(p["duration_s"]), "--sample-rate", str(p["sample_rate_hz"]),
           "--basis", p["basis"], "--noise-std", repr(p["noise_std"]),
           "--noise-seed", str(p["noise_seed"]), "--excitation", "chirp",
           "--exc-amplitude-deg", repr(p["excitation_amplitude_deg"]),
           "--exc-f0-hz", repr(p["excitation_f0_hz"]), "--exc-f1-hz", repr(p["excitation_f1_hz"]),
           "--exc-start-s", repr(p["excitation_start_s"]),
           "--exc-duration-s", repr(p["excitation_duration_s"]),
           "--actuator-bandwidth-hz", repr(p["actuator_bandwidth_hz"]),
           "--actuator-order", str(p["actuator_order"]),
           "--actuator-damping", repr(p["actuator_damping_ratio"]),
           "--turbulence", p["turbulence_model"], "--sigma", repr(p["turbulence_sigma_m_s"]),
           "--length", repr(p["turbulence_length_m"]), "--seed", str(p["turbulence_seed"]),
           "--npz", str(npz), "--json"]
    done = subprocess.run(cmd, cwd=tmp_path, env=node_env(DOMAIN), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout)["regime"] == "forced"
    with np.load(npz) as z:
        rows, names, t = z["rows"], list(z["columns"]), z["sim_time_s"]
    assert rows.shape[0] == n + 1          # simulate's record holds t = 0 .. duration
    np.testing.assert_array_equal(t[:n], col["sim_time_s"])
    assert set(names) <= set(col), set(names) - set(col)
    assert np.std(col["root_pitch.position"]) > 0 and np.std(col["inputs.gust_m_s"]) > 0
    assert np.std(col["inputs.actuator_rad"]) > 0
    for j, name in enumerate(names):
        scale = max(float(np.max(np.abs(rows[:n, j]))), 1e-300)
        worst = float(np.max(np.abs(col[name] - rows[:n, j])))
        assert worst <= 1e-12 * scale, (name, worst, scale)
