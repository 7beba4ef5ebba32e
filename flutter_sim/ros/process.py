"""The ``sim_node`` process: its arguments checked before rcl sees them, SIGINT / SIGTERM
turned into a clean stop (the bag closed by the node), the executor spun for parameters,
services and subscriptions while the node's own thread paces the plant, and the exit code:
0 after a run, 2 on a bad argument, parameter, params file or config (a message naming it)."""

from __future__ import annotations

import gc
import json
import signal
import sys

__all__ = ["run", "SPIN_TIMEOUT_S"]

#: the executor's wait between callbacks [s]: the latency of a stop by SIGINT / SIGTERM
SPIN_TIMEOUT_S = 0.25


def run(node_class, argv: list[str] | None = None) -> int:
    """Run ``node_class()`` (flutter_sim.ros.node.SimNode) as the process's one node."""
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from flutter_sim.ros.arguments import ArgumentError, check_arguments
    from flutter_sim.ros.node_io import DuplicateNodeError

    args = sys.argv if argv is None else argv
    try:
        checked = check_arguments(list(args[1:]))
    except ArgumentError as exc:
        print(f"sim_node: error: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's own refusal of an argument the checks let through
        print(f"sim_node: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    for text in checked.warnings:
        rclpy.logging.get_logger(checked.node_name).warning(text)
    stop = {"signal": None}

    def on_signal(signum, frame):  # close the bag ourselves on SIGINT / SIGTERM
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    code = 0
    try:
        node = node_class()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # the start-up's objects (model, modules, rclpy) out of the cyclic collector's reach:
        # a full collection of them took up to 40 ms inside the loop thread, twice in 30 s
        gc.collect()
        gc.freeze()
        node.start()
        # a long wait: each wake of rclpy's executor costs ~0.7 ms of Python (20 wakes a
        # second were 0.014 of a core); the loop thread's guard condition (node.wake) ends the
        # wait when the run finishes, a signal is seen within the timeout
        while rclpy.ok() and not node.finished and stop["signal"] is None:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        code = node.exit_code
        node.get_logger().info("run stats: " + json.dumps(node.run_stats()))
    except (ValueError, OSError, InvalidParameterValueException, InvalidParameterTypeException,
            DuplicateNodeError) as exc:  # bad parameter or config, unwritable dir, name taken
        print(f"sim_node: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
