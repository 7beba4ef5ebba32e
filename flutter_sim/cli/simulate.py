"""``flutter-sim simulate --airspeed U --freeplay-deg S --alpha0-deg A0 --duration T
[--sample-rate HZ] [--integrator exact|reference] [--basis fm|direct|nominal] [--config F]
[--density RHO] [--out run.csv] [--plot run.png] [--json]``: one time response of the fin with
root freeplay from a rigid pitch alpha0 (the paper's Figs. 5-8), classified as damped, LCO,
chaotic or divergent.

Inputs (as the node takes them): ``--command-csv F`` (columns time_s, command_rad
[, disturbance_nm]; each value held from its time on, zero before the first row), or an
excitation ``--excitation sine|chirp|logchirp|multisine|doublet|impulse`` with
``--exc-amplitude-deg --exc-f0-hz --exc-f1-hz --exc-frequencies-hz --exc-start-s
--exc-duration-s``; ``--disturbance-nm`` a constant hinge moment; ``--airspeed-rate R
--airspeed-target U1`` a ramp; the actuator ``--actuator-bandwidth-hz --actuator-order
--actuator-damping --actuator-rate-limit-deg-s --actuator-position-limit-deg`` (an actuator is
used whenever a command or an excitation is given).

Gusts: ``--turbulence none|von_karman|dryden|von_karman_campbell --sigma SIGMA --length L --seed N`` (vertical
turbulence, sigma_w [m/s], scale length L_w [m], seeded) and ``--gust-1cos H,AMP,T0`` (a
1-cosine gust: gradient distance H [m], peak AMP [m/s], start T0 [s]). With --out the run's
settings go to a JSON file beside the CSV (same name, .json), which ``flutter-sim psd`` reads."""

from __future__ import annotations

import argparse
import json
import math
import time

