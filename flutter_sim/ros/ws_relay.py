"""The WebSocket relay of ``flutter-sim view`` (see flutter_sim/ros/view.py), run as
``python -m flutter_sim.ros.ws_relay LISTEN_FD UPSTREAM_PORT`` by the view: it accepts on the
listening socket it is handed and relays each connection to the foxglove-sdk server on
127.0.0.1:UPSTREAM_PORT. A request offering ``foxglove.sdk.v1`` passes unchanged; one offering
only ``foxglove.websocket.v1`` is relayed with the subprotocol renamed in the request and back in
the reply (the frames are not touched); any other gets HTTP 400 with a body that says which
subprotocols are served. No rclpy here: a process of its own, so copying frames never takes
the view's GIL. Ends on SIGTERM (the view's stop) or when the view is gone.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import sys
import threading

__all__ = ["SUBPROTOCOLS", "main"]

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
_HEADER = re.compile(rb"^sec-websocket-protocol:[ \t]*(.*?)\r\n", re.I | re.M)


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


def refusal(offered: list[str]) -> bytes:
    body = (f"flutter-sim view serves the Foxglove WebSocket subprotocols "
            f"{', '.join(SUBPROTOCOLS)}; this client offered "
            f"{', '.join(offered) if offered else 'none'}. Clients that work: Foxglove "
            f"(app 2.x: foxglove.sdk.v1; Studio 1.x: foxglove.websocket.v1), Lichtblick, "
            f"@foxglove/ws-protocol clients. docs/hardening.md\n").encode()
    return (b"HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\n"
            b"Content-Length: " + str(len(body)).encode() + b"\r\nConnection: close\r\n\r\n"
            + body)


def _pump(src, dst) -> None:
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


def handle(conn, upstream: tuple[str, int]) -> None:
    up = None
    try:
        head, rest = _read_head(conn)
        m = _HEADER.search(head)
        offered = [p.strip() for p in m.group(1).decode("latin-1").split(",")] if m else []
        if SUBPROTOCOLS[0] in offered:
            rename = None
        elif SUBPROTOCOLS[1] in offered:
            rename = SUBPROTOCOLS[1]
            head = _HEADER.sub(b"Sec-WebSocket-Protocol: " + SUBPROTOCOLS[0].encode() + b"\r\n",
                               head, count=1)
        else:
            conn.sendall(refusal(offered))
            conn.close()
            return
        up = socket.create_connection(upstream)
        for s in (conn, up):       # small frames at 2 kHz: no Nagle delay in the relay
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        up.sendall(head + rest)
        reply, extra = _read_head(up)
        if rename is not None:
            reply = _HEADER.sub(b"Sec-WebSocket-Protocol: " + rename.encode() + b"\r\n", reply,
                                count=1)
        conn.sendall(reply + extra)
    except (OSError, ConnectionError):
        for s in (conn, up):
            if s is not None:
                s.close()
        return
    threading.Thread(target=_pump, args=(up, conn), daemon=True).start()
    _pump(conn, up)
    conn.close()
    up.close()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    listener = socket.socket(fileno=int(argv[0]))
    upstream = ("127.0.0.1", int(argv[1]))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the view stops us (Ctrl-C goes to both)
    parent = os.getppid()
    listener.settimeout(1.0)
    while True:
        if os.getppid() != parent:   # the view is gone (even by SIGKILL): so are we
            return 0
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        except OSError:
            return 0
        conn.settimeout(None)
        threading.Thread(target=handle, args=(conn, upstream), daemon=True).start()


if __name__ == "__main__":
    sys.exit(main())
