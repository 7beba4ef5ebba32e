"""``flutter-sim analyze BAG [--json] [--plot DIR] [--repair] [--twin]``: settled regime,
amplitude and frequency per segment of constant parameters of a sim_node bag
(flutter_sim.analysis.regimes.classify_record, as simulate and the sweep call them). ``--twin``
runs each segment's quiet twin on the model of the fin config the bag recorded: lambda_1 with
its interval for the call, and the unforced regime of forced segments."""

from __future__ import annotations

import argparse
import json

from flutter_sim.cli.options import add_repair_option, repair_if_asked


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("analyze", help="classify the segments of a recorded bag",
                              description=__doc__)
    p.add_argument("bag", help="rosbag2 bag directory written by sim_node")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="DIR", help="write time history / phase / spectrum PNGs")
    p.add_argument("--twin", action="store_true",
                   help="run each segment's quiet twin (lambda_1, unforced regime)")
    add_repair_option(p)
    return p


def run(args) -> int:
    from flutter_sim.bag.analyze import analyze_bag

    repair_if_asked(args)
    summary = analyze_bag(args.bag, plot_dir=args.plot, twin=args.twin)
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
        return 0
    print(f"{summary['bag']}: {summary['samples']} samples over {summary['duration_s']:.3f} s")
    # start_s / end_s: sim time [s] since the episode start (sample_block's column), as the
    # README shows; a bag without it: since the bag's first sample. The stamps themselves (ROS
    # time, epoch seconds unless use_sim_time) follow the table, named as such
    segs = summary["segments"]
    t0 = segs[0]["start_s"] if segs else 0.0
    print(f"{'start_s':>9} {'end_s':>9} {'U m/s':>7} {'gap':>6} {'regime':>14} {'live':>9} "
          f"{'amp deg':>9} {'f Hz':>7}")
    for s in segs:
        amp = s["amplitude_deg"]
        f = s["frequency_hz"]
        gap = s["gap_ratio"]
        start = s["sim_start_s"] if s.get("sim_start_s") is not None else s["start_s"] - t0
        end = s["sim_end_s"] if s.get("sim_end_s") is not None else s["end_s"] - t0
        print(f"{start:9.3f} {end:9.3f} {s['airspeed_m_s'] or 0:7.1f} "
              f"{gap if gap is not None else float('nan'):6.3f} {str(s['regime']):>14} "
              f"{str(s['live_regime']):>9} {amp if amp is not None else float('nan'):9.4f} "
              f"{f if f is not None else float('nan'):7.2f}")
    if segs:
        print(f"stamps (ROS time [s]): first sample {segs[0]['start_s']:.6f}, last "
              f"{segs[-1]['end_s']:.6f}")
    for fig in summary.get("figures", []):
        print(f"wrote {fig}")
    return 0