from flutter_sim.cli import options
from flutter_sim.dynamics.gusts import TURBULENCE_MODELS
from flutter_sim.plant.outputs import INPUT_COLUMNS


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("simulate", help="time response with root freeplay (Eqs. 12, 18)",
                              description=__doc__)
    p.add_argument("--airspeed", type=float, metavar="U", help="airspeed [m/s] (required unless --test-card)")
    p.add_argument("--freeplay-deg", type=float, default=0.0, metavar="S",
                   help="freeplay half-gap s [deg] (default 0: linear hinge)")
    p.add_argument("--preload-deg", type=float, default=0.0, metavar="P",
                   help="offset of the gap centre [deg] (default 0)")
    options.add_alpha0(p)
    p.add_argument("--duration", type=float, default=1.0, metavar="T",
                   help="simulated time [s] (default 1)")
    options.add_sample_rate(p)
    p.add_argument("--integrator", choices=("exact", "reference"), default="exact",
                   help="exact piecewise-linear propagation (default) or DOP853 reference")
    options.add_basis(p, help="modal basis")
    options.add_modes(p)
    options.add_config(p)
    options.add_density(p)
    p.add_argument("--damping", type=float, metavar="ZETA",
                   help="modal damping ratio (default: the config's damping.modal_damping_ratio)")
    p.add_argument("--bound-deg", type=float, default=None, metavar="B",
                   help="stop as divergent when |alpha| exceeds B [deg] (default: 50 x "
                        "max(alpha0, s), the sweep's and the node's bound)")
    p.add_argument("--turbulence", choices=TURBULENCE_MODELS, default="none",
                   help="continuous vertical turbulence model (default none)")
    p.add_argument("--sigma", type=float, default=1.0, metavar="SIGMA",
                   help="turbulence intensity sigma_w [m/s] (default 1)")
    p.add_argument("--length", type=float, default=50.0, metavar="L",
                   help="turbulence scale length L_w [m] (default 50)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="turbulence noise seed (default 0; the same seed gives the same run)")
    p.add_argument("--gust-1cos", metavar="H,AMP,T0", dest="gust_1cos",
                   help="a 1-cosine gust: gradient distance H [m], peak AMP [m/s], start T0 [s]")
    g = p.add_argument_group("inputs")
    g.add_argument("--command-csv", metavar="F",
                   help="CSV with time_s, command_rad[, disturbance_nm] (zero-order hold)")
    g.add_argument("--excitation", choices=("sine", "chirp", "logchirp", "multisine",
                                            "doublet", "impulse"), help="excitation on delta")
    g.add_argument("--exc-amplitude-deg", type=float, default=0.01, metavar="A",
                   help="excitation amplitude [deg] (default 0.01)")
    g.add_argument("--exc-f0-hz", type=float, metavar="F0", help="(start) frequency [Hz]")
    g.add_argument("--exc-f1-hz", type=float, metavar="F1", help="end frequency of a chirp [Hz]")
    g.add_argument("--exc-frequencies-hz", metavar="LIST", help="multisine frequencies, a,b,c [Hz]")
    g.add_argument("--exc-start-s", type=float, default=0.0, metavar="T0", help="start [s]")
    g.add_argument("--exc-duration-s", type=float, metavar="T", help="duration (impulse: width) [s]")
    g.add_argument("--disturbance-nm", type=float, default=0.0, metavar="M",
                   help="constant hinge-moment disturbance [N m]")
    g.add_argument("--airspeed-rate", type=float, metavar="R",
                   help="ramp the airspeed at R [m/s per s] toward --airspeed-target")
    g.add_argument("--airspeed-target", type=float, metavar="U1", help="ramp target [m/s]")
    g.add_argument("--actuator-bandwidth-hz", type=float, metavar="F",
                   help="actuator bandwidth [Hz] (default 100; gives an actuator)")
    g.add_argument("--actuator-order", type=int, default=2, choices=(1, 2))
    g.add_argument("--actuator-damping", type=float, default=0.7, metavar="ZETA")
    g.add_argument("--actuator-rate-limit-deg-s", type=float, default=math.inf, metavar="R")
    g.add_argument("--actuator-position-limit-deg", type=float, default=math.inf, metavar="P")
    p.add_argument("--noise-std", type=float, default=0.0, metavar="SIGMA",
                   help="white sensor noise on the sample_block rows of --npz, in each "
                        "channel's SI unit (the node's noise_std; default 0)")
    p.add_argument("--noise-seed", type=int, default=0, metavar="N",
                   help="seed of the sensor noise (the node's noise_seed; default 0)")
    p.add_argument("--out", metavar="run.csv", help="write the samples as CSV")
    p.add_argument("--npz", metavar="run.npz",
                   help="write the samples as the node's sample_block (float64, noise in)")
    p.add_argument("--plot", metavar="run.png", help="pitch, tip displacement, phase portrait")
    p.add_argument("--json", action="store_true", help="print JSON")
    from flutter_sim.cli import test_card

    test_card.add_arguments(p)
    return p


def _check(args) -> None:
    for name in ("airspeed", "freeplay_deg", "preload_deg", "alpha0_deg", "duration",
                 "sample_rate", "density", "bound_deg"):
        v = getattr(args, name)
        if v is None:
            continue
        if not math.isfinite(v):
            raise ValueError(f"--{name.replace('_', '-')} {v!r}: must be finite")
    if args.airspeed < 0.0:
        raise ValueError(f"--airspeed {args.airspeed!r}: must be >= 0")
    if args.freeplay_deg < 0.0:
        raise ValueError(f"--freeplay-deg {args.freeplay_deg!r}: must be >= 0")
    if args.duration <= 0.0:
        raise ValueError(f"--duration {args.duration!r}: must be > 0")
    if args.sample_rate <= 0.0:
        raise ValueError(f"--sample-rate {args.sample_rate!r}: must be > 0")
    if args.density < 0.0:
        raise ValueError(f"--density {args.density!r}: must be >= 0")
    if args.bound_deg is not None and args.bound_deg <= 0.0:
        raise ValueError(f"--bound-deg {args.bound_deg!r}: must be > 0")
    if args.damping is not None and not 0.0 <= args.damping < 1.0:
        raise ValueError(f"--damping {args.damping!r}: must be in [0, 1)")
    if args.modes is not None and args.modes < 1:
        raise ValueError(f"--modes {args.modes!r}: must be >= 1")
    for name in ("sigma", "length"):
        v = getattr(args, name, None)
        if v is not None and (not math.isfinite(v) or v < 0.0 or (name == "length" and v == 0.0)):
            raise ValueError(f"--{name} {v!r}: must be finite and {'> 0' if name == 'length' else '>= 0'}")
    if getattr(args, "seed", 0) < 0:
        raise ValueError(f"--seed {args.seed!r}: must be >= 0")
    if (args.airspeed_rate is None) != (args.airspeed_target is None):
        raise ValueError("--airspeed-rate and --airspeed-target go together")
    if args.airspeed_rate is not None and not (math.isfinite(args.airspeed_rate)
                                               and args.airspeed_rate > 0.0):
        raise ValueError(f"--airspeed-rate {args.airspeed_rate!r}: must be finite and > 0")
    if not (math.isfinite(args.noise_std) and args.noise_std >= 0.0):
        raise ValueError(f"--noise-std {args.noise_std!r}: must be finite and >= 0")
    if args.noise_seed < 0:
        raise ValueError(f"--noise-seed {args.noise_seed!r}: must be >= 0")
    if not math.isfinite(args.disturbance_nm):
        raise ValueError(f"--disturbance-nm {args.disturbance_nm!r}: must be finite")


def read_command_csv(path, times_s, bounds=None):
    """(command (n,), disturbance (n,) or None) at the sample times from a CSV with a header
    time_s, command_rad[, disturbance_nm]: each row's value held from its time on (ZOH),
    zero before the first row (read_command_rows checks it)."""
    from flutter_sim.plant.core import held

    t, cmd, dist = read_command_rows(path, bounds)
    return held(t, cmd, times_s), (None if dist is None else held(t, dist, times_s))


def read_command_rows(path, bounds=None):
    """(time_s (m,), command_rad (m,), disturbance_nm (m,) or None) from a CSV with a header
    time_s, command_rad[, disturbance_nm], times increasing. Errors name the file's line (the header is line 1), the column
    and the value as written; ``bounds`` (dynamics.input_bounds.InputBounds): values the model
    cannot take are refused likewise."""
    import csv

    import numpy as np

    where = f"--command-csv {path}"
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = [(i + 1, r) for i, r in enumerate(csv.reader(fh))]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{where}: {exc}") from exc
    rows = [(n, r) for n, r in rows if any(c.strip() for c in r)]      # blank lines
    if not rows:
        raise ValueError(f"{where}: the file is empty (expected a header time_s, "
                         f"command_rad[, disturbance_nm] and data rows)")
    line, header = rows[0]
    header = [h.strip() for h in header]
    if header[:2] != ["time_s", "command_rad"] or not set(header[2:]) <= {"disturbance_nm"} \
            or len(header) > 3:
        raise ValueError(f"{where}: line {line}: header {', '.join(header)!r}; expected "
                         f"time_s, command_rad[, disturbance_nm]")
    if len(rows) == 1:
        raise ValueError(f"{where}: no data rows after the header (line {line})")
    limits = {"command_rad": "pitch_command", "disturbance_nm": "hinge_moment_disturbance"}
    data = np.empty((len(rows) - 1, len(header)))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"{where}: line {line}: {len(row)} values, the header has "
                             f"{len(header)} ({', '.join(header)})")
        for j, (name, text) in enumerate(zip(header, row)):
            try:
                v = float(text)
            except ValueError:
                raise ValueError(f"{where}: line {line}: {name} {text.strip()!r} is not a "
                                 f"number") from None
            if not np.isfinite(v):
                raise ValueError(f"{where}: line {line}: {name} {text.strip()!r} is not finite")
            if bounds is not None and name in limits:
                reason = bounds.check(limits[name], v)
                if reason:
                    raise ValueError(f"{where}: line {line}: {name} {text.strip()}: "
                                     f"{reason.split(': ', 1)[1]}")
            data[k, j] = v
        if k and data[k, 0] <= data[k - 1, 0]:
            raise ValueError(f"{where}: line {line}: time_s {row[0].strip()} does not increase "
                             f"(the line before has {rows[k][1][0].strip()})")
    return data[:, 0], data[:, 1], (data[:, 2] if len(header) == 3 else None)


