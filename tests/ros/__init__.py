"""Helpers for the ROS tests: run ``sim_node`` as a real subprocess on a test's own DDS domain
(loopback only) and talk to it from an rclpy context of the test process."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: the node's "run stats: {json}" line at exit
STATS_RE = re.compile(r"run stats: (\{.*\})")
SIM_NODE = Path(sys.executable).parent / "sim_node"


def suite_domain(offset: int) -> int:
    """A DDS domain id of this suite: $FLUTTER_SIM_TEST_DOMAIN_BASE (default 60) + offset, so
    that two checkouts can run their suites side by side without hearing each other."""
    return int(os.environ.get("FLUTTER_SIM_TEST_DOMAIN_BASE", "60")) + int(offset)


#: the localhost-only Fast DDS profile the suite runs its processes with (docs/hardening.md)
DDS_PROFILE = REPO / "config" / "fastdds_localhost.xml"


def node_env(domain_id: int) -> dict:
    """The environment of a process of the suite: loopback discovery on ``domain_id``, the
    localhost-only Fast DDS profile (unless FASTDDS_DEFAULT_PROFILES_FILE names another;
    Fast DDS 2.14 reads the FASTRTPS_ spelling, Fast DDS 3 the FASTDDS_ one)."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id),
               PYTHONUNBUFFERED="1")
    env.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", str(DDS_PROFILE))
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", env["FASTDDS_DEFAULT_PROFILES_FILE"])
    return env


def _arg(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def start_node(workdir: Path, domain_id: int, params: dict, *ros_args: str,
               log_name: str = "sim_node.log") -> subprocess.Popen:
    """Start ``sim_node --ros-args -p name:=value ...`` in ``workdir``; output to a log file."""
    cmd = [str(SIM_NODE), "--ros-args", *ros_args]   # before -p: the last value given wins
    for k, v in params.items():
        cmd += ["-p", f"{k}:={_arg(v)}"]
    log = open(Path(workdir) / log_name, "w")
    proc = subprocess.Popen(cmd, cwd=workdir, env=node_env(domain_id), stdout=log,
                            stderr=subprocess.STDOUT)
    proc.log_path = Path(workdir) / log_name
    return proc


def log_text(proc) -> str:
    return Path(proc.log_path).read_text()


def stop_node(proc, sig=signal.SIGINT, timeout: float = 30.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


class RosSide:
    """An rclpy context + node + executor of the test process on ``domain_id``."""

    def __init__(self, domain_id: int, name: str = "tester"):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout: float, proc=None) -> bool:
        """Spin until predicate() is true (True) or the timeout / the process ends (False)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def wait_future(self, future, timeout: float = 10.0):
        self.spin_until(future.done, timeout)
        assert future.done(), "service call timed out"
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def sensor_qos(depth: int = 20000, transient_local: bool = False):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                      else DurabilityPolicy.VOLATILE)


def latched_qos(depth: int = 1):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def only_bag(record_dir: Path) -> Path:
    bags = [p for p in Path(record_dir).iterdir() if p.is_dir()]
    assert len(bags) == 1, f"expected one bag in {record_dir}, found {bags}"
    return bags[0]


def sample_block_rows(msgs):
    """The rows of a bag's sample_block messages (std_msgs/Float64MultiArray, an iterable of
    deserialized messages or (time, message) pairs): (stamps [ns] (n,), {column: (n,)})."""
    import numpy as np

    tables, columns = [], None
    for item in msgs:
        msg = item[1] if isinstance(item, tuple) else item
        rows, cols = msg.layout.dim[0].size, msg.layout.dim[1].size
        columns = msg.layout.dim[1].label.split(",")
        tables.append(np.asarray(msg.data, dtype=float).reshape(rows, cols))
    table = np.concatenate(tables)
    col = {c: table[:, i] for i, c in enumerate(columns)}
    stamps = col["stamp_sec"].astype(np.int64) * 10**9 + col["stamp_nanosec"].astype(np.int64)
    return stamps, col


def recorded_run(workdir: Path, domain_id: int, params: dict, timeout: float = 120.0):
    """Run a recording sim_node with ``params`` (a duration_s > 0) to its end; return the
    parameters the bag recorded (metadata custom_data flutter_sim.parameters) and its
    sample_block columns ({column: (n,)}, sample_block_rows)."""
    import json

    import yaml
    from rosbags.highlevel import AnyReader

    proc = start_node(workdir, domain_id, {**params, "record_dir": str(workdir / "runs")})
    try:
        assert proc.wait(timeout) == 0, log_text(proc)[-3000:]
    finally:
        stop_node(proc)
    bag = only_bag(workdir / "runs")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    recorded = json.loads(info["custom_data"]["flutter_sim.parameters"])
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/sample_block"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    return recorded, sample_block_rows(msgs)[1]
