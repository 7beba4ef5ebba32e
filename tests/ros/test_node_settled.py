"""Issue 15: the node's settled label agrees with ``flutter-sim simulate`` on every case of the
10-case subset of tests/test_settled_regimes.py (there simulate, the sweep and the analysis of a
bag agree with each other), heard from another process over DDS (domain + 34).

One node runs every case: an atomic set of airspeed and freeplay_deg, then ``~/reset`` (a new
run from alpha0, as simulate's). The node's settled label is the ``settled_regime`` of its
regime diagnostics once ``settled`` is true and the quiet twin's reference has arrived
(``unforced_regime`` set: the live call then has the twin's lambda_1, as a chaotic call needs),
or ``divergent`` when the run halts at the amplitude bound. The node runs at factor 5: on a busy
machine it slips (the trajectory does not: sim time is only late), and the test waits for
sim time. simulate's label is taken at 8 s (the issue's T); the subset's labels are the same at
4, 8 and 16 s (checked when the subset was chosen, and the point of classify_record).
"""

import json

from . import RosSide, latched_qos, log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(34)
SUBSET = [(120.0, 0.0), (130.0, 0.05), (130.0, 0.5), (135.0, 0.05), (140.0, 0.5),
          (145.0, 0.2), (150.0, 1.0), (155.0, 0.2), (125.0, 1.0), (160.0, 0.0)]
ALPHA0_DEG = 0.1
#: the monitor's settled call needs 8 s of record and 3 agreeing checks a second apart: a
#: label taken at 12 s of the episode or later has had 2 checks at least with the reference
SETTLED_BY_S = 12.0


def _simulate_label(u, g, capsys):
    from flutter_sim.cli import main

    assert main(["simulate", "--airspeed", str(u), "--freeplay-deg", str(ALPHA0_DEG * g),
                 "--alpha0-deg", str(ALPHA0_DEG), "--duration", "8", "--json"]) == 0
    return json.loads(capsys.readouterr().out)["regime"]


def test_node_settled_label_agrees_with_simulate_on_the_subset(tmp_path, capsys):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    want = {(u, g): _simulate_label(u, g, capsys) for u, g in SUBSET}
    ros = RosSide(DOMAIN)
    diags, events = [], []

    def on_diag(msg):
        for st in msg.status:
            if st.name == "/sim_node: regime":
                diags.append({kv.key: kv.value for kv in st.values} | {"message": st.message})
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    ros.node.create_subscription(String, "/run_events", lambda m: events.append(json.loads(m.data)),
                                 latched_qos(50))
    proc = start_node(tmp_path, DOMAIN, {"record": False, "real_time_factor": 5.0,
                                         "initial_pitch_deg": ALPHA0_DEG})
    got = {}
    try:
        client = AsyncParameterClient(ros.node, "sim_node")
        reset = ros.node.create_client(Trigger, "/sim_node/reset")
        assert client.wait_for_services(timeout_sec=60.0), log_text(proc)
        assert reset.wait_for_service(timeout_sec=30.0)
        for u, g in SUBSET:
            res = ros.wait_future(client.set_parameters_atomically([
                Parameter("airspeed", Parameter.Type.DOUBLE, u),
                Parameter("freeplay_deg", Parameter.Type.DOUBLE, ALPHA0_DEG * g)]), 30.0)
            assert res.result.successful, res.result.reason
            n_events = len(events)
            assert ros.wait_future(reset.call_async(Trigger.Request()), 30.0).success
            assert ros.spin_until(lambda: any(e["event"] == "reset" for e in events[n_events:]),
                                  30.0), (u, g, events[n_events:], log_text(proc)[-3000:])
            del diags[:]

            def label():
                if any(e["event"] == "diverged" for e in events[n_events:]):
                    return "divergent"
                for d in reversed(diags):
                    if (float(d["sim_time_s"]) >= SETTLED_BY_S and d["settled"] == "true"
                            and d["unforced_regime"]):
                        return d["settled_regime"]
                return None
            assert ros.spin_until(lambda: label() is not None, 120.0, proc), \
                (u, g, diags[-1:] if diags else None, log_text(proc)[-2000:])
            got[(u, g)] = label()
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    assert got == want, {k: (got.get(k), want[k]) for k in want if got.get(k) != want[k]}
    assert {"damped", "lco", "chaotic", "divergent"} <= set(got.values())
