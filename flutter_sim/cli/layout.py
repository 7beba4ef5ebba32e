"""``flutter-sim layout [--namespace NS] [--sensor S ...] [-o FILE]``: the Foxglove layout of a
sim_node (the same as docs/foxglove/flutter_sim.json, with every topic of the node under its
namespace): import it in Foxglove ("Layouts", "Import from file"), then open the node's bag or
``flutter-sim view --namespace NS``."""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("layout", help="write the Foxglove layout of a (namespaced) node",
                              description=__doc__)
    p.add_argument("--namespace", default="/", help="the node's namespace (default /)")
    p.add_argument("--sensor", action="append", dest="sensors", metavar="NAME",
                   help="tip sensor to plot (repeatable; default: those of config/fin.yaml)")
    p.add_argument("-o", "--output", metavar="FILE", help="write here (default: stdout)")
    return p


def run(args) -> int:
    from rclpy.validate_namespace import validate_namespace

    ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else "/"
    try:
        validate_namespace(ns)
    except Exception as exc:
        raise ValueError(f"--namespace {args.namespace!r}: {str(exc).splitlines()[0]}") from exc
    sensors = args.sensors
    if not sensors:
        from flutter_sim.config import load_fin_config

        sensors = list(load_fin_config().sensors)
    from flutter_sim.ros.layout import layout_json

    text = layout_json(sensors, ns)
    if args.output:
        with open(args.output, "w") as f:
            f.write(text)
        print(args.output, file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
