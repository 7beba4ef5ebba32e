"""sim_node's inputs and ground truth over real DDS, driven from another process (issue 8,
items 3 and 4): pitch_command and hinge_moment_disturbance reach the actuator and the hinge and
are recorded per sample on ``inputs``; the airspeed ramps at airspeed_rate without a jump; the
excitation generator is set by parameters; the latched ``ground_truth`` topic arrives on every
condition change with labelled fields equal to flutter_sim.analysis.flutter.ground_truth (the same
numbers as ``flutter-sim flutter --at U``), and all of it is in the bag."""

import math

import numpy as np
import pytest

from . import (RosSide, latched_qos, log_text, only_bag, sample_block_rows, start_node, stop_node,
               suite_domain)

DOMAIN = suite_domain(21)
COMMAND_RAD = 2e-3
DISTURBANCE_NM = 0.01
RAMP = (131.0, 2.0)                # target [m/s], rate [m/s per s]
SINE = {"excitation_type": "sine", "excitation_amplitude_deg": 0.02, "excitation_f0_hz": 50.0,
        "excitation_duration_s": 0.2}


def _truth_values(msg):
    st = msg.status[0]
    return st.name, {kv.key: float(kv.value) for kv in st.values}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from . import sensor_qos

    work = tmp_path_factory.mktemp("inputs")
    ros = RosSide(DOMAIN)
    truths, samples = [], [0]
    ros.node.create_subscription(DiagnosticArray, "/ground_truth", truths.append, latched_qos())
    ros.node.create_subscription(JointState, "/root_pitch",
                                 lambda m: samples.__setitem__(0, samples[0] + 1), sensor_qos())
    cmd = ros.node.create_publisher(Float64, "/pitch_command", 10)
    dist = ros.node.create_publisher(Float64, "/hinge_moment_disturbance", 10)
    proc = start_node(work, DOMAIN, {"airspeed": 130.0, "real_time_factor": 2.0,
                                     "record_dir": str(work / "runs")})
    out = {"work": work}
    try:
        params = AsyncParameterClient(ros.node, "sim_node")
        assert params.wait_for_services(timeout_sec=60.0), log_text(proc)
        assert ros.spin_until(lambda: truths, 30.0), log_text(proc)
        out["first_truth"] = truths[0]
        ros.spin_until(lambda: cmd.get_subscription_count() and dist.get_subscription_count(), 10.0)
        assert ros.spin_until(lambda: samples[0] > 1000, 30.0), log_text(proc)   # running
        for _ in range(3):
            cmd.publish(Float64(data=COMMAND_RAD))
            dist.publish(Float64(data=DISTURBANCE_NM))
            ros.spin_for(0.1)
        ros.spin_for(0.5)
        set_ = lambda *ps: ros.wait_future(params.set_parameters(list(ps))).results  # noqa: E731
        assert all(r.successful for r in set_(
            Parameter("airspeed_rate", Parameter.Type.DOUBLE, RAMP[1]),
            Parameter("airspeed", Parameter.Type.DOUBLE, RAMP[0])))
        assert ros.spin_until(lambda: _truth_values(truths[-1])[1]["airspeed_m_s"] == RAMP[0],
                              90.0), log_text(proc)
        types = {str: Parameter.Type.STRING, float: Parameter.Type.DOUBLE}
        # one atomic call: the non-atomic service sets each parameter on its own (ROS
        # semantics), so a tick between two of them would arm the sine twice
        res = ros.wait_future(params.set_parameters_atomically(
            [Parameter(k, types[type(v)], v) for k, v in SINE.items()]))
        assert res.result.successful, res.result.reason
        ros.spin_for(1.0)
        bad = set_(Parameter("excitation_type", Parameter.Type.STRING, "square"))
        out["refused"] = bad[0].reason
        out["descriptors"] = ros.wait_future(params.describe_parameters(
            ["airspeed_rate", "actuator_bandwidth_hz", "excitation_type", "command_wait_s"])).descriptors
        out["truths"] = list(truths)
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    out["bag"] = only_bag(work / "runs")
    return out


def _bag(bag):
    from rosbags.highlevel import AnyReader

    msgs = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            if conn.topic in ("/root_pitch", "/inputs", "/ground_truth", "/parameter_events",
                              "/sample_block"):
                msgs.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return msgs


def test_ground_truth_topic_has_labelled_fields_equal_to_the_core(run):
    from flutter_sim.config import load_fin_config
    from flutter_sim.analysis.flutter import ground_truth
    from flutter_sim.system import build_aeroelastic_model

    name, kv = _truth_values(run["first_truth"])
    assert name == "/sim_node: ground truth"
    model = build_aeroelastic_model(load_fin_config(), "fm")
    truth = ground_truth(model, 130.0, 1.225, 0.0, airspeeds=np.arange(5.0, 400.0 + 1e-9, 5.0))
    want = dict(truth.key_values())
    assert set(kv) == set(want)
    for k, v in want.items():
        assert kv[k] == pytest.approx(v, rel=1e-8, abs=1e-12), k
    assert kv["margin_m_s"] == pytest.approx(kv["flutter_speed_m_s"] - 130.0, abs=1e-6)
    # Table 2: the state space on the refit over k <= 1.5 (FM), 140.39 m/s, within 0.1 % of p-k 140.42
    assert kv["flutter_speed_m_s"] == pytest.approx(140.39, abs=0.05)


