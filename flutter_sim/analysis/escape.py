"""Fig. 10 from the dynamics: when does the freeplay fin escape to divergent flutter?

Divergence of the freeplay system needs the outer linear region unstable (U above the linear
flutter speed U_f; below it every response is bounded, flutter_sim.analysis.conditions.outer_region_growth_rate)
and the trajectory leaving the amplitude bound. Above U_f a bounded chaotic motion may be a
transient that escapes late (transient chaos): its lifetime depends on the initial condition
and grows steeply as U falls toward the boundary crisis. So instead of one bisected speed per
gap ratio this runs, on a grid of airspeeds above U_f, a set of initial conditions (rigid
pitches alpha0 (1 + spread d_k), d_k evenly in [-1, 1], the freeplay s = gap_ratio * alpha0
fixed) for a record T, and reports the escape time of each and the fraction that escaped.

Per gap ratio three speeds summarise it (NaN when not reached on the grid):
* ``first``: the lowest airspeed at which any initial condition escaped within T;
* ``median``: the lowest airspeed from which on at least half of them escape at every higher
  grid speed;
* ``all``: the lowest airspeed from which on all of them escape at every higher grid speed.
The band first..all is where the escape is a matter of initial condition and record length;
``median`` is the Fig. 10 divergence speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["EscapeMap", "escape_time", "escape_map", "write_escape_csv", "write_escape_json"]


@dataclass(frozen=True)
class EscapeMap:
    """gap_ratios (ng,); airspeeds_m_s (nU,); escape_time_s (ng, nU, n_ic) [s], NaN: bounded
    over the record (or U < U_f: provably bounded, not run); record_s; alpha0_rad (n_ic,) the
    initial pitches; freeplay_alpha0_rad: the alpha0 that sets s = gap ratio * it;
    linear_flutter_speed_m_s."""

    gap_ratios: np.ndarray
    airspeeds_m_s: np.ndarray
    escape_time_s: np.ndarray
    record_s: float
    alpha0_rad: np.ndarray
    freeplay_alpha0_rad: float
    linear_flutter_speed_m_s: float

    def fraction(self) -> np.ndarray:
        """(ng, nU) fraction of the initial conditions that escaped within the record."""
        return np.mean(np.isfinite(self.escape_time_s), axis=2)

    def speeds(self) -> dict[str, np.ndarray]:
        """Per gap ratio the 'first', 'median' and 'all' escape speeds [m/s] (module doc)."""
        frac = self.fraction()
        us = self.airspeeds_m_s
        out = {k: np.full(self.gap_ratios.size, np.nan) for k in ("first", "median", "all")}
        for i in range(self.gap_ratios.size):
            f = frac[i]
            hit = np.flatnonzero(f > 0.0)
            if hit.size:
                out["first"][i] = us[hit[0]]
            for key, level in (("median", 0.5), ("all", 1.0)):
                ok = f >= level - 1e-12
                # the lowest speed from which on every higher grid speed qualifies
                tail = np.flatnonzero(~ok)
                start = 0 if tail.size == 0 else tail[-1] + 1
                if start < us.size:
                    out[key][i] = us[start]
        return out

    def to_dict(self) -> dict:
        def num(v):
            return float(v) if math.isfinite(v) else None
        sp = self.speeds()
        return {"gap_ratios": self.gap_ratios.tolist(), "airspeeds_m_s": self.airspeeds_m_s.tolist(),
                "record_s": self.record_s, "alpha0_deg": np.degrees(self.alpha0_rad).tolist(),
                "freeplay_alpha0_deg": math.degrees(self.freeplay_alpha0_rad),
                "linear_flutter_speed_m_s": num(self.linear_flutter_speed_m_s),
                "escape_fraction": self.fraction().tolist(),
                "escape_time_s": [[[num(t) for t in row] for row in g] for g in self.escape_time_s],
                **{f"{k}_escape_speed_m_s": [num(v) for v in vals] for k, vals in sp.items()}}


def escape_time(model, airspeed_m_s: float, freeplay_rad: float, alpha0_rad: float,
                record_s: float, *, air_density_kg_m3: float = 1.225,
                bound_factor: float = 50.0, sample_rate_hz: float = 2000.0) -> float:
    """Time [s] at which the response from the rigid pitch alpha0 leaves the amplitude bound
    bound_factor * max(alpha0, s), NaN when it does not within record_s (exact integrator)."""
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator
    from flutter_sim.analysis.conditions import flight_mach

    bound = bound_factor * max(alpha0_rad, freeplay_rad)
    u = float(airspeed_m_s)
    sim = Simulator(model, FlightCondition(u, air_density_kg_m3, mach=flight_mach(model, u)),
                    Freeplay(float(model.basis.k_alpha), float(freeplay_rad)),
                    sample_rate_hz=sample_rate_hz, initial_pitch_rad=alpha0_rad,
                    amplitude_bound_rad=bound)
    n_total = int(round(record_s * sample_rate_hz)) + 1
    done = 0
    while done < n_total:
        blk = sim.advance(min(4096, n_total - done))
        done += len(blk)
        if blk.diverged:
            return float(blk.time_s[-1]) if len(blk) else done / sample_rate_hz
        if len(blk) == 0:
            break
    return float("nan")


def _escape_row(model, airspeed, gap_ratio, alpha0s, freeplay_alpha0, record_s, density,
                bound_factor, sample_rate_hz):
    from flutter_sim.analysis.conditions import outer_region_growth_rate

    if outer_region_growth_rate(model, airspeed, density) < 0.0:
        return [float("nan")] * len(alpha0s)      # bounded: no escape is possible
    s = gap_ratio * freeplay_alpha0
    return [escape_time(model, airspeed, s, a0, record_s, air_density_kg_m3=density,
                        bound_factor=bound_factor, sample_rate_hz=sample_rate_hz)
            for a0 in alpha0s]


def escape_map(model, gap_ratios, airspeeds_m_s, *, record_s: float = 8.0,
               n_initial: int = 5, spread: float = 0.02, alpha0_rad: float = math.radians(0.1),
               air_density_kg_m3: float = 1.225, bound_factor: float = 50.0,
               sample_rate_hz: float = 2000.0, linear_flutter_speed_m_s: float = float("nan"),
               workers: int | None = None, scheduler=None, progress: bool = True) -> EscapeMap:
    """Escape times over gap ratios x airspeeds x initial conditions (one task per (gap,
    airspeed), on local processes or Dask as the sweeps run)."""
    from flutter_sim.analysis.executors import execute

    gs = np.asarray(gap_ratios, float).reshape(-1)
    us = np.asarray(airspeeds_m_s, float).reshape(-1)
    if gs.size == 0 or np.any(~np.isfinite(gs)) or np.any(gs < 0.0):
        raise ValueError(f"gap_ratios={gap_ratios!r} must be finite and >= 0")
    if us.size == 0 or np.any(~np.isfinite(us)) or np.any(us <= 0.0):
        raise ValueError(f"airspeeds_m_s={airspeeds_m_s!r} must be finite and > 0")
    if int(n_initial) < 1:
        raise ValueError(f"n_initial={n_initial!r} must be >= 1")
    if not (math.isfinite(spread) and 0.0 <= spread < 1.0):
        raise ValueError(f"spread={spread!r} must be in [0, 1)")
    if not (math.isfinite(record_s) and record_s > 0.0):
        raise ValueError(f"record_s={record_s!r} must be > 0")
    d = np.linspace(-1.0, 1.0, int(n_initial)) if n_initial > 1 else np.zeros(1)
    alpha0s = alpha0_rad * (1.0 + spread * d)
    tasks = [(float(u), float(g), tuple(alpha0s.tolist()), float(alpha0_rad), float(record_s),
              float(air_density_kg_m3), float(bound_factor), float(sample_rate_hz))
             for g in gs for u in us]
    rows = execute(_escape_row, tasks, model, workers=workers, scheduler=scheduler,
                    progress=progress, desc="escape times")
    times = np.array(rows, dtype=float).reshape(gs.size, us.size, alpha0s.size)
    return EscapeMap(gs, us, times, float(record_s), alpha0s, float(alpha0_rad),
                     float(linear_flutter_speed_m_s))


def write_escape_csv(result: EscapeMap, path) -> Path:
    """Per gap ratio: the first, median and all escape speeds."""
    from flutter_sim.analysis.executors import write_csv

    sp = result.speeds()
    return write_csv(path, ("gap_ratio", "first_escape_speed_m_s", "median_escape_speed_m_s",
                            "all_escape_speed_m_s"),
                     ([float(g)] + [float(sp[k][i]) for k in ("first", "median", "all")]
                      for i, g in enumerate(result.gap_ratios)))


def write_escape_json(result: EscapeMap, path) -> Path:
    from flutter_sim.analysis.executors import write_json

    return write_json(result.to_dict(), path)
