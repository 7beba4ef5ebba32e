"""The localhost-only Fast DDS profile (config/fastdds_localhost.xml, issue 17): with it the
node and the view bind their DDS sockets on loopback, and the node still talks to a subscriber
in another process (which runs with the profile too). Checked with ``ss -tulpn`` (iproute2)
while the node streams and the view serves.

What the profile cannot close: under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the house rule),
rmw_fastrtps_cpp 8.4 / Fast DDS 2.14 still open two *send* sockets per participant outside
loopback (an ephemeral port on 0.0.0.0 and one on the external interface; measured: they
appear only with LOCALHOST, not with SUBNET or OFF and the same profile). They carry no
well-known RTPS port and nothing reads from them; the strict test below says so (xfail,
strict: it turns red the day they are gone, to be tightened). docs/hardening.md."""

import ipaddress
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import REPO, log_text, node_env, start_node, stop_node, suite_domain

DOMAIN = suite_domain(13)
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"
PLAIN = Path(__file__).with_name("plain_subscriber.py")
# RTPS well-known ports of a domain (RTPS 2.2 sec. 9.6.1.1: PB 7400, DG 250, PG 2): every
# port a participant receives on lies in [PB + DG d, PB + DG (d + 1))
PORTS = range(7400 + 250 * DOMAIN, 7400 + 250 * (DOMAIN + 1))


def _sockets(pid: int) -> list[tuple[str, str, int]]:
    """(proto, local address, port) of every TCP/UDP socket of process ``pid``."""
    out = subprocess.run(["ss", "-tulpnH"], capture_output=True, text=True, check=True).stdout
    socks = []
    for line in out.splitlines():
        if f"pid={pid}," not in line:
            continue
        cols = line.split()
        addr, _, port = cols[4].rpartition(":")
        addr = addr.strip("[]").split("%")[0]
        socks.append((cols[0], addr, int(port)))
    return socks


def _outside(socks) -> list:
    return [s for s in socks if s[1] == "*" or not ipaddress.ip_address(s[1]).is_loopback]


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    if shutil.which("ss") is None:
        pytest.skip("ss (iproute2) is not installed")
    pytest.importorskip("foxglove")
    tmp = tmp_path_factory.mktemp("dds")
    env = node_env(DOMAIN)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(REPO / "config" / "fastdds_localhost.xml")
    node = start_node(tmp, DOMAIN, {"record": False})
    view = subprocess.Popen([str(FLUTTER_SIM), "view", "--port", "0"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = tmp / "sub.json"
    sub = subprocess.Popen([sys.executable, str(PLAIN), str(out), "echo", "/root_pitch"],
                           env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert view.stdout.readline().startswith("serving ws://")
        assert sub.stdout.readline().strip() == "subscribed"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "regime" not in log_text(node):
            time.sleep(0.2)
        time.sleep(3.0)    # discovery done, data flowing
        socks = {"node": _sockets(node.pid), "view": _sockets(view.pid)}
        sub.send_signal(signal.SIGINT)
        sub.wait(30)
        received = json.loads(out.read_text())["/root_pitch"]
        yield socks, received
    finally:
        for p in (sub, view):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        stop_node(node)


def test_node_talks_to_another_process_through_the_profile(running):
    _socks, received = running
    assert len(received) > 100, len(received)   # root_pitch at 400 Hz for several seconds


def test_every_receiving_dds_socket_and_the_websocket_are_on_loopback(running):
    socks, _ = running
    for who in ("node", "view"):
        rtps = [s for s in socks[who] if s[0] == "udp" and s[2] in PORTS]
        assert rtps, (who, socks[who])                      # it does take part in DDS
        assert not _outside(rtps), (who, rtps)
    tcp = [s for s in socks["view"] if s[0] == "tcp"]
    assert tcp and not _outside(tcp), tcp                   # the Foxglove WebSocket server
    assert not [s for s in socks["node"] if s[0] == "tcp"]


@pytest.mark.xfail(strict=True, reason="rmw_fastrtps 8.4 under ROS_AUTOMATIC_DISCOVERY_RANGE="
                   "LOCALHOST opens two send sockets outside loopback that the profile cannot "
                   "restrict (module doc, docs/hardening.md)")
def test_no_socket_at_all_outside_loopback(running):
    socks, _ = running
    assert not _outside(socks["node"] + socks["view"]), socks
