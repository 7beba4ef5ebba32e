"""``flutter-sim view [--namespace NS] [--port P] [--host H] [--duration S]``: serve a running
sim_node's topics live to Foxglove through its WebSocket protocol (open Foxglove, "Open
connection", ws://HOST:PORT); the same channels and schemas as the node's bags, so the layout
docs/foxglove/flutter_sim.json works on both."""

from __future__ import annotations

import argparse
import math
import sys


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("view", help="serve a running node live to Foxglove (WebSocket)",
                              description=__doc__)
    p.add_argument("--namespace", default="/", help="the node's namespace (default /)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default loopback)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0 = any free)")
    p.add_argument("--duration", type=float, default=0.0, metavar="S",
                   help="stop after S wall seconds (default 0: until Ctrl-C)")
    return p


def run(args) -> int:
    from rclpy.validate_namespace import validate_namespace

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port!r} is not a TCP port (0-65535)")
    if not (math.isfinite(args.duration) and args.duration >= 0):
        raise ValueError(f"--duration {args.duration!r} must be >= 0")
    try:
        validate_namespace(args.namespace)
    except Exception as exc:
        raise ValueError(f"--namespace {args.namespace!r}: {str(exc).splitlines()[0]}") from exc
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from flutter_sim.ros.view import serve

    # Ctrl-C and SIGTERM stop the view cleanly (exit 0): our handlers end the serve loop;
    # rclpy's own would shut the context down under the executor (ExternalShutdownException)
    stop = {"signal": None}

    def on_signal(signum, frame):
        stop["signal"] = signum

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    counts = {}
    try:
        counts = serve(namespace=args.namespace, host=args.host, port=args.port,
                       duration_s=args.duration, should_stop=lambda: stop["signal"] is not None,
                       on_ready=lambda port: print(f"serving ws://{args.host}:{port}",
                                                   flush=True))
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        rclpy.try_shutdown()
    for topic, n in sorted(counts.items()):
        print(f"{topic}: {n} messages", file=sys.stderr)
    return 0
