"""Bag layer without a running node: CDR encoding against rclpy, the MCAP/rosbag2 writer read
back by independent readers (rosbags, the mcap library), crash safety, repair, analysis, and
the parameter table's validation."""

import math
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml

from flutter_sim.bag.analyze import analyze_bag
from flutter_sim.bag.reader import read_bag, read_mcap_metadata, repair_mcap
from flutter_sim.bag.recorder import BagRecorder, qos_profile_dict
from flutter_sim.ros import messages as m
from flutter_sim.ros.parameters import PARAMETERS, coerce, validate


# --- CDR against rclpy.serialization -----------------------------------------------------------

def _same_bytes_but_padding(ours: bytes, theirs: bytes, padding) -> None:
    assert len(ours) == len(theirs)
    pad = set(padding)
    diff = [i for i in range(len(ours)) if ours[i] != theirs[i] and i not in pad]
    assert diff == [], f"bytes differ at {diff[:10]}"


def test_joint_state_cdr_matches_rclpy_byte_for_byte():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    tpl = m.joint_state_template("root_pitch")
    for stamp_ns, pos, vel, eff in [(0, 0.0, 0.0, 0.0), (1_500_000_123, 1.7e-3, -2.5, 0.19),
                                    (86_400_000_000_001, -math.pi, 1e300, -5e-324)]:
        ours = tpl.encode(stamp_ns, position=pos, velocity=vel, effort=eff)
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.name = ["root_pitch"]
        msg.position, msg.velocity, msg.effort = [pos], [vel], [eff]
        # rclpy leaves alignment padding uninitialised: every other byte must agree
        _same_bytes_but_padding(ours, serialize_message(msg), tpl.padding)
        back = deserialize_message(ours, JointState)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(stamp_ns, 10**9)
        assert back.name == ["root_pitch"]
        assert list(back.position) == [pos] and list(back.velocity) == [vel]
        assert list(back.effort) == [eff]


def test_imu_cdr_matches_rclpy_byte_for_byte():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu

    tpl = m.imu_template("trailing_edge", linear_acceleration_variance=0.25,
                         angular_velocity_variance=4e-6)
    ours = tpl.encode(2_000_000_500, linear_acceleration_z=-981.0, angular_velocity_x=0.3,
                      angular_velocity_y=-0.7)
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 2, 500
    msg.header.frame_id = "trailing_edge"
    msg.orientation.w = 0.0
    msg.orientation_covariance[0] = -1.0   # REP 145: no orientation
    msg.angular_velocity.x, msg.angular_velocity.y = 0.3, -0.7
    msg.linear_acceleration.z = -981.0
    for i in (0, 4, 8):
        msg.linear_acceleration_covariance[i] = 0.25
        msg.angular_velocity_covariance[i] = 4e-6
    _same_bytes_but_padding(ours, serialize_message(msg), tpl.padding)
    back = deserialize_message(ours, Imu)
    assert back.header.frame_id == "trailing_edge"
    assert back.orientation_covariance[0] == -1.0
    assert back.linear_acceleration.z == -981.0


def test_string_and_clock_cdr_match_rclpy():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    assert m.encode_string_msg("divergent") == serialize_message(String(data="divergent"))
    c = Clock()
    c.clock.sec, c.clock.nanosec = 12, 345
    assert m.encode_clock(12_000_000_345) == serialize_message(c)


def test_parameter_event_cdr_reads_back_in_rclpy_and_rosbags():
    from rclpy.serialization import deserialize_message
    from rcl_interfaces.msg import ParameterEvent
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    raw = m.encode_parameter_event(3_000_000_001, "/fin2/sim_node",
                                   {"airspeed": 145.0, "sample_rate_hz": 4000, "record": True,
                                    "basis": "direct"})
    ev = deserialize_message(raw, ParameterEvent)
    assert (ev.stamp.sec, ev.stamp.nanosec, ev.node) == (3, 1, "/fin2/sim_node")
    vals = {p.name: p.value for p in ev.changed_parameters}
    assert (vals["airspeed"].type, vals["airspeed"].double_value) == (3, 145.0)
    assert (vals["sample_rate_hz"].type, vals["sample_rate_hz"].integer_value) == (2, 4000)
    assert (vals["record"].type, vals["record"].bool_value) == (1, True)
    assert (vals["basis"].type, vals["basis"].string_value) == (4, "direct")
    store = get_typestore(Stores.EMPTY)
    name = "rcl_interfaces/msg/ParameterEvent"
    store.register(get_types_from_msg(m.message_definition(name), name))
    back = store.deserialize_cdr(raw, name)   # strict about the message size
    assert back.changed_parameters[0].value.double_value == 145.0


