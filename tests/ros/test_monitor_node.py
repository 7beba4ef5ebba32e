"""The flutter_monitor node over real DDS between real processes: sim_node streams a damped
point in turbulence (124 m/s, von Karman 1 m/s), flutter_monitor (its own process, launched
as the console script) publishes labelled estimate rows on /flutter_monitor/estimates that a
plain rclpy subscriber of the test reads back; the critical mode matches sim_node's own
/ground_truth (frequency 1 %; damping within 50 %: the output-only estimate's statistical
spread on ~10 s of data is 1 / sqrt(zeta omega T) = 16 %, so 3 sigma), no onset alarm, and
the estimates bag it records at shutdown holds the same rows (scorer's reader)."""

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from . import RosSide, latched_qos, node_env, start_node, stop_node, suite_domain

DOMAIN = suite_domain(25)
MONITOR = Path(sys.executable).parent / "flutter_monitor"


def test_monitor_node_estimates_over_dds(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    from flutter_sim.monitor.estimates import decode_estimates
    from flutter_sim.bag.monitor_io import read_run

    ros = RosSide(DOMAIN)
    rows, truths = [], []
    ros.node.create_subscription(
        Float64MultiArray, "/flutter_monitor/estimates",
        lambda m: rows.extend(decode_estimates(m.data, m.layout.dim[1].label)), 100)
    ros.node.create_subscription(DiagnosticArray, "/ground_truth", truths.append, latched_qos())
    log = open(tmp_path / "monitor.log", "w")
    mon = subprocess.Popen([str(MONITOR), "--ros-args", "-p",
                            f"record_dir:={tmp_path / 'estimates'}"], cwd=tmp_path,
                           env=node_env(DOMAIN), stdout=log, stderr=subprocess.STDOUT)
    sim = start_node(tmp_path, DOMAIN, {"airspeed": 124.0, "freeplay_deg": 0.0,
                                        "turbulence_model": "von_karman",
                                        "turbulence_sigma_m_s": 1.0, "turbulence_seed": 3,
                                        "record": False, "duration_s": 14.0})
    try:
        got = ros.spin_until(lambda: sum(r["final"] == 0.0 for r in rows) >= 3, 90.0, sim)
        assert got, (tmp_path / "monitor.log").read_text()
        ros.spin_until(lambda: sim.poll() is not None, 60.0)
    finally:
        stop_node(sim)
        mon.send_signal(signal.SIGINT)
        mon.wait(30)
    ros.spin_for(0.5)
    truth = {kv.key: float(kv.value) for kv in truths[-1].status[0].values}
    k = int(truth["flutter_mode"])
    f_true = truth[f"gap_closed/mode_{k}/frequency_hz"]
    z_true = truth[f"gap_closed/mode_{k}/damping_ratio"]
    last = [r for r in rows if np.isfinite(r["frequency_hz"])][-1]
    assert abs(last["airspeed_m_s"] - 124.0) < 0.05
    assert abs(last["frequency_hz"] - f_true) <= 0.01 * f_true, (last, f_true)
    assert abs(last["damping_ratio"] - z_true) <= 0.5 * z_true, (last, z_true)
    assert all(r["lco_alarm"] == 0.0 for r in rows)
    recorded = read_run([tmp_path / "estimates"]).estimates
    assert len(recorded) >= len(rows) and recorded[0]["stamp_s"] == rows[0]["stamp_s"]
    ros.close()
