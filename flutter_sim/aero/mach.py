"""Aero tables at several Mach numbers and the Roger fit between them (matched Mach).

The doublet lattice gives Q(k; M) at one Mach number per table. For a model whose Mach number
follows its airspeed (M = U / a, ``aero.mach: matched``), the tables at ``aero.mach_table``
are fitted by Eq. (8) with common lags (aero/rfa.common_lag_fit: the lags of the lowest
table's own fit, so the Mach-0 model is the paper's model unchanged), and in between the
coefficient matrices A_i(M) are interpolated, entry by entry, by a cubic spline in M (linear
with two tables). With common lags the interpolated fit is again of Roger's form, with the same
lag states, so the state space keeps its size while the Mach number changes. The tabulated
Q(k; M) are interpolated the same way (for V-g and p-k at a matched Mach number).

Units: Mach numbers dimensionless, speeds [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate

from flutter_sim.aero.gaf import GeneralizedAerodynamicForces
from flutter_sim.aero.rfa import RogerFit, RogerGustFit

__all__ = ["MachTable", "matched_mach"]


def matched_mach(airspeed_m_s: float, speed_of_sound_m_s: float) -> float:
    """M = U / a."""
    a = float(speed_of_sound_m_s)
    if not (np.isfinite(a) and a > 0.0):
        raise ValueError(f"speed of sound {speed_of_sound_m_s!r} m/s must be > 0")
    return float(airspeed_m_s) / a


@dataclass(frozen=True, eq=False)
class MachTable:
    """GAF tables and common-lag Roger fits at increasing Mach numbers.

    machs: (nM,) strictly increasing; gafs, fits: one GeneralizedAerodynamicForces / RogerFit
    per Mach number, all on the same reduced frequencies, N and lags. gust_fits: one
    RogerGustFit of each table's gust column Q_hg on the common lags, or None; its D_i are
    interpolated in M like the A_i.
    """

    machs: np.ndarray
    gafs: tuple
    fits: tuple
    gust_fits: tuple | None = None

    def __post_init__(self) -> None:
        m = np.asarray(self.machs, dtype=float).reshape(-1)
        if m.size < 2 or np.any(np.diff(m) <= 0.0):
            raise ValueError(f"MachTable: Mach numbers {m.tolist()!r} must be >= 2, increasing")
        if len(self.gafs) != m.size or len(self.fits) != m.size:
            raise ValueError("MachTable: one GAF table and one fit per Mach number")
        lags = np.asarray(self.fits[0].lags)
        if any(f.lags.shape != lags.shape or not np.allclose(f.lags, lags) for f in self.fits):
            raise ValueError("MachTable: the fits must share their lags")
        object.__setattr__(self, "machs", m)
        kind = "cubic" if m.size >= 4 else "linear"
        coeff = np.array([f.coefficients for f in self.fits])
        q = np.array([g.matrices for g in self.gafs])
        object.__setattr__(self, "_coeff", _interpolant(m, coeff, kind))
        object.__setattr__(self, "_q_re", _interpolant(m, q.real, kind))
        object.__setattr__(self, "_q_im", _interpolant(m, q.imag, kind))
        if self.gust_fits is not None:
            if len(self.gust_fits) != m.size or any(
                    not np.allclose(g.lags, lags) for g in self.gust_fits):
                raise ValueError("MachTable: one gust fit per Mach number, on the common lags")
            d = np.array([g.coefficients for g in self.gust_fits])
            gq = np.array([g.gust for g in self.gafs])
            object.__setattr__(self, "_gust_coeff", _interpolant(m, d, kind))
            object.__setattr__(self, "_gust_re", _interpolant(m, gq.real, kind))
            object.__setattr__(self, "_gust_im", _interpolant(m, gq.imag, kind))

    def to_arrays(self) -> dict:
        """Named arrays for the disk cache (aero/cache.py): ``machs`` and each array of the
        tables stacked over the Mach numbers (``gafs.<name>``, ``fits.<name>``,
        ``gust_fits.<name>``: one array per name, not per table, so a read opens few)."""
        out = {"machs": np.asarray(self.machs)}
        for part in ("gafs", "fits", "gust_fits"):
            per_table = [obj.to_arrays() for obj in getattr(self, part) or ()]
            if per_table:
                out.update({f"{part}.{n}": np.stack([t[n] for t in per_table])
                            for n in per_table[0]})
        return out

    @classmethod
    def from_arrays(cls, d: dict | None) -> "MachTable | None":
        """The inverse of to_arrays, or None when a table is not sound."""
        if d is None:
            return None
        n = int(np.asarray(d["machs"]).size)

        def tables(part, kind):
            stacked = _part(d, f"{part}.")
            if stacked is None:
                return None
            if any(v.shape[:1] != (n,) for v in stacked.values()):
                return (None,)
            return tuple(kind.from_arrays({k: v[i] for k, v in stacked.items()})
                         for i in range(n))

        gafs = tables("gafs", GeneralizedAerodynamicForces)
        fits = tables("fits", RogerFit)
        gust = tables("gust_fits", RogerGustFit)
        if gafs is None or fits is None or any(o is None for o in gafs + fits + (gust or ())):
            return None
        return cls(machs=d["machs"], gafs=gafs, fits=fits, gust_fits=gust)

    @property
    def mach_range(self) -> tuple[float, float]:
        return float(self.machs[0]), float(self.machs[-1])

    def _check(self, mach: float) -> float:
        m = float(mach)
        lo, hi = self.mach_range
        if not (np.isfinite(m) and lo - 1e-12 <= m <= hi + 1e-12):
            raise ValueError(f"Mach number {mach!r} is outside the aero tables [{lo:g}, {hi:g}] "
                             f"(aero.mach_table)")
        return min(max(m, lo), hi)

    def fit_at(self, mach: float) -> RogerFit:
        """The Roger fit at Mach number ``mach``: A_i interpolated, the common lags."""
        m = self._check(mach)
        f0 = self.fits[0]
        i = int(np.argmin(np.abs(self.machs - m)))
        if abs(self.machs[i] - m) < 1e-12:
            return self.fits[i]
        near = self.fits[min(int(np.searchsorted(self.machs, m)), self.machs.size - 1)]
        return RogerFit(coefficients=np.asarray(self._coeff(m)), lags=f0.lags,
                        reference_half_chord_m=f0.reference_half_chord_m,
                        reduced_frequencies=f0.reduced_frequencies,
                        relative_error_overall=near.relative_error_overall,
                        relative_error_entries=near.relative_error_entries,
                        lag_bounds=f0.lag_bounds, match_steady=f0.match_steady)

    def gust_fit_at(self, mach: float) -> RogerGustFit | None:
        """The gust column's Roger fit at Mach number ``mach``: D_i interpolated, the common
        lags (None without gust fits)."""
        if self.gust_fits is None:
            return None
        m = self._check(mach)
        i = int(np.argmin(np.abs(self.machs - m)))
        if abs(self.machs[i] - m) < 1e-12:
            return self.gust_fits[i]
        g0 = self.gust_fits[0]
        near = self.gust_fits[min(int(np.searchsorted(self.machs, m)), self.machs.size - 1)]
        return RogerGustFit(coefficients=np.asarray(self._gust_coeff(m)), lags=g0.lags,
                            gust_reference_x_m=g0.gust_reference_x_m,
                            reference_half_chord_m=g0.reference_half_chord_m,
                            reduced_frequencies=g0.reduced_frequencies,
                            relative_error_entries=near.relative_error_entries,
                            relative_error_overall=near.relative_error_overall)

    def gaf_at(self, mach: float) -> GeneralizedAerodynamicForces:
        """The tabulated Q(k) at Mach number ``mach``, interpolated between the tables."""
        m = self._check(mach)
        i = int(np.argmin(np.abs(self.machs - m)))
        if abs(self.machs[i] - m) < 1e-12:
            return self.gafs[i]
        g0 = self.gafs[0]
        return GeneralizedAerodynamicForces(
            reduced_frequencies=g0.reduced_frequencies,
            matrices=np.asarray(self._q_re(m)) + 1j * np.asarray(self._q_im(m)),
            reference_half_chord_m=g0.reference_half_chord_m, mach=m,
            gust=(None if self.gust_fits is None
                  else np.asarray(self._gust_re(m)) + 1j * np.asarray(self._gust_im(m))),
            gust_reference_x_m=g0.gust_reference_x_m)


def _part(d: dict, prefix: str) -> dict | None:
    """The arrays of ``d`` named ``prefix + name``, as ``name``; None when there are none."""
    out = {n[len(prefix):]: v for n, v in d.items() if n.startswith(prefix)}
    return out or None


def _interpolant(m, values, kind):
    if kind == "cubic":
        return scipy.interpolate.CubicSpline(m, values, axis=0)
    return scipy.interpolate.interp1d(m, values, axis=0, kind="linear")
