"""A live view of a running sim_node in Foxglove, without a ROS bridge (``flutter-sim view``).

The node's topics are taken from the ROS graph (root_pitch, tip_accel/*, sample_block, inputs,
ground_truth, regime, run_events, /diagnostics, /clock, under the given namespace) and served through Foxglove's WebSocket
protocol by the ``foxglove-sdk`` server, on loopback by default. Each topic is a channel with
the same name, schema and encoding as in the node's bags: the full ros2msg definition
(``ros2msg``) and the CDR bytes as published (``cdr``), so a layout made on a bag works on the
live view. The subscriptions take the publishers' reliability and durability and a history
of 4000 messages, and run on rclpy's EventsExecutor (a plain executor cannot take 2 kHz on a
busy machine). Log times are the header stamps (sim time) where a message has one, like the
bag's.

Latched topics (those whose publisher offers transient-local durability: regime,
ground_truth, run_events) are latched here too: the view keeps their last messages (the last
``LATCHED_DEPTH`` run events, the last message of the others) and sends them to a client when
it subscribes, so a client that connects after the start sees the current regime and ground
truth at once (Foxglove itself only shows what arrives after its subscription).

Subprotocols: foxglove-sdk 0.30 serves ``foxglove.sdk.v1`` only (Foxglove app 2.x, Lichtblick
with sdk support). ``serve`` fronts it with a small TCP relay (flutter_sim/ros/ws_relay.py, a
process of its own) on the public port that
reads each client's WebSocket upgrade request: a request offering ``foxglove.sdk.v1`` goes to the
SDK server unchanged; one offering only ``foxglove.websocket.v1`` (older Foxglove Studio,
Lichtblick before its sdk support) is relayed with the subprotocol renamed both ways (the
messages of the two are the same ws-protocol JSON/binary frames for what the view uses:
serverInfo, advertise, subscribe, messageData); anything else gets HTTP 400 with a body that
says which subprotocols are served. docs/hardening.md.
"""

from __future__ import annotations

import struct
import time

__all__ = ["serve", "VIEW_TOPICS", "LATCHED_DEPTH", "SUBPROTOCOLS"]

#: run events a view keeps for late subscribers (the node's run_events history depth)
LATCHED_DEPTH = 20
#: messages the SDK server buffers per client before it drops the oldest (its default, 1024, is
#: 0.5 s of the three sample topics at 2 kHz: a relay hop or a busy core can take that long)
BACKLOG = 8192
#: the WebSocket subprotocols a view accepts (the first is the SDK server's own)
from flutter_sim.ros.ws_relay import SUBPROTOCOLS  # noqa: E402

#: the node's topics a view serves (relative names resolve in the namespace)
VIEW_TOPICS = ("root_pitch", "tip_accel/", "sample_block", "inputs", "ground_truth", "regime",
               "run_events", "/diagnostics", "/clock")


def _wanted(topic: str, namespace: str) -> bool:
    ns = namespace.rstrip("/")
    for name in VIEW_TOPICS:
        full = name if name.startswith("/") else f"{ns}/{name}"
        if topic == full or (full.endswith("/") and topic.startswith(full)):
            return True
    return False


def _stamp_ns(type_name: str, raw: bytes) -> int | None:
    """Header stamp of a CDR message whose first field is a std_msgs/Header (or the Clock)."""
    if type_name in ("sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu",
                     "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"):
        sec, nsec = struct.unpack_from("<iI", raw, 4)   # after the 4-byte CDR encapsulation
        return sec * 1_000_000_000 + nsec
    return None


class _Relay:
    """The relay (flutter_sim/ros/ws_relay.py) in a process of its own, so that copying the
    frames never competes with the executor for this process's GIL: the listening socket on
    (host, port) is made here (the port is known at once) and handed to it."""

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        import socket
        import subprocess
        import sys

        self.sock = socket.create_server((host, int(port)))
        self.port = self.sock.getsockname()[1]
        fd = self.sock.fileno()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "flutter_sim.ros.ws_relay", str(fd), str(int(upstream_port))],
            pass_fds=(fd,))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except Exception:
                self.proc.kill()
                self.proc.wait()
        self.sock.close()


