"""The aero chain of a fin: Q_hh(k) on the modal basis (Eq. 7), its Roger fit (Eq. 8), the gust
column Q_hg(k) (aero/gust.py) fitted on the same lags (rfa.gust_column_fit), and, for matched
Mach, the tables at every ``aero.mach_table`` Mach number with common lags (aero/mach.py).

Pure steps: functions of their arguments, no file, no cache. The disk memo stands at one
boundary around :func:`aero_chain` (flutter_sim/system/, aero/cache.memoised), whose key
hashes the ``aero`` and ``rfa`` sections (every fit setting), the fixed fit settings and
what the FinModel and ModalBasis were built from; :func:`computed_on` is its check that a
stored result belongs to the basis at hand.

Arrows: chain -> gaf (DLM tables), rfa (the fits), mach (the tables) -> config.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flutter_sim import config
from flutter_sim.aero.gaf import GeneralizedAerodynamicForces, generalized_aerodynamic_forces
from flutter_sim.aero.mach import MachTable
from flutter_sim.aero.rfa import (RogerFit, RogerGustFit, common_lag_fit, gust_column_fit,
                                  rational_function_fit)

__all__ = ["AeroChain", "aero_chain", "mach_tables", "gust_fit", "fit_settings",
           "FIXED_FIT_SETTINGS", "computed_on"]

#: settings of rational_function_fit that are not config keys (part of the cache key)
FIXED_FIT_SETTINGS = {"weights": None, "initial_lags": None, "max_iterations": 4000}

#: a stored chain belongs to a basis whose shapes agree with the stored ones to this fraction of
#: their largest entry (eigenvectors differ ~5e-11 between BLAS thread counts)
SHAPES_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class AeroChain:
    """What the model needs from the aerodynamics.

    gaf: Q_hh(k) (and Q_hg) at the model's Mach number; rfa: its Roger fit (Eq. 8);
    gust_rfa: the gust column's fit on the same lags; mach_table: the matched-Mach tables
    (gaf, rfa, gust_rfa are then its lowest table), else None; shapes_full: (n_full, N) the
    mode shapes the tables were computed on.
    """

    gaf: GeneralizedAerodynamicForces
    rfa: RogerFit
    gust_rfa: RogerGustFit
    shapes_full: np.ndarray
    mach_table: MachTable | None = None

    def to_arrays(self) -> dict:
        """Named arrays for the disk cache (aero/cache.py), each part under its field name;
        with Mach tables only the tables (gaf, rfa, gust_rfa are their lowest)."""
        out = {"shapes_full": np.asarray(self.shapes_full)}
        parts = ("mach_table",) if self.mach_table is not None else ("gaf", "rfa", "gust_rfa")
        for part in parts:
            out.update({f"{part}.{n}": v for n, v in getattr(self, part).to_arrays().items()})
        return out

    @classmethod
    def from_arrays(cls, d: dict | None) -> "AeroChain | None":
        """The inverse of to_arrays, or None when a part is missing or not sound."""
        if d is None:
            return None
        if "mach_table.machs" in d:
            table = MachTable.from_arrays(_part(d, "mach_table."))
            if table is None:
                return None
            return cls(gaf=table.gafs[0], rfa=table.fits[0],
                       gust_rfa=table.gust_fit_at(float(table.machs[0])),
                       shapes_full=d["shapes_full"], mach_table=table)
        gaf = GeneralizedAerodynamicForces.from_arrays(_part(d, "gaf."))
        fit = RogerFit.from_arrays(_part(d, "rfa."))
        gfit = RogerGustFit.from_arrays(_part(d, "gust_rfa."))
        if gaf is None or fit is None or gfit is None:
            return None
        return cls(gaf=gaf, rfa=fit, gust_rfa=gfit, shapes_full=d["shapes_full"])


def _part(d: dict, prefix: str) -> dict | None:
    out = {n[len(prefix):]: v for n, v in d.items() if n.startswith(prefix)}
    return out or None


def fit_settings(r: config.Rfa, fixed: dict | None = None) -> dict:
    """Keyword arguments of rational_function_fit for the config's ``rfa`` section and the
    settings that are not config (``fixed``, default :data:`FIXED_FIT_SETTINGS`)."""
    return dict(lag_count=r.lag_count, lag_bounds=tuple(r.lag_bounds), k_max=r.k_max,
                match_steady=r.match_steady, min_lag_ratio=r.min_lag_ratio,
                **(FIXED_FIT_SETTINGS if fixed is None else fixed))


def gust_fit(rfa: config.Rfa, gaf: GeneralizedAerodynamicForces, fit: RogerFit) -> RogerGustFit:
    """The Roger fit of gaf.gust on the lags of ``fit`` over k <= rfa.k_max."""
    return gust_column_fit(gaf, fit, k_max=rfa.k_max, match_steady=rfa.match_steady)


def mach_tables(fin, basis, aero: config.Aero, rfa: config.Rfa,
                fixed_fit_settings: dict | None = None) -> MachTable:
    """GAF tables at every Mach number of ``aero.mach_table``, their Roger fits (the ``rfa``
    settings) with common lags, those of the lowest table's own fit, and each table's gust
    column fitted on them (aero/mach.py)."""
    machs = [float(m) for m in aero.mach_table]
    gafs = [generalized_aerodynamic_forces(fin, basis, aero.at_mach(m)) for m in machs]
    # the lags of the lowest table's own fit (Mach 0 by default: the paper's model, unchanged);
    # a joint lag search over 0..0.6 fits 0.03-0.07 % too, but its high-k A2 leaves mode 2
    # slightly unstable below 10 m/s
    fits = tuple(common_lag_fit(gafs, lag_table=0, **fit_settings(rfa, fixed_fit_settings)))
    gust_fits = (None if any(g.gust is None for g in gafs)
                 else tuple(gust_fit(rfa, g, f) for g, f in zip(gafs, fits)))
    return MachTable(machs=machs, gafs=tuple(gafs), fits=fits, gust_fits=gust_fits)


def aero_chain(fin, basis, aero: config.Aero, rfa: config.Rfa,
               fixed_fit_settings: dict | None = None) -> AeroChain:
    """The aero chain of a FinModel and ModalBasis: DLM Q(k) (Eq. 7) at ``aero``, its Roger fit
    (Eq. 8) with the ``rfa`` settings and the gust column's fit on its lags. With
    ``aero.mach: matched``, the tables at every ``aero.mach_table`` Mach number
    (:func:`mach_tables`); the chain's gaf, rfa and gust_rfa are then those of the lowest.
    fixed_fit_settings: the fit settings that are not config (default FIXED_FIT_SETTINGS)."""
    if aero.matched:
        table = mach_tables(fin, basis, aero, rfa, fixed_fit_settings)
        return AeroChain(gaf=table.gafs[0], rfa=table.fits[0],
                         gust_rfa=table.gust_fit_at(float(table.machs[0])),
                         shapes_full=basis.shapes_full, mach_table=table)
    gaf = generalized_aerodynamic_forces(fin, basis, aero)
    fit = rational_function_fit(gaf, **fit_settings(rfa, fixed_fit_settings))
    return AeroChain(gaf=gaf, rfa=fit, gust_rfa=gust_fit(rfa, gaf, fit),
                     shapes_full=basis.shapes_full)


def computed_on(chain: AeroChain, basis, **_) -> bool:
    """True when ``chain`` was computed on mode shapes that agree with ``basis``'s (the cache's
    check of a hit: a structure source whose key missed an input is caught here)."""
    mine, theirs = np.asarray(basis.shapes_full), np.asarray(chain.shapes_full)
    return (mine.shape == theirs.shape
            and bool(np.all(np.abs(mine - theirs) <= SHAPES_RTOL * np.abs(mine).max())))