def test_encode_block_rows_are_independent_messages():
    tpl = m.joint_state_template()
    stamps = np.array([0, 500_000, 1_000_000])
    rows = tpl.encode_block(stamps, position=np.array([1.0, 2.0, 3.0]),
                            velocity=np.zeros(3), effort=np.zeros(3))
    assert rows.shape == (3, tpl.size)
    assert rows[2].tobytes() == tpl.encode(1_000_000, position=3.0, velocity=0.0, effort=0.0)
    with pytest.raises(ValueError, match="no field"):
        tpl.encode_block(stamps, torque=np.zeros(3))


def test_message_definition_holds_every_dependency():
    text = m.message_definition("sensor_msgs/msg/Imu")
    for dep in ("MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3"):
        assert dep in text
    from rosbags.typesys import get_types_from_msg

    assert "sensor_msgs/msg/Imu" in get_types_from_msg(text, "sensor_msgs/msg/Imu")
    with pytest.raises(ValueError, match="pkg/msg/Name"):
        m.message_definition("Imu")


# --- the writer, read back independently ---------------------------------------------------------

def _write_bag(path, n=3000, fs=2000.0, compression="zstd", close=True, chunk_bytes=1 << 20):
    rec = BagRecorder(path, compression=compression, chunk_bytes=chunk_bytes,
                      custom_data={"flutter_sim.parameters": '{"airspeed": 130.0}'})
    rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
    rec.add_topic("/tip_accel/leading_edge", m.IMU, m.message_definition(m.IMU))
    rec.add_topic("/regime", "std_msgs/msg/String", m.message_definition("std_msgs/msg/String"),
                  [qos_profile_dict(depth=1, transient_local=True)])
    rec.add_metadata("flutter_sim.fin_config", {"yaml": "hinge: {k_alpha_nm_per_rad: 120.0}\n"})
    t = np.arange(n) / fs
    stamps = np.round(t * 1e9).astype(np.int64)
    pitch = 1e-3 * np.sin(2 * np.pi * 100 * t)
    jt = m.joint_state_template()
    it = m.imu_template("leading_edge")
    rec.write("/regime", int(stamps[0]), m.encode_string_msg("lco"))
    for i in range(0, n, 40):
        s = slice(i, i + 40)
        rec.write_interleaved(["/root_pitch", "/tip_accel/leading_edge"], stamps[s], [
            jt.encode_block(stamps[s], position=pitch[s], velocity=np.gradient(pitch)[s] * fs,
                            effort=120 * pitch[s]),
            it.encode_block(stamps[s], linear_acceleration_z=-pitch[s])])
    if close:
        rec.close()
    return rec, stamps, pitch


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_bag_reads_back_with_rosbags_in_order(tmp_path, compression):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    _, stamps, pitch = _write_bag(bag, compression=compression, chunk_bytes=64 << 10)
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            "/root_pitch": 3000, "/tip_accel/leading_edge": 3000, "/regime": 1}
        conn = [c for c in reader.connections if c.topic == "/root_pitch"]
        got = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(conn)]
        qos = [c for c in reader.connections if c.topic == "/regime"][0].ext.offered_qos_profiles
    assert [t for t, _ in got] == stamps.tolist()
    assert np.array_equal([g.position[0] for _, g in got], pitch)
    assert got[1][1].header.stamp.nanosec == 500_000
    assert "TRANSIENT_LOCAL" in str(qos[0].durability).upper()
    # the mcap library: summary, compressed chunks, metadata record
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 6001
    assert len(summary.chunk_indexes) > 1
    assert {ci.compression for ci in summary.chunk_indexes} == {compression}
    assert all(ci.compressed_size < ci.uncompressed_size for ci in summary.chunk_indexes)
    assert read_mcap_metadata(bag)["flutter_sim.fin_config"]["yaml"].startswith("hinge")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 6001 and info["storage_identifier"] == "mcap"
    assert info["custom_data"]["flutter_sim.parameters"] == '{"airspeed": 130.0}'


