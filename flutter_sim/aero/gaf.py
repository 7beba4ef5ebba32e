"""Aerodynamic forces on the FE DOFs (Eq. 5) and generalized aerodynamic forces (Eq. 7).

Eq. (5):  F = q Q(k) u,   Q(k) = W_load^T diag(A) P(k) (W'_control + i k/b W_control)
          on the full nodal DOF vector u [m, rad], F the nodal forces [N, N m], q = rho U^2 / 2.
Eq. (7):  Q_hh(k) = Phi^T Q(k) Phi for a modal basis Phi (basis.shapes_full), so that the
          generalized forces are F_h = q Q_hh(k) xi (e^{+i omega t}, k = omega b / U).
P(k) is the DLM pressure influence of aero/dlm.py: delta_cp = P(k) w_n / U.
Gust column (aero/gust.py): F_h = q Q_hg(k) (w_g / U), Q_hg(k) = Phi^T W_load^T diag(A) P(k) w_g,n,
computed from the same P(k) in the same pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flutter_sim import config
from flutter_sim.aero import dlm
from flutter_sim.aero.gust import DEFAULT_GUST_REFERENCE_X_M, gust_normalwash
from flutter_sim.aero.interpolation import aero_interpolation
from flutter_sim.aero.lattice import BoxLattice, lattice_from_config

__all__ = ["GeneralizedAerodynamicForces", "fe_aerodynamic_matrices", "generalized_matrices",
           "generalized_matrices_with_gust", "generalized_aerodynamic_forces", "fin_lattice"]


@dataclass(frozen=True, eq=False)
class GeneralizedAerodynamicForces:
    """Q_hh(k) of Eq. (7): F = q Q(k) xi.

    reduced_frequencies: (nk,) k = omega b / U; matrices: (nk, N, N) complex [N/m^2 ... per unit
    q and unit modal coordinate]; reference_half_chord_m: b [m]; mach: the DLM Mach number.
    gust: (nk, N) complex Q_hg(k), F_h = q Q_hg (w_g / U) for a vertical gust w_g [m/s] at the
    gust reference point x = gust_reference_x_m [m] (aero/gust.py), or None when not computed.
    """

    reduced_frequencies: np.ndarray
    matrices: np.ndarray
    reference_half_chord_m: float
    mach: float
    gust: np.ndarray | None = None
    gust_reference_x_m: float = DEFAULT_GUST_REFERENCE_X_M

    @property
    def n_modes(self) -> int:
        return int(self.matrices.shape[1])

    ARRAYS = ("reduced_frequencies", "matrices", "reference_half_chord_m", "mach", "gust",
              "gust_reference_x_m")

    def to_arrays(self) -> dict:
        """Named arrays for the disk cache (aero/cache.py); no gust column is stored as (0,)."""
        out = {n: np.asarray(getattr(self, n)) for n in self.ARRAYS if n != "gust"}
        out["gust"] = np.zeros(0, dtype=complex) if self.gust is None else np.asarray(self.gust)
        return out

    @classmethod
    def from_arrays(cls, d: dict | None) -> "GeneralizedAerodynamicForces | None":
        """The inverse of to_arrays, or None when the arrays are not a sound table."""
        if d is None:
            return None
        ks, mats, gust = d["reduced_frequencies"], d["matrices"], d["gust"]
        if (ks.ndim != 1 or mats.ndim != 3 or mats.shape[0] != ks.size
                or not np.all(np.isfinite(mats)) or not np.iscomplexobj(mats)):
            return None
        if gust.size == 0:
            gust = None
        elif (gust.shape != mats.shape[:2] or not np.iscomplexobj(gust)
              or not np.all(np.isfinite(gust))):
            return None
        return cls(reduced_frequencies=ks, matrices=mats,
                   reference_half_chord_m=float(d["reference_half_chord_m"]), mach=float(d["mach"]),
                   gust=gust, gust_reference_x_m=float(d["gust_reference_x_m"]))


def fin_lattice(fin, aero: config.Aero, chordwise: int | None = None,
                spanwise: int | None = None) -> BoxLattice:
    """The box lattice on the fin's planform (fin.config.planform)."""
    if getattr(fin, "config", None) is None:
        raise ValueError("fin_lattice: the FinModel carries no config; pass a lattice")
    return lattice_from_config(fin.config.planform, aero, chordwise, spanwise)


