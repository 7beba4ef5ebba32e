"""Republish a recorded bag's topics with their original timing (``flutter-sim replay``).

The bag is read with ``rosbags`` and the stored CDR bytes are published unchanged, each at
its log time scaled by ``1 / rate`` from the start (rate 2 = twice as fast). Topics keep their
recorded names; the QoS durability recorded for each topic (transient local for ``regime``
and ``run_events``) is offered again. ``/parameter_events`` is not republished (the replay node
owns that topic for its own parameters).

Nothing is lost for a subscriber that keeps up on average: publishers are reliable with a
history of ``HISTORY_DEPTH`` messages, and after every ``HISTORY_DEPTH // 2`` messages on a
topic the replay waits until its subscribers have acknowledged all of them (paced by
acknowledgement, as ``ros2 bag play --wait-for-all-acked`` does), so the history never
overwrites a message a subscriber has not received. A slow subscriber therefore slows the
replay down instead of losing data; one that does not acknowledge within ``ack_timeout_s``
is reported and left behind. ``wait_for_subscribers`` holds the first message until that many
subscribers have matched each topic (or ``start_delay_s`` ran out).
"""

from __future__ import annotations

import contextlib
import importlib
import math
import time
from pathlib import Path

__all__ = ["message_class", "replay_bag", "replay_main", "HISTORY_DEPTH"]

_SKIP = {"/parameter_events", "/rosout"}
#: publisher history per topic [messages]; acknowledgements are awaited every half of it
HISTORY_DEPTH = 2000


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = type_name.split("/")
    if kind != "msg":
        raise ValueError(f"{type_name!r} is not a message type")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _qos(conn):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    profiles = getattr(conn.ext, "offered_qos_profiles", None) or []
    durable = any("TRANSIENT" in str(getattr(p, "durability", "")).upper() for p in profiles)
    return QoSProfile(depth=HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)


@contextlib.contextmanager
def _open_reader(bag_dir: Path):
    """rosbags' AnyReader on the bag; its own errors on opening (a metadata.yaml that is not
    YAML, has the wrong shape or names a missing file) as a BagError naming the bag, as
    ``analyze`` reports them."""
    from rosbags.highlevel import AnyReader

    from flutter_sim.bag.repair import BagError

    reader = AnyReader([bag_dir])
    try:
        reader.open()
    except Exception as exc:
        raise BagError(f"{bag_dir} cannot be read: {type(exc).__name__}: "
                       f"{str(exc).splitlines()[0] if str(exc) else ''}") from exc
    try:
        yield reader
    finally:
        reader.close()


def replay_bag(bag: str | Path, rate: float = 1.0, *, node=None, start_delay_s: float = 1.0,
               topics: list[str] | None = None, should_stop=lambda: False,
               wait_for_subscribers: int = 0, ack_timeout_s: float = 10.0,
               report=None, stats: dict | None = None) -> dict[str, int]:
    """Publish the bag's messages; return the count published per topic.

    rate > 0: playback speed factor. node: an rclpy Node to publish from (default: a new node
    ``flutter_sim_replay``; rclpy must be initialised). start_delay_s: wall time given to
    subscribers to discover the publishers before the first message (with
    ``wait_for_subscribers`` > 0: at most this long, until each topic has that many).
    report(text): where warnings go (default: the node's logger). stats: a dict that receives
    ``wall_s`` (first to last message), ``bag_s`` (the same span of the bag, / rate) and
    ``ack_wait_s`` (wall time spent waiting for acknowledgements inside that span).
    """
    from flutter_sim.bag.repair import check_bag

    bag_dir = check_bag(bag)   # a damaged or foreign file: BagError naming it
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise ValueError(f"replay rate {rate!r} must be a positive number")
    own = node is None
    if own:
        from rclpy.node import Node

        node = Node("flutter_sim_replay")
    counts: dict[str, int] = {}
    try:
        with _open_reader(bag_dir) as reader:
            conns = [c for c in reader.connections if c.topic not in _SKIP
                     and (topics is None or c.topic in topics)]
            pubs = {}
            for c in conns:
                if c.topic not in pubs:
                    pubs[c.topic] = node.create_publisher(message_class(c.msgtype), c.topic, _qos(c))
                    counts[c.topic] = 0
            from rclpy.duration import Duration

            say = report or (lambda text: node.get_logger().warning(text))
            _wait_for_subscribers(pubs, wait_for_subscribers, start_delay_s)
            window = HISTORY_DEPTH // 2
            lagging: set[str] = set()

            def settle(topic, pub, timeout_s):
                if topic in lagging or pub.get_subscription_count() == 0:
                    return
                if not pub.wait_for_all_acked(Duration(seconds=timeout_s)):
                    lagging.add(topic)
                    say(f"replay: a subscriber of {topic} acknowledged nothing for "
                        f"{timeout_s:g} s: no longer waiting for it (it may lose messages)")

            t0_wall = time.monotonic()
            t0_bag = None
            first_wall = last_wall = None
            ack_wait = 0.0
            last_bag = 0
            for conn, stamp_ns, raw in reader.messages(connections=conns):
                if should_stop():
                    break
                if t0_bag is None:
                    t0_bag = stamp_ns
                due = t0_wall + (stamp_ns - t0_bag) * 1e-9 / rate
                wait = due - time.monotonic()
                if wait > 0.0005:
                    time.sleep(wait)
                pubs[conn.topic].publish(bytes(raw))
                last_wall, last_bag = time.monotonic(), stamp_ns
                first_wall = last_wall if first_wall is None else first_wall
                counts[conn.topic] += 1
                if counts[conn.topic] % window == 0:   # paced by acknowledgement
                    before = time.monotonic()
                    settle(conn.topic, pubs[conn.topic], ack_timeout_s)
                    waited = time.monotonic() - before
                    t0_wall += waited                    # the schedule moves with the wait
                    ack_wait += waited
            if stats is not None and first_wall is not None:
                stats.update(wall_s=last_wall - first_wall, ack_wait_s=ack_wait,
                             bag_s=(last_bag - t0_bag) * 1e-9 / rate)
            for topic, pub in pubs.items():  # let reliable subscribers take the last messages
                settle(topic, pub, ack_timeout_s)
    finally:
        if own:
            node.destroy_node()
    return counts


def _wait_for_subscribers(pubs: dict, n: int, timeout_s: float) -> None:
    """Sleep ``timeout_s``; with n > 0 only until every publisher has n subscribers."""
    end = time.monotonic() + max(0.0, timeout_s)
    while time.monotonic() < end:
        if n > 0 and all(p.get_subscription_count() >= n for p in pubs.values()):
            time.sleep(0.2)   # the writer may see a reader before the reader sees the writer
            return
        time.sleep(0.02)


def replay_main(bag: str | Path, rate: float = 1.0, *, start_delay_s: float = 1.0,
                topics: list[str] | None = None, wait_for_subscribers: int = 0,
                stats: dict | None = None) -> dict[str, int]:
    """replay_bag in a process of its own: initialise rclpy, replay, shut rclpy down."""
    import rclpy

    rclpy.init()
    try:
        return replay_bag(bag, rate, start_delay_s=start_delay_s, topics=topics,
                          wait_for_subscribers=wait_for_subscribers, stats=stats)
    finally:
        rclpy.try_shutdown()
