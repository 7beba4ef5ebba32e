"""Soak of sim_node: runs the default case (config/sim_node.yaml values, recording on) at real
time for a long time and prints one JSON object.

* ``rss_slope_mb_per_h``: least-squares slope of the node process's resident set size
  (``VmRSS`` of /proc/<pid>/status, sampled every ``--every`` s) over the run after the
  warm-up (``--warmup`` s: kernels, caches, the bag's first chunks); also the RSS at the
  start and end of the fit and the peak.
* ``sample_block_lost``: sample_block messages missing in a subscriber of this process
  (reliable, depth 1000): each message carries BLOCK_S of consecutive samples, so a gap in
  the stamps of more than one sample period is ``gap / BLOCK_S`` messages lost.
* ``behind_episodes``: the node's own count of falling-behind episodes (its run stats at the
  end), and the count of "falling behind" warnings in its log.
* ``calibration``: bench/_calibration.py, so runs on different machines compare.

Run: ``.venv/bin/python bench/bench_soak.py [--duration 3600] [--every 10] [--warmup 120]
[-p record:=false ...]``
(DDS on loopback, ROS_DOMAIN_ID from the environment, default 66; the localhost-only Fast DDS
profile config/fastdds_localhost.xml unless FASTDDS_DEFAULT_PROFILES_FILE names another).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "66"))
SIM_NODE = Path(sys.executable).parent / "sim_node"
STATS = re.compile(r"run stats: (\{.*\})")


def _env() -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN),
               PYTHONUNBUFFERED="1")
    # Fast DDS 2.14 (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE, Fast DDS 3 the FASTDDS_ name
    profile = str(REPO / "config" / "fastdds_localhost.xml")
    env.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", profile)
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", env["FASTDDS_DEFAULT_PROFILES_FILE"])
    return env


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0      # kB -> MB (MiB)
    raise RuntimeError("no VmRSS")


def slope_mb_per_h(t_s: np.ndarray, rss: np.ndarray) -> float:
    """Least-squares slope of rss [MB] over t [s], in MB/h."""
    if len(t_s) < 3:
        return float("nan")
    a = np.vstack([t_s, np.ones_like(t_s)]).T
    slope, _ = np.linalg.lstsq(a, rss, rcond=None)[0]
    return float(slope * 3600.0)


class BlockCounter:
    """sample_block subscriber in this process: counts messages and the samples missing between
    consecutive messages (from the stamp columns)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64MultiArray

        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=DOMAIN)
        self.node = rclpy.create_node("soak_listener", context=self.context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.count = 0
        self.missing_samples = 0
        self.rows_per_msg = None
        self.dt_ns = None
        self._last_ns = None
        self.node.create_subscription(Float64MultiArray, "/sample_block", self._cb, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _cb(self, msg) -> None:
        rows, cols = msg.layout.dim[0].size, msg.layout.dim[1].size
        labels = msg.layout.dim[1].label.split(",")
        table = np.asarray(msg.data, dtype=float).reshape(rows, cols)
        ns = (table[:, labels.index("stamp_sec")].astype(np.int64) * 10**9
              + table[:, labels.index("stamp_nanosec")].astype(np.int64))
        self.count += 1
        if rows > 1 and self.dt_ns is None:
            self.dt_ns = int(np.median(np.diff(ns)))
            self.rows_per_msg = rows
        if self._last_ns is not None and self.dt_ns:
            gap = int(round((ns[0] - self._last_ns) / self.dt_ns)) - 1
            if gap > 0:
                self.missing_samples += gap
        self._last_ns = int(ns[-1])

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def soak(duration_s: float, every_s: float, warmup_s: float, params=()) -> dict:
    counter = BlockCounter()
    with tempfile.TemporaryDirectory() as tmp:
        args = [str(SIM_NODE), "--ros-args", "--params-file", str(REPO / "config" / "sim_node.yaml"),
                "-p", f"record_dir:={Path(tmp) / 'runs'}"]
        for p in params:
            args += ["-p", p]
        log_path = Path(tmp) / "sim_node.log"
        log = open(log_path, "w")
        proc = subprocess.Popen(args, env=_env(), stdout=log, stderr=subprocess.STDOUT, cwd=tmp)
        t0 = time.monotonic()
        samples = []
        try:
            while time.monotonic() - t0 < duration_s and proc.poll() is None:
                counter.spin_for(every_s)
                samples.append((time.monotonic() - t0, rss_mb(proc.pid)))
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            counter.spin_for(1.0)
            counter.close()
            log.close()
        text = log_path.read_text()
    m = STATS.search(text)
    stats = json.loads(m.group(1)) if m else {}
    t = np.array([s[0] for s in samples])
    r = np.array([s[1] for s in samples])
    fit = t >= warmup_s
    lost_msgs = (counter.missing_samples / counter.rows_per_msg) if counter.rows_per_msg else None
    return {
        "duration_s": float(t[-1]) if len(t) else 0.0, "every_s": every_s, "warmup_s": warmup_s,
        "exit_code": proc.returncode,
        "rss_start_mb": float(r[fit][0]) if fit.any() else None,
        "rss_end_mb": float(r[fit][-1]) if fit.any() else None,
        "rss_peak_mb": float(r.max()) if len(r) else None,
        "rss_slope_mb_per_h": slope_mb_per_h(t[fit], r[fit]),
        "rss_samples": [[round(a, 1), round(b, 2)] for a, b in samples],
        "sample_block_received": counter.count,
        "sample_block_missing_samples": counter.missing_samples,
        "sample_block_lost": lost_msgs,
        "behind_episodes": stats.get("behind_episodes"),
        "falling_behind_warnings": text.count("falling behind"),
        "achieved_factor": stats.get("achieved_factor"),
        "run_stats": stats,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=3600.0, help="wall seconds (default 1 h)")
    p.add_argument("--every", type=float, default=10.0, help="RSS sample period [s]")
    p.add_argument("--warmup", type=float, default=120.0, help="s left out of the slope fit")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                   help="a node parameter over config/sim_node.yaml (repeatable)")
    a = p.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).parent))
    from _calibration import calibration

    result = {"calibration": calibration()}
    result["parameters"] = list(a.param)
    result.update(soak(a.duration, a.every, a.warmup, a.param))
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
