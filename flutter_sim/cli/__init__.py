"""``flutter-sim``: the command-line front end.

Each subcommand lives in its own module ``flutter_sim.cli.<name>`` exposing
``add_parser(subparsers)`` (registers its argparse sub-parser) and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand modules, in the order ``--help`` lists them
SUBCOMMANDS = ("modes", "aero", "rfa", "flutter", "simulate", "psd", "sweep", "lyapunov",
               "bifurcation", "analyze", "replay", "validate", "view", "layout", "bdf", "monitor",
               "score")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flutter-sim",
        description="Aeroelastic analysis of a flexible control fin with root pitch freeplay "
        "(Lee & Kim 1995): modes, aerodynamics, flutter, time simulation, maps, bags.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"flutter_sim.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"flutter_sim.cli.{name}":
                raise
            continue  # a subcommand not built yet in this checkout
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from flutter_sim.config import ConfigError

    try:
        return int(args._run(args) or 0)
    except ConfigError as exc:
        print(f"flutter-sim {args.command}: config error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as exc:
        print(f"flutter-sim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
