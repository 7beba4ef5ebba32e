"""QoS per REP 2003 (issue 17, item 1), on the suite's DDS domain + 27: root_pitch, tip_accel/*
and inputs are offered reliable + volatile (the system-default profile), so a best-effort
(sensor-data) and a reliable late reader both match, and a late ``ros2 topic echo --once``-style
reader (reliable, depth 10) is not handed a burst of old samples (on main: transient local,
depth 200, 0.5 s of history at once); the latched low-rate topics (regime, run_events,
ground_truth) stay transient local: a late latched reader still gets them."""

import time

from . import RosSide, latched_qos, log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(27)


def test_late_readers_match_and_are_not_flooded(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,
                           qos_profile_sensor_data)
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import String

    proc = start_node(tmp_path, DOMAIN, {"record": False})
    ros = RosSide(DOMAIN)
    try:
        probe = []
        ros.node.create_subscription(String, "/run_events", probe.append, latched_qos(20))
        assert ros.spin_until(lambda: probe, 60.0, proc), log_text(proc)
        ros.spin_for(2.0)   # the stream runs: a reader created now is late
        for topic in ("/root_pitch", "/tip_accel/leading_edge", "/inputs"):
            infos = ros.node.get_publishers_info_by_topic(topic)
            assert infos, topic
            q = infos[0].qos_profile
            assert q.reliability == ReliabilityPolicy.RELIABLE, (topic, q.reliability)
            assert q.durability == DurabilityPolicy.VOLATILE, (topic, q.durability)
        got = {"best_effort": [], "reliable": [], "imu": []}
        created_ns = time.time_ns()
        ros.node.create_subscription(JointState, "/root_pitch",
                                     lambda m: got["best_effort"].append(m), qos_profile_sensor_data)
        ros.node.create_subscription(JointState, "/root_pitch", lambda m: got["reliable"].append(m),
                                     QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        ros.node.create_subscription(Imu, "/tip_accel/leading_edge", lambda m: got["imu"].append(m),
                                     qos_profile_sensor_data)
        latched = {"regime": [], "truth": []}
        ros.node.create_subscription(String, "/regime", latched["regime"].append, latched_qos())
        ros.node.create_subscription(DiagnosticArray, "/ground_truth", latched["truth"].append,
                                     latched_qos())
        assert ros.spin_until(lambda: all(len(v) >= 40 for v in got.values()), 30.0, proc), \
            {k: len(v) for k, v in got.items()}
        assert ros.spin_until(lambda: all(latched.values()), 10.0, proc), latched
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    # no history burst: the first sample a late reader gets was stamped after it was created
    # (the stamps track the system clock within the integration lead, < 0.1 s; the volatile
    # writer keeps nothing for late joiners)
    for kind in ("best_effort", "reliable"):
        first = got[kind][0].header.stamp
        first_ns = first.sec * 10**9 + first.nanosec
        assert first_ns >= created_ns - 100_000_000, (kind, (created_ns - first_ns) * 1e-9)
