"""Bifurcation diagrams of the freeplay fin: the peaks of the root pitch on the Poincare section
alpha-dot = 0 (alpha-dot going from + to -) against airspeed, after a transient.

A limit cycle shows as a few points per airspeed (one per local maximum of its period), a
period doubling as their splitting, chaos as a smear, and an escape (divergence) ends the
column; the classic picture of the route to chaos.

Each airspeed starts from the paper's rigid pitch alpha0 with the freeplay half-gap
s = gap_ratio * alpha0 (Eq. 12) and is run with the exact integrator; the section is located
on its exact samples: alpha-dot is a state, so its sign change is bracketed between two
samples, and the peak is the maximum of the cubic Hermite interpolant of (alpha, alpha-dot)
there (the samples come at 10 kHz by default, ~90 per cycle of the 113 Hz flutter mode).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BifurcationDiagram", "section_peaks", "bifurcation_diagram", "write_bifurcation_csv"]


@dataclass(frozen=True)
class BifurcationDiagram:
    """gap_ratio; airspeeds_m_s (n,); peaks_rad: per airspeed, the section values alpha [rad]
    after transient_s; escape_time_s (n,): when the amplitude bound was hit (NaN: never);
    duration_s, transient_s, alpha0_rad, sample_rate_hz, min_prominence: how it was run."""

    gap_ratio: float
    airspeeds_m_s: np.ndarray
    peaks_rad: tuple
    escape_time_s: np.ndarray
    duration_s: float
    transient_s: float
    alpha0_rad: float
    sample_rate_hz: float
    min_prominence: float = 0.0

    def to_dict(self) -> dict:
        return {"gap_ratio": self.gap_ratio, "airspeeds_m_s": self.airspeeds_m_s.tolist(),
                "peak_counts": [int(p.size) for p in self.peaks_rad],
                "escape_time_s": [None if not math.isfinite(t) else float(t)
                                  for t in self.escape_time_s],
                "duration_s": self.duration_s, "transient_s": self.transient_s,
                "alpha0_deg": math.degrees(self.alpha0_rad), "sample_rate_hz": self.sample_rate_hz,
                "min_prominence": self.min_prominence}


def section_peaks(time_s, alpha_rad, rate_rad_s,
                  min_prominence: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], alpha [rad]) where alpha-dot crosses 0 from + to - between samples, on the
    cubic Hermite interpolant of the samples (alpha and its exact derivative).

    min_prominence: keep only maxima that stand at least this fraction of the record's
    peak-to-peak range above the deeper of the minima on either side (scipy.signal's
    prominence); 0 keeps every maximum, including the ripples of the high modes."""
    t = np.asarray(time_s, float)
    a = np.asarray(alpha_rad, float)
    v = np.asarray(rate_rad_s, float)
    i = np.flatnonzero((v[:-1] > 0.0) & (v[1:] <= 0.0))
    if i.size and min_prominence > 0.0:
        from scipy.signal import peak_prominences

        top = np.where(a[i + 1] > a[i], i + 1, i)
        ok = (top > 0) & (top < a.size - 1)
        i, top = i[ok], top[ok]
        with warnings.catch_warnings():   # a sampled plateau has prominence 0: dropped anyway
            warnings.simplefilter("ignore")
            prom = peak_prominences(a, top)[0] if top.size else np.empty(0)
        i = i[prom >= min_prominence * float(np.ptp(a))]
    if i.size == 0:
        return np.empty(0), np.empty(0)
    h = t[i + 1] - t[i]
    # linear guess of the zero of alpha-dot, then the Hermite value there
    th = v[i] / (v[i] - v[i + 1])
    a0, a1, d0, d1 = a[i], a[i + 1], v[i] * h, v[i + 1] * h
    h00 = 2 * th ** 3 - 3 * th ** 2 + 1
    h10 = th ** 3 - 2 * th ** 2 + th
    h01 = -2 * th ** 3 + 3 * th ** 2
    h11 = th ** 3 - th ** 2
    peak = h00 * a0 + h10 * d0 + h01 * a1 + h11 * d1
    return t[i] + th * h, np.maximum(peak, np.maximum(a0, a1))


def _one_speed(model, airspeed: float, gap_ratio: float, duration_s: float, transient_s: float,
               alpha0_rad: float, sample_rate_hz: float, density: float, bound_factor: float,
               min_prominence: float):
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, simulate
    from flutter_sim.analysis.conditions import flight_mach

    s = gap_ratio * alpha0_rad
    u = float(airspeed)
    blk = simulate(model, FlightCondition(u, density, mach=flight_mach(model, u)),
                   Freeplay(float(model.basis.k_alpha), s), duration_s=duration_s,
                   sample_rate_hz=sample_rate_hz, initial_pitch_rad=alpha0_rad,
                   amplitude_bound_rad=bound_factor * max(alpha0_rad, s))
    keep = blk.time_s >= transient_s
    _, peaks = section_peaks(blk.time_s[keep], blk.pitch_rad[keep], blk.pitch_rate_rad_s[keep],
                             min_prominence)
    escape = float(blk.time_s[-1]) if blk.diverged else float("nan")
    return peaks, escape


def bifurcation_diagram(model, gap_ratio: float, airspeeds_m_s, *, duration_s: float = 4.0,
                        transient_s: float | None = None, alpha0_rad: float = math.radians(0.1),
                        sample_rate_hz: float = 10000.0, air_density_kg_m3: float = 1.225,
                        bound_factor: float = 50.0, min_prominence: float = 0.1,
                        workers: int | None = None, scheduler=None,
                        progress: bool = True) -> BifurcationDiagram:
    """The section peaks per airspeed (one task per airspeed, on local processes or Dask as
    the sweeps run). transient_s: default half of duration_s; min_prominence: see
    section_peaks (default 0.1: the peaks of the flutter oscillation, not the ripples of the
    high FM modes on it)."""
    from flutter_sim.analysis.executors import execute

    g = float(gap_ratio)
    if not (math.isfinite(g) and g >= 0.0):
        raise ValueError(f"gap_ratio={gap_ratio!r} must be >= 0")
    us = np.asarray(airspeeds_m_s, float).reshape(-1)
    if us.size == 0 or not np.all(np.isfinite(us)) or np.any(us <= 0.0):
        raise ValueError(f"airspeeds_m_s={airspeeds_m_s!r} must be finite and > 0")
    d = float(duration_s)
    tr = 0.5 * d if transient_s is None else float(transient_s)
    if not (math.isfinite(d) and d > 0.0 and 0.0 <= tr < d):
        raise ValueError(f"duration_s={duration_s!r}, transient_s={transient_s!r}: need "
                         f"0 <= transient < duration")
    tasks = [(float(u), g, d, tr, float(alpha0_rad), float(sample_rate_hz),
              float(air_density_kg_m3), float(bound_factor), float(min_prominence)) for u in us]
    out = execute(_one_speed, tasks, model, workers=workers, scheduler=scheduler,
                   progress=progress, desc="bifurcation")
    return BifurcationDiagram(g, us, tuple(o[0] for o in out), np.array([o[1] for o in out]),
                              d, tr, float(alpha0_rad), float(sample_rate_hz),
                              float(min_prominence))


def write_bifurcation_csv(diagram: BifurcationDiagram, path) -> Path:
    """One row per section point: airspeed_m_s, alpha_deg."""
    from flutter_sim.analysis.executors import write_csv

    return write_csv(path, ("airspeed_m_s", "alpha_deg"),
                     ((float(u), math.degrees(float(a)))
                      for u, peaks in zip(diagram.airspeeds_m_s, diagram.peaks_rad) for a in peaks))