def test_mcap_ros2_decoder_reads_the_bag(tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    bag = tmp_path / "bag"
    _write_bag(bag, n=400)
    msgs = list(read_ros2_messages(str(next(bag.glob("*.mcap"))), topics=["/tip_accel/leading_edge"]))
    assert len(msgs) == 400
    assert msgs[0].ros_msg.orientation_covariance[0] == -1.0


def test_unfinished_bag_is_readable_up_to_the_last_flush(tmp_path):
    """A copy taken while the writer is still open (what SIGKILL leaves behind)."""
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    rec, stamps, _ = _write_bag(bag, n=2000, close=False, chunk_bytes=16 << 10)
    rec.flush()
    snap = tmp_path / "snap"
    shutil.copytree(bag, snap)
    rec.write_block("/root_pitch", stamps[-1:] + 1, m.joint_state_template().encode_block(
        stamps[-1:] + 1, position=np.zeros(1)))  # unflushed: may be lost
    with AnyReader([snap]) as reader:
        n = sum(1 for c, _, _ in reader.messages() if c.topic == "/root_pitch")
    assert n == 2000
    rec.close()


def test_repair_cut_file(tmp_path, foxglove):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    _write_bag(bag, n=4000, chunk_bytes=16 << 10)
    f = next(bag.glob("*.mcap"))
    data = f.read_bytes()
    # cut in the middle of the data section (as a full disk would)
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(Exception):
        with AnyReader([bag]) as reader:
            list(reader.messages())
    assert repair_mcap(bag) is True
    assert repair_mcap(bag) is False
    with AnyReader([bag]) as reader:
        times = [t for c, t, _ in reader.messages() if c.topic == "/root_pitch"]
    assert 0 < len(times) < 4000
    assert times == sorted(times) and times[0] == 0
    assert np.all(np.diff(times) == 500_000)   # no gap: whole chunks kept
    # indexed again (Foxglove), and metadata.yaml states what was kept
    fox = foxglove(bag)
    assert fox["topics"]["/root_pitch"]["count"] == len(times)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == sum(t["count"] for t in fox["topics"].values())


def test_recorder_refuses_bad_input(tmp_path):
    rec = BagRecorder(tmp_path / "b")
    with pytest.raises(ValueError, match="not added"):
        rec.write("/nope", 0, b"\x00\x01\x00\x00")
    rec.add_topic("/regime", "std_msgs/msg/String", m.message_definition("std_msgs/msg/String"))
    with pytest.raises(ValueError, match="already added"):
        rec.add_topic("/regime", "std_msgs/msg/String", "")
    with pytest.raises(ValueError, match="negative log time"):
        rec.write("/regime", -1, m.encode_string_msg("x"))
    rec.close()
    with pytest.raises(ValueError, match="closed"):
        rec.write("/regime", 0, m.encode_string_msg("x"))
    with pytest.raises(ValueError, match="not empty"):
        BagRecorder(tmp_path / "b")
    with pytest.raises(ValueError, match="compression"):
        BagRecorder(tmp_path / "c", compression="gzip")


# --- analysis of a recorded run ------------------------------------------------------------------

def test_analyze_segments_of_a_synthetic_run(tmp_path):
    """Two segments: a decaying 110 Hz oscillation (damped), then one growing at 8 1/s
    (divergent); each segment's offline regime must match the analytic behaviour."""
    import json

    bag = tmp_path / "bag"
    rec = BagRecorder(bag)
    rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
    rec.add_topic("/run_events", "std_msgs/msg/String", m.message_definition("std_msgs/msg/String"))
    fs, a0 = 2000.0, math.radians(0.1)
    params = {"airspeed": 135.0, "freeplay_deg": 0.0, "initial_pitch_deg": 0.1}
    t = np.arange(4000) / fs
    x1 = a0 * np.exp(-6.0 * t) * np.cos(2 * np.pi * 110 * t)
    x2 = 0.3 * a0 * np.exp(8.0 * t) * np.cos(2 * np.pi * 110 * t)
    jt = m.joint_state_template()
    for k, (x, p, ev) in enumerate([(x1, params, "start"),
                                    (x2, dict(params, airspeed=150.0), "parameters")]):
        stamps = np.round((t + 2.0 * k) * 1e9).astype(np.int64)
        rec.write("/run_events", int(stamps[0]), m.encode_string_msg(json.dumps(
            {"event": ev, "time_s": stamps[0] * 1e-9, "parameters": p})))
        rec.write_block("/root_pitch", stamps, jt.encode_block(stamps, position=x))
    rec.close()
    summary = analyze_bag(bag, plot_dir=tmp_path / "plots")
    segs = summary["segments"]
    assert [s["regime"] for s in segs] == ["damped", "divergent"]
    assert [s["airspeed_m_s"] for s in segs] == [135.0, 150.0]
    assert [s["samples"] for s in segs] == [4000, 4000]
    assert abs(segs[0]["frequency_hz"] - 110.0) < 3.0
    assert len(summary["figures"]) == 2 and all((tmp_path / "plots").glob("*.png"))


def test_read_bag_rejects_a_non_bag(tmp_path):
    with pytest.raises(ValueError, match="metadata.yaml"):
        read_bag(tmp_path)


# --- the parameter table -------------------------------------------------------------------------

def test_parameter_validation_reasons():
    assert validate("airspeed", 145.0) is None
    assert coerce("airspeed", 145) == 145.0 and isinstance(coerce("airspeed", 145), float)
    assert validate("airspeed", 145) is None          # ros2 param set sends an integer
    assert "not finite" in validate("airspeed", float("nan"))
    assert "outside" in validate("airspeed", -1.0)
    assert "expected float" in validate("airspeed", "fast")
    assert "expected float" in validate("airspeed", True)
    assert "unknown parameter" in validate("wind_speed", 1.0)
    assert "not one of" in validate("basis", "modal")
    assert "expected int" in validate("sample_rate_hz", 2000.5)
    for spec in PARAMETERS.values():
        assert validate(spec.name, spec.default) is None, spec.name
        assert spec.description


def test_sim_node_yaml_holds_the_defaults(repo_root):
    data = yaml.safe_load((repo_root / "config" / "sim_node.yaml").read_text())
    params = data["/**"]["ros__parameters"]
    assert set(params) == set(PARAMETERS)
    for name, value in params.items():
        assert validate(name, value) is None, name
    assert params["airspeed"] == 130.0 and params["freeplay_deg"] == 0.005
    assert params["initial_pitch_deg"] == 0.1 and params["sample_rate_hz"] == 2000
    assert params["record"] is True and params["record_dir"] == "runs"


# --- bags every reader opens: crash safety, type hashes, a full disk ----------------------------

def test_closed_bag_opens_in_foxglove_readers(tmp_path, foxglove):
    bag = tmp_path / "bag"
    _write_bag(bag, n=3000, chunk_bytes=32 << 10)
    fox = foxglove(bag)
    assert fox["topics"]["/root_pitch"]["count"] == 3000
    assert {"flutter_sim.fin_config", "rosbag2"} <= set(fox["metadata"])


def test_open_bag_is_indexed_and_its_yaml_matches_at_every_flush(tmp_path, foxglove):
    """What SIGKILL leaves behind, at several moments: each copy taken while the writer is
    open is an indexed MCAP (Foxglove's McapIndexedReader, mcap's seeking reader) holding
    exactly what metadata.yaml says."""
    from mcap.reader import make_reader

    bag = tmp_path / "bag"
    rec, stamps, _ = _write_bag(bag, n=2, close=False, chunk_bytes=16 << 10)
    jt = m.joint_state_template()
    for k in range(3):
        s = 10**9 + np.arange(k * 700, (k + 1) * 700) * 500_000
        rec.write_block("/root_pitch", s, jt.encode_block(s, position=np.zeros(s.size)))
        rec.flush()
        rec.write_block("/root_pitch", s[-1:] + 250_000, jt.encode_block(
            s[-1:] + 250_000, position=np.zeros(1)))   # buffered, not in the file yet
        snap = tmp_path / f"snap{k}"
        shutil.copytree(bag, snap)
        fox = foxglove(snap)
        info = yaml.safe_load((snap / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        counts = {t["topic_metadata"]["name"]: t["message_count"]
                  for t in info["topics_with_message_count"]}
        assert counts["/root_pitch"] == fox["topics"]["/root_pitch"]["count"] == 701 * (k + 1) + 1
        assert info["message_count"] == sum(t["count"] for t in fox["topics"].values())
        with open(next(snap.glob("*.mcap")), "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary.statistics.channel_message_counts[1] == 701 * (k + 1) + 1
    rec.close()


def test_metadata_yaml_from_its_template_is_the_full_dump_at_every_flush(tmp_path):
    """metadata.yaml is filled into a dumped template at each flush (bag/recorder.py): its text
    must be exactly yaml.dump's of the bag info, also after a topic is added and after the
    custom data change (a new layout), with counts and times of many digits."""
    from flutter_sim.bag.recorder import dump_yaml

    bag = tmp_path / "bag"
    rec, stamps, _ = _write_bag(bag, n=400, close=False, chunk_bytes=4 << 10)
    jt = m.joint_state_template()

    def full() -> str:
        return dump_yaml({"rosbag2_bagfile_information": rec._bag_info()})

    t0 = 1_797_742_919_906_145_036          # a ROS time stamp [ns], 19 digits
    for k in range(4):
        if k == 2:
            rec.add_topic("/inputs", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
        if k == 3:
            rec.custom_data["flutter_sim.card"] = "default"
        s = t0 + np.arange(k * 500, (k + 1) * 500) * 500_000
        rec.write_block("/root_pitch", s, jt.encode_block(s, position=np.full(s.size, 1e-3)))
        rec.flush()
        text = (bag / "metadata.yaml").read_text()
        assert text == full()
        info = yaml.safe_load(text)["rosbag2_bagfile_information"]
        assert info["starting_time"]["nanoseconds_since_epoch"] == 0   # the first write's stamp
        assert info["duration"]["nanoseconds"] == int(s[-1])
        counts = {t["topic_metadata"]["name"]: t["message_count"]
                  for t in info["topics_with_message_count"]}
        assert counts["/root_pitch"] == 400 + 500 * (k + 1)
        assert ("/inputs" in counts) == (k >= 2)
        assert ("flutter_sim.card" in info["custom_data"]) == (k >= 3)
    rec.close()


def test_type_hashes_as_rosbag2_writes_them_and_no_yaml_anchors(tmp_path):
    """type_description_hash (metadata.yaml) and topic_type_hash (MCAP channels): the RIHS01
    hash of REP-2011, equal to the hash rosidl installed with each type."""
    import json as _json

    from mcap.reader import make_reader

    from flutter_sim.bag.type_hash import type_description_file, type_description_hash

    bag = tmp_path / "bag"
    _write_bag(bag, n=100)
    text = (bag / "metadata.yaml").read_text()
    assert "&id" not in text and "*id" not in text
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    for t in info["topics_with_message_count"]:
        tm = t["topic_metadata"]
        stated = _json.loads(type_description_file(tm["type"]).read_text())["type_hashes"][0]
        assert stated["type_name"] == tm["type"]
        assert tm["type_description_hash"] == stated["hash_string"]
        assert tm["type_description_hash"].startswith("RIHS01_") and len(tm["type_description_hash"]) == 71
    # a known value: sensor_msgs/msg/JointState in Jazzy
    assert type_description_hash(m.JOINT_STATE) == \
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    with open(next(bag.glob("*.mcap")), "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
        for ch in channels:
            assert ch.metadata["topic_type_hash"] == type_description_hash(
                {"/root_pitch": m.JOINT_STATE, "/tip_accel/leading_edge": m.IMU,
                 "/regime": "std_msgs/msg/String"}[ch.topic])
            assert "&id" not in ch.metadata["offered_qos_profiles"]


_FILL = r"""
import json, sys
import numpy as np
from flutter_sim.bag.recorder import BagRecorder
from flutter_sim.ros import messages as m
errors = []
rec = BagRecorder(sys.argv[1], chunk_bytes=8 << 10, on_error=errors.append)
rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
jt = m.joint_state_template()
rng = np.random.default_rng(0)   # incompressible values: the file grows
k = 0
while not errors and k < 10**6:
    s = np.arange(k, k + 100) * 500_000
    rec.write_block("/root_pitch", s, jt.encode_block(s, position=rng.normal(size=100)))
    k += 100
rec.write_block("/root_pitch", s + 10**9, jt.encode_block(s + 10**9, position=np.zeros(100)))
rec.close()                                     # after the failure: no error, nothing written
print(json.dumps({"error": str(errors[0]) if errors else None, "errno": errors[0].errno if errors else None,
                  "n_errors": len(errors), "written": k, "in_file": rec.flushed_counts["/root_pitch"]}))
"""


def _check_cut_bag(bag, result, foxglove):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    assert result["n_errors"] == 1 and "recording stopped" in result["error"]
    assert next(bag.glob("*.mcap")).name in result["error"]
    n = result["in_file"]
    assert 0 < n <= result["written"]   # == when metadata.yaml was the write that failed
    with AnyReader([bag]) as reader:                       # no repair step
        times = [t for c, t, _ in reader.messages() if c.topic == "/root_pitch"]
    assert len(times) == n and np.all(np.diff(times) == 500_000)
    with open(next(bag.glob("*.mcap")), "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == n
        f.seek(0)
        assert sum(1 for _ in make_reader(f).iter_messages()) == n
    assert foxglove(bag)["topics"]["/root_pitch"]["count"] == n
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert n - 100 <= info["message_count"] <= n   # within the last flush (a chunk per block of 100)


def test_full_disk_stops_recording_and_leaves_a_valid_bag(tmp_path, foxglove):
    """A tmpfs of 256 KiB fills up (ENOSPC): one error through on_error, the file stays the
    indexed MCAP of the last complete flush, readable by every reader without repair."""
    import json as _json
    import subprocess
    import sys

    import small_fs

    reason = small_fs.available()
    if reason:
        pytest.skip(f"no small filesystem here ({reason}); the RLIMIT_FSIZE test covers the writer")
    mnt, out = tmp_path / "mnt", tmp_path / "out"
    proc = subprocess.run(small_fs.command(mnt, 256, out, [sys.executable, "-c", _FILL,
                                                           str(mnt / "bag")]),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = _json.loads(proc.stdout)
    assert result["errno"] == 28 and "No space left on device" in result["error"]   # ENOSPC
    _check_cut_bag(out / "bag", result, foxglove)


def test_file_size_limit_stops_recording_and_leaves_a_valid_bag(tmp_path, foxglove):
    """The same with the kernel's file-size limit (RLIMIT_FSIZE, EFBIG): no namespace needed."""
    import json as _json
    import resource
    import signal as _signal
    import subprocess
    import sys

    def limit():
        _signal.signal(_signal.SIGXFSZ, _signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    proc = subprocess.run([sys.executable, "-c", _FILL, str(tmp_path / "bag")],
                          capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert proc.returncode == 0, proc.stderr
    result = _json.loads(proc.stdout)
    assert result["errno"] == 27 and "File too large" in result["error"]   # EFBIG
    _check_cut_bag(tmp_path / "bag", result, foxglove)


@pytest.mark.parametrize("size_kb", [224, 232, 240, 248, 256, 264, 272, 280])
def test_full_disk_yaml_matches_the_file_exactly(tmp_path, size_kb):
    """Issue 17: wherever the disk fills -- in a chunk's write or in the metadata.yaml write
    right after it -- and after close(), metadata.yaml counts exactly the messages the file
    holds, which equal the summary statistics and what rosbags (which trusts the yaml)
    decodes. On main the yaml could lag the file by one flush (3491 vs 3898 messages in the
    node), and rosbags then decoded one chunk less than the statistics counted."""
    import json as _json
    import subprocess
    import sys

    import small_fs
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    reason = small_fs.available()
    if reason:
        pytest.skip(f"no small filesystem here ({reason})")
    mnt, out = tmp_path / "mnt", tmp_path / "out"
    proc = subprocess.run(small_fs.command(mnt, size_kb, out, [sys.executable, "-c", _FILL,
                                                               str(mnt / "bag")]),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = _json.loads(proc.stdout)
    bag = out / "bag"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(next(bag.glob("*.mcap")), "rb") as f:
        stats = make_reader(f).get_summary().statistics.message_count
    with AnyReader([bag]) as reader:
        decoded = sum(1 for c, _t, _ in reader.messages() if c.topic == "/root_pitch")
    assert info["message_count"] == stats == decoded == result["in_file"], (
        result["error"], info["message_count"], stats, decoded, result["in_file"])
    assert info["topics_with_message_count"][0]["message_count"] == stats


def test_analyze_prints_sim_time_as_start_and_end(tmp_path):
    """Issue 17: the table's start_s / end_s are sim time from the start (the README shows
    0.000 and 3.000), not the epoch stamps (main printed 1797720667.970); the stamps follow,
    named as ROS time."""
    import json
    import subprocess
    import sys

    bag = tmp_path / "bag"
    rec = BagRecorder(bag)
    rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
    rec.add_topic("/run_events", "std_msgs/msg/String", m.message_definition("std_msgs/msg/String"))
    fs, a0, epoch = 2000.0, math.radians(0.1), 1_797_720_667.0
    t = np.arange(6000) / fs
    x = a0 * np.exp(-6.0 * t) * np.cos(2 * np.pi * 110 * t)
    stamps = np.round((t + epoch) * 1e9).astype(np.int64)
    rec.write("/run_events", int(stamps[0]), m.encode_string_msg(json.dumps(
        {"event": "start", "time_s": stamps[0] * 1e-9,
         "parameters": {"airspeed": 110.0, "initial_pitch_deg": 0.1, "freeplay_deg": 0.0}})))
    rec.write_block("/root_pitch", stamps, m.joint_state_template().encode_block(stamps, position=x))
    rec.close()
    out = subprocess.run([str(Path(sys.executable).parent / "flutter-sim"), "analyze", str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[1].split()[:2] == ["start_s", "end_s"]
    start, end = (float(v) for v in lines[2].split()[:2])
    assert start == pytest.approx(0.0, abs=1e-6) and end == pytest.approx(2.9995, abs=1e-3)
    assert "stamps (ROS time [s]): first sample 1797720667.000000" in out.stdout


def test_node_streams_record_batches_across_a_backward_stamp_jump(tmp_path):
    """The node's Streams hand the output samples to the recorder in batches (drain): a stamp
    base that jumps back between two takes (use_sim_time switched on at runtime) must not
    put decreasing log times into one recorder call (it refuses them, and the loop died so
    with the reverted fixed-stamp queue); both runs' samples are in the bag, in the order
    they were sent, and the bag closes whole."""
    import rclpy
    from rclpy.context import Context
    from rosbags.highlevel import AnyReader

    from flutter_sim.plant.outputs import INPUT_COLUMNS, OutputQueue, sensor_channels
    from flutter_sim.ros.publishing import RECORD_BATCH, Streams

    import os

    ctx = Context()   # a domain of its own (the suite's base + 36, as tests/ros/suite_domain)
    rclpy.init(context=ctx,
               domain_id=int(os.environ.get("FLUTTER_SIM_TEST_DOMAIN_BASE", "60")) + 36)
    node = rclpy.create_node("streams_test", context=ctx)
    try:
        sensors = ["leading_edge"]
        out = Streams(node, sensors, publish_clock=False)
        width = len(sensor_channels(sensors)) + len(INPUT_COLUMNS)
        out.configure(OutputQueue(len(sensor_channels(sensors)), 2000, 5), 0.0)
        rec = BagRecorder(tmp_path / "bag")
        out.add_bag_topics(rec)
        out.recorder = rec
        later = 50 * 10**9 + np.arange(10) * 2_500_000       # on the system clock's base
        earlier = 2 * 10**9 + np.arange(10) * 2_500_000      # then an external /clock's
        out._publish_outputs(np.zeros((10, width)), later)
        assert 0 < out._pending_n < RECORD_BATCH             # held for a batch
        out._publish_outputs(np.ones((10, width)), earlier)   # no ValueError
        out.drain()
        rec.close()
    finally:
        node.destroy_node()
        ctx.try_shutdown()
    with AnyReader([tmp_path / "bag"]) as reader:
        got = [t for c, t, _ in reader.messages() if c.topic == "/root_pitch"]
    assert sorted(got) == sorted([*later.tolist(), *earlier.tolist()])
