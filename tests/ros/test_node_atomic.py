"""Parameter calls apply atomically and inputs are warned per topic (issue 17, items 2 and 4),
on the suite's DDS domain + 25: setting every parameter to the value it has (what ``ros2 param
load`` of the node's own dump does) restarts nothing and emits no run_events event; one call
changing two restart parameters is one restart, whose event names both; a non-finite value on
each input topic is warned once per topic (on main the flag was shared: the second topic's NaN
went unwarned)."""

import json
import math

from . import RosSide, latched_qos, log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(31)
EPISODE = {"start", "restart", "reset", "parameters", "time_source"}


def test_param_reload_is_a_no_op_and_a_set_is_one_restart(tmp_path):
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import Float64, String

    from flutter_sim.ros.parameters import PARAMETERS

    ros = RosSide(DOMAIN)
    events = []
    ros.node.create_subscription(String, "/run_events", lambda m: events.append(json.loads(m.data)),
                                 latched_qos(20))
    cmd = ros.node.create_publisher(Float64, "/pitch_command", 10)
    dist = ros.node.create_publisher(Float64, "/hinge_moment_disturbance", 10)
    proc = start_node(tmp_path, DOMAIN, {"record": False})
    try:
        client = AsyncParameterClient(ros.node, "sim_node")
        assert client.wait_for_services(timeout_sec=60.0), log_text(proc)
        assert ros.spin_until(lambda: any(e["event"] == "start" for e in events), 60.0, proc), \
            log_text(proc)
        names = [n for n, spec in PARAMETERS.items() if spec.apply != "fixed"] + ["use_sim_time"]
        values = ros.wait_future(client.get_parameters(names)).values
        dump = [Parameter(n, value=parameter_value_to_python(v)) for n, v in zip(names, values)]
        n0 = len(events)
        res = ros.wait_future(client.set_parameters(dump))
        assert all(r.successful for r in res.results), [r.reason for r in res.results]
        res = ros.wait_future(client.set_parameters_atomically(dump))
        assert res.result.successful, res.result.reason
        ros.spin_for(1.5)
        # (falling_behind / caught_up may come on a busy machine: not what is tested here)
        assert [e["event"] for e in events[n0:] if e["event"] in EPISODE] == [], events[n0:]
        # two restart parameters in one call: one restart naming both
        res = ros.wait_future(client.set_parameters_atomically([
            Parameter("initial_pitch_deg", Parameter.Type.DOUBLE, 0.2),
            Parameter("actuator_bandwidth_hz", Parameter.Type.DOUBLE, 80.0)]))
        assert res.result.successful, res.result.reason
        assert ros.spin_until(lambda: any(e["event"] in EPISODE for e in events[n0:]), 20.0, proc), \
            log_text(proc)
        ros.spin_for(1.5)
        new = [e for e in events[n0:] if e["event"] in EPISODE]
        assert [e["event"] for e in new] == ["restart"], new
        assert new[0]["changed"] == {"initial_pitch_deg": 0.2, "actuator_bandwidth_hz": 80.0}
        # non-finite inputs: one warning per topic, not one for both
        for _ in range(2):
            cmd.publish(Float64(data=math.nan))
            dist.publish(Float64(data=math.inf))
            ros.spin_for(0.5)
        ros.spin_for(1.0)
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    text = log_text(proc)
    assert text.count("pitch_command: ignored the non-finite value nan") == 1, text[-2000:]
    assert text.count("hinge_moment_disturbance: ignored the non-finite value inf") == 1, text[-2000:]


def test_reset_keeps_the_whole_run_stats(tmp_path):
    # factor 50 is beyond what the node can integrate (the Simulator alone: ~29x on this
    # machine idle), so each episode falls behind once; the run stats printed at exit count
    # both episodes' (on main ~/reset zeroed them: 1)
    from std_srvs.srv import Trigger

    from . import STATS_RE

    ros = RosSide(DOMAIN)
    proc = start_node(tmp_path, DOMAIN, {"record": False, "real_time_factor": 50.0})
    try:
        reset = ros.node.create_client(Trigger, "/sim_node/reset")
        assert reset.wait_for_service(timeout_sec=60.0), log_text(proc)
        assert ros.spin_until(lambda: "falling behind" in log_text(proc), 60.0, proc), log_text(proc)
        assert ros.wait_future(reset.call_async(Trigger.Request()), 30.0).success
        assert ros.spin_until(lambda: log_text(proc).count("falling behind") >= 2, 60.0, proc), \
            log_text(proc)
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    stats = json.loads(STATS_RE.search(log_text(proc)).group(1))
    assert stats["behind_episodes"] >= 2, stats
