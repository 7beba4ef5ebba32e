"""sim_node on a clamped, hinge-less fin (config/agard445_6.yaml, the AGARD 445.6 wing): no
pitch DOF and no freeplay, so the node streams the linear fin and says so in its log; its bag
holds the sensor streams, and root_pitch is identically zero."""

import numpy as np

from . import REPO, log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(33)
FS = 2000
RATE = 400              # publish_rate_hz default: root_pitch and tip_accel/* decimated
DURATION = 0.5


def test_clamped_fin_streams_the_linear_fin(tmp_path):
    from flutter_sim.bag.reader import read_bag
    from . import only_bag

    proc = start_node(tmp_path, DOMAIN, {
        "fin_config": str(REPO / "config" / "agard445_6.yaml"), "duration_s": DURATION,
        "real_time_factor": 1.0, "airspeed": 150.0, "freeplay_deg": 0.01,
        "record_dir": str(tmp_path / "runs")})
    try:
        proc.wait(timeout=180)
    finally:
        code = stop_node(proc)
    log = log_text(proc)
    assert code == 0, log[-3000:]
    assert "clamped root in the fin config: no pitch DOF, no freeplay; streaming the linear fin" in log
    bag = read_bag(only_bag(tmp_path / "runs"))
    n = int(DURATION * FS)
    assert bag.pitch.time_s.size == n                  # every sample, from sample_block
    # decimated: the last outputs need the filter's half length (15 ms) beyond the run's end
    n_out = int(DURATION * RATE)
    assert n_out - 7 <= bag.message_counts["/root_pitch"] <= n_out
    for topic in ("/tip_accel/tip_leading_edge", "/tip_accel/tip_trailing_edge", "/inputs"):
        assert bag.message_counts[topic] == bag.message_counts["/root_pitch"], topic
    assert np.all(bag.pitch.pitch_rad == 0.0) and np.all(bag.pitch.hinge_moment_nm == 0.0)
    acc = bag.sensors["tip_leading_edge"].normal_accel_m_s2
    assert np.max(np.abs(acc)) > 0.0  # the fin moves: it starts from the twisted pitch field