def test_ground_truth_follows_every_condition_change(run):
    speeds = [_truth_values(m)[1]["airspeed_m_s"] for m in run["truths"]]
    assert speeds[0] == 130.0 and speeds[-1] == RAMP[0]
    # the ramp's intermediate speeds were published (at most every 0.25 s of wall time)
    assert len({s for s in speeds if 130.0 < s < RAMP[0]}) >= 1
    assert all(b >= a for a, b in zip(speeds, speeds[1:]))
    msgs = _bag(run["bag"])
    recorded = [float({kv.key: kv.value for kv in m.status[0].values}["airspeed_m_s"])
                for _, m in msgs["/ground_truth"]]
    assert recorded[0] == 130.0 and recorded[-1] == RAMP[0]


def test_commands_disturbance_ramp_and_excitation_are_applied_and_recorded(run):
    msgs = _bag(run["bag"])
    pitch, inputs = msgs["/root_pitch"], msgs["/inputs"]
    stamp = lambda m: m.header.stamp.sec * 10**9 + m.header.stamp.nanosec  # noqa: E731
    # inputs: one message per root_pitch message (publish_rate_hz), same stamps; every
    # integrated sample's inputs are in sample_block's last columns, equal at those stamps
    assert len(inputs) == len(pitch)
    in_stamps = np.array([stamp(m) for _, m in inputs])
    assert np.array_equal(in_stamps, [stamp(m) for _, m in pitch])
    block_stamps, block = sample_block_rows(msgs["/sample_block"])
    at = np.searchsorted(block_stamps, in_stamps)
    assert np.array_equal(block_stamps[at], in_stamps)
    assert abs(in_stamps.size * 5 - block_stamps.size) <= 5 * 8
    names = list(inputs[0][1].name)
    assert names == ["pitch_command", "actuator", "hinge_disturbance", "airspeed", "gust"]
    topic = {"command_rad": [m.position[0] for _, m in inputs],
             "actuator_rad": [m.position[1] for _, m in inputs],
             "disturbance_nm": [m.effort[2] for _, m in inputs],
             "airspeed_m_s": [m.velocity[3] for _, m in inputs]}
    for name, values in topic.items():   # the applied values, not filtered
        assert np.array_equal(block[f"inputs.{name}"][at], values), name
    # every integrated sample (2 kHz) from here on; the ramp and the burst are defined in sim
    # time (a slip on a busy machine re-stamps, it does not stretch sim time)
    t = block["sim_time_s"]
    command, delta = block["inputs.command_rad"], block["inputs.actuator_rad"]
    moment, speed = block["inputs.disturbance_nm"], block["inputs.airspeed_m_s"]
    on = np.nonzero(command != 0.0)[0][0]
    assert command[on] == COMMAND_RAD
    # the disturbance is held exactly from its first sample on, zero before it. The two inputs
    # come on two topics, in two executor callbacks, so the loop may integrate a chunk (80
    # samples at factor 2) between them: a 5-sample window between them failed once in a
    # fresh clone with a CPU burner. Both within the 0.1 s of wall (400 samples at factor 2)
    # before the test sends them again
    d_on = np.nonzero(moment != 0.0)[0][0]
    assert np.all(moment[:d_on] == 0.0) and np.all(moment[d_on:] == DISTURBANCE_NM)
    assert abs(int(d_on) - int(on)) <= int(0.1 * 2.0 * 2000)
    # the order-2 100 Hz actuator has settled on the held command 0.05 s later
    later = on + int(0.05 * 2000)
    assert delta[later] == pytest.approx(COMMAND_RAD, rel=0.01)
    # the ramp: from 130 to 131 m/s in steps of 0.1 m/s, at 2 m/s per s of sim time
    assert speed[0] == 130.0 and speed[-1] == RAMP[0]
    steps = np.diff(speed)
    assert np.all(steps >= 0.0) and np.max(steps) <= 0.1 + 1e-9
    up = np.nonzero((speed > 130.0) & (speed < RAMP[0]))[0]
    rate = np.polyfit(t[up], speed[up], 1)[0]     # through the 0.1 m/s quantisation
    assert rate == pytest.approx(RAMP[1], rel=0.05)
    # the sine: 0.2 s at 50 Hz, 0.02 deg on top of the held command
    exc = command - COMMAND_RAD
    burst = np.nonzero(np.abs(exc) > 1e-9)[0]
    burst = burst[burst > up[-1]]
    assert (t[burst[-1]] - t[burst[0]]) == pytest.approx(0.2, abs=0.002)
    assert np.max(np.abs(exc[burst])) == pytest.approx(math.radians(0.02), rel=0.01)
    # the pitch follows delta: its mean moved by about the command (the fin is stiff in pitch)
    alpha = block["root_pitch.position"]
    assert np.mean(alpha[later:up[0]]) == pytest.approx(COMMAND_RAD, rel=0.3)


def test_input_parameters_have_units_ranges_and_refuse_bad_values(run):
    d = {x.name: x for x in run["descriptors"]}
    assert "[m/s per s]" in d["airspeed_rate"].description
    assert d["airspeed_rate"].floating_point_range[0].to_value == 100.0
    assert "[Hz]" in d["actuator_bandwidth_hz"].description
    assert "chirp_log" in d["excitation_type"].additional_constraints
    assert "excitation_type" in run["refused"] and "square" in run["refused"]