def serve(*, namespace: str = "/", host: str = "127.0.0.1", port: int = 8765,
          duration_s: float = 0.0, should_stop=lambda: False, on_ready=None) -> dict[str, int]:
    """Serve the live topics until ``duration_s`` (wall, 0 = until stopped) or should_stop();
    return the messages forwarded per topic. rclpy must be initialised."""
    import foxglove
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from flutter_sim.ros import messages as m
    from flutter_sim.ros.replay import message_class

    import collections
    import threading

    node = Node("flutter_sim_view")
    channels: dict[str, object] = {}
    counts: dict[str, int] = {}
    latched: dict[str, collections.deque] = {}      # topic -> last (raw, log_time)
    joins: collections.deque = collections.deque()  # (client id, topic) subscribed since
    lock = threading.Lock()

    class _Listener:
        """Subscriptions arrive on the server's thread: queue them for the main loop."""

        def on_subscribe(self, client, channel) -> None:
            joins.append((client.id, channel.topic))

    # the SDK server on a loopback port of its own, behind the relay on the public one
    server = foxglove.start_server(name="flutter_sim", host="127.0.0.1", port=0,
                                   server_listener=_Listener(),
                                   message_backlog_size=BACKLOG)
    try:
        relay = _Relay(host, port, server.port)
    except OSError:
        server.stop()
        raise
    executor = EventsExecutor()
    executor.add_node(node)

    def add(topic: str, type_name: str) -> None:
        infos = node.get_publishers_info_by_topic(topic)
        if not infos:
            return
        offered = infos[0].qos_profile
        qos = QoSProfile(depth=4000, history=HistoryPolicy.KEEP_LAST,
                         reliability=(ReliabilityPolicy.RELIABLE
                                      if offered.reliability == ReliabilityPolicy.RELIABLE
                                      else ReliabilityPolicy.BEST_EFFORT),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                     if offered.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                     else DurabilityPolicy.VOLATILE))
        schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                 data=m.message_definition(type_name).encode())
        channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        channels[topic] = channel
        counts[topic] = 0
        keep = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        if keep:
            latched[topic] = collections.deque(
                maxlen=LATCHED_DEPTH if topic.endswith("run_events") else 1)

        def forward(raw: bytes, topic=topic, type_name=type_name, channel=channel) -> None:
            stamp = _stamp_ns(type_name, raw)
            t = stamp if stamp is not None else time.time_ns()
            data = bytes(raw)
            if keep:
                with lock:
                    latched[topic].append((data, t))
            channel.log(data, log_time=t)
            counts[topic] += 1

        node.create_subscription(message_class(type_name), topic, forward, qos, raw=True)

    def discover() -> None:
        for topic, types in node.get_topic_names_and_types():
            if topic not in channels and _wanted(topic, namespace) and types:
                add(topic, types[0])

    def send_latched() -> None:
        """The kept messages of a latched channel to each client that subscribed to it."""
        while joins:
            client_id, topic = joins.popleft()
            with lock:
                kept = list(latched.get(topic, ()))
            for data, t in kept:
                channels[topic].log(data, log_time=t, sink_id=client_id)

    try:
        discover()
        if on_ready is not None:
            on_ready(relay.port)
        end = time.monotonic() + duration_s if duration_s > 0 else float("inf")
        next_discovery = time.monotonic() + 0.5
        while time.monotonic() < end and not should_stop():
            executor.spin_once(timeout_sec=0.05)
            send_latched()
            if time.monotonic() >= next_discovery:
                discover()
                next_discovery = time.monotonic() + 0.5
    finally:
        relay.stop()
        server.stop()
        executor.shutdown()
        node.destroy_node()
    return counts