def _amplitude_bound_deg(args, model, profile, spec) -> float:
    """--bound-deg, or 0 (the plant's one divergence bound, analysis.regimes.
    divergence_bound_rad: 50 x max(alpha0, s)) with alpha0 raised to the largest pitch the
    inputs impose (a commanded or excited pitch, a disturbance over k_alpha): a forced run
    escapes only well beyond them."""
    import numpy as np

    from flutter_sim.analysis.regimes import divergence_bound_rad

    if args.bound_deg is not None:
        return float(args.bound_deg)
    alpha0 = math.radians(args.alpha0_deg)
    k_alpha = float(model.basis.k_alpha)   # 0 on a clamped root: no hinge to move
    per_k = (lambda m: abs(m) / k_alpha) if k_alpha > 0.0 else (lambda m: 0.0)
    imposed = [abs(alpha0), per_k(float(args.disturbance_nm))]
    if profile is not None:
        imposed.append(float(np.max(np.abs(profile[1]))))
        if profile[2] is not None:
            imposed.append(per_k(float(np.max(np.abs(profile[2])))))
    if spec is not None:
        imposed.append(float(spec["amplitude_rad"]))
    if max(imposed) <= abs(alpha0):
        return 0.0
    return math.degrees(divergence_bound_rad(max(imposed), math.radians(args.freeplay_deg)))


