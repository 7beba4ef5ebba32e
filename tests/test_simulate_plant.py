"""``flutter-sim simulate`` is an offline run of the node's plant (issue 20): its options map
onto the plant settings, so ``simulate --npz`` gives, bit for bit, the ``sample_block`` rows of
a Plant built from the node's parameters with the same values and stepped offline (the same
Simulator calls in the same chunks; no DDS here: tests/ros/test_node_simulate.py compares with
a real node's bag). Non-default values everywhere a mapping could slip: airspeed, damping,
excitation, turbulence seed, sensor noise."""

import numpy as np

from flutter_sim.cli import main


def test_simulate_npz_is_the_plant_run_of_the_same_parameters(tmp_path):
    from flutter_sim.plant import Plant
    from flutter_sim.ros.parameters import defaults

    npz = tmp_path / "run.npz"
    assert main(["simulate", "--airspeed", "125", "--freeplay-deg", "0.005", "--alpha0-deg", "0.1",
                 "--damping", "0.01", "--duration", "0.3", "--excitation", "chirp",
                 "--exc-amplitude-deg", "0.02", "--exc-f0-hz", "20", "--exc-f1-hz", "200",
                 "--exc-duration-s", "1", "--turbulence", "dryden", "--seed", "3",
                 "--noise-std", "1e-4", "--noise-seed", "7", "--npz", str(npz)]) == 0
    with np.load(npz) as z:
        rows, names = z["rows"], list(z["columns"])
    n = int(round(0.3 * 2000)) + 1
    assert rows.shape[0] == n

    p = dict(defaults(), airspeed=125.0, freeplay_deg=0.005, initial_pitch_deg=0.1,
             modal_damping_ratio=0.01, excitation_type="chirp_linear",
             excitation_amplitude_deg=0.02, excitation_f0_hz=20.0, excitation_f1_hz=200.0,
             excitation_duration_s=1.0, turbulence_model="dryden", turbulence_seed=3,
             noise_std=1e-4, noise_seed=7, record=False)
    plant = Plant(p, warm=False)
    plant.integrate(n)
    plant.anchor(0)
    ref = np.concatenate([b[0] for b in plant.take(n, flush=True).blocks])
    assert names == plant.channels + [c for c in names if c.startswith("inputs.")]
    assert np.std(ref[:, names.index("inputs.actuator_rad")]) > 0
    assert np.std(ref[:, names.index("inputs.gust_m_s")]) > 0
    np.testing.assert_array_equal(rows, ref)