def _ks(aero: config.Aero, k) -> np.ndarray:
    ks = np.atleast_1d(np.asarray(aero.reduced_frequencies if k is None else k, dtype=float))
    if ks.ndim != 1 or ks.size == 0 or np.any(~np.isfinite(ks)) or np.any(ks < 0):
        raise ValueError(f"reduced frequencies {ks!r} must be a non-empty list of finite k >= 0")
    return ks


def fe_aerodynamic_matrices(fin, aero: config.Aero, k=None, lattice: BoxLattice | None = None
                            ) -> np.ndarray:
    """Eq. (5) Q(k) on the full nodal DOFs: (nk, n_full, n_full) complex, F = q Q u.

    k: reduced frequencies (default aero.reduced_frequencies); lattice: default the config's.
    """
    ks = _ks(aero, k)
    lat = fin_lattice(fin, aero) if lattice is None else lattice
    itp = aero_interpolation(fin, lat)
    p = dlm.pressure_influence_from_config(lat, aero, ks)
    b = aero.reference_half_chord_m
    out = np.empty((ks.size, itp.w_load.shape[1], itp.w_load.shape[1]), dtype=complex)
    force_rows = itp.w_load.T * itp.areas[None, :]  # (n_full, n_box): box cp -> nodal force / q
    for i, kk in enumerate(ks):
        out[i] = force_rows @ (p[i] @ itp.normalwash(kk, b))
    return out


def generalized_matrices(fin, shapes_full: np.ndarray, aero: config.Aero, k=None,
                         lattice: BoxLattice | None = None) -> np.ndarray:
    """Eq. (7) Phi^T Q(k) Phi: (nk, N, N) complex for mode shapes (n_full, N).

    Works in modal rows (W Phi) rather than forming the full Q(k): same result, much cheaper.
    """
    return generalized_matrices_with_gust(fin, shapes_full, aero, k, lattice)[0]


def generalized_matrices_with_gust(fin, shapes_full: np.ndarray, aero: config.Aero, k=None,
                                   lattice: BoxLattice | None = None,
                                   gust_reference_x_m: float = DEFAULT_GUST_REFERENCE_X_M
                                   ) -> tuple[np.ndarray, np.ndarray]:
    """Q_hh(k) (nk, N, N) of Eq. (7) and the gust column Q_hg(k) (nk, N), from one P(k).

    Q_hg is per unit gust angle w_g / U of a vertical gust referred to x = gust_reference_x_m.
    """
    ks = _ks(aero, k)
    phi = np.asarray(shapes_full, dtype=float)
    if phi.ndim != 2 or phi.shape[0] != 3 * len(fin.nodes):
        raise ValueError(f"shapes_full has shape {phi.shape}, expected ({3 * len(fin.nodes)}, N)")
    lat = fin_lattice(fin, aero) if lattice is None else lattice
    itp = aero_interpolation(fin, lat)
    p = dlm.pressure_influence_from_config(lat, aero, ks)
    b = aero.reference_half_chord_m
    w_c, s_c, w_l = itp.w_control @ phi, itp.slope_control @ phi, itp.w_load @ phi
    force_rows = w_l.T * itp.areas[None, :]
    out = np.empty((ks.size, phi.shape[1], phi.shape[1]), dtype=complex)
    gust = np.empty((ks.size, phi.shape[1]), dtype=complex)
    x_c = lat.control_points[:, 0]
    for i, kk in enumerate(ks):
        out[i] = force_rows @ (p[i] @ (s_c + 1j * (kk / b) * w_c))
        gust[i] = force_rows @ (p[i] @ gust_normalwash(x_c, kk, b, gust_reference_x_m))
    return out, gust


def generalized_aerodynamic_forces(fin, basis, aero: config.Aero,
                                   reduced_frequencies=None) -> GeneralizedAerodynamicForces:
    """Q_hh(k) of Eq. (7) and the gust column Q_hg(k) for a ModalBasis, at the reduced
    frequencies ``reduced_frequencies`` (default aero.reduced_frequencies).

    A pure step: the disk cache stands around the whole chain (aero/chain.py, system/).
    """
    ks = _ks(aero, reduced_frequencies)
    mats, gust = generalized_matrices_with_gust(fin, basis.shapes_full, aero, ks)
    return GeneralizedAerodynamicForces(reduced_frequencies=ks, matrices=mats,
                                        reference_half_chord_m=float(aero.reference_half_chord_m),
                                        mach=float(aero.mach), gust=gust)
