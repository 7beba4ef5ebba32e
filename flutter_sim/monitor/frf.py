"""Input-output modal estimate for excited test points: the frequency response from the
measured actuator position delta to the outputs, and a common-denominator rational fit.

FRF (H1): H_c(f) = S_{y_c delta}(f) / S_{delta delta}(f) by Welch averaging (Hann windows of
``segment_s``, half overlap) of the band-passed signals; the turbulence response, not
correlated with delta, averages out of the cross spectrum.

Fit: H_c(s) = N_c(s) / D(s) with one monic denominator D of order n for every channel c
(Levy's linearised least squares N_c - H_c D = 0 at the frequencies of the fit band, then
Sanathanan-Koerner iterations weighting each equation by 1 / |D_prev|), on a normalised
variable s / omega_ref for conditioning. Poles are D's roots; frequency |s| / 2 pi [Hz],
damping ratio -Re s / |s|. Only frequencies where the input has power (coherent lines of
the excitation) enter: bins with S_dd below ``min_input_share`` of its band median are
dropped.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

__all__ = ["frf_h1", "fit_poles", "io_modes"]


def frf_h1(u: np.ndarray, y: np.ndarray, fs_hz: float, segment_s: float = 2.0):
    """(f [Hz] (m,), H (m, l) complex, S_uu (m,)) of outputs y (N, l) over input u (N,)."""
    nper = int(round(segment_s * fs_hz))
    # a periodic excitation whose period is segment_s: rectangular, non-overlapping
    # segments of one period see exact lines (no leakage, which a Hann window adds: it
    # widens a resonance as narrow as the line spacing and biases the damping up)
    kw = {"nperseg": nper, "window": "boxcar", "noverlap": 0, "detrend": False}
    f, suu = signal.welch(u, fs_hz, **kw)
    h = np.empty((f.size, y.shape[1]), dtype=complex)
    for c in range(y.shape[1]):
        _, suy = signal.csd(u, y[:, c], fs_hz, **kw)
        h[:, c] = suy / np.where(suu > 0, suu, np.inf)
    return f, h, suu


def fit_poles(f_hz: np.ndarray, h: np.ndarray, order: int, iterations: int = 8) -> np.ndarray:
    """Continuous poles s [1/s] (upper half plane, one per pair) of a common-denominator fit
    of order ``order`` to H (m, l) at f_hz (m,)."""
    w_ref = 2 * math.pi * float(np.mean(f_hz))
    s = 1j * 2 * math.pi * np.asarray(f_hz) / w_ref
    m, l = h.shape
    n = int(order)
    nb = n            # numerator order n - 1 + 1 terms: strictly proper plus a direct term
    weight = np.ones(m)
    pw = s[:, None] ** np.arange(n + 1)[None, :]          # s^0..s^n
    a = None
    for _ in range(iterations):
        rows, rhs = [], []
        for c in range(l):
            # unknowns: a_0..a_{n-1} (shared), b_{c,0..nb} per channel
            blk = np.zeros((m, n + l * (nb + 1)), dtype=complex)
            blk[:, :n] = -h[:, c:c + 1] * pw[:, :n]
            blk[:, n + c * (nb + 1):n + (c + 1) * (nb + 1)] = pw[:, :nb + 1]
            rows.append(blk * weight[:, None])
            rhs.append(h[:, c] * pw[:, n] * weight)
        a_mat = np.vstack(rows)
        b_vec = np.concatenate(rhs)
        a_ri = np.vstack([a_mat.real, a_mat.imag])
        b_ri = np.concatenate([b_vec.real, b_vec.imag])
        scale = np.linalg.norm(a_ri, axis=0)
        scale[scale == 0] = 1.0
        x = np.linalg.lstsq(a_ri / scale, b_ri, rcond=None)[0] / scale
        a = np.concatenate([x[:n], [1.0]])
        d = pw @ a
        weight = 1.0 / np.maximum(np.abs(d), 1e-12)
    roots = np.roots(a[::-1]) * w_ref
    return roots[roots.imag > 0]


def io_modes(u: np.ndarray, y: np.ndarray, fs_hz: float, band_hz: tuple, order: int = 4,
             segment_s: float = 2.0, min_input_share: float = 0.1) -> list:
    """[(frequency [Hz], damping ratio)] of the fitted poles in band_hz, lowest first."""
    f, h, suu = frf_h1(u, y, fs_hz, segment_s)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    if sel.sum() < 2 * order:
        return []
    sel &= suu >= min_input_share * float(np.median(suu[sel]))
    poles = fit_poles(f[sel], h[sel], order)
    out = []
    for p in poles:
        fr = abs(p) / (2 * math.pi)
        z = -p.real / abs(p)
        if band_hz[0] <= fr <= band_hz[1] and -0.5 < z < 0.5:
            out.append((float(fr), float(z)))
    return sorted(out)
