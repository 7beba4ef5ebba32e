"""Flutter monitor estimates in bags: encode estimate rows (monitor/estimates.py convention)
as std_msgs/Float64MultiArray CDR bytes, and read a test-card run (run_events, ground_truth,
estimates) from one or more bags into a monitor.score.RunRecord (rosbags AnyReader)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from flutter_sim.monitor.estimates import decode_estimates, estimates_table
from flutter_sim.monitor.score import RunRecord

__all__ = ["encode_estimates", "read_run"]


def encode_estimates(rows: list) -> bytes:
    """CDR bytes of the Float64MultiArray of estimate rows."""
    from flutter_sim.ros.messages import encode_float64_multiarray   # no rclpy in there

    return encode_float64_multiarray(*estimates_table(rows))


def read_run(bags, estimates_topic: str = "/flutter_monitor/estimates") -> RunRecord:
    """Events, ground truth and estimates from the bags (rosbags AnyReader)."""
    from rosbags.highlevel import AnyReader

    from flutter_sim.bag.repair import check_bag

    rec = RunRecord(bags=[str(b) for b in bags])
    starts: dict = {}
    want_est = estimates_topic.rstrip("/")
    for bag in bags:
        path = check_bag(bag)
        with AnyReader([Path(path)]) as reader:
            conns = [c for c in reader.connections if c.topic.endswith("/run_events")
                     or c.topic.endswith("/ground_truth") or c.topic == want_est
                     or c.topic == want_est.lstrip("/")]
            for conn, t_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic.endswith("/run_events"):
                    ev = json.loads(msg.data)
                    if ev.get("event") == "point_start":
                        starts[ev["point"]] = ev
                    elif ev.get("event") == "point_end" and ev.get("point") in starts:
                        s = starts.pop(ev["point"])
                        rec.points.append({"index": int(ev["point"]),
                                           "airspeed_m_s": float(ev["airspeed_m_s"]),
                                           "start_s": float(s["time_s"]),
                                           "end_s": float(ev["time_s"]),
                                           "diverged": bool(ev.get("diverged", False))})
                elif conn.topic.endswith("/ground_truth"):
                    h = msg.header.stamp
                    for st in msg.status:
                        rec.truths.append((h.sec + h.nanosec * 1e-9,
                                           {kv.key: float(kv.value) for kv in st.values}))
                else:
                    rec.estimates += decode_estimates(msg.data, msg.layout.dim[1].label)
    rec.points.sort(key=lambda p: p["start_s"])
    rec.truths.sort(key=lambda x: x[0])
    rec.estimates.sort(key=lambda r: r.get("stamp_s", math.nan))
    return rec


