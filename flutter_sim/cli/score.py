"""``flutter-sim score BAG [BAG ...] [--estimates TOPIC] [--json-out F] [--plot F] [--json]``:
grade a flutter monitor's estimates against the recorded ground truth of a test-card run
(flutter_sim/monitor/score.py: damping and frequency error per test point, predicted-U_f
error against the remaining margin and interval cover, LCO latency and false alarms). The
bags are read together: the run's bag and, if the monitor recorded its own, that one."""

from __future__ import annotations

import json

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("score", help="grade a flutter monitor against the ground truth",
                              description=__doc__)
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (or .mcap files)")
    p.add_argument("--estimates", default="/flutter_monitor/estimates", metavar="TOPIC",
                   help="estimates topic (default /flutter_monitor/estimates)")
    p.add_argument("--json-out", metavar="F", help="write the score as JSON")
    p.add_argument("--plot", metavar="F", help="write the figure (PNG)")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def run(args) -> int:
    from flutter_sim.bag.monitor_io import read_run
    from flutter_sim.monitor.score import format_table, plot_score, score_run

    rec = read_run(args.bags, args.estimates)
    if not rec.points:
        raise ValueError(f"{' '.join(args.bags)}: no test points (point_start/point_end "
                         "run_events) to grade")
    if not rec.estimates:
        raise ValueError(f"{' '.join(args.bags)}: no estimates on {args.estimates}")
    score = score_run(rec)
    if args.json_out:
        with open(args.json_out, "w", encoding="utf-8") as fh:
            json.dump(score, fh, indent=1)
        score["json"] = args.json_out
    if args.plot:
        score["plot"] = plot_score(score, args.plot)
    if args.json:
        print(json.dumps(score, indent=1))
        return 0
    print(format_table(score))
    for k in ("json", "plot"):
        if k in score:
            print(f"  {k:<5} {score[k]}")
    return 0