def parse_gust(text: str) -> tuple[float, float, float]:
    """'H,AMP,T0' -> (gradient distance [m], amplitude [m/s], start [s])."""
    try:
        h, amp, t0 = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise ValueError(f"--gust-1cos {text!r}: expected H,AMP,T0 (three numbers)") from exc
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"--gust-1cos {text!r}: gradient distance H must be > 0")
    if not math.isfinite(amp):
        raise ValueError(f"--gust-1cos {text!r}: amplitude must be finite")
    if not (math.isfinite(t0) and t0 >= 0):
        raise ValueError(f"--gust-1cos {text!r}: start time T0 must be >= 0")
    return h, amp, t0


def write_csv(path, block) -> str:
    """Samples as CSV: time, pitch [rad], pitch rate, hinge moment, then per sensor
    displacement [m], normal acceleration [m/s^2], rate_x, rate_y [rad/s]."""
    import numpy as np

    cols = [block.time_s, block.pitch_rad, block.pitch_rate_rad_s, block.hinge_moment_nm,
            block.command_rad, block.actuator_rad, block.disturbance_nm, block.airspeed_m_s]
    names = ["time_s", "pitch_rad", "pitch_rate_rad_s", "hinge_moment_nm", "command_rad",
             "actuator_rad", "disturbance_nm", "airspeed_m_s"]
    for sname, s in block.sensors.items():
        for field in ("displacement_m", "normal_accel_m_s2", "rate_x_rad_s", "rate_y_rad_s"):
            cols.append(getattr(s, field))
            names.append(f"{sname}.{field}")
    if len(block.gust_m_s) == len(block):   # the vertical gust velocity [m/s], last column
        cols.append(block.gust_m_s)
        names.append("gust_m_s")
    data = np.column_stack(cols) if len(block) else np.zeros((0, len(cols)))
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    return str(path)


def plant_settings(args, model) -> dict:
    """The plant settings (flutter_sim.plant.Plant: the node's parameters plus
    OFFLINE_SETTINGS) of the simulate options ``args`` (checked), for ``model``."""
    from flutter_sim.ros.parameters import defaults

    fs = float(args.sample_rate)
    if fs != int(fs):
        raise ValueError(f"--sample-rate {args.sample_rate!r}: must be a whole number of Hz")
    p = defaults()
    p.update(airspeed=float(args.airspeed), air_density=float(args.density),
             freeplay_deg=float(args.freeplay_deg), initial_pitch_deg=float(args.alpha0_deg),
             modal_damping_ratio=float(model.modal_damping_ratio if args.damping is None
                                       else args.damping),
             sample_rate_hz=int(fs), publish_rate_hz=int(fs), duration_s=0.0,
             real_time_factor=1.0, noise_std=float(args.noise_std),
             noise_seed=int(args.noise_seed), record=False, fin_config=args.config or "",
             basis=args.basis, turbulence_model=args.turbulence,
             turbulence_sigma_m_s=float(args.sigma), turbulence_length_m=float(args.length),
             turbulence_seed=int(args.seed), excitation_type="none",
             airspeed_rate=float(args.airspeed_rate or 0.0),
             actuator_bandwidth_hz=(100.0 if args.actuator_bandwidth_hz is None
                                    else float(args.actuator_bandwidth_hz)),
             actuator_order=int(args.actuator_order),
             actuator_damping_ratio=float(args.actuator_damping),
             actuator_rate_limit_deg_s=(float(args.actuator_rate_limit_deg_s)
                                        if math.isfinite(args.actuator_rate_limit_deg_s) else 0.0),
             actuator_position_limit_deg=(float(args.actuator_position_limit_deg)
                                          if math.isfinite(args.actuator_position_limit_deg)
                                          else 0.0))
    profile = None
    if args.command_csv:
        from flutter_sim.dynamics.input_bounds import input_bounds

        # what any pitch reading can take (90 deg); the run's own bound follows from the inputs
        profile = read_command_rows(args.command_csv, input_bounds(model, 0.5 * math.pi))
    spec = None
    if args.excitation:
        freqs = None
        if args.exc_frequencies_hz:
            try:
                freqs = [float(v) for v in args.exc_frequencies_hz.split(",")]
            except ValueError as exc:
                raise ValueError(f"--exc-frequencies-hz {args.exc_frequencies_hz!r}: "
                                 f"{exc}") from exc
        spec = dict(kind=args.excitation, amplitude_rad=math.radians(args.exc_amplitude_deg),
                    f0_hz=args.exc_f0_hz, f1_hz=args.exc_f1_hz, start_s=args.exc_start_s,
                    duration_s=args.exc_duration_s, frequencies_hz=freqs)
        from flutter_sim.dynamics.excitation import make_excitation

        make_excitation(**spec)   # a bad option combination fails here, naming it
    p.update(integrator=args.integrator, preload_deg=float(args.preload_deg),
             amplitude_bound_deg=_amplitude_bound_deg(args, model, profile, spec),
             actuator=bool(profile is not None or spec is not None
                           or args.actuator_bandwidth_hz is not None),
             excitation_spec=spec, command_profile=profile, record_blocks=True)
    return p


