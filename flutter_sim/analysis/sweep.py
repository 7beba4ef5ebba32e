"""Parameter maps of the nonlinear fin: airspeed x gap ratio (Lee & Kim 1995, Figs. 9 and 10).

Every case starts from the paper's initial condition, a rigid root pitch alpha0 (0.1 deg by
default), with the freeplay half-gap s = gap_ratio * alpha0 (Eq. 12; gap ratio 0 is the linear
hinge), runs the time simulation (``flutter_sim.dynamics.simulator.Simulator``) for at least
``duration_s`` and on, in steps, until the motion has settled, the amplitude bound is hit or
``max_duration_s`` is reached, and classifies the settled response
(``flutter_sim.analysis.regimes.classify_response``; the decision rules are in :func:`run_case`).

* :func:`regime_map` -- the Fig. 9 map: one regime per (gap ratio, airspeed).
* :func:`divergence_speeds` -- Fig. 10: per gap ratio, the lowest airspeed whose response is
  ``divergent``, by bisection in airspeed (it assumes one damped/LCO/chaotic -> divergent
  transition inside the bracket, as the paper's map shows).

Cases run in parallel over local processes by default (``concurrent.futures``; each worker
receives the model once, through the pool initializer) or on a Dask distributed cluster when a
scheduler address (or a ``dask.distributed.Client``) is given. A progress bar (tqdm) goes to
stderr. Results are deterministic for a given model and settings: every case is independent
and results are stored in case order whatever the completion order.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from flutter_sim.analysis.conditions import flight_mach, outer_region_growth_rate
from flutter_sim.analysis.executors import execute, write_csv, write_json
from flutter_sim.analysis.regimes import (SETTLED_REGIMES, RegimeCall, classify_record,
                                         classify_response, DIVERGENCE_BOUND_FACTOR,
                                         large_amplitude_growth_rate, lyapunov_of_record)

__all__ = [
    "SweepSettings",
    "CaseResult",
    "RegimeMap",
    "DivergenceCurve",
    "parse_range",
    "parse_values",
    "run_case",
    "regime_map",
    "divergence_speeds",
    "write_map_csv",
    "write_map_json",
    "write_divergence_csv",
    "write_divergence_json",
    "regime_counts",
]


@dataclass(frozen=True)
class SweepSettings:
    """How each case is run.

    alpha0_rad: initial rigid pitch [rad] (the paper: 0.1 deg); duration_s: the shortest
    simulated time [s] (the first classification is made there); max_duration_s: the longest
    [s] a case runs while its motion has not settled (see :func:`run_case`; None or a value
    <= duration_s classifies a fixed-length record of duration_s, the pre-settling behaviour);
    sample_rate_hz: output rate [Hz]; air_density_kg_m3; bound_factor: the run counts as
    divergent once |alpha| > bound_factor * max(alpha0, s); settle_fraction: the first
    classification analyses the last (1 - settle_fraction) of the duration_s record, later ones
    a trailing window of the same length; settle_tolerance: the motion has settled when the
    envelope (max |alpha| over that window) changes by less than this fraction from one window
    to the next (and the change itself no longer changes by more); settle_checks: ... and the
    regime call is the same for this many consecutive checks (a check every half window);
    integrator: 'exact' | 'reference'; structural_damping: zeta (None: the model's);
    lyapunov_s: > 0 measures the largest Lyapunov exponent with its 95 % interval over the last
    half of the record (the exact tangent map; flutter_sim.analysis.lyapunov), which the
    settled call uses (chaotic only with lambda_1 > 0 beyond its interval); 0: not measured.
    """

    alpha0_rad: float = math.radians(0.1)
    duration_s: float = 1.0
    sample_rate_hz: float = 2000.0
    air_density_kg_m3: float = 1.225
    bound_factor: float = DIVERGENCE_BOUND_FACTOR
    settle_fraction: float = 0.5
    integrator: str = "exact"
    structural_damping: float | None = None
    max_duration_s: float | None = 8.0
    settle_tolerance: float = 0.03
    settle_checks: int = 2
    lyapunov_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("alpha0_rad", "duration_s", "sample_rate_hz", "air_density_kg_m3"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"SweepSettings.{name} = {v!r} must be finite and > 0")
        if not (math.isfinite(self.bound_factor) and self.bound_factor > 1.0):
            raise ValueError(f"SweepSettings.bound_factor = {self.bound_factor!r} must be > 1")
        if not 0.0 <= self.settle_fraction < 1.0:
            raise ValueError(f"SweepSettings.settle_fraction = {self.settle_fraction!r} must be in [0, 1)")
        if self.duration_s * self.sample_rate_hz < 32:
            raise ValueError(f"SweepSettings: duration_s * sample_rate_hz = "
                             f"{self.duration_s * self.sample_rate_hz:g} samples; need >= 32")
        if self.integrator not in ("exact", "reference"):
            raise ValueError(f"SweepSettings.integrator = {self.integrator!r}: 'exact' or 'reference'")
        m = self.max_duration_s
        if m is not None and not (isinstance(m, (int, float)) and math.isfinite(m) and m > 0.0):
            raise ValueError(f"SweepSettings.max_duration_s = {m!r} must be finite and > 0 (or None)")
        if not (math.isfinite(self.settle_tolerance) and 0.0 < self.settle_tolerance < 1.0):
            raise ValueError(f"SweepSettings.settle_tolerance = {self.settle_tolerance!r} "
                             f"must be in (0, 1)")
        if not (math.isfinite(self.lyapunov_s) and self.lyapunov_s >= 0.0):
            raise ValueError(f"SweepSettings.lyapunov_s = {self.lyapunov_s!r} must be >= 0")
        if int(self.settle_checks) != self.settle_checks or self.settle_checks < 1:
            raise ValueError(f"SweepSettings.settle_checks = {self.settle_checks!r} must be an "
                             f"integer >= 1")

    @property
    def settling(self) -> bool:
        """True when cases run on until settled (max_duration_s above duration_s)."""
        return self.max_duration_s is not None and self.max_duration_s > self.duration_s

    def to_dict(self) -> dict:
        d = asdict(self)
        d["alpha0_deg"] = math.degrees(self.alpha0_rad)
        return d


@dataclass(frozen=True)
class CaseResult:
    """One simulated case and its regime (see flutter_sim.analysis.regimes.RegimeEstimate).

    simulated_s: time of the last sample [s]; stop: why the run ended -- 'fixed' (fixed-length record),
    'settled', 'bound' (amplitude bound hit: divergent), 'max_duration' (not settled by
    max_duration_s); large_amplitude_growth_1_s: the envelope growth rate extrapolated to
    infinite amplitude [1/s] (flutter_sim.analysis.regimes.large_amplitude_growth_rate), computed only
    when the envelope is still growing at max_duration_s (NaN otherwise); escape_time_s: when
    the trajectory left the amplitude bound [s] (NaN: it did not within the record);
    outer_growth_1_s: the largest real part of the eigenvalues of the outer linear region (the
    hinge spring k_alpha closed in) [1/s]: below 0 (U below the linear flutter speed) every
    response is bounded and the case is never divergent; lyapunov_1_s: the largest Lyapunov
    exponent [1/s] over the last half of the record (NaN: not measured) and lyapunov_ci_1_s the
    half-width of its 95 % interval; period_s, period_loops: the limit cycle's period [s] and
    loops per period (lco; NaN, 0 otherwise); decay_rate_1_s: damped cases' decay rate [1/s];
    settled, reason: from the settled call (flutter_sim.analysis.regimes.RegimeCall)."""

    airspeed_m_s: float
    gap_ratio: float
    freeplay_rad: float
    regime: str
    amplitude_rad: float
    frequency_hz: float
    growth_rate_1_s: float
    confidence: float
    diverged: bool
    simulated_s: float
    k_01: float = float("nan")
    stop: str = "fixed"
    large_amplitude_growth_1_s: float = float("nan")
    escape_time_s: float = float("nan")
    outer_growth_1_s: float = float("nan")
    lyapunov_1_s: float = float("nan")
    lyapunov_ci_1_s: float = float("nan")
    period_s: float = float("nan")
    period_loops: int = 0
    decay_rate_1_s: float = float("nan")
    settled: bool = False
    reason: str = ""

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


@dataclass(frozen=True)
class RegimeMap:
    """Fig. 9: cases over gap_ratios (ng,) x airspeeds_m_s (nU,), gap-ratio-major order."""

    airspeeds_m_s: np.ndarray
    gap_ratios: np.ndarray
    cases: tuple[CaseResult, ...]
    settings: SweepSettings

    def regime_grid(self) -> np.ndarray:
        """(ng, nU) array of regime words."""
        return np.array([c.regime for c in self.cases], dtype=object).reshape(
            self.gap_ratios.size, self.airspeeds_m_s.size)

    def to_dict(self) -> dict:
        return {"settings": self.settings.to_dict(),
                "airspeeds_m_s": [float(u) for u in self.airspeeds_m_s],
                "gap_ratios": [float(g) for g in self.gap_ratios],
                "regimes": self.regime_grid().tolist(),
                "cases": [c.to_dict() for c in self.cases]}


@dataclass(frozen=True)
class DivergenceCurve:
    """Fig. 10: divergent flutter speed [m/s] per gap ratio (NaN: not divergent up to the top
    of the bracket; equal to the bracket's bottom: divergent already there).

    evaluations: per gap ratio, the (airspeed, regime) pairs the bisection tried, in order."""

    gap_ratios: np.ndarray
    speeds_m_s: np.ndarray
    speed_range_m_s: tuple[float, float]
    tolerance_m_s: float
    settings: SweepSettings
    evaluations: tuple[tuple[tuple[float, str], ...], ...] = ()
    linear_flutter_speed_m_s: float = float("nan")

    def to_dict(self) -> dict:
        def num(v):
            return float(v) if math.isfinite(v) else None
        return {"settings": self.settings.to_dict(),
                "gap_ratios": [float(g) for g in self.gap_ratios],
                "divergence_speeds_m_s": [num(u) for u in self.speeds_m_s],
                "speed_range_m_s": list(self.speed_range_m_s),
                "tolerance_m_s": self.tolerance_m_s,
                "linear_flutter_speed_m_s": num(self.linear_flutter_speed_m_s),
                "evaluations": [[[u, r] for u, r in ev] for ev in self.evaluations]}


# --------------------------------------------------------------------------- argument parsing

def parse_range(text: str) -> np.ndarray:
    """'start:stop:step' (stop included when it lies on the grid) or a comma list -> (n,)."""
    text = str(text).strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"range {text!r}: expected start:stop:step")
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError as exc:
            raise ValueError(f"range {text!r}: not numbers") from exc
        if not (math.isfinite(start) and math.isfinite(stop) and math.isfinite(step)) or step <= 0.0:
            raise ValueError(f"range {text!r}: step must be > 0 and all values finite")
        if stop < start:
            raise ValueError(f"range {text!r}: stop is below start")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = start + step * np.arange(n)
        return np.round(values, 12)
    return parse_values(text)


def parse_values(text: str) -> np.ndarray:
    """'a,b,c' -> (n,); a range 'start:stop:step' is accepted as well."""
    text = str(text).strip()
    if ":" in text:
        return parse_range(text)
    try:
        values = np.array([float(p) for p in text.split(",") if p.strip()])
    except ValueError as exc:
        raise ValueError(f"list {text!r}: not numbers") from exc
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"list {text!r}: need at least one finite number")
    return values


# --------------------------------------------------------------------------- one case

def run_case(model, airspeed_m_s: float, gap_ratio: float,
             settings: SweepSettings = SweepSettings()) -> CaseResult:
    """Simulate one (airspeed, gap ratio) case from the rigid pitch alpha0 and classify its
    settled response (the paper classifies "when the motion is considered to be settled down",
    Fig. 9).

    The incremental Simulator runs duration_s first and the record is classified as a
    fixed-length one would be (flutter_sim.analysis.regimes.classify_response on its last
    1 - settle_fraction). Unless settings.settling is False, the run then goes on in steps of
    half that analysis window W, classifying the trailing window after every step, until one of:

    * the amplitude bound is hit (the simulator's ``diverged`` flag): ``divergent``,
      stop = 'bound';
    * (below the flutter speed only) the motion has settled: the regime call is the same, and not divergent, for
      settle_checks consecutive checks, and at each of them the envelope E (max |alpha| over
      the trailing window) grew by less than settle_tolerance (relative, in log) against the
      window before, and the change extrapolated one check ahead is below it as well (a
      decaying transient over a slowly growing mode bends the envelope up before it grows):
      the call stands, stop = 'settled'. For the linear hinge (gap ratio 0) a steadily
      growing envelope (changes above settle_tolerance that differ by less than it) called
      divergent settle_checks times has settled too: a linear system cannot saturate;
    * max_duration_s is reached, stop = 'max_duration'.

    The windows only decide when to stop. The case's call is the settled call
    (flutter_sim.analysis.regimes.classify_record, the classifier of simulate and bag
    analysis) on the last half of the whole record, with lambda_1 and its interval over the
    same half: escape -> divergent; decaying swings -> damped; lambda_1 > 0 beyond its interval
    -> chaotic; a return to the Poincare section -> lco with its period; else quasi_periodic.
    An envelope still growing without escape (a significant exponential trend, not the
    fluctuation of a chaotic envelope) is, below the linear flutter speed (outer region
    stable, outer_region_growth_rate < 0: the response is bounded), growth toward a limit
    cycle: ``lco``; above it the growth rate extrapolated to infinite amplitude
    (large_amplitude_growth_rate on the window peaks of the run's second half) decides:
    sigma_inf > 0 ``divergent``, else ``lco`` (confidence 0.5 + 0.25 min(1, |sigma_inf| / 3
    standard errors)).

    Deterministic: the same settings give the same samples and the same decisions.
    """
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator

    u = float(airspeed_m_s)
    g = float(gap_ratio)
    if not (math.isfinite(u) and u > 0.0):
        raise ValueError(f"airspeed {airspeed_m_s!r} m/s must be > 0")
    if not (math.isfinite(g) and g >= 0.0):
        raise ValueError(f"gap ratio {gap_ratio!r} must be >= 0")
    s = g * settings.alpha0_rad
    a0 = settings.alpha0_rad
    linear = s == 0.0
    k_alpha = float(model.basis.k_alpha)
    hinge = Freeplay(k_alpha, s)
    outer = outer_region_growth_rate(model, u, settings.air_density_kg_m3,
                                     settings.structural_damping)
    # With the outer region stable the response is bounded (see outer_region_growth_rate): no
    # amplitude bound is needed, and none is hit by a long growth toward a large limit cycle.
    bounded = outer < 0.0
    # one bound for simulate, the sweep and the node (regimes.divergence_bound_rad at the
    # default factor); below U_f the response is bounded and far below it
    bound = settings.bound_factor * max(a0, s)
    sim = Simulator(model, FlightCondition(u, settings.air_density_kg_m3, mach=flight_mach(model, u)),
                    hinge,
                    sample_rate_hz=settings.sample_rate_hz, initial_pitch_rad=a0,
                    structural_damping=settings.structural_damping, amplitude_bound_rad=bound,
                    integrator=settings.integrator)
    rate = sim.sample_rate_hz
    n_min = int(round(settings.duration_s * rate)) + 1   # as simulate(duration_s) emits
    n_max = n_min
    if settings.settling:
        n_max = max(n_min, int(round(settings.max_duration_s * rate)) + 1)
    pitch = np.empty(n_max)
    first = sim.advance(n_min)
    n = len(first)
    pitch[:n] = first.pitch_rad

    x0 = np.array(sim.state, dtype=float)

    def result(est, stop: str, sigma_inf: float = float("nan"), regime: str | None = None,
               confidence: float | None = None) -> CaseResult:
        """The settled call (flutter_sim.analysis.regimes.classify_record, the classifier
        simulate and bag analysis use) on the last half of the record, lambda_1 with its
        interval over the same half from the exact tangent map along the same trajectory."""
        t_end = (n - 1) / rate if n else 0.0
        lam = None
        if (not sim.diverged and settings.lyapunov_s > 0.0 and settings.integrator == "exact"
                and n >= 16):
            lam = lyapunov_of_record(sim.ss, hinge, x0, t_end, rate, 0.5)
        if n >= 16:
            call = classify_record(np.arange(n) / rate, pitch[:n], freeplay_rad=s,
                                   initial_pitch_rad=a0, diverged=bool(sim.diverged),
                                   linear=linear, lyapunov=lam, outer_growth_1_s=outer)
        else:
            call = RegimeCall("divergent", True, 1.0, "escaped at once")
        word, conf = call.regime, call.confidence
        if word == "divergent" and not sim.diverged:
            # growth without an escape: the growth rate extrapolated to large amplitude
            # decides whether it ever saturates (large_amplitude_growth_rate)
            peaks = _window_peaks(pitch, max(n // 2, n_min), n, step_n)
            if bounded:
                word = "lco"
            elif peaks.size >= 4 and np.all(peaks > 0.0):
                sigma_inf, se = large_amplitude_growth_rate(peaks, step_n / rate, s)
                conf = 0.5 + 0.25 * min(1.0, abs(sigma_inf) / (3.0 * se) if se > 0 else 1.0)
                word = "divergent" if (sigma_inf > 0.0 or linear) else "lco"
        lam_v = call.lyapunov_1_s
        return CaseResult(u, g, s, word, call.amplitude_rad, call.frequency_hz,
                          call.growth_rate_1_s, conf, bool(sim.diverged), t_end,
                          float(est.statistics.get("k_01", float("nan"))) if est else float("nan"),
                          stop, sigma_inf, t_end if sim.diverged else float("nan"), outer, lam_v,
                          call.lyapunov_ci_1_s, call.period_s, call.period_loops,
                          call.decay_rate_1_s, bool(call.settled and word == call.regime),
                          call.reason)

    def classify(lo: int, hi: int, **kw):
        est = classify_response(np.arange(lo, hi) / rate, pitch[lo:hi], freeplay_rad=s,
                                initial_pitch_rad=a0, linear=linear, **kw)
        if bounded and est.regime == "divergent":
            # a growing window of a bounded response: it grows toward a limit cycle
            est = replace(est, regime="lco")
        return est

    def bound_hit() -> CaseResult:
        if n < 16:
            t_end = (n - 1) / rate if n else 0.0
            return CaseResult(u, g, s, "divergent", bound, float("nan"), float("nan"), 1.0, True,
                              t_end, float("nan"), "bound", float("nan"), t_end, outer,
                              reason="the run left the amplitude bound (escape)")
        # inside the first duration_s: as a fixed-length record; later: the trailing window
        later = n > n_min
        lo = n - n_tail if later else 0
        est = classify(lo, n, diverged=True,
                       settle_fraction=0.0 if later else settings.settle_fraction)
        return result(est, "bound")

    # the first classification: the record of duration_s as a fixed-length sweep sees it
    n_tail = n_min - min(int(settings.settle_fraction * n_min), n_min - 8)
    step_n = max(n_tail // 2, 8)
    if sim.diverged:
        return bound_hit()
    est = classify(0, n, settle_fraction=settings.settle_fraction)
    if not settings.settling:
        return result(est, "fixed")

    step = max(n_tail // 2, 8)
    tol = float(settings.settle_tolerance)
    calls = [est]
    changes = [_envelope_change(pitch, n, step)]
    while True:
        # above the flutter speed a bounded motion may be a chaotic transient that escapes
        # late: it runs the whole record (the call is made at its end, escape_time_s if not)
        if bounded and _settled(calls, changes, settings.settle_checks, tol):
            return result(calls[-1], "settled")
        if linear and _linear_growth_settled(calls, changes, settings.settle_checks, tol):
            return result(calls[-1], "settled")
        if n >= n_max:
            break
        block = sim.advance(min(step, n_max - n))
        k = len(block)
        pitch[n:n + k] = block.pitch_rad
        n += k
        if sim.diverged:
            return bound_hit()
        lo = n - n_tail
        calls.append(classify(lo, n, settle_fraction=0.0))
        changes.append(_envelope_change(pitch, n, step))

    # max_duration_s reached: the settled call decides (a growth without escape is
    # extrapolated to large amplitude inside result())
    return result(calls[-1], "max_duration")


def _window_peaks(pitch: np.ndarray, lo: int, n: int, step: int) -> np.ndarray:
    """max |alpha| over the consecutive windows of step samples that end at n, back to lo."""
    k = (n - lo) // step
    if k <= 0:
        return np.empty(0)
    seg = np.abs(pitch[n - k * step:n]).reshape(k, step)
    return seg.max(axis=1)


def _envelope_change(pitch: np.ndarray, n: int, step: int) -> float:
    """ln(E_now / E_before): E = max |alpha| over the last two windows of step samples and over
    the two before them (NaN when the record is shorter than four windows)."""
    if n < 4 * step:
        return float("nan")
    p = _window_peaks(pitch, n - 4 * step, n, step)
    before, now = max(p[0], p[1]), max(p[2], p[3])
    if before <= 0.0:
        return 0.0 if now <= 0.0 else float("inf")
    if now <= 0.0:
        return float("-inf")
    return float(math.log(now / before))


def _settled(calls: list, changes: list, checks: int, tol: float) -> bool:
    """The last `checks` calls agree and are not divergent, the envelope grew by < tol at each
    of them and is not about to: the change extrapolated one check ahead, 2 c_k - c_(k-1), is
    below tol too (a fast transient dying away over a slowly growing mode bends the envelope
    up before it grows)."""
    if len(calls) < checks or len(changes) < max(checks, 2):
        return False
    regime = calls[-1].regime
    if regime == "divergent" or any(c.regime != regime for c in calls[-checks:]):
        return False
    recent = changes[-max(checks, 2):]
    if any(math.isnan(c) or c >= tol for c in recent):
        return False
    a, b = changes[-2], changes[-1]
    if math.isinf(a) or math.isinf(b):
        return a == b            # no motion at all in both windows (0/0 is 0, not inf)
    return 2.0 * b - a < tol


def _linear_growth_settled(calls: list, changes: list, checks: int, tol: float) -> bool:
    """Linear hinge only: a sum of modes whose envelope grows at a steady rate (the change
    differs by < tol between the last checks, all above tol) and is called divergent
    settle_checks times in a row has one growing mode left: it cannot saturate."""
    k = max(checks, 2)
    if len(calls) < checks or len(changes) < k:
        return False
    if any(c.regime != "divergent" for c in calls[-checks:]):
        return False
    recent = changes[-k:]
    if not all(math.isfinite(c) and c >= tol for c in recent):
        return False
    return max(recent) - min(recent) < tol


def _bisect_divergence(model, gap_ratio: float, lo: float, hi: float, tol: float,
                       settings: SweepSettings):
    """Lowest divergent airspeed in [lo, hi] to tol, with the trail of evaluations."""
    trail = []

    def divergent(u):
        r = run_case(model, u, gap_ratio, settings)
        trail.append((float(u), r.regime))
        return r.regime == "divergent"

    if divergent(lo):
        return lo, tuple(trail)
    if not divergent(hi):
        return float("nan"), tuple(trail)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if divergent(mid):
            hi = mid
        else:
            lo = mid
    return hi, tuple(trail)


# --------------------------------------------------------------------------- execution

def _grid(values, name: str, positive: bool) -> np.ndarray:
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: need at least one finite value, got {values!r}")
    if (positive and np.any(v <= 0.0)) or np.any(v < 0.0):
        raise ValueError(f"{name}: {v.tolist()!r} must be {'> 0' if positive else '>= 0'}")
    return v


def regime_map(model, airspeeds_m_s, gap_ratios, settings: SweepSettings = SweepSettings(), *,
               workers: int | None = None, scheduler: Any = None,
               progress: bool = True) -> RegimeMap:
    """Fig. 9: classify every (gap ratio, airspeed) case. model: an AeroelasticModel.

    workers: local processes (default os.cpu_count(); 1 runs in this process); scheduler: a Dask
    scheduler address or Client (then workers is ignored)."""
    us = _grid(airspeeds_m_s, "airspeeds_m_s", positive=True)
    gs = _grid(gap_ratios, "gap_ratios", positive=False)
    tasks = [(float(u), float(g), settings) for g in gs for u in us]
    cases = execute(run_case, tasks, model, workers=workers, scheduler=scheduler,
                     progress=progress, desc="regime map")
    return RegimeMap(us, gs, tuple(cases), settings)


def divergence_speeds(model, gap_ratios, speed_range_m_s: tuple[float, float],
                      settings: SweepSettings = SweepSettings(), *, tolerance_m_s: float = 0.5,
                      workers: int | None = None, scheduler: Any = None, progress: bool = True,
                      linear_flutter_speed_m_s: float = float("nan")) -> DivergenceCurve:
    """Fig. 10: per gap ratio the lowest airspeed in speed_range_m_s = (lo, hi) whose response
    is divergent, by bisection to tolerance_m_s (one parallel task per gap ratio)."""
    gs = _grid(gap_ratios, "gap_ratios", positive=False)
    lo, hi = (float(v) for v in speed_range_m_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f"speed_range_m_s {speed_range_m_s!r} must satisfy 0 < lo < hi")
    if not (math.isfinite(tolerance_m_s) and tolerance_m_s > 0.0):
        raise ValueError(f"tolerance_m_s = {tolerance_m_s!r} must be > 0")
    tasks = [(float(g), lo, hi, float(tolerance_m_s), settings) for g in gs]
    out = execute(_bisect_divergence, tasks, model, workers=workers, scheduler=scheduler,
                   progress=progress, desc="divergence speed")
    return DivergenceCurve(gs, np.array([o[0] for o in out]), (lo, hi), float(tolerance_m_s),
                           settings, tuple(o[1] for o in out), float(linear_flutter_speed_m_s))


# --------------------------------------------------------------------------- output

_CSV_FIELDS = ("gap_ratio", "airspeed_m_s", "freeplay_rad", "regime", "amplitude_rad",
               "frequency_hz", "growth_rate_1_s", "confidence", "diverged", "simulated_s", "k_01",
               "stop", "large_amplitude_growth_1_s", "escape_time_s", "outer_growth_1_s",
               "lyapunov_1_s", "lyapunov_ci_1_s", "period_s", "period_loops", "decay_rate_1_s",
               "settled", "reason")


def write_map_csv(result: RegimeMap, path: str | Path) -> Path:
    """One row per case (columns: _CSV_FIELDS)."""
    return write_csv(path, _CSV_FIELDS, ([getattr(c, f) for f in _CSV_FIELDS] for c in result.cases))


def write_map_json(result: RegimeMap, path: str | Path) -> Path:
    return write_json(result.to_dict(), path)


def write_divergence_csv(curve: DivergenceCurve, path: str | Path) -> Path:
    return write_csv(path, ("gap_ratio", "divergence_speed_m_s"),
                     ((float(g), float(u)) for g, u in zip(curve.gap_ratios, curve.speeds_m_s)))


def write_divergence_json(curve: DivergenceCurve, path: str | Path) -> Path:
    return write_json(curve.to_dict(), path)


def regime_counts(result: RegimeMap) -> dict[str, int]:
    """How many cases fell in each regime (every SETTLED_REGIMES key present)."""
    grid = result.regime_grid()
    return {r: int(np.count_nonzero(grid == r)) for r in SETTLED_REGIMES}

