"""Linear response to vertical gusts in the frequency domain (the checks of the time model).

For a linear hinge (f = k_alpha alpha) and a harmonic gust w_g e^{i omega t} at the gust
reference point, the modal amplitudes xi solve (e^{+i omega t}, k = omega b / U, q = rho U^2/2)

    [-omega^2 GM + i omega GC + GK + k_alpha p p^T - q Q(k)] xi = q Q_hg(k) w_g / U

with Q(k), Q_hg(k) either the tabulated DLM values (interpolated in k by cubic splines of their
real and imaginary parts; the independent reference) or the Roger fits (the transfer function
the time-domain state space realises exactly). Root pitch alpha = p . xi; a sensor's normal
acceleration -omega^2 w . xi. Responses to a gust history come from its FFT times these; the
response spectrum to turbulence is |H(i omega)|^2 Phi_w(omega).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flutter_sim.dynamics.statespace import damping_matrix

__all__ = ["GustTable", "gust_transfer", "tabulated_evaluators", "rfa_evaluators",
           "response_to_gust_history", "octave_bands", "octave_band_means",
           "half_power_damping"]


@dataclass(frozen=True, eq=False)
class GustTable:
    """Tabulated aero: reduced_frequencies (nk,), matrices (nk, N, N), gust (nk, N)."""

    reduced_frequencies: np.ndarray
    matrices: np.ndarray
    gust: np.ndarray


def tabulated_evaluators(table):
    """(Q(k), Q_hg(k)) callables interpolating a GustTable (or a GAF with a gust column)."""
    from scipy.interpolate import CubicSpline

    ks = np.asarray(table.reduced_frequencies, dtype=float)
    q = np.asarray(table.matrices)
    g = np.asarray(table.gust)
    sq = CubicSpline(ks, q, axis=0)
    sg = CubicSpline(ks, g, axis=0)
    top = float(ks.max())

    def check(k):
        k = np.atleast_1d(np.asarray(k, dtype=float))
        if np.any(k > top * (1 + 1e-12)) or np.any(k < 0):
            raise ValueError(f"reduced frequency {k.max()!r} outside the table (0 .. {top})")
        return k
    return (lambda k: sq(check(k))), (lambda k: sg(check(k)))


def rfa_evaluators(model):
    """(Q(k), Q_hg(k)) of the model's Roger fits."""
    if model.gust_rfa is None:
        raise ValueError("the model has no gust fit (model.gust_rfa)")
    return model.rfa.evaluate, model.gust_rfa.evaluate


def gust_transfer(model, airspeed_m_s: float, air_density_kg_m3: float, omega, q_of_k, qg_of_k,
                  damping_ratio: float | None = None) -> np.ndarray:
    """(nw, N) complex modal amplitudes xi per unit gust w_g [m/s] at omega [rad/s] (>= 0)."""
    u = float(airspeed_m_s)
    if not u > 0:
        raise ValueError(f"airspeed_m_s={airspeed_m_s!r} must be > 0")
    om = np.atleast_1d(np.asarray(omega, dtype=float))
    basis = model.basis
    gm = np.asarray(basis.generalized_mass, float)
    p = np.asarray(basis.pitch_row, float).reshape(-1)
    zeta = model.modal_damping_ratio if damping_ratio is None else float(damping_ratio)
    gc = damping_matrix(gm, basis.generalized_stiffness, p, basis.k_alpha, zeta)
    kk = np.asarray(basis.generalized_stiffness, float) + basis.k_alpha * np.outer(p, p)
    b = float(model.rfa.reference_half_chord_m)
    q = 0.5 * float(air_density_kg_m3) * u * u
    ks = om * b / u
    qk, qg = q_of_k(ks), qg_of_k(ks)
    out = np.empty((om.size, p.size), dtype=complex)
    for i, w in enumerate(om):
        lhs = -w * w * gm + 1j * w * gc + kk - q * qk[i]
        out[i] = np.linalg.solve(lhs, q * qg[i] / u)
    return out


def response_to_gust_history(transfer_rows, dt_s: float, gust_m_s: np.ndarray) -> np.ndarray:
    """Time histories (n, R) of outputs whose transfer functions per unit w_g are given.

    transfer_rows: callable omega (nf,) -> (nf, R) complex; gust_m_s (n,) sampled at dt from
    rest and long enough that the response has died out at its end (the FFT is periodic)."""
    w = np.asarray(gust_m_s, dtype=float)
    n = w.size
    om = 2 * np.pi * np.fft.rfftfreq(n, dt_s)
    h = transfer_rows(om)
    return np.fft.irfft(np.fft.rfft(w)[:, None] * h, n=n, axis=0)


def octave_bands(f_lo: float, f_hi: float) -> list[tuple[float, float]]:
    """Octave bands [f, 2f) from f_lo, the last one cut at f_hi."""
    if not 0 < f_lo < f_hi:
        raise ValueError(f"octave bands: need 0 < f_lo < f_hi, got {f_lo!r}, {f_hi!r}")
    out, lo = [], float(f_lo)
    while lo < f_hi * (1 - 1e-9):
        out.append((lo, min(2 * lo, float(f_hi))))
        lo *= 2
    return out


def octave_band_means(f_hz: np.ndarray, psd: np.ndarray, f_lo: float, f_hi: float):
    """(bands [(lo, hi)], mean PSD over each octave band) from f_lo up to f_hi, by the
    trapezoid rule on the given grid (give a grid fine enough for the spectrum's peaks)."""
    f_hz, psd = np.asarray(f_hz, float), np.asarray(psd, float)
    bands = octave_bands(f_lo, f_hi)
    means = []
    for lo, hi in bands:
        sel = (f_hz >= lo) & (f_hz <= hi)
        means.append(float(np.trapezoid(psd[sel], f_hz[sel]) / (f_hz[sel][-1] - f_hz[sel][0])))
    return bands, np.array(means)


def half_power_damping(f_hz: np.ndarray, psd: np.ndarray, f_lo: float, f_hi: float
                       ) -> tuple[float, float]:
    """(peak frequency [Hz], damping ratio) of the highest peak of a PSD inside [f_lo, f_hi]
    by the half-power bandwidth: zeta = (f2 - f1) / (2 f_peak), f1, f2 where the PSD falls to
    half the peak (linear interpolation between bins). For a single lightly damped mode this
    is its damping ratio; the PSD's resolution must be well below 2 zeta f_peak."""
    f_hz, psd = np.asarray(f_hz, float), np.asarray(psd, float)
    sel = np.flatnonzero((f_hz >= f_lo) & (f_hz <= f_hi))
    if sel.size < 3:
        raise ValueError(f"half_power_damping: fewer than 3 bins in {f_lo}..{f_hi} Hz")
    i = sel[np.argmax(psd[sel])]
    half = 0.5 * psd[i]
    j = i
    while j > 0 and psd[j] > half:
        j -= 1
    k = i
    while k < f_hz.size - 1 and psd[k] > half:
        k += 1
    f1 = np.interp(half, [psd[j], psd[j + 1]], [f_hz[j], f_hz[j + 1]])
    f2 = np.interp(half, [psd[k], psd[k - 1]], [f_hz[k], f_hz[k - 1]])
    return float(f_hz[i]), float((f2 - f1) / (2 * f_hz[i]))
