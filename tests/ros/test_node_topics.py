"""sim_node as a real process on DDS domain 66: every documented topic arrives in another
process with its documented type and units; sample_block carries every integrated sample,
complete and gapless; root_pitch and tip_accel/* are those samples through the anti-aliasing
filter, decimated to publish_rate_hz; with publish_clock the stamps equal /clock, and a second
/clock publisher is warned about; the node ends itself after duration_s with exit code 0; a
second node runs beside it under ``-r __ns:=/fin2``."""

import math

import numpy as np
import pytest

from . import REPO, RosSide, latched_qos, log_text, sensor_qos, start_node, stop_node, suite_domain

DOMAIN = suite_domain(6)
FS = 2000
RATE = 400             # publish_rate_hz default
M = FS // RATE
DURATION = 1.5
K_ALPHA = 120.0        # config/fin.yaml hinge.k_alpha_nm_per_rad (Lee & Kim 1995)
FREEPLAY_DEG = 0.005
REGIMES = {"damped", "lco", "chaotic", "divergent"}
NOISE = 1e-5           # the second fin's sensor noise, in each channel's SI unit


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, String

    work = tmp_path_factory.mktemp("topics")
    ros = RosSide(DOMAIN)
    got = {k: [] for k in ("pitch", "le", "te", "regime", "diag", "clock", "events", "fin2",
                           "block")}
    n = ros.node
    # the sample topics are volatile (REP 2003): the node starts its clock once these readers
    # have matched; sample_block keeps a transient-local history, so a late match still
    # gets its first blocks
    sensor = sensor_qos()
    late = sensor_qos(transient_local=True)
    n.create_subscription(JointState, "/root_pitch", got["pitch"].append, sensor, raw=True)
    n.create_subscription(Imu, "/tip_accel/leading_edge", got["le"].append, sensor, raw=True)
    n.create_subscription(Imu, "/tip_accel/trailing_edge", got["te"].append, sensor, raw=True)
    n.create_subscription(Float64MultiArray, "/sample_block", got["block"].append, late, raw=True)
    # a second /clock publisher while the node publishes /clock: the node must warn
    n.create_publisher(Clock, "/clock", 10)
    n.create_subscription(String, "/regime", got["regime"].append, latched_qos())
    n.create_subscription(String, "/run_events", got["events"].append, latched_qos(20))
    n.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, 100)
    n.create_subscription(Clock, "/clock", got["clock"].append, sensor_qos(1000))
    n.create_subscription(String, "/fin2/regime", got["fin2"].append, latched_qos())
    ros.spin_for(0.3)
    import time

    t_start = time.time()
    main = start_node(work, DOMAIN, {"duration_s": DURATION, "real_time_factor": 1.0,
                                     "publish_clock": True, "record_dir": str(work / "runs")})
    fin2 = start_node(work, DOMAIN, {"duration_s": 2.0, "real_time_factor": 1.0,
                                     "record_dir": str(work / "runs_fin2"),
                                     "noise_std": NOISE, "noise_seed": 7},
                      "-r", "__ns:=/fin2", "--params-file", str(REPO / "config" / "sim_node.yaml"),
                      log_name="fin2.log")
    try:
        ros.spin_until(lambda: main.poll() is not None and fin2.poll() is not None, 90.0)
        ros.spin_for(0.5)  # drain what is in flight
        codes = (stop_node(main), stop_node(fin2))
    finally:
        ros.close()
    return {"got": got, "codes": codes, "log": log_text(main), "fin2_log": log_text(fin2),
            "work": work, "t_start": t_start}


def _decode(raws, cls):
    from rclpy.serialization import deserialize_message

    return [deserialize_message(r, cls) for r in raws]


def _stamps(msgs):
    return np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])


def test_node_exits_zero_after_duration(run):
    assert run["codes"] == (0, 0), run["log"][-3000:]
    assert "duration_s 1.5 reached" in run["log"]


def _block_table(run):
    """sample_block rows of the run: {column: (n,) array}."""
    from std_msgs.msg import Float64MultiArray

    msgs = _decode(run["got"]["block"], Float64MultiArray)
    cols = msgs[0].layout.dim[1].label.split(",")
    table = np.concatenate([np.asarray(m.data).reshape(m.layout.dim[0].size, len(cols))
                            for m in msgs])
    return {c: table[:, i] for i, c in enumerate(cols)}


