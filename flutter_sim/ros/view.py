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
with sdk support). ``serve`` fronts it with a small TCP relay (``_Relay``) on the public port that
reads each client's WebSocket upgrade request: a request offering ``foxglove.sdk.v1`` goes to the
SDK server unchanged; one offering only ``foxglove.websocket.v1`` (older Foxglove Studio,
Lichtblick before its sdk support) is relayed with the subprotocol renamed both ways (the
messages of the two are the same ws-protocol JSON/binary frames for what the view uses:
serverInfo, advertise, subscribe, messageData); anything else gets HTTP 400 with a body that
says which subprotocols are served. docs/hardening.md.
"""

from __future__ import annotations

import re
import struct
import time

__all__ = ["serve", "VIEW_TOPICS", "LATCHED_DEPTH", "SUBPROTOCOLS"]

#: run events a view keeps for late subscribers (the node's run_events history depth)
LATCHED_DEPTH = 20
#: messages the SDK server buffers per client before it drops the oldest (its default, 1024, is
#: 0.5 s of the three sample topics at 2 kHz: a relay hop or a busy core can take that long)
BACKLOG = 8192
#: the WebSocket subprotocols a view accepts (the first is the SDK server's own)
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")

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
    """A TCP relay on (host, port) in front of the SDK server on 127.0.0.1:upstream_port that
    serves both subprotocols (see the module doc). One thread accepts; two per connection
    copy bytes (the WebSocket frames are not touched, only the upgrade request and reply)."""

    _HEADER = re.compile(rb"^sec-websocket-protocol:[ \t]*(.*?)\r\n", re.I | re.M)

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        import socket
        import threading

        self.upstream = ("127.0.0.1", int(upstream_port))
        self.sock = socket.create_server((host, int(port)))
        self.port = self.sock.getsockname()[1]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._accept, name="flutter_sim_view_relay",
                                        daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        try:
            self.sock.close()
        except OSError:
            pass

    def _accept(self) -> None:
        import threading

        self.sock.settimeout(0.2)
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=self._handle, args=(conn,), daemon=True).start()

    @staticmethod
    def _read_head(sock) -> tuple[bytes, bytes]:
        """(the HTTP head up to and with the blank line, what came after it)."""
        buf = b""
        while b"\r\n\r\n" not in buf:
            part = sock.recv(65536)
            if not part:
                raise ConnectionError("closed during the HTTP head")
            buf += part
            if len(buf) > 65536:
                raise ConnectionError("HTTP head too long")
        i = buf.index(b"\r\n\r\n") + 4
        return buf[:i], buf[i:]

    def _refuse(self, conn, offered: list[str]) -> None:
        body = (f"flutter-sim view serves the Foxglove WebSocket subprotocols "
                f"{', '.join(SUBPROTOCOLS)}; this client offered "
                f"{', '.join(offered) if offered else 'none'}. Clients that work: Foxglove "
                f"(app 2.x: foxglove.sdk.v1; Studio 1.x: foxglove.websocket.v1), Lichtblick, "
                f"@foxglove/ws-protocol clients. docs/hardening.md\n").encode()
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\n"
                     b"Content-Length: " + str(len(body)).encode() + b"\r\nConnection: close"
                     b"\r\n\r\n" + body)

    def _handle(self, conn) -> None:
        import socket
        import threading

        up = None
        try:
            head, rest = self._read_head(conn)
            m = self._HEADER.search(head)
            offered = [p.strip() for p in m.group(1).decode("latin-1").split(",")] if m else []
            if SUBPROTOCOLS[0] in offered:
                rename = None
            elif SUBPROTOCOLS[1] in offered:
                rename = SUBPROTOCOLS[1]
                head = self._HEADER.sub(b"Sec-WebSocket-Protocol: " + SUBPROTOCOLS[0].encode()
                                        + b"\r\n", head, count=1)
            else:
                self._refuse(conn, offered)
                return
            up = socket.create_connection(self.upstream)
            for sock in (conn, up):    # small frames at 2 kHz: no Nagle delay in the relay
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            up.sendall(head + rest)
            reply, extra = self._read_head(up)
            if rename is not None:
                reply = self._HEADER.sub(b"Sec-WebSocket-Protocol: " + rename.encode() + b"\r\n",
                                         reply, count=1)
            conn.sendall(reply + extra)
        except (OSError, ConnectionError):
            for s in (conn, up):
                if s is not None:
                    s.close()
            return

        def pump(src, dst) -> None:
            try:
                while True:
                    data = src.recv(1 << 16)
                    if not data:
                        break
                    dst.sendall(data)
            except OSError:
                pass
            finally:
                for s in (src, dst):
                    try:
                        s.shutdown(socket.SHUT_RDWR)
                    except OSError:
                        pass

        threading.Thread(target=pump, args=(up, conn), daemon=True).start()
        pump(conn, up)
        conn.close()
        up.close()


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
