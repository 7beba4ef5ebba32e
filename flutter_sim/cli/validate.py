"""``flutter-sim validate agard445_6 [--config F] [--json] [--plot F.png]``: p-k at every
subsonic test point of the AGARD 445.6 weakened model 3 (Yates 1987), at the point's Mach and
density, as a table of ours against the experiment (flutter speed index, frequency ratio) and
the figure of FSI against Mach."""

from __future__ import annotations

import argparse
import json
import sys

from flutter_sim.cli import options

CASES = ("agard445_6",)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("validate", help="a published benchmark: ours against the experiment",
                              description=__doc__)
    p.add_argument("case", choices=CASES, help="agard445_6: the AGARD 445.6 weakened model 3")
    options.add_config(p)
    options.add_speed_max(p, 700.0, "p-k")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="F.png", help="FSI and frequency ratio against Mach")
    return p


def run(args) -> int:
    from flutter_sim.analysis.agard445 import validate
    from flutter_sim.config import ConfigError, load_fin_config
    from flutter_sim.config import default_fin_config_path

    path = args.config or default_fin_config_path().with_name("agard445_6.yaml")
    cfg = load_fin_config(path)
    if cfg.references is None:
        raise ConfigError(f"{path}: has no references section (b_s, reference mode, volume)")
    if not args.speed_max > 60.0:
        raise ValueError(f"--speed-max {args.speed_max!r}: must be > 60 m/s")
    head = (f"{'M':>6} {'rho kg/m3':>9} {'U_f m/s':>8} {'FSI':>7} {'exp':>7} {'diff %':>7} "
            f"{'wf/wa':>7} {'exp':>7} {'diff %':>7} {'U_f %':>7} {'f_f %':>7}")
    out = sys.stderr if args.json else sys.stdout
    print(f"AGARD 445.6 weakened model 3 in air: p-k at each test point's Mach and density "
          f"({path})", file=out)
    print("(FSI and wf/wa: ours referred to the model's own first torsion and mass, the "
          "experiment's to the test article's;\n U_f %, f_f %: the dimensional flutter speed and "
          "frequency against the measured ones)", file=out)
    print(head, file=out)

    def show(r):
        e = r["experiment"]
        if r.get("fsi_error") is None:
            print(f"{r['mach']:6.3f} {r['density_kg_m3']:9.4f}   no flutter below --speed-max",
                  file=out)
            return
        print(f"{r['mach']:6.3f} {r['density_kg_m3']:9.4f} {r['speed_m_s']:8.2f} "
              f"{r['flutter_speed_index']:7.4f} {e['flutter_speed_index']:7.4f} "
              f"{100 * r['fsi_error']:+7.2f} {r['frequency_ratio']:7.4f} "
              f"{e['frequency_ratio']:7.4f} {100 * r['frequency_ratio_error']:+7.2f} "
              f"{100 * r['speed_error']:+7.2f} {100 * r['frequency_error']:+7.2f}", file=out,
              flush=True)

    rows = validate(cfg, speed_max_m_s=args.speed_max, progress=show)
    result = {"case": args.case, "config": str(path), "points": rows}
    if args.plot:
        from flutter_sim.plots.validation import plot_fsi_against_mach

        result["plot"] = str(plot_fsi_against_mach(rows, args.plot,
                                                   "AGARD 445.6 weakened model 3, in air"))
        print(f"wrote {result['plot']}", file=out)
    if args.json:
        print(json.dumps(result, indent=1))
    return 0