def _first(block, n: int, diverged: bool):
    """The first n samples of a SampleBlock (diverged as given)."""
    import dataclasses

    def cut(a):
        return a[:n] if len(a) else a

    sensors = {k: type(v)(**{f: cut(x) for f, x in vars(v).items()})
               for k, v in block.sensors.items()}
    flags = ("sensors", "diverged", "numerical_fault")
    fields = {f.name: cut(getattr(block, f.name)) for f in dataclasses.fields(block)
              if f.name not in flags}
    return type(block)(**fields, sensors=sensors, diverged=diverged,
                       numerical_fault=bool(getattr(block, "numerical_fault", False)))


def write_sample_block(path, plant, n: int) -> str:
    """The run's samples as the node publishes them on ``sample_block`` (every sample, the
    sensor noise in, float64): an NPZ with ``rows`` (n, columns), ``columns`` (names: the
    sample_block layout's labels without sim_time_s) and ``sim_time_s`` (n,)."""
    import numpy as np

    plant.anchor(0)
    got = plant.take(n, flush=True)
    rows = (np.concatenate([b[0] for b in got.blocks]) if got.blocks
            else np.zeros((0, len(plant.channels) + len(INPUT_COLUMNS))))
    first = got.blocks[0][1] if got.blocks else 0
    np.savez(path, rows=rows, columns=np.array(plant.channels + list(INPUT_COLUMNS)),
             sim_time_s=(first + np.arange(rows.shape[0])) / plant.fs)
    return str(path)


def classify_run(model, args, block, *, x0, ss, hinge, clamped: bool, forced: bool):
    """The settled call of this run (flutter_sim.analysis.regimes.classify_record, the
    classifier the sweep and bag analysis use): lambda_1 over the record's last half from the
    tangent map along the same trajectory (unforced hinged runs); a forced run gets
    ``forced`` and the call of its quiet twin (the same condition, no inputs, from alpha0).
    Returns (call, outer_growth_1_s)."""
    from flutter_sim.analysis.conditions import outer_region_growth_rate
    from flutter_sim.analysis.regimes import classify_case, classify_record, lyapunov_of_record

    gap, alpha0 = math.radians(args.freeplay_deg), math.radians(args.alpha0_deg)
    preload = math.radians(args.preload_deg)
    linear = clamped or (gap == 0.0 and preload == 0.0)
    if clamped:
        # no pitch DOF: classify the first sensor's displacement (the linear fin)
        signal = next(iter(block.sensors.values())).displacement_m
        outer = None
    else:
        signal = block.pitch_rad
        outer = outer_region_growth_rate(model, args.airspeed, args.density, args.damping)
    if len(block) < 16:
        from flutter_sim.analysis.regimes import RegimeCall

        return RegimeCall("divergent" if block.diverged else "damped", False, 0.5,
                          "record too short to classify", forced=forced), outer
    unforced, lyap = None, None
    if forced and not clamped:
        twin_alpha0 = alpha0 if alpha0 != 0.0 else math.radians(0.1)
        unforced = classify_case(model, args.airspeed, gap, twin_alpha0, args.duration,
                                 air_density_kg_m3=args.density, structural_damping=args.damping,
                                 sample_rate_hz=args.sample_rate, preload_rad=preload)
    elif forced and clamped:
        unforced = "damped" if outer is None or outer < 0.0 else "divergent"
    elif (not clamped and not block.diverged and args.integrator == "exact"
          and args.airspeed_rate is None):
        lyap = lyapunov_of_record(ss, hinge, x0, float(block.time_s[-1]), args.sample_rate)
    call = classify_record(block.time_s, signal, freeplay_rad=gap,
                           initial_pitch_rad=None if clamped else alpha0,
                           diverged=bool(block.diverged), linear=linear, lyapunov=lyap,
                           outer_growth_1_s=outer, forced=forced, unforced=unforced)
    return call, outer


