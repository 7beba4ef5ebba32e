"""``flutter-sim simulate --test-card F [--bag DIR] [--monitor] [--json]``: fly a test card
offline (config/test_card.py, run by system/test_card.py) and record it as the node records a
run: ``/sample_block`` (every integrated sample, the node's columns), ``/ground_truth`` (the
linear truth at each point's start, the node's key/values), ``/run_events`` (card_start,
point_start, point_end, diverged, card_end: JSON with time_s in ROS time, sim_time_s, the
point's index and airspeed) and MCAP metadata (``flutter_sim.test_card``: the card and its
schedule; ``flutter_sim.parameters``). With ``--monitor`` the reference flutter monitor runs
on the same samples and its rows go to ``/flutter_monitor/estimates``. A point that diverges
ends the card (a ``diverged`` event, then card_end).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

__all__ = ["add_arguments", "run", "record_card", "EPOCH_NS"]

#: ROS time of the card's start in an offline bag [ns] (fixed: the same card gives the same bag)
EPOCH_NS = 1_000_000_000 * 1_000_000_000
GROUND_TRUTH_TOPIC = "/ground_truth"
SAMPLE_BLOCK_TOPIC = "/sample_block"
RUN_EVENTS_TOPIC = "/run_events"


def add_arguments(p) -> None:
    g = p.add_argument_group("test card")
    g.add_argument("--test-card", metavar="F", help="fly this test card (YAML) instead of one "
                   "airspeed; --airspeed is then not needed")
    g.add_argument("--bag", metavar="DIR", help="with --test-card: record the run as a bag")
    g.add_argument("--monitor", action="store_true",
                   help="with --test-card: run the reference flutter monitor, record its estimates")


def _columns(sensor_names):
    from flutter_sim.bag.sample_block import sample_block_columns

    return sample_block_columns(sensor_names)


def _table(block, t0_index, fs):
    cols = [block.pitch_rad, block.pitch_rate_rad_s, block.hinge_moment_nm]
    for s in block.sensors.values():
        cols += [s.normal_accel_m_s2, s.rate_x_rad_s, s.rate_y_rad_s]
    n = len(block)
    zero = np.zeros(n)
    cols += [block.command_rad if len(block.command_rad) == n else zero,
             block.actuator_rad if len(block.actuator_rad) == n else zero,
             block.disturbance_nm if len(block.disturbance_nm) == n else zero,
             block.airspeed_m_s if len(block.airspeed_m_s) == n else zero,
             block.gust_m_s if len(block.gust_m_s) == n else zero]
    idx = t0_index + np.arange(n, dtype=np.int64)
    stamp = EPOCH_NS + np.round(idx * (1e9 / fs)).astype(np.int64)
    sec, nsec = stamp // 1_000_000_000, stamp % 1_000_000_000
    return np.column_stack([sec.astype(float), nsec.astype(float), idx / fs, *cols]), stamp


def record_card(model, card, bag_dir=None, monitor=None, progress=None) -> dict:
    """Fly ``card`` on ``model``; record to ``bag_dir`` (None: no bag); feed ``monitor`` (a
    FlutterMonitor or None). Returns a summary (points flown, diverged, estimates rows)."""
    from flutter_sim.analysis.flutter import ground_truth, state_space_flutter
    from flutter_sim.bag.monitor_io import encode_estimates
    from flutter_sim.monitor.estimates import ESTIMATES_TOPIC
    from flutter_sim.ros import messages as m
    from flutter_sim.system.test_card import make_simulator, run_test_card, schedule_summary

    sim = make_simulator(model, card)
    fs = sim.sample_rate_hz
    zeta = float(sim.damping)
    flutter = state_space_flutter(model, card.air_density_kg_m3, damping_ratio=zeta,
                                  airspeeds=np.arange(5.0, 400.0 + 1e-9, 5.0))
    rec = None
    names = None
    if bag_dir is not None:
        from flutter_sim.bag.recorder import BagRecorder, qos_profile_dict

        rec = BagRecorder(bag_dir, custom_data={"flutter_sim.test_card": card.name})
        rec.add_topic(SAMPLE_BLOCK_TOPIC, m.FLOAT64_MULTIARRAY,
                      m.message_definition(m.FLOAT64_MULTIARRAY),
                      [qos_profile_dict(depth=200, transient_local=True)])
        rec.add_topic(GROUND_TRUTH_TOPIC, m.DIAGNOSTIC_ARRAY, m.message_definition(m.DIAGNOSTIC_ARRAY),
                      [qos_profile_dict(depth=1, transient_local=True)])
        rec.add_topic(RUN_EVENTS_TOPIC, m.STRING, m.message_definition(m.STRING),
                      [qos_profile_dict(depth=20, transient_local=True)])
        if monitor is not None:
            rec.add_topic(ESTIMATES_TOPIC, m.FLOAT64_MULTIARRAY,
                          m.message_definition(m.FLOAT64_MULTIARRAY))
        rec.add_metadata("flutter_sim.test_card", {
            "card": json.dumps(card.to_dict()), "schedule": json.dumps(schedule_summary(card))})
        rec.add_metadata("flutter_sim.parameters", {
            "freeplay_deg": json.dumps(math.degrees(card.freeplay_rad)),
            "air_density": json.dumps(card.air_density_kg_m3),
            "sample_rate_hz": json.dumps(fs), "modal_damping_ratio": json.dumps(zeta),
            "test_card": json.dumps(card.name)})
    index = 0
    last_ns = EPOCH_NS
    n_rows = 0
    summary = {"card": card.name, "points": [], "diverged": False, "estimates": 0}

    def event(name, **extra):
        body = {"event": name, "time_s": last_ns * 1e-9, "sim_time_s": index / fs, **extra}
        if rec is not None:
            rec.write(RUN_EVENTS_TOPIC, last_ns, m.encode_string_msg(json.dumps(body, sort_keys=True)))

    def estimates(rows):
        nonlocal n_rows
        if rows and rec is not None:
            for r in rows:
                rec.write(ESTIMATES_TOPIC, max(last_ns, int(round(r["stamp_s"] * 1e9))),
                          encode_estimates([r]))
        n_rows += len(rows)

    event("card_start", card=card.name, points=len(card.points))
    for ev in run_test_card(sim, card):
        kind, step = ev[0], ev[1]
        if kind == "point_start":
            truth = ground_truth(model, step.airspeed_m_s, card.air_density_kg_m3, zeta,
                                 flutter=flutter)
            event("point_start", point=step.index, airspeed_m_s=step.airspeed_m_s,
                  dwell_s=step.end_s - step.time_s)
            if rec is not None:
                rec.write(GROUND_TRUTH_TOPIC, last_ns, m.encode_diagnostic_array(last_ns, [(
                    0, "/sim_node: ground truth",
                    f"linear modes at {truth.airspeed_m_s:g} m/s; U_f - U = {truth.margin_m_s:+.2f} m/s",
                    "flutter_sim_fin", [(k, f"{v:.9g}") for k, v in truth.key_values()])]))
        elif kind == "block":
            block = ev[2]
            if names is None:
                names = _columns(list(block.sensors))
            table, stamp = _table(block, index, fs)
            index += len(block)
            last_ns = int(stamp[-1])
            if rec is not None:
                rec.write(SAMPLE_BLOCK_TOPIC, last_ns,
                          m.encode_float64_multiarray(table, ("sample", ",".join(names))))
            if monitor is not None:
                estimates(monitor.push(table, names))
        else:
            diverged = ev[2]
            if diverged and monitor is not None:
                estimates(monitor.finish())
            event("point_end", point=step.index, airspeed_m_s=step.airspeed_m_s,
                  diverged=bool(diverged))
            summary["points"].append({"point": step.index, "airspeed_m_s": step.airspeed_m_s,
                                      "end_s": last_ns * 1e-9, "diverged": bool(diverged)})
            if diverged:
                summary["diverged"] = True
                event("diverged", point=step.index, airspeed_m_s=step.airspeed_m_s)
            if progress:
                progress(step)
    if monitor is not None and not summary["diverged"]:
        estimates(monitor.finish())
    event("card_end", diverged=summary["diverged"])
    if rec is not None:
        rec.close()
        summary["bag"] = str(bag_dir)
    summary["estimates"] = n_rows
    summary["sim_time_s"] = index / fs
    return summary


def run(args) -> int:
    from flutter_sim.cli import options
    from flutter_sim.config import load_fin_config
    from flutter_sim.config.test_card import load_test_card
    from flutter_sim.system import build_aeroelastic_model

    if (args.bag or args.monitor) and not args.test_card:
        raise ValueError("--bag and --monitor go with --test-card")
    card = load_test_card(args.test_card)
    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    model = build_aeroelastic_model(cfg, args.basis, n_modes=args.modes)
    mon = None
    if args.monitor:
        from flutter_sim.monitor.flutter_monitor import FlutterMonitor, MonitorSettings

        mon = FlutterMonitor(MonitorSettings(air_density_kg_m3=card.air_density_kg_m3))
    t0 = time.perf_counter()
    out = record_card(model, card, args.bag, mon)
    out["wall_time_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"test card {card.name}: {len(out['points'])} of {len(card.points)} points, "
          f"{out['sim_time_s']:.1f} s simulated in {out['wall_time_s']:.1f} s"
          + (", DIVERGED (card ended)" if out["diverged"] else ""))
    if args.bag:
        print(f"  bag        {args.bag}")
    if mon is not None:
        print(f"  estimates  {out['estimates']} rows")
    return 0
