"""``flutter-sim monitor BAG [--out DIR] [--json]``: run the reference flutter monitor
(flutter_sim/monitor/flutter_monitor.py, the code of the flutter_monitor node) on a recorded
run's ``sample_block`` and print its per-point estimates; ``--out DIR`` records them as a bag
with ``/flutter_monitor/estimates`` (``flutter-sim score BAG DIR`` grades them)."""

from __future__ import annotations

import json
import math
import time

__all__ = ["add_parser", "run", "monitor_bag"]


def add_parser(subparsers):
    p = subparsers.add_parser("monitor", help="reference flutter monitor on a recorded bag",
                              description=__doc__)
    p.add_argument("bag", help="bag directory (or .mcap) with sample_block")
    p.add_argument("--out", metavar="DIR", help="write the estimates as a bag here")
    p.add_argument("--density", type=float, default=None, metavar="RHO",
                   help="air density for the flutter margin [kg/m^3] (default: the bag's, or 1.225)")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def monitor_bag(bag, density=None, out=None):
    """(estimate rows, wall time [s]) of the reference monitor over the bag's sample_block."""
    from pathlib import Path

    import numpy as np
    from rosbags.highlevel import AnyReader

    from flutter_sim.bag.reader import read_mcap_metadata
    from flutter_sim.bag.repair import check_bag
    from flutter_sim.bag.monitor_io import encode_estimates
    from flutter_sim.monitor.estimates import ESTIMATES_TOPIC
    from flutter_sim.monitor.flutter_monitor import FlutterMonitor, MonitorSettings

    path = check_bag(bag)
    if density is None:
        params = read_mcap_metadata(path).get("flutter_sim.parameters", {})
        density = float(json.loads(params.get("air_density", "1.225")))
    if not (math.isfinite(density) and density > 0):
        raise ValueError(f"--density {density!r}: must be finite and > 0")
    mon = FlutterMonitor(MonitorSettings(air_density_kg_m3=density))
    rows = []
    t0 = time.perf_counter()
    with AnyReader([Path(path)]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith("sample_block")]
        if not conns:
            raise ValueError(f"{path}: no sample_block topic to monitor")
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            dims = msg.layout.dim
            table = np.asarray(msg.data, dtype=float).reshape(dims[0].size, dims[1].size)
            rows += mon.push(table, dims[1].label.split(","))
    rows += mon.finish()
    wall = time.perf_counter() - t0
    if out is not None:
        from flutter_sim.bag.recorder import BagRecorder
        from flutter_sim.ros import messages as m

        with BagRecorder(out) as rec:
            rec.add_topic(ESTIMATES_TOPIC, m.FLOAT64_MULTIARRAY,
                          m.message_definition(m.FLOAT64_MULTIARRAY))
            last = 0
            for r in rows:
                last = max(last, int(round(r["stamp_s"] * 1e9)))
                rec.write(ESTIMATES_TOPIC, last, encode_estimates([r]))
    return rows, wall


def run(args) -> int:
    rows, wall = monitor_bag(args.bag, args.density, args.out)
    finals = [r for r in rows if r["final"] == 1.0]
    if args.json:
        print(json.dumps({"estimates": rows, "wall_time_s": wall, "out": args.out},
                         indent=1, allow_nan=True))
        return 0
    print(f"monitor: {len(rows)} estimate rows, {len(finals)} test points, {wall:.1f} s")
    print(f"{'U m/s':>6} {'f Hz':>8} {'zeta':>9} {'sd':>8} {'U_f m/s':>8} {'interval':>17} {'LCO':>4}")
    for r in finals:
        print(f"{r['airspeed_m_s']:6.1f} {r['frequency_hz']:8.2f} {r['damping_ratio']:9.5f} "
              f"{r['damping_sd']:8.5f} {r['flutter_speed_m_s']:8.2f} "
              f"[{r['flutter_speed_lo_m_s']:6.1f}, {r['flutter_speed_hi_m_s']:6.1f}] "
              f"{int(r['lco_alarm']):>4}")
    alarms = [r["stamp_s"] for r in rows if r["lco_alarm"] == 1.0]
    if alarms:
        print(f"  LCO/onset alarm from t = {alarms[0]:.3f} s")
    if args.out:
        print(f"  estimates bag {args.out}")
    return 0