def run(args) -> int:
    if args.test_card or args.bag or args.monitor:   # a test card: flutter_sim/cli/test_card.py
        from flutter_sim.cli import test_card

        return test_card.run(args)
    if args.airspeed is None:
        raise ValueError("--airspeed U is required (or --test-card F)")
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    _check(args)
    cfg = load_fin_config(args.config)
    args.basis = options.resolve_basis(args, cfg)
    clamped = cfg.support.kind == "clamped"
    if clamped and (args.freeplay_deg != 0.0 or args.preload_deg != 0.0):
        raise ValueError(f"--freeplay-deg {args.freeplay_deg!r} / --preload-deg "
                         f"{args.preload_deg!r}: the clamped root of {args.config or 'the config'} "
                         "has no hinge, so no freeplay; use 0")
    model = build_aeroelastic_model(cfg, args.basis, n_modes=args.modes)
    gap = math.radians(args.freeplay_deg)
    settings = plant_settings(args, model)
    n = int(round(args.duration * args.sample_rate)) + 1
    t0 = time.perf_counter()
    from flutter_sim.plant import Plant

    # the node's plant, stepped offline in the same chunks (a node run with these settings
    # gives the same samples: tests/ros/test_node_simulate.py)
    plant = Plant(settings, model=model, warm=False)
    sim = plant.sim
    x0 = sim.state            # the initial state: lambda_1 runs along the same trajectory
    nl = plant._nonlinearity()
    if args.disturbance_nm != 0.0:
        plant.set_disturbance(args.disturbance_nm)
    if args.airspeed_rate is not None:   # from --airspeed toward the target (a live change)
        plant.apply({"airspeed": float(args.airspeed_target)})
    gust = parse_gust(args.gust_1cos) if args.gust_1cos else None
    if gust is not None:
        plant.fire_gust(*gust)
    plant.integrate(n)       # to the chunk boundary at or past n
    record = plant.record()
    diverged = plant.halted and not plant.sim.fault and len(record) <= n
    block = _first(record, n, diverged)
    wall = time.perf_counter() - t0
    command = settings["command_profile"]
    excitation = sim.excitation
    actuator = sim.actuator
    forced = bool(command is not None or excitation is not None or args.turbulence != "none"
                  or gust is not None or args.disturbance_nm != 0.0
                  or args.airspeed_rate is not None)
    call, outer = classify_run(model, args, block, x0=x0, ss=sim.ss, hinge=nl,
                               clamped=clamped, forced=forced)
    est, regime = call, call.regime
    out = {
        "regime": regime,
        "settled": call.settled,
        "reason": call.reason,
        "forced": call.forced,
        "unforced_regime": call.unforced_regime,
        "period_s": call.period_s if math.isfinite(call.period_s) else None,
        "period_loops": call.period_loops,
        "decay_rate_1_s": call.decay_rate_1_s if math.isfinite(call.decay_rate_1_s) else None,
        "lambda1_1_s": call.lyapunov_1_s if math.isfinite(call.lyapunov_1_s) else None,
        "lambda1_ci95_half_width_1_s": (call.lyapunov_ci_1_s if math.isfinite(call.lyapunov_ci_1_s)
                                        else None),
        "outer_growth_1_s": outer,
        "amplitude_deg": math.degrees(est.amplitude_rad),
        "frequency_hz": est.frequency_hz if math.isfinite(est.frequency_hz) else None,
        "growth_rate_1_s": est.growth_rate_1_s if math.isfinite(est.growth_rate_1_s) else None,
        "confidence": est.confidence,
        "diverged": bool(block.diverged),
        "airspeed_m_s": args.airspeed, "freeplay_deg": args.freeplay_deg,
        "gap_ratio": args.freeplay_deg / args.alpha0_deg if args.alpha0_deg else None,
        "alpha0_deg": args.alpha0_deg, "duration_s": float(block.time_s[-1]) if len(block) else 0.0,
        "samples": len(block), "sample_rate_hz": args.sample_rate, "integrator": args.integrator,
        "basis": args.basis, "modes": int(model.n_modes), "states": int(sim.ss.n_states),
        "density_kg_m3": args.density, "wall_time_s": wall,
        "root": "clamped (no pitch DOF, no freeplay: the linear fin)" if clamped else "hinged",
        "max_abs_pitch_deg": math.degrees(float(abs(block.pitch_rad).max())) if len(block) else 0.0,
        "turbulence": args.turbulence, "sigma_m_s": args.sigma, "length_m": args.length,
        "seed": args.seed, "gust_1cos": list(gust) if gust else None,
        "config": args.config, "damping": args.damping, "freeplay_rad": gap,
        "gust_std_m_s": float(block.gust_m_s.std()) if len(block) else 0.0,
        "inputs": {
            "actuator": None if actuator is None else {
                k: (getattr(actuator, k) if math.isfinite(getattr(actuator, k)) else None)
                for k in ("bandwidth_hz", "order", "damping_ratio", "rate_limit_rad_s",
                          "position_limit_rad")},
            "excitation": None if excitation is None else {
                "kind": args.excitation,
                **{k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                   for k, v in vars(excitation).items()}},
            "command_csv": args.command_csv,
            "max_abs_command_rad": float(abs(block.command_rad).max()) if len(block) else 0.0,
            "max_abs_disturbance_nm": float(abs(block.disturbance_nm).max()) if len(block) else 0.0,
            "airspeed_end_m_s": float(block.airspeed_m_s[-1]) if len(block) else args.airspeed,
        },
    }
    if clamped:  # the classified signal is a displacement [m], not a pitch
        out["amplitude_m"] = out.pop("amplitude_deg") * math.pi / 180.0
    if args.npz:
        out["npz"] = write_sample_block(args.npz, plant, n)
    if args.out:
        from pathlib import Path

        out["csv"] = write_csv(args.out, block)
        meta = Path(args.out).with_suffix(".json")
        meta.write_text(json.dumps(out, indent=1))
        out["settings_json"] = str(meta)
    if args.plot:
        from flutter_sim.plots.response import plot_response

        title = (f"U = {args.airspeed:g} m/s, s = {args.freeplay_deg:g} deg, "
                 f"alpha0 = {args.alpha0_deg:g} deg: {regime}")
        out["plot"] = str(plot_response(block, args.plot, freeplay_rad=gap,
                                        preload_rad=math.radians(args.preload_deg), title=title))
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"simulate: U = {args.airspeed:g} m/s, s = {args.freeplay_deg:g} deg, alpha0 = "
          f"{args.alpha0_deg:g} deg, {out['duration_s']:.3f} s at {args.sample_rate:g} Hz "
          f"({args.integrator}, basis {args.basis}, {model.n_modes} modes)")
    print(f"  regime     {regime}  (confidence {est.confidence:.2f}"
          f"{'' if call.settled else ', not settled'}): {call.reason}")
    if call.forced:
        print(f"  unforced   {call.unforced_regime} (quiet twin at this condition)")
    if math.isfinite(call.lyapunov_1_s):
        print(f"  lambda_1   {call.lyapunov_1_s:.4g} +- {call.lyapunov_ci_1_s:.2g} 1/s (95 %)")
    if clamped:
        print(f"  amplitude  {out['amplitude_m']:.6g} m (first sensor; clamped root, linear fin)")
    else:
        print(f"  amplitude  {out['amplitude_deg']:.5f} deg")
    print(f"  frequency  {est.frequency_hz:.2f} Hz"
          + (f", period {call.period_s * 1e3:.3f} ms ({call.period_loops} loop"
             f"{'s' if call.period_loops > 1 else ''})" if call.period_loops else ""))
    print(f"  wall time  {wall:.3f} s")
    for key in ("csv", "npz", "plot"):
        if key in out:
            print(f"  {key:<10} {out[key]}")
    return 0
