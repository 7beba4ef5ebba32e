"""use_sim_time mid-run (issue 17, item 3), on the suite's DDS domain + 26: a /clock that stops
for 3 s warns (log, /diagnostics, run_events ``clock_silent``) instead of stalling silently
(on main the warning fired only before the first /clock), and a /clock that jumps back
restarts the episode at the new time (run_events ``clock_jump``; stamps from the new time)."""

import json

from . import RosSide, latched_qos, log_text, sensor_qos, start_node, stop_node, suite_domain

DOMAIN = suite_domain(26)
STEP_NS = 5_000_000          # the test's clock: 5 ms per message at 200 Hz


def test_clock_silence_warns_and_a_jump_back_restarts(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    ros = RosSide(DOMAIN)
    events, diags, stamps = [], [], []
    ros.node.create_subscription(String, "/run_events", lambda m: events.append(json.loads(m.data)),
                                 latched_qos(20))
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
    ros.node.create_subscription(
        JointState, "/root_pitch",
        lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), sensor_qos())
    pub = ros.node.create_publisher(Clock, "/clock", 10)
    clock = {"ns": 1000 * 10**9, "run": True}

    def tick():
        if clock["run"]:
            clock["ns"] += STEP_NS
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(clock["ns"], 10**9)
            pub.publish(msg)

    ros.node.create_timer(STEP_NS * 1e-9, tick)
    proc = start_node(tmp_path, DOMAIN, {"use_sim_time": True, "record": False})
    try:
        assert ros.spin_until(lambda: any(e["event"] == "start" for e in events), 60.0, proc), \
            log_text(proc)
        ros.spin_for(1.0)
        clock["run"] = False                      # /clock stops mid-run
        assert ros.spin_until(lambda: any(e["event"] == "clock_silent" for e in events), 10.0,
                              proc), log_text(proc)[-2000:]
        ros.spin_for(0.5)   # the /diagnostics array went out just before the event
        silent = [e for e in events if e["event"] == "clock_silent"][0]
        assert silent["silent_s"] >= 2.0
        assert any(s.name.endswith(": clock") and s.level in (1, b"\x01")
                   for a in diags for s in a.status)
        clock["run"] = True
        ros.spin_for(1.0)
        back_to = 500 * 10**9
        clock["ns"] = back_to                     # ... and jumps back 500 s
        assert ros.spin_until(lambda: any(e["event"] == "clock_jump" for e in events), 10.0,
                              proc), log_text(proc)[-2000:]
        jump = [e for e in events if e["event"] == "clock_jump"][0]
        assert jump["to_s"] < 600 < jump["from_s"]
        assert jump["episode_start_s"] < 600
        n = len(stamps)
        assert ros.spin_until(lambda: len(stamps) > n + 20, 20.0, proc), log_text(proc)[-2000:]
        assert back_to <= stamps[-1] < back_to + 100 * 10**9
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    assert "/clock has not moved for" in log_text(proc)
