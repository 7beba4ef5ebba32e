"""The node's bag, read back with ``rosbags`` (not our writer) and with Foxglove's own readers
(Node.js), on the suite's DDS domain + 8: SIGINT and SIGTERM leave a complete, finalised bag
holding every sample in order, the parameter change and the run's configuration;
``flutter-sim analyze`` on it gives the live classification of each segment; SIGKILL after
5 s leaves an indexed bag missing at most the last second, with a metadata.yaml that matches
it within the last flush and the type hashes the live graph reports; a full disk stops the
recording with an ERROR while the node streams on; ``flutter-sim replay`` republishes a bag
with its timing and every message."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from . import RosSide, latched_qos, log_text, node_env, only_bag, sensor_qos, start_node, stop_node, suite_domain

DOMAIN = suite_domain(8)
FS = 2000
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"


def _rosbags_read(bag):
    """topic -> list of (log time ns, message), via rosbags only."""
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        counts = {c.topic: c.msgcount for c in reader.connections}
    return out, counts


def _stamps(msgs):
    return np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs])


def _block_stamps(msgs, column=None):
    """Stamps [ns] of every sample in the sample_block messages (log time, message) pairs, or
    the values of ``column``."""
    out = []
    for _, m in msgs:
        names = m.layout.dim[1].label.split(",")
        rows = np.asarray(m.data).reshape(-1, len(names))
        out.append(rows[:, names.index(column)] if column else
                   rows[:, 0].astype(np.int64) * 10**9 + rows[:, 1].astype(np.int64))
    return np.concatenate(out)


def _assert_every_sample(msgs):
    """One episode: sim time gapless at 1/FS; stamps increasing, by 1/FS except where a node
    that fell behind re-stamped from the clock (forward jumps, reported as slipped)."""
    sim = _block_stamps(msgs, "sim_time_s")
    assert np.allclose(np.diff(sim), 1.0 / FS, rtol=0, atol=1e-9)
    steps = np.diff(_block_stamps(msgs))
    assert np.all(steps >= 10**9 // FS)
    return sim


@pytest.fixture(scope="module")
def sigint_run(tmp_path_factory):
    """135 m/s (damped), then 150 m/s (divergent) mid-run, freeplay 0; stopped with SIGINT."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String

    work = tmp_path_factory.mktemp("bag")
    ros = RosSide(DOMAIN)
    regimes = []
    ros.node.create_subscription(String, "/regime", lambda m: regimes.append(m.data), latched_qos())
    t_start = time.time()
    proc = start_node(work, DOMAIN, {"airspeed": 135.0, "freeplay_deg": 0.0,
                                     "real_time_factor": 2.0, "record_dir": str(work / "runs")})
    try:
        params = AsyncParameterClient(ros.node, "sim_node")
        assert params.wait_for_services(timeout_sec=30.0)
        assert ros.spin_until(lambda: regimes[-1:] == ["damped"], 30.0), log_text(proc)
        ros.spin_for(0.5)
        fut = params.set_parameters([Parameter("airspeed", Parameter.Type.DOUBLE, 150.0)])
        assert ros.wait_future(fut).results[0].successful
        assert ros.spin_until(lambda: regimes[-1:] == ["divergent"], 40.0), log_text(proc)
        ros.spin_for(0.5)
        code = stop_node(proc, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.close()
    return {"code": code, "bag": only_bag(work / "runs"), "work": work, "log": log_text(proc),
            "live": regimes, "t_start": t_start}


def test_sigint_closes_a_complete_bag(sigint_run, foxglove):
    assert sigint_run["code"] == 0, sigint_run["log"][-3000:]
    bag = sigint_run["bag"]
    fox = foxglove(bag)
    msgs, counts = _rosbags_read(bag)
    blocks = _block_stamps(msgs["/sample_block"])
    assert blocks.size > FS  # more than a second of sim time
    # every integrated sample, in order, in ROS time (the run started at the system time)
    assert abs(blocks[0] * 1e-9 - sigint_run["t_start"]) < 60.0
    _assert_every_sample(msgs["/sample_block"])
    pitch = msgs["/root_pitch"]
    st = _stamps(pitch)
    assert [t for t, _ in pitch] == st.tolist()                # log time = header stamp
    assert np.isin(st, blocks).all()                           # published = decimated samples
    for s in ("leading_edge", "trailing_edge"):
        imu = msgs[f"/tip_accel/{s}"]
        assert np.array_equal(_stamps(imu), st)
        assert imu[0][1].header.frame_id == s
    # finalised: the mcap library finds the summary; metadata.yaml has the final counts
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == sum(counts.values())
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == counts
    assert set(counts) >= {"/root_pitch", "/tip_accel/leading_edge", "/tip_accel/trailing_edge",
                           "/sample_block", "/inputs", "/ground_truth",
                           "/regime", "/run_events", "/diagnostics", "/parameter_events"}
    assert {t: v["count"] for t, v in fox["topics"].items()} == counts


def test_bag_holds_parameter_change_and_configuration(sigint_run, repo_root):
    from flutter_sim.bag.reader import read_mcap_metadata
    from flutter_sim.config import config_to_mapping, load_fin_config

    msgs, _ = _rosbags_read(sigint_run["bag"])
    changes = [(t, {p.name: p.value.double_value for p in ev.changed_parameters})
               for t, ev in msgs["/parameter_events"]]
    assert [c for _, c in changes] == [{"airspeed": 150.0}]
    st = _stamps(msgs["/root_pitch"])
    assert st[0] < changes[0][0] < st[-1]
    meta = read_mcap_metadata(sigint_run["bag"])
    fin = yaml.safe_load(meta["flutter_sim.fin_config"]["yaml"])
    assert fin == config_to_mapping(load_fin_config(repo_root / "config" / "fin.yaml"))
    params = {k: json.loads(v) for k, v in meta["flutter_sim.parameters"].items()}
    assert params["airspeed"] == 135.0 and params["freeplay_deg"] == 0.0
    assert params["sample_rate_hz"] == FS


def test_analyze_matches_the_live_classification(sigint_run):
    out = subprocess.run([str(FLUTTER_SIM), "analyze", str(sigint_run["bag"]), "--json",
                          "--plot", str(sigint_run["work"] / "plots")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    segs = summary["segments"]
    assert [s["airspeed_m_s"] for s in segs] == [135.0, 150.0]
    assert [s["regime"] for s in segs] == ["damped", "divergent"]
    assert [s["live_regime"] for s in segs] == ["damped", "divergent"]
    assert sigint_run["live"][-1] == "divergent"
    assert len(list((sigint_run["work"] / "plots").glob("*.png"))) == 2


def _live_type_hashes(ros, topics):
    """topic -> RIHS01 hash the live graph reports for its publisher."""
    out = {}
    for topic in topics:
        infos = ros.node.get_publishers_info_by_topic(topic)
        assert infos, topic
        th = infos[0].topic_type_hash
        out[topic] = th if isinstance(th, str) else str(th)
    return out


def test_sigkill_leaves_a_readable_bag(tmp_path, foxglove):
    from rosgraph_msgs.msg import Clock

    ros = RosSide(DOMAIN)
    clock = []
    ros.node.create_subscription(
        Clock, "/clock", lambda m: clock.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    proc = start_node(tmp_path, DOMAIN, {"real_time_factor": 1.0, "publish_clock": True,
                                         "record_dir": str(tmp_path / "runs")})
    try:
        assert ros.spin_until(lambda: clock, 30.0), log_text(proc)
        ros.spin_for(5.0)
        live_hashes = _live_type_hashes(ros, ["/root_pitch", "/tip_accel/leading_edge", "/clock",
                                              "/regime", "/diagnostics"])
        proc.send_signal(signal.SIGKILL)
        last_live = clock[-1]
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.close()
    assert proc.returncode == -signal.SIGKILL
    bag = only_bag(tmp_path / "runs")
    msgs, _ = _rosbags_read(bag)          # no repair step: the file is valid as left
    st = _block_stamps(msgs["/sample_block"])
    _assert_every_sample(msgs["/sample_block"])
    assert last_live - st[0] > 4.0e9
    # SIGKILL loses at most the last flush period (the recorder's 1 s), plus a busy machine's
    # lateness of that flush
    assert st[-1] >= last_live - 1.75e9, (st[-1], last_live)
    # and the offline tools cope with the summary-less file
    from flutter_sim.bag.analyze import analyze_bag

    summary = analyze_bag(bag)
    assert summary["samples"] == st.size
    assert summary["segments"][0]["regime"] in ("damped", "lco", "chaotic")
    # Foxglove's indexed reader opens it as left, and metadata.yaml (what `ros2 bag info`
    # trusts) states the file's counts, or lags them by at most the last flush (1 s)
    fox = foxglove(bag)
    text = (bag / "metadata.yaml").read_text()
    assert "&id" not in text
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    in_yaml = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    in_file = {t: v["count"] for t, v in fox["topics"].items()}
    assert set(in_yaml) == set(in_file)
    lag = in_file["/root_pitch"] - in_yaml["/root_pitch"]
    assert 0 <= lag <= 1.2 * FS, (in_yaml, in_file)
    assert all(0 <= in_file[t] - in_yaml[t] <= 1.2 * FS for t in in_file), (in_yaml, in_file)
    # the type hashes rosbag2 would write: those the live graph reports
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in info["topics_with_message_count"]}
    for topic, live in live_hashes.items():
        assert hashes[topic] == live, topic
        assert fox["topics"][topic]["topic_type_hash"] == live, topic


def test_sigterm_closes_a_complete_bag(tmp_path, foxglove):
    proc = start_node(tmp_path, DOMAIN, {"record_dir": str(tmp_path / "runs"),
                                         "real_time_factor": 2.0})
    try:
        bag = None
        end = time.monotonic() + 60.0
        while time.monotonic() < end and bag is None:   # wait for 1 s of sim time in the file
            time.sleep(0.25)
            bags = list((tmp_path / "runs").glob("*/metadata.yaml")) if (tmp_path / "runs").is_dir() else []
            if bags:
                info = yaml.safe_load(bags[0].read_text())["rosbag2_bagfile_information"]
                if info["duration"]["nanoseconds"] > 1e9:
                    bag = bags[0].parent
        assert bag is not None, log_text(proc)
        code = stop_node(proc, signal.SIGTERM)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 0, log_text(proc)[-3000:]
    fox = foxglove(bag)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == {t: v["count"] for t, v in fox["topics"].items()}
    assert "rosbag2" in fox["metadata"]      # written at close only: the bag was finalised


def test_full_disk_stops_recording_while_the_node_streams_on(tmp_path, foxglove):
    """record_dir on a 320 KiB tmpfs (a private mount namespace): the disk fills within
    seconds; the node logs an ERROR, publishes an ERROR diagnostic and a recording_failed run
    event, and streams on; SIGINT still ends it with 0; the bag opens in rosbags, mcap and
    Foxglove's reader without repair."""
    import small_fs
    from diagnostic_msgs.msg import DiagnosticArray
    from mcap.reader import make_reader
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    reason = small_fs.available()
    if reason:
        pytest.skip(f"no small filesystem here ({reason}); tests/test_bag.py covers the writer")
    mnt, out = tmp_path / "mnt", tmp_path / "out"
    ros = RosSide(DOMAIN, name="disk_listener")
    events, errors, stamps = [], [], []
    ros.node.create_subscription(String, "/run_events", lambda m: events.append(json.loads(m.data)),
                                 latched_qos(20))
    ros.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda a: errors.extend(s for s in a.status if s.name.endswith(": recording")), 50)
    ros.node.create_subscription(
        JointState, "/root_pitch",
        lambda m: stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), sensor_qos())
    cmd = [str(Path(sys.executable).parent / "sim_node"), "--ros-args",
           "-p", f"record_dir:={mnt / 'runs'}", "-p", "real_time_factor:=1.0"]
    log = open(tmp_path / "node.log", "w")
    proc = subprocess.Popen(small_fs.command(mnt, 320, out, cmd), cwd=tmp_path,
                            env=node_env(DOMAIN), stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)   # its own process group: killed whole
    proc.log_path = tmp_path / "node.log"
    try:
        failed = lambda: any(e["event"] == "recording_failed" for e in events)
        assert ros.spin_until(failed, 60.0), log_text(proc)[-3000:]
        at_failure = stamps[-1] if stamps else 0.0
        assert ros.spin_until(lambda: stamps and stamps[-1] > at_failure + 1.0, 30.0), \
            log_text(proc)[-3000:]   # still streaming, a sim second later
        assert proc.poll() is None
        ros.spin_until(lambda: errors, 5.0)
        code = stop_node(proc, signal.SIGINT)
    finally:
        if proc.poll() is None:
            import os

            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        ros.close()
    text = log_text(proc)
    assert code == 0, text[-3000:]
    assert "Traceback" not in text
    assert "[ERROR]" in text and "recording stopped: No space left on device" in text
    ev = [e for e in events if e["event"] == "recording_failed"][0]
    assert ev["errno"] == 28 and "No space left on device" in ev["error"]
    assert errors and errors[0].level in (2, b"\x02") and "No space left on device" in errors[0].message
    bag = only_bag(out / "runs")
    msgs, counts = _rosbags_read(bag)
    st = _stamps(msgs["/root_pitch"])
    # evenly spaced to the stamps' nanosecond rounding; a slip after falling behind (the node
    # re-stamps from its clock, README "Falling behind") may open a forward step on a busy
    # machine, never a step back
    d = np.diff(st)
    even = np.abs(d - np.median(d)) <= 1000          # [ns]
    assert st.size > 100 and (d > 0).all() and np.mean(even) > 0.99, np.unique(d)[:10]
    with open(next(bag.glob("*.mcap")), "rb") as f:
        stats = make_reader(f).get_summary().statistics.message_count
    # metadata.yaml (rosbags' msgcount) counts exactly what the file holds, = the summary
    # statistics = the decoded messages (issue 17: when the disk filled at the yaml write, in
    # one run of three, the yaml lagged the file by one chunk, ~411 messages, even after
    # SIGINT; bag/recorder.py now takes that chunk back out or rewrites the yaml in place)
    assert stats == sum(counts.values()) == sum(len(v) for v in msgs.values())
    fox = foxglove(bag)
    assert fox["topics"]["/root_pitch"]["count"] == st.size


def test_replay_republishes_with_timing(sigint_run):
    """Every message arrives, in order, and the replay keeps the bag's timing. The pacing is
    measured on the DDS source timestamps (when the replay published), so a busy subscriber
    process does not change the result; the replay waits for acknowledgements, so a busy
    subscriber loses nothing."""
    from sensor_msgs.msg import JointState

    msgs, counts = _rosbags_read(sigint_run["bag"])
    ros = RosSide(DOMAIN, name="replay_listener")
    sources = []
    ros.node.create_subscription(JointState, "/root_pitch",
                                 lambda raw, info: sources.append(info["source_timestamp"]),
                                 sensor_qos(), raw=True)
    rate = 2.0
    proc = subprocess.Popen([str(FLUTTER_SIM), "replay", str(sigint_run["bag"]), "--rate",
                             str(rate), "--topic", "/root_pitch", "--start-delay", "30",
                             "--wait-for-subscribers", "1"],
                            env=node_env(DOMAIN), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    n = counts["/root_pitch"]
    try:
        ros.spin_until(lambda: proc.poll() is not None and len(sources) >= n, 180.0)
        ros.spin_for(0.2)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.close()
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert f"/root_pitch: {n} messages" in out
    assert len(sources) == n, (len(sources), n)
    assert sources == sorted(sources)
    span_bag = (_stamps(msgs["/root_pitch"])[-1] - _stamps(msgs["/root_pitch"])[0]) * 1e-9
    span_live = (sources[-1] - sources[0]) * 1e-9
    import re

    waited = float(re.search(r"([0-9.]+) s of it waiting for acknowledgements", err).group(1))
    # never ahead of the schedule; behind it by the acknowledgement waits (a busy subscriber)
    # and by at most a few seconds of a busy machine
    assert span_bag / rate * 0.98 <= span_live <= span_bag / rate + waited + 3.0, \
        (span_live, span_bag / rate, waited)
