"""``flutter-sim view`` for late joiners and older clients (issue 17), with a real WebSocket
client (the ``websockets`` package) against a real node:

* a client that connects well after the start and subscribes to the latched channels
  (regime, ground_truth, run_events) gets their current messages at once (main: nothing until
  the next change: the regime panel stayed blank at a steady lco);
* a client offering only ``foxglove.websocket.v1`` (older Foxglove / Lichtblick) is served:
  serverInfo, advertise, and root_pitch samples that decode (main: HTTP 400, no reason);
* a client offering neither gets HTTP 400 whose body names the subprotocols served."""

import asyncio
import json
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import log_text, node_env, start_node, stop_node, suite_domain

DOMAIN = suite_domain(14)
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"
LATCHED = ("/regime", "/ground_truth", "/run_events")


async def _session(url, subprotocols, topics, seconds):
    """Connect, subscribe to ``topics`` once advertised; (negotiated subprotocol, server info,
    {topic: [payload, ...]} received within ``seconds`` of the subscription)."""
    import websockets

    async with websockets.connect(url, subprotocols=subprotocols, max_size=None) as ws:
        info, channels, got, sub_ids = None, {}, {t: [] for t in topics}, {}
        end, deadline = None, time.monotonic() + 60.0
        while time.monotonic() < (end or deadline):
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    info = msg
                elif msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["topic"]] = ch
                    if end is None and all(t in channels for t in topics):
                        subs = [{"id": i + 1, "channelId": channels[t]["id"]}
                                for i, t in enumerate(topics)]
                        sub_ids = {s["id"]: t for s, t in zip(subs, topics)}
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        end = time.monotonic() + seconds
            elif frame[0] == 0x01:
                sub, _t = struct.unpack_from("<IQ", frame, 1)
                if sub in sub_ids:
                    got[sub_ids[sub]].append(bytes(frame[13:]))
        return ws.subprotocol, info, got, channels


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    pytest.importorskip("websockets")
    pytest.importorskip("foxglove")
    tmp = tmp_path_factory.mktemp("view")
    node = start_node(tmp, DOMAIN, {"record": False})
    proc = subprocess.Popen([str(FLUTTER_SIM), "view", "--port", "0"], env=node_env(DOMAIN),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("serving ws://"), line
        url = line.split()[1]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "regime:" not in log_text(node):
            time.sleep(0.2)
        time.sleep(4.0)      # the regime, ground truth and start event are out: a late joiner
        yield url, node
    finally:
        proc.terminate()
        proc.wait(30)
        stop_node(node)


def test_late_joiner_gets_the_latched_channels_at_once(view):
    from rclpy.serialization import deserialize_message
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String

    url, node = view
    _proto, _info, got, _ = asyncio.run(_session(url, ["foxglove.sdk.v1"], LATCHED, 1.5))
    assert got["/regime"], log_text(node)[-2000:]
    regime = deserialize_message(got["/regime"][-1], String).data
    from flutter_sim.analysis.regimes import REGIMES

    assert regime in REGIMES, regime
    truth = deserialize_message(got["/ground_truth"][-1], DiagnosticArray)
    assert truth.status and truth.status[0].values
    events = [json.loads(deserialize_message(p, String).data)["event"] for p in got["/run_events"]]
    assert events, events       # the run's events so far (at least its start)


def test_client_offering_only_the_older_subprotocol_is_served(view):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    url, _ = view
    proto, info, got, channels = asyncio.run(
        _session(url, ["foxglove.websocket.v1"], ("/root_pitch",), 2.0))
    assert proto == "foxglove.websocket.v1"
    assert info is not None and info["name"] == "flutter_sim"
    assert channels["/root_pitch"]["schemaName"] == "sensor_msgs/msg/JointState"
    assert len(got["/root_pitch"]) > 50       # 400 Hz for 2 s, on a busy machine
    msg = deserialize_message(got["/root_pitch"][-1], JointState)
    assert len(msg.position) == 1 and abs(msg.position[0]) < 0.2


def test_client_offering_no_known_subprotocol_is_told_why(view):
    import websockets

    url, _ = view

    async def attempt():
        try:
            async with websockets.connect(url, subprotocols=["some.other.v9"]):
                return None
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response

    response = asyncio.run(attempt())
    assert response is not None and response.status_code == 400
    body = response.body.decode()
    assert "foxglove.sdk.v1" in body and "foxglove.websocket.v1" in body and "some.other.v9" in body
