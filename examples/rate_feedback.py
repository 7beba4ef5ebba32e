"""A pitch-rate feedback law closed through sim_node's topics: delta_c = -g alpha_dot.

    python examples/rate_feedback.py --gain -5e-5 [--ns /fin2]

Subscribes ``root_pitch`` (sensor_msgs/JointState, velocity = alpha_dot [rad/s]) and answers
every sample with ``pitch_command`` (std_msgs/Float64, rad), written as a user writes a node:
plain ``rclpy.spin`` and the default executor. The node holds each command from its next
sample on (a zero-order hold), so the law acts with one sample of delay when the reply comes
within one sample period of wall time (run sim_node at a low real_time_factor for that).
"""

from __future__ import annotations

import argparse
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
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = Node("rate_feedback", namespace=args.ns or None)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64, "pitch_command", qos)
    gain = float(args.gain)

    def on_pitch(msg):
        pub.publish(Float64(data=-gain * msg.velocity[0]))

    node.create_subscription(JointState, "root_pitch", on_pitch, qos)
    print("rate_feedback ready", flush=True)
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):   # Ctrl-C, SIGTERM
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
