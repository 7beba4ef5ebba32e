"""Covariance-driven stochastic subspace identification (SSI-cov) with a stabilisation diagram.

Output-only modal identification of a linear system driven by broadband (unmeasured) input:
Peeters & De Roeck (1999), "Reference-based stochastic subspace identification for
output-only modal analysis", MSSP 13(6).

For outputs y_k (l channels, sample period dt) the output covariances R_i = E[y_{k+i} y_k^T]
(l x l) of a state-space system x_{k+1} = A x_k + w_k, y_k = C x_k + v_k factor as
R_i = C A^{i-1} G. The block Toeplitz matrix T (p l x p l) of R_1 ... R_{2p-1},

    T[a, b] = R_{p + a - b}     (block row a, block column b, 0-based),

is O Gamma with the observability matrix O = [C; C A; ...; C A^{p-1}]. Its SVD
T = U S V^T truncated at order n gives O = U_n S_n^{1/2}, C = O[:l] and A from the shift
O[:-l] A = O[l:] (least squares). Each eigenvalue mu of A gives a continuous pole
s = ln(mu) / dt, frequency |s| / 2 pi [Hz], damping ratio zeta = -Re s / |s|, and mode shape
phi = C psi (psi the eigenvector).

The stabilisation diagram repeats this for n = 2, 4, ..., n_max (the SVD once) and keeps a
pole as *stable* when a pole at the next lower order lies within ``df`` in frequency
(relative), ``dz`` in damping (relative) and has a mode-shape MAC above ``mac_min``.
Why our own code rather than pyoma-2: see docs/monitor.md (measured there: same poles, the
SVD done once for all orders here, and no heavy dependency tree in a live node).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

__all__ = ["Pole", "StabilisationDiagram", "ssi_cov", "output_covariances", "mac",
           "stable_modes", "ModeEstimate"]


@dataclass(frozen=True)
class Pole:
    """One identified pole: model order, frequency [Hz], damping ratio, mode shape (l,)
    complex, and whether it is stable against the next lower order."""

    order: int
    frequency_hz: float
    damping_ratio: float
    shape: np.ndarray
    stable: bool = False


@dataclass(frozen=True)
class StabilisationDiagram:
    """Poles over model orders (orders ascending), the sample period dt [s], the singular
    values of the Toeplitz matrix (their drop suggests the order)."""

    poles: tuple
    dt_s: float
    singular_values: np.ndarray

    def stable(self) -> list:
        return [p for p in self.poles if p.stable]


@dataclass(frozen=True)
class ModeEstimate:
    """A physical mode from a cluster of stable poles: frequency [Hz] and damping ratio
    (medians over the cluster's orders), their spread (standard deviations over the
    orders), the number of stable poles, and the mode shape of the highest order."""

    frequency_hz: float
    damping_ratio: float
    frequency_spread_hz: float
    damping_spread: float
    count: int
    shape: np.ndarray


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion |a^H b|^2 / (a^H a)(b^H b), in [0, 1]."""
    num = abs(np.vdot(a, b)) ** 2
    den = float(np.vdot(a, a).real * np.vdot(b, b).real)
    return float(num / den) if den > 0.0 else 0.0


def output_covariances(y: np.ndarray, max_lag: int) -> np.ndarray:
    """R_i = 1/(N - i) sum_k y_{k+i} y_k^T for i = 0..max_lag: (max_lag + 1, l, l).
    y: (N, l) with its mean removed by the caller (or here: it is removed)."""
    y = np.asarray(y, dtype=float)
    y = y - y.mean(axis=0)
    n, l = y.shape
    if n <= max_lag + 1:
        raise ValueError(f"{n} samples are too few for covariance lags up to {max_lag}")
    # by FFT: all lags of all channel pairs at once (O(N log N) per pair)
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    f = np.fft.rfft(y, nfft, axis=0)
    cross = np.fft.irfft(f[:, :, None] * np.conj(f[:, None, :]), nfft, axis=0)[:max_lag + 1]
    return cross / (n - np.arange(max_lag + 1))[:, None, None]


def ssi_cov(y: np.ndarray, dt_s: float, block_rows: int, max_order: int, *,
            df: float = 0.01, dz: float = 0.05, mac_min: float = 0.95,
            f_range_hz: tuple = (0.0, math.inf)) -> StabilisationDiagram:
    """SSI-cov of the outputs y (N, l) at sample period dt [s]: block_rows p (T is p l square),
    orders 2..max_order (even, <= p l). Poles outside f_range_hz or with zeta outside
    (-0.5, 0.5) are dropped; stability against the next lower order as in the module doc."""
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    l = y.shape[1]
    p = int(block_rows)
    if max_order > p * l:
        raise ValueError(f"max_order {max_order} exceeds block_rows x channels = {p * l}")
    r = output_covariances(y, 2 * p)
    # T[a, b] = R_{p + a - b}: rows a = 0..p-1, columns b = 0..p-1 (lags 1..2p-1)
    t = np.empty((p * l, p * l))
    for a in range(p):
        for b in range(p):
            t[a * l:(a + 1) * l, b * l:(b + 1) * l] = r[p + a - b]
    # one BLAS thread: small matrices, and a multi-threaded BLAS on a busy 2-core machine
    # spins (measured: 120 x 120 SVD 1 s instead of 5 ms beside the plant)
    with threadpool_limits(1):
        u, s, _ = np.linalg.svd(t)
    poles: list = []
    prev: list = []
    for n in range(2, int(max_order) + 1, 2):
        obs = u[:, :n] * np.sqrt(s[:n])
        c = obs[:l]
        a_mat = np.linalg.lstsq(obs[:-l], obs[l:], rcond=None)[0]
        mu, psi = np.linalg.eig(a_mat)
        cur = []
        for k in range(n):
            if mu[k].imag <= 0.0:        # one of each conjugate pair
                continue
            sc = np.log(mu[k]) / dt_s
            w = abs(sc)
            f = w / (2 * math.pi)
            z = -sc.real / w
            if not (f_range_hz[0] <= f <= f_range_hz[1]) or not -0.5 < z < 0.5:
                continue
            shape = c @ psi[:, k]
            stable = any(abs(q.frequency_hz - f) <= df * f
                         and abs(q.damping_ratio - z) <= dz * max(abs(z), 1e-4)
                         and mac(q.shape, shape) >= mac_min for q in prev)
            cur.append(Pole(n, float(f), float(z), shape, stable))
        poles.extend(cur)
        prev = cur
    return StabilisationDiagram(tuple(poles), float(dt_s), s)


def stable_modes(diagram: StabilisationDiagram, min_count: int = 4,
                 cluster_df: float = 0.02) -> list:
    """Physical modes: stable poles grouped by frequency (within cluster_df relative of the
    group's median), groups with at least ``min_count`` poles, lowest frequency first."""
    st = sorted(diagram.stable(), key=lambda p: p.frequency_hz)
    groups: list = []
    for pole in st:
        for g in groups:
            fm = float(np.median([q.frequency_hz for q in g]))
            if abs(pole.frequency_hz - fm) <= cluster_df * fm and mac(g[-1].shape, pole.shape) > 0.8:
                g.append(pole)
                break
        else:
            groups.append([pole])
    out = []
    for g in groups:
        if len(g) < min_count:
            continue
        f = np.array([q.frequency_hz for q in g])
        z = np.array([q.damping_ratio for q in g])
        top = max(g, key=lambda q: q.order)
        out.append(ModeEstimate(float(np.median(f)), float(np.median(z)), float(f.std()),
                                float(z.std()), len(g), top.shape))
    return sorted(out, key=lambda m: m.frequency_hz)
