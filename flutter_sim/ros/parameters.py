"""The sim node's parameters: names, types, defaults, units, ranges, and how a change applies.

The table :data:`PARAMETERS` is plain data; :func:`validate` checks one value against it (the
node calls it from its set-parameters callback, so a refused value comes back to the caller
in ``SetParametersResult.reason``); :func:`descriptor` builds the rclpy ParameterDescriptor
(description with units, FloatingPointRange / IntegerRange, read-only flag).

How a change takes effect (``apply``):
  live     -- applied from the current state (a wind-tunnel speed change)
  restart  -- the run restarts from the initial condition (a new episode)
  timing   -- re-anchors the sim/wall clock (real_time_factor) or the run length
  noise    -- sensor noise from the next sample on
  excite   -- re-arms the excitation generator: it starts excitation_start_s after the change
  gust     -- turbulence from the next sample on (a new noise stream from turbulence_seed)
  fixed    -- read-only after start (model, recording, clock topic)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from flutter_sim.dynamics.gusts import TURBULENCE_MODELS   # turbulence_model values

__all__ = ["ParameterSpec", "PARAMETERS", "validate", "validate_together", "coerce",
           "descriptor", "defaults", "BASES", "EXCITATION_TYPES", "TIMEOUT_ACTIONS",
           "TURBULENCE_MODELS", "actuator_from", "excitation_from"]

BASES = ("fm", "direct", "nominal")
#: excitation_type values -> flutter_sim.dynamics.excitation kinds (None: off)
EXCITATION_TYPES = {"none": None, "sine": "sine", "chirp_linear": "chirp", "chirp_log": "logchirp",
                    "multisine": "multisine", "doublet": "doublet", "impulse": "impulse"}
TIMEOUT_ACTIONS = ("hold", "zero")


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    kind: type            # float | int | bool | str
    default: Any
    description: str
    units: str
    low: float | None = None
    high: float | None = None
    apply: str = "live"
    choices: tuple[str, ...] = ()


PARAMETERS: dict[str, ParameterSpec] = {p.name: p for p in [
    ParameterSpec("airspeed", float, 130.0, "free-stream airspeed U", "m/s", 0.0, 400.0),
    ParameterSpec("air_density", float, 1.225, "air density rho", "kg/m^3", 0.0, 5.0),
    ParameterSpec("freeplay_deg", float, 0.005,
                  "root pitch freeplay half-gap s (Eq. 12); gap ratio = freeplay_deg / "
                  "initial_pitch_deg", "deg", 0.0, 5.0),
    ParameterSpec("initial_pitch_deg", float, 0.1,
                  "rigid root pitch alpha0 of the initial condition; a change restarts the run",
                  "deg", -10.0, 10.0, apply="restart"),
    ParameterSpec("modal_damping_ratio", float, 0.0, "structural damping ratio zeta per mode",
                  "1", 0.0, 0.99),
    ParameterSpec("real_time_factor", float, 1.0, "sim time advanced per wall-clock second",
                  "s/s", 0.01, 100.0, apply="timing"),
    ParameterSpec("sample_rate_hz", int, 2000,
                  "integration sample rate: every sample goes out on sample_block and into the "
                  "bag; a change restarts the run", "Hz", 100, 20000, apply="restart"),
    ParameterSpec("publish_rate_hz", int, 400,
                  "rate of root_pitch and tip_accel/*: the samples through an anti-aliasing "
                  "filter (passband 0.35 x this rate), decimated; must divide sample_rate_hz; "
                  "a change restarts the run", "Hz", 10, 20000, apply="restart"),
    ParameterSpec("duration_s", float, 0.0,
                  "sim time after which the node closes the bag and exits 0 (0 = until stopped)",
                  "s", 0.0, 1.0e6, apply="timing"),
    ParameterSpec("noise_std", float, 0.0,
                  "white Gaussian sensor noise, the same number in each channel's SI unit: "
                  "pitch [rad], pitch rate [rad/s], hinge moment [N m], normal acceleration "
                  "[m/s^2], rotation rates [rad/s]", "SI unit of each channel", 0.0, 1.0e4,
                  apply="noise"),
    ParameterSpec("noise_seed", int, 0, "seed of the sensor-noise generator (reseeds on change)",
                  "1", 0, 2**31 - 1, apply="noise"),
    ParameterSpec("record", bool, True, "record every published topic to a rosbag2/MCAP bag",
                  "", apply="fixed"),
    ParameterSpec("record_dir", str, "runs", "directory that receives one bag per run", "",
                  apply="fixed"),
    ParameterSpec("fin_config", str, "", "fin model YAML (empty = the packaged config/fin.yaml)",
                  "", apply="fixed"),
    ParameterSpec("basis", str, "fm", "modal basis: fm (fictitious mass), direct, nominal", "",
                  apply="fixed", choices=BASES),
    ParameterSpec("publish_clock", bool, False, "publish rosgraph_msgs/Clock on /clock", "",
                  apply="fixed"),
    # -- inputs: airspeed ramp, actuator, excitation generator (issue 8, item 3)
    ParameterSpec("airspeed_rate", float, 0.0,
                  "rate at which the airspeed moves toward the airspeed parameter (the slow-"
                  "acceleration test), continuously in the state; 0 = a step", "m/s per s",
                  0.0, 100.0),
    ParameterSpec("actuator_bandwidth_hz", float, 100.0,
                  "pitch actuator bandwidth (order 1: corner, order 2: natural frequency); "
                  "pitch_command drives it and the freeplay sits between it and the fin", "Hz",
                  1.0, 5000.0, apply="restart"),
    ParameterSpec("actuator_order", int, 2, "pitch actuator order (1 or 2)", "1", 1, 2,
                  apply="restart"),
    ParameterSpec("actuator_damping_ratio", float, 0.7, "damping ratio of the order-2 actuator",
                  "1", 0.05, 2.0, apply="restart"),
    ParameterSpec("actuator_rate_limit_deg_s", float, 0.0,
                  "rate limit on the held command (0 = none)", "deg/s", 0.0, 1.0e5,
                  apply="restart"),
    ParameterSpec("actuator_position_limit_deg", float, 0.0,
                  "position limit on the held command (0 = none)", "deg", 0.0, 90.0,
                  apply="restart"),
    ParameterSpec("command_timeout_s", float, 0.0,
                  "sim time without a pitch_command after which command_timeout_action applies "
                  "(0 = never)", "s", 0.0, 3600.0, apply="restart"),
    ParameterSpec("command_timeout_action", str, "hold",
                  "on a command timeout: hold the last command, or return to 0 (at the rate "
                  "limit)", "", apply="restart", choices=TIMEOUT_ACTIONS),
    ParameterSpec("command_wait_s", float, 0.0,
                  "lockstep with a controller: while pitch_command has a publisher, wait up to "
                  "this wall time before each sample for the reply to the previous one (exactly "
                  "one sample of loop delay, at most one sample per tick); > 0 also publishes "
                  "root_pitch and tip_accel/* at the full sample rate with nothing integrated "
                  "ahead (a change from or to 0 restarts the run); 0 = never wait",
                  "s", 0.0, 10.0),
    ParameterSpec("excitation_type", str, "none",
                  "built-in excitation added to the actuator command", "", apply="excite",
                  choices=tuple(EXCITATION_TYPES)),
    ParameterSpec("excitation_amplitude_deg", float, 0.01, "excitation amplitude on delta",
                  "deg", 0.0, 10.0, apply="excite"),
    ParameterSpec("excitation_f0_hz", float, 20.0,
                  "sine frequency; chirp start frequency; multisine lowest tone", "Hz", 0.01,
                  5000.0, apply="excite"),
    ParameterSpec("excitation_f1_hz", float, 200.0,
                  "chirp end frequency; multisine highest tone", "Hz", 0.01, 5000.0,
                  apply="excite"),
    ParameterSpec("excitation_start_s", float, 0.0,
                  "sim time from the change (or the run start) to the excitation's start", "s",
                  0.0, 1.0e6, apply="excite"),
    ParameterSpec("excitation_duration_s", float, 1.0,
                  "excitation length (chirp sweep time, doublet length, impulse width)", "s",
                  1.0e-4, 1.0e6, apply="excite"),
    ParameterSpec("excitation_tones", int, 8,
                  "multisine: number of tones, evenly spaced from f0 to f1 (Schroeder phases)",
                  "1", 1, 64, apply="excite"),
    ParameterSpec("turbulence_model", str, "none",
                  "continuous vertical turbulence: a shaping filter driven by seeded white noise, "
                  "von_karman and dryden exact to 0.42 x sample_rate_hz (docs/turbulence.md), "
                  "von_karman_campbell Campbell's rational approximation (before issue 15)",
                  "", apply="gust", choices=TURBULENCE_MODELS),
    ParameterSpec("turbulence_sigma_m_s", float, 1.0, "turbulence intensity sigma_w", "m/s",
                  0.0, 30.0, apply="gust"),
    ParameterSpec("turbulence_length_m", float, 50.0, "turbulence scale length L_w", "m",
                  0.1, 1.0e4, apply="gust"),
    ParameterSpec("turbulence_seed", int, 0,
                  "seed of the turbulence noise (the same seed gives the same gusts)", "1", 0,
                  2 ** 31 - 1, apply="gust"),
    ParameterSpec("gust_gradient_m", float, 1.0,
                  "1-cosine gust of the ~/fire_gust service: gradient distance H (the gust "
                  "rises over H and falls over H)", "m", 0.01, 1.0e3),
    ParameterSpec("test_card", str, "",
                  "test card YAML to fly (config/test_cards/, docs/monitor.md): each point's "
                  "airspeed, turbulence and excitation at its sim time, run_events point_start/"
                  "point_end/card_end, the run ends with the card (and halts at a divergence); "
                  "the card sets freeplay_deg, air_density, sample_rate_hz, airspeed; a change "
                  "restarts the run flying the new card, ~/run_test_card flies it again; empty "
                  "= no card", "", apply="restart"),
    ParameterSpec("gust_amplitude_m_s", float, 1.0,
                  "1-cosine gust of the ~/fire_gust service: peak vertical velocity w0", "m/s",
                  -50.0, 50.0),
]}


def defaults() -> dict[str, Any]:
    return {name: p.default for name, p in PARAMETERS.items()}


def coerce(name: str, value: Any) -> Any:
    """An integer given for a float parameter becomes a float (``ros2 param set ... 145``)."""
    spec = PARAMETERS.get(name)
    if spec is not None and spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def validate(name: str, value: Any) -> str | None:
    """None when ``value`` is acceptable for parameter ``name``, else the reason (a sentence
    naming the parameter and the bad value)."""
    spec = PARAMETERS.get(name)
    if spec is None:
        import difflib

        near = difflib.get_close_matches(name, list(PARAMETERS), n=1, cutoff=0.6)
        hint = f"did you mean {near[0]!r}? " if near else ""
        return (f"unknown parameter {name!r} (not declared by sim_node): {hint}"
                f"(known: {', '.join(PARAMETERS)})")
    value = coerce(name, value)
    if spec.kind is bool:
        ok = isinstance(value, bool)
    elif spec.kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif spec.kind is float:
        ok = isinstance(value, float)
    else:
        ok = isinstance(value, str)
    if not ok:
        return (f"{name}: wrong type: expected {spec.kind.__name__}, got "
                f"{type(value).__name__} {value!r}")
    if spec.kind in (int, float):
        if not math.isfinite(value):
            return f"{name}: {value!r} is not finite"
        if (spec.low is not None and value < spec.low) or (spec.high is not None and value > spec.high):
            return f"{name}: {value!r} {spec.units} is outside [{spec.low}, {spec.high}]"
    if spec.choices and value not in spec.choices:
        return f"{name}: {value!r} is not one of {', '.join(spec.choices)}"
    return None


def validate_together(values: dict) -> str | None:
    """None when the parameter set is consistent, else the reason (rules across parameters)."""
    fs, rate = values.get("sample_rate_hz"), values.get("publish_rate_hz")
    if isinstance(fs, int) and isinstance(rate, int) and rate > 0 and (rate > fs or fs % rate):
        return (f"publish_rate_hz: {rate} Hz must divide sample_rate_hz {fs} Hz (the published "
                f"topics are the samples decimated by an integer factor)")
    return None


def descriptor(spec: ParameterSpec):
    """rcl_interfaces/ParameterDescriptor for ``spec`` (imports rcl_interfaces lazily)."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)

    types = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
             bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING}
    text = spec.description + (f" [{spec.units}]" if spec.units else "")
    if spec.apply == "live":
        text += " (applies live, from the current state)"
    d = ParameterDescriptor(name=spec.name, type=types[spec.kind], description=text,
                            read_only=spec.apply == "fixed")
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.kind is float and spec.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    if spec.kind is int and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return d


