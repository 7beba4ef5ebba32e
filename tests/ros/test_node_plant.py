"""The node and an offline run drive the same plant (flutter_sim.plant.Plant): sim_node, run in
real time on the suite's DDS domain + 24 with noise, a chirp excitation and Dryden turbulence,
records a bag whose ``sample_block`` holds the same samples as ``Plant`` stepped offline with
the parameters the bag itself records (metadata custom_data ``flutter_sim.parameters``), to
1e-12 of each column's range. The real-time run batches its steps by the wall clock (and
falls behind on a busy machine: only its stamps change); the samples must not see it."""


import numpy as np

from . import recorded_run, suite_domain

DOMAIN = suite_domain(30)
DURATION_S = 1.0
FS = 2000


def test_node_and_offline_plant_give_the_same_samples(tmp_path):

    from flutter_sim.plant import Plant

    settings, col = recorded_run(tmp_path, DOMAIN, {
        "duration_s": DURATION_S, "noise_std": 1e-4, "noise_seed": 7,
        "excitation_type": "chirp_linear", "turbulence_model": "dryden"})
    n = col["sim_time_s"].size
    assert n == int(DURATION_S * FS)
    np.testing.assert_array_equal(col["sim_time_s"], np.arange(n) / FS)

    plant = Plant(settings, warm=False)
    plant.integrate(n)
    plant.anchor(0)
    blocks = plant.take(n, flush=True).blocks
    offline = np.concatenate([b[0] for b in blocks])
    names = plant.channels + [c for c in col if c.startswith("inputs.")]   # the bag's order
    assert offline.shape == (n, len(names))
    assert np.std(col["root_pitch.position"]) > 0 and np.std(col["inputs.gust_m_s"]) > 0
    for j, name in enumerate(names):
        scale = max(float(np.max(np.abs(offline[:, j]))), 1e-300)
        worst = float(np.max(np.abs(col[name] - offline[:, j])))
        assert worst <= 1e-12 * scale, (name, worst, scale)
