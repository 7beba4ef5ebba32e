"""A pitch-rate feedback law closed through sim_node's topics: delta_c = -g alpha_dot.

    python examples/rate_feedback.py --gain -5e-5 [--ns /fin2]

Subscribes ``root_pitch`` (sensor_msgs/JointState, velocity = alpha_dot [rad/s]) and answers
every sample with ``pitch_command`` (std_msgs/Float64, rad), written as a user writes a node:
one subscription callback on the default executor. It spins with a timeout and its own
SIGINT / SIGTERM handlers rather than ``rclpy.spin`` with rclpy's: a plain ``rclpy.spin`` node
missed the wake-up of a SIGTERM in 1 run of 8 here (Jazzy wheels; it stayed in ``rcl_wait``
for good), and a controller that cannot be stopped hangs a launch. The node holds each command from its next
sample on (a zero-order hold), so the law acts with one sample of delay when the reply comes
within one sample period of wall time (run sim_node at a low real_time_factor for that).
"""

from __future__ import annotations

import argparse
import signal
import sys


def main(argv=None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gain", type=float, required=True, help="g [s] in delta_c = -g alpha_dot")
    ap.add_argument("--ns", default="", help="the sim_node's namespace")
    args, ros_args = ap.parse_known_args(argv)
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[sys.argv[0], *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda signum, frame: stop.append(signum))
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.append(signum))
    node = Node("rate_feedback", namespace=args.ns or None)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64, "pitch_command", qos)
    gain = float(args.gain)

    def on_pitch(msg):
        pub.publish(Float64(data=-gain * msg.velocity[0]))

    node.create_subscription(JointState, "root_pitch", on_pitch, qos)
    print("rate_feedback ready", flush=True)
    try:
        while rclpy.ok() and not stop:   # a signal is seen within the timeout
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
