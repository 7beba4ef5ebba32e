"""The flutter test rehearsal, measured: the full default card and the freeplay onset card,
recorded as bags with the reference monitor's estimates, graded by the scorer; and the
monitor beside a live sim_node at factor 1 (its lag).

    python bench/bench_monitor.py [--out docs/figures/monitor] [--live-s 30] [--no-live | --live-only]

Prints, and writes to OUT (default docs/figures/monitor):
* default_card.png / default_card.json / default_card.txt: ``flutter-sim score`` of the
  default card (100-136 m/s, 20 s each, von Karman 1 m/s + 0.6 deg multisine) with the
  reference monitor: per point frequency / damping errors, the U_f predicted after each point
  and its interval;
* freeplay_lco.json / .txt: the onset card's latency and false alarms;
* the monitor's offline speed (card seconds per wall second) with the machine calibration
  (bench/_calibration.py), as ratios;
* live: sim_node (factor 1, 124 m/s, turbulence, recording) and flutter_monitor as processes on DDS
  domain $ROS_DOMAIN_ID (loopback): the lag of each estimate (receive wall time - ROS time of
  its last sample), and sim_node's falling_behind events.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(REPO))


def card_run(name, out, model):
    from flutter_sim.cli.test_card import record_card
    from flutter_sim.config.test_card import load_test_card
    from flutter_sim.monitor.flutter_monitor import FlutterMonitor, MonitorSettings
    from flutter_sim.bag.monitor_io import read_run
    from flutter_sim.monitor.score import format_table, plot_score, score_run

    import shutil
    import tempfile

    card = load_test_card(REPO / "config" / "test_cards" / f"{name}.yaml")
    bag = Path(tempfile.mkdtemp(prefix="bench_monitor_")) / name
    t0 = time.perf_counter()
    summary = record_card(model, card, bag,
                          FlutterMonitor(MonitorSettings(air_density_kg_m3=card.air_density_kg_m3)))
    wall = time.perf_counter() - t0
    score = score_run(read_run([bag]))
    score["wall_time_s"] = wall
    score["sim_time_s"] = summary["sim_time_s"]
    table = format_table(score)
    (out / f"{name}.txt").write_text(table + "\n")
    (out / f"{name}.json").write_text(json.dumps(score, indent=1))
    plot_score(score, out / f"{name}.png")
    shutil.rmtree(bag.parent, ignore_errors=True)
    print(f"== {name}: {summary['sim_time_s']:.0f} s of card (plant + monitor + bag) in "
          f"{wall:.1f} s wall")
    print(table)
    return score


def live(seconds: float) -> dict:
    """sim_node + flutter_monitor at factor 1: lag of the estimates, plant falling behind."""
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Float64MultiArray, String

    from flutter_sim.monitor.estimates import decode_estimates

    bindir = Path(sys.executable).parent
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    domain = int(env.setdefault("ROS_DOMAIN_ID", "97"))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_monitor", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    lags, events = [], []

    def on_est(m):
        now = time.time()
        for r in decode_estimates(m.data, m.layout.dim[1].label):
            lags.append(now - r["stamp_s"])

    node.create_subscription(Float64MultiArray, "/flutter_monitor/estimates", on_est, 100)
    node.create_subscription(String, "/run_events", lambda m: events.append(json.loads(m.data)),
                             QoSProfile(depth=20, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    mon = subprocess.Popen([str(bindir / "flutter_monitor")], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import tempfile

    tmp = tempfile.TemporaryDirectory()   # recording on, as in the rehearsal's launch file
    sim = subprocess.Popen([str(bindir / "sim_node"), "--ros-args", "-p", "airspeed:=124.0",
                            "-p", "turbulence_model:=von_karman", "-p",
                            f"record_dir:={tmp.name}", "-p", f"duration_s:={seconds}"], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + seconds + 30
    while time.monotonic() < end and sim.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    for p in (sim, mon):
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        p.wait(30)
    ex.shutdown()
    node.destroy_node()
    ctx.try_shutdown()
    tmp.cleanup()
    lag = np.array(lags)
    behind = [e for e in events if e.get("event") == "falling_behind"]
    return {"estimates": int(lag.size), "lag_median_s": float(np.median(lag)) if lag.size else None,
            "lag_max_s": float(lag.max()) if lag.size else None,
            "falling_behind_events": len(behind), "seconds": seconds}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "figures" / "monitor"))
    ap.add_argument("--live-s", type=float, default=30.0)
    ap.add_argument("--no-live", action="store_true")
    ap.add_argument("--live-only", action="store_true", help="skip the two cards")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from _calibration import calibration

    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    cal = calibration()
    print(f"calibration: reference {cal['reference_s']:.3f} s "
          f"(python {cal['python_s']:.3f} s, numpy {cal['numpy_s']:.3f} s)")
    model = build_aeroelastic_model(load_fin_config(None), "fm")
    result = {"calibration": cal}
    for name in () if args.live_only else ("default", "freeplay_lco"):
        s = card_run(name, out, model)
        speed = s["sim_time_s"] / s["wall_time_s"]
        result[name] = {"card_s_per_wall_s": speed,
                        "card_s_per_wall_s_x_reference": speed * cal["reference_s"],
                        "lco": s["lco"]}
        print(f"   offline speed {speed:.2f} card s per wall s "
              f"({speed * cal['reference_s']:.3f} x reference)")
    if not args.no_live:
        lv = live(args.live_s)
        result["live"] = lv
        print(f"== live, factor 1, {args.live_s:g} s at 124 m/s: {lv['estimates']} estimates, "
              f"lag median {lv['lag_median_s']} s, max {lv['lag_max_s']} s; sim_node "
              f"falling_behind events: {lv['falling_behind_events']}")
    result["calibration_after"] = calibration()
    if args.live_only:
        print(json.dumps(result, indent=1))
        return 0
    (out / "bench.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
