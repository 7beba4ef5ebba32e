"""``flutter_monitor``: the reference flutter monitor as a ROS 2 node (a thin adapter over
flutter_sim/monitor/flutter_monitor.py, the code ``flutter-sim monitor BAG`` runs).

Subscribes ``sample_block`` (std_msgs/Float64MultiArray, every integrated sample of sim_node;
reliable, transient local, depth 200 like the publisher). Publishes ``~/estimates``
(= ``/flutter_monitor/estimates`` for the default node name; std_msgs/Float64MultiArray, the
convention of flutter_sim/monitor/estimates.py: one labelled row per estimate; reliable,
depth 100). Parameters: ``air_density`` [kg/m^3] (1.225, for the flutter margin's dynamic
pressure), ``record_dir`` ('' = none: else the estimates also go to a bag there, MCAP, so
``flutter-sim score RUN_BAG ESTIMATES_BAG`` grades them), ``sample_block_topic``
('sample_block'). At shutdown it logs its lag (wall time of each estimate minus the ROS time
of its last sample: meaningful when sim_node stamps with the wall clock).
"""

from __future__ import annotations

import math
import signal
import sys
import time

import numpy as np

__all__ = ["main"]


def _make_node():
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from flutter_sim.bag.monitor_io import encode_estimates
    from flutter_sim.monitor.flutter_monitor import FlutterMonitor, MonitorSettings

    class MonitorNode(Node):
        def __init__(self) -> None:
            super().__init__("flutter_monitor")
            rho = float(self.declare_parameter("air_density", 1.225).value)
            if not (math.isfinite(rho) and rho > 0.0):
                raise ValueError(f"air_density {rho!r}: must be finite and > 0")
            record_dir = str(self.declare_parameter("record_dir", "").value)
            topic = str(self.declare_parameter("sample_block_topic", "sample_block").value)
            self.monitor = FlutterMonitor(MonitorSettings(air_density_kg_m3=rho))
            block_qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                   history=HistoryPolicy.KEEP_LAST)
            self.pub = self.create_publisher(Float64MultiArray, "~/estimates", 100)
            self.sub = self.create_subscription(Float64MultiArray, topic, self._on_block,
                                                block_qos, raw=True)
            self.recorder = None
            if record_dir:
                from flutter_sim.bag.recorder import BagRecorder
                from flutter_sim.ros import messages as m

                self.recorder = BagRecorder(record_dir)
                self.recorder.add_topic(self.pub.topic_name, m.FLOAT64_MULTIARRAY,
                                        m.message_definition(m.FLOAT64_MULTIARRAY))
            self.lags: list = []
            self.encode = encode_estimates
            self.get_logger().info(f"flutter_monitor: {self.sub.topic_name} -> "
                                   f"{self.pub.topic_name}")

        def _on_block(self, raw: bytes) -> None:
            from rclpy.serialization import deserialize_message

            msg = deserialize_message(raw, Float64MultiArray)
            dims = msg.layout.dim
            if len(dims) != 2:
                return
            table = np.asarray(msg.data, dtype=float).reshape(dims[0].size, dims[1].size)
            self._send(self.monitor.push(table, dims[1].label.split(",")))

        def _send(self, rows) -> None:
            for r in rows:
                data = self.encode([r])
                self.pub.publish(data)
                self.lags.append(time.time() - r["stamp_s"])
                if self.recorder is not None:
                    self.recorder.write(self.pub.topic_name,
                                        int(round(r["stamp_s"] * 1e9)), data)
                if r["final"] == 1.0:
                    self.get_logger().info(
                        f"point {int(r['point'])} at {r['airspeed_m_s']:.1f} m/s: "
                        f"f {r['frequency_hz']:.2f} Hz, zeta {r['damping_ratio']:.5f}, "
                        f"U_f {r['flutter_speed_m_s']:.1f} m/s")

        def close(self) -> None:
            self._send(self.monitor.finish())
            if self.recorder is not None:
                self.recorder.close()
            if self.lags:
                lag = np.array(self.lags)
                self.get_logger().info(f"lag: median {np.median(lag):.3f} s, max "
                                       f"{lag.max():.3f} s over {lag.size} estimates")

    return rclpy, MonitorNode


def main(argv=None) -> int:
    rclpy, MonitorNode = _make_node()
    rclpy.init(args=argv if argv is not None else sys.argv)
    try:
        node = MonitorNode()
    except ValueError as exc:
        print(f"flutter_monitor: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    stop = {"flag": False}

    def _stop(*_):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        while rclpy.ok() and not stop["flag"]:
            rclpy.spin_once(node, timeout_sec=0.1)
    except Exception:   # noqa: BLE001 - the context may already be shut down at a signal
        pass
    node.close()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
