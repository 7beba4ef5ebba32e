"""Command-line options that several ``flutter-sim`` subcommands share, spelled once."""

from __future__ import annotations

import argparse
import sys

from flutter_sim.structure.modes import BASIS_NAMES


def add_config(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="F", help="fin YAML (default: the package's config/fin.yaml)")


def add_basis(p: argparse.ArgumentParser, default: str = "fm",
              help: str = "modal basis of the model") -> None:
    p.add_argument("--basis", choices=BASIS_NAMES, default=None,
                   help=f"{help} (default {default}; direct for a clamped root, which has no "
                        "pitch DOF)")
    p.set_defaults(_basis_default=default)


def resolve_basis(args, cfg) -> str:
    """The --basis asked for, or the default: 'direct' when the root is clamped (no pitch DOF,
    so neither the nominal nor the FM basis exists)."""
    if args.basis is not None:
        return args.basis
    if cfg.support.kind == "clamped" or cfg.structure_source == "mode_table":
        return "direct"  # a mode table is its own (direct) basis
    return args._basis_default


def add_speed_max(p: argparse.ArgumentParser, default: float, what: str) -> None:
    p.add_argument("--speed-max", type=float, default=default, metavar="U",
                   help=f"top of the airspeed scan of {what} [m/s] (default {default:g})")


def add_mach(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mach", type=float, metavar="M",
                   help="Mach number of the aerodynamics (default: the config's aero.mach); the "
                        "aero cache is keyed on it")


def config_at_mach(cfg, mach):
    """cfg with aero.mach = mach (validated like the config), or cfg when mach is None."""
    if mach is None:
        return cfg
    import math

    if not (math.isfinite(mach) and 0.0 <= mach < 1.0):
        raise ValueError(f"--mach {mach!r}: must be in [0, 1) (subsonic doublet lattice)")
    return cfg.replace(**{"aero.mach": float(mach)})


def add_modes(p: argparse.ArgumentParser) -> None:
    p.add_argument("--modes", type=int, metavar="N", help="number of modes (default: modes.count)")


def add_density(p: argparse.ArgumentParser) -> None:
    p.add_argument("--density", type=float, default=1.225, metavar="RHO",
                   help="air density [kg/m^3] (default 1.225, sea level)")


def add_alpha0(p: argparse.ArgumentParser) -> None:
    p.add_argument("--alpha0-deg", type=float, default=0.1, metavar="DEG",
                   help="initial rigid pitch [deg] (default 0.1, the paper's)")


def add_parallel(p: argparse.ArgumentParser) -> None:
    """--workers, --scheduler, --no-progress: how the cases of a sweep are run."""
    p.add_argument("--scheduler", metavar="ADDR",
                   help="Dask scheduler address (tcp://host:port); default: local processes")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: all cores; 1 = in this process)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def add_sample_rate(p: argparse.ArgumentParser, default: float = 2000.0,
                    what: str = "output sample rate") -> None:
    p.add_argument("--sample-rate", type=float, default=default, metavar="HZ",
                   help=f"{what} [Hz] (default {default:g})")


def add_repair_option(parser) -> None:
    """``--repair``: recover the readable prefix of a bag's MCAP file cut off mid-way."""
    parser.add_argument("--repair", action="store_true",
                        help="first recover the readable prefix of an MCAP file that was cut "
                             "off (kept up to its last complete chunk, with a new summary)")


def repair_if_asked(args) -> None:
    """Check the bag ``args.bag``; repair it first with ``--repair`` (BagError, a ValueError
    naming the file, when it is damaged and not repaired, or cannot be)."""
    from flutter_sim.bag.repair import check_bag, repair_mcap

    if args.repair and repair_mcap(args.bag):
        print(f"repaired {args.bag}: kept its readable prefix", file=sys.stderr)
    check_bag(args.bag)