def actuator_from(p: dict):
    """The Actuator (flutter_sim.dynamics.actuator) of the parameters ``p`` (0 = no limit)."""
    from flutter_sim.dynamics.actuator import Actuator

    def limit(value_deg):
        return math.radians(value_deg) if value_deg > 0.0 else math.inf
    return Actuator(bandwidth_hz=float(p["actuator_bandwidth_hz"]), order=int(p["actuator_order"]),
                    damping_ratio=float(p["actuator_damping_ratio"]),
                    rate_limit_rad_s=limit(float(p["actuator_rate_limit_deg_s"])),
                    position_limit_rad=limit(float(p["actuator_position_limit_deg"])),
                    command_timeout_s=(float(p["command_timeout_s"]) if p["command_timeout_s"] > 0.0
                                       else math.inf),
                    timeout_action=str(p["command_timeout_action"]))


def excitation_from(p: dict, armed_at_s: float):
    """The excitation of the parameters ``p``, armed at sim time armed_at_s [s] (it starts
    excitation_start_s later), or None for excitation_type none."""
    from flutter_sim.dynamics.excitation import make_excitation

    kind = EXCITATION_TYPES[p["excitation_type"]]
    if kind is None:
        return None
    f0, f1 = float(p["excitation_f0_hz"]), float(p["excitation_f1_hz"])
    tones = None
    if kind == "multisine":
        tones = _evenly(f0, f1, int(p["excitation_tones"]))
    return make_excitation(kind, math.radians(float(p["excitation_amplitude_deg"])), f0_hz=f0,
                           f1_hz=f1, start_s=float(armed_at_s) + float(p["excitation_start_s"]),
                           duration_s=float(p["excitation_duration_s"]), frequencies_hz=tones)


def _evenly(a: float, b: float, n: int) -> list[float]:
    """n values evenly spaced from a to b."""
    return [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