def test_sample_block_holds_every_integrated_sample(run):
    b = _block_table(run)
    st = b["stamp_sec"].astype(np.int64) * 10**9 + b["stamp_nanosec"].astype(np.int64)
    n = int(FS * DURATION)
    assert st.size == n                                   # every sample, none extra
    assert np.all(np.diff(st) == 10**9 // FS)             # gapless, in order
    assert np.array_equal(b["sim_time_s"], np.arange(n) / FS)
    alpha, rate = b["root_pitch.position"], b["root_pitch.velocity"]
    moment = b["root_pitch.effort"]
    # starts from the paper's initial condition: a rigid pitch of 0.1 deg
    assert alpha[0] == pytest.approx(math.radians(0.1), rel=1e-6)
    # effort is the freeplay hinge moment of Eq. (12) [N m] with k_alpha = 120 N m/rad
    s = math.radians(FREEPLAY_DEG)
    expected = np.where(np.abs(alpha) <= s, 0.0, K_ALPHA * (alpha - np.sign(alpha) * s))
    assert np.allclose(moment, expected, rtol=1e-9, atol=1e-12)
    # velocity is d(alpha)/dt [rad/s]: at the dominant pitch frequency f0 its spectral
    # amplitude is 2 pi f0 times alpha's
    tail = slice(len(alpha) // 3, None)
    win = np.hanning(alpha[tail].size)
    spec_a = np.abs(np.fft.rfft((alpha[tail] - alpha[tail].mean()) * win))
    spec_v = np.abs(np.fft.rfft((rate[tail] - rate[tail].mean()) * win))
    freqs = np.fft.rfftfreq(alpha[tail].size, 1.0 / FS)
    k = np.argmax(spec_a[1:]) + 1
    assert 50.0 < freqs[k] < 200.0          # the flutter-mode range, Table 2: 114 Hz
    assert spec_v[k] / spec_a[k] == pytest.approx(2 * np.pi * freqs[k], rel=0.05)


def test_root_pitch_is_the_antialiased_decimated_block(run):
    """root_pitch sample j is the block's samples through the FIR, at sample j * M, stamped
    with that sample's stamp: the node's filter is the documented one."""
    from sensor_msgs.msg import JointState

    from flutter_sim.dynamics.decimation import design_antialias

    b = _block_table(run)
    bst = b["stamp_sec"].astype(np.int64) * 10**9 + b["stamp_nanosec"].astype(np.int64)
    msgs = _decode(run["got"]["pitch"], JointState)
    st = _stamps(msgs)
    assert all(m.name == ["root_pitch"] for m in msgs[:50])
    assert np.all(np.diff(st) == 10**9 // RATE)           # gapless at the publish rate
    assert st[0] == bst[0]
    filt = design_antialias(FS, M, 0.35 * RATE)
    d = filt.delay
    # the last outputs need d samples past the end of the run: at most d / M + 1 are missing
    assert int(FS * DURATION) // M - len(msgs) <= d // M + 1
    alpha = b["root_pitch.position"]
    padded = np.concatenate([np.full(d, alpha[0]), alpha, np.full(d, np.nan)])
    idx = np.arange(len(msgs)) * M
    want = np.array([filt.taps @ padded[i:i + filt.taps.size] for i in idx])
    got = np.array([m.position[0] for m in msgs])
    assert np.allclose(got, want, rtol=0, atol=1e-12 * np.abs(alpha).max())
    assert np.array_equal(st, bst[idx])


def test_tip_accel_imu_per_sensor(run):
    """After the anti-aliasing filter the published stream's strongest line is the pitch
    motion's (the filter itself: tests/test_decimation.py)."""
    from sensor_msgs.msg import Imu, JointState

    pitch = _decode(run["got"]["pitch"], JointState)
    alpha = np.array([m.position[0] for m in pitch])
    for key, frame in (("le", "leading_edge"), ("te", "trailing_edge")):
        msgs = _decode(run["got"][key], Imu)
        assert len(msgs) == len(pitch)
        assert np.array_equal(_stamps(msgs), _stamps(pitch))
        assert {m.header.frame_id for m in msgs} == {frame}
        assert all(m.orientation_covariance[0] == -1.0 for m in msgs)   # REP 145
        az = np.array([m.linear_acceleration.z for m in msgs])
        assert np.all(np.isfinite(az)) and np.any(az != 0.0)
        tail = slice(len(az) // 3, None)
        win = np.hanning(az[tail].size)
        spec_a = np.abs(np.fft.rfft((alpha[tail] - alpha[tail].mean()) * win))
        spec_z = np.abs(np.fft.rfft((az[tail] - az[tail].mean()) * win))
        k = np.argmax(spec_a[1:]) + 1
        assert abs(np.argmax(spec_z[1:]) + 1 - k) <= 2        # the pitch line dominates
        rates = np.array([[m.angular_velocity.x, m.angular_velocity.y] for m in msgs])
        assert np.all(np.isfinite(rates)) and np.any(rates != 0.0)


def test_regime_and_diagnostics(run):
    regimes = [m.data for m in run["got"]["regime"]]
    assert regimes and set(regimes) <= REGIMES
    every = [s for arr in run["got"]["diag"] for s in arr.status]
    diags = [s for s in every if s.name == "/sim_node: regime"]
    # the first live call waits for 0.5 s of settling, a full 0.5 s window and the dwell:
    # about 1.2 s of this 1.5 s run
    assert len(diags) >= 1
    assert float({kv.key: kv.value for kv in diags[0].values}["sim_time_s"]) >= 1.0
    levels = {"damped": 0, "lco": 1, "chaotic": 1, "divergent": 2}
    for st in diags:
        assert st.message in REGIMES
        level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
        assert level == levels[st.message]
        values = {kv.key: kv.value for kv in st.values}
        for key in ("amplitude_rad", "frequency_hz", "growth_rate_1_s", "airspeed_m_s",
                    "gap_ratio"):
            assert key in values
        assert float(values["airspeed_m_s"]) == 130.0
        assert float(values["gap_ratio"]) == pytest.approx(0.05)
    assert diags[-1].message == regimes[-1]


def test_clock_and_events(run):
    """publish_clock: /clock carries sim time, anchored at the system time when the run
    started (a bag opens at its date, not 1970), and every stamp published is a /clock value."""
    import json

    from sensor_msgs.msg import JointState

    clocks = np.array([c.clock.sec * 10**9 + c.clock.nanosec for c in run["got"]["clock"]])
    assert clocks.size > 10 and np.all(np.diff(clocks) > 0)
    st = _stamps(_decode(run["got"]["pitch"], JointState))
    b = _block_table(run)
    bst = b["stamp_sec"].astype(np.int64) * 10**9 + b["stamp_nanosec"].astype(np.int64)
    # /clock steps by output samples: each value is the stamp of a root_pitch message sent
    # (at the end: the run's last samples, whose filtered outputs need samples past the end)
    assert np.isin(clocks[clocks <= st[-1]], st).all()
    assert np.isin(clocks[clocks > st[-1]], bst).all() and clocks[-1] == bst[-1]
    assert abs(st[0] * 1e-9 - run["t_start"]) < 30.0
    events = [json.loads(m.data) for m in run["got"]["events"]]
    assert events[0]["event"] == "start" and events[0]["parameters"]["airspeed"] == 130.0
    assert events[0]["time_source"] == "publish_clock"
    assert events[0]["episode_start_s"] == pytest.approx(st[0] * 1e-9, abs=1e-6)


def test_second_clock_publisher_is_warned(run):
    assert "another /clock publisher appeared" in run["log"], run["log"][-2000:]


def test_namespaced_second_fin(run):
    assert run["got"]["fin2"], run["fin2_log"][-2000:]
    from flutter_sim.bag.reader import read_bag
    from . import only_bag

    bag = read_bag(only_bag(run["work"] / "runs_fin2"))
    assert bag.pitch.time_s.size == int(2.0 * FS)         # every sample, from sample_block
    assert bag.message_counts["/fin2/root_pitch"] >= int(2.0 * RATE) - 6
    assert "/fin2/tip_accel/leading_edge" in bag.message_counts
    # it read config/sim_node.yaml (the -p values given after it win)
    assert bag.parameters["record_dir"] == str(run["work"] / "runs_fin2")
    assert bag.parameters["airspeed"] == 130.0 and bag.parameters["freeplay_deg"] == 0.005


def test_sensor_noise_has_the_set_deviation(run):
    """Noise is added per channel after the physics: outside the freeplay gap the published
    effort - k (position - s sign) = n_effort - k n_position, whose standard deviation is
    noise_std sqrt(1 + k^2) for independent channels (k = 120 N m/rad)."""
    from rosbags.highlevel import AnyReader

    from flutter_sim.bag.reader import read_bag
    from flutter_sim.dynamics.decimation import design_antialias
    from . import only_bag

    bag = only_bag(run["work"] / "runs_fin2")
    blocks = read_bag(bag)             # the noisy samples before the anti-aliasing filter
    alpha, effort = blocks.pitch.pitch_rad, blocks.pitch.hinge_moment_nm
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/fin2/tip_accel/trailing_edge"]
        imu = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    s = math.radians(FREEPLAY_DEG)
    out = np.abs(alpha) > s + 6 * NOISE          # surely outside the gap
    resid = effort[out] - K_ALPHA * (alpha[out] - np.sign(alpha[out]) * s)
    assert out.sum() > 200
    assert np.std(resid) == pytest.approx(NOISE * math.sqrt(1 + K_ALPHA**2), rel=0.15)
    # the published covariance is the noise variance after the filter: sum of taps^2
    gain = design_antialias(FS, M, 0.35 * RATE).noise_gain
    assert imu[0].linear_acceleration_covariance[0] == pytest.approx((NOISE * gain) ** 2)
