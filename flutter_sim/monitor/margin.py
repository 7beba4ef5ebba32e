"""Flutter prediction across test points: the Zimmerman-Weissenburger flutter margin and
damping extrapolation, each with an interval.

Zimmerman & Weissenburger (1964), "Prediction of flutter onset speed based on flight testing
at subcritical speeds", J. Aircraft 1(4): for a binary flutter mechanism with the two modes'
roots s_j = -beta_j +- i omega_j (beta = zeta omega_n the decay rate [1/s], omega the damped
frequency [rad/s]) the flutter margin

    F = [ (w2^2 - w1^2)/2 + (b2^2 - b1^2)/2 ]^2 + 4 b1 b2 [ (w2^2 + w1^2)/2 + 2 ((b2 + b1)/2)^2 ]
        - [ (b2 - b1)/(b2 + b1) (w2^2 - w1^2)/2 + 2 ((b2 + b1)/2)^2 ]^2

(the Routh stability criterion of the binary characteristic polynomial) is zero at flutter
and, for quasi-steady aerodynamics, quadratic in the dynamic pressure q = rho U^2 / 2. A
quadratic fit F(q) = B2 q^2 + B1 q + B0 through the points flown gives q_f at its first root
above the last point, U_f = sqrt(2 q_f / rho). The interval comes from Monte Carlo draws of
the modal estimates within their standard deviations (percentiles of the predicted U_f).

Damping extrapolation: a polynomial (degree 1, or 2 with four points or more) in U through
the critical mode's damping ratios of the last points, extrapolated to zeta = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["flutter_margin", "FlutterPrediction", "predict_zw", "predict_damping"]


def flutter_margin(f1_hz, z1, f2_hz, z2):
    """Zimmerman-Weissenburger F [1/s^4] of two modes (frequency [Hz], damping ratio);
    numpy broadcasting over the arguments."""
    wn1, wn2 = 2 * np.pi * np.asarray(f1_hz, float), 2 * np.pi * np.asarray(f2_hz, float)
    z1, z2 = np.asarray(z1, float), np.asarray(z2, float)
    b1, b2 = z1 * wn1, z2 * wn2
    w1, w2 = wn1 * np.sqrt(1 - z1 ** 2), wn2 * np.sqrt(1 - z2 ** 2)
    half_dw = (w2 ** 2 - w1 ** 2) / 2
    bm = (b2 + b1) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (b2 - b1) / (b2 + b1)
    return ((half_dw + (b2 ** 2 - b1 ** 2) / 2) ** 2
            + 4 * b1 * b2 * ((w2 ** 2 + w1 ** 2) / 2 + 2 * bm ** 2)
            - (ratio * half_dw + 2 * bm ** 2) ** 2)


@dataclass(frozen=True)
class FlutterPrediction:
    """Predicted flutter speed [m/s] (NaN: none found) and its interval [lo, hi] (the
    ``level`` central fraction of the Monte Carlo draws; hi = inf when some draws find no
    flutter above the last point), from ``n_points`` test points."""

    speed_m_s: float
    lo_m_s: float
    hi_m_s: float
    n_points: int
    method: str


def _zw_root(q, f, q_last, deg):
    """First root of the polynomial fit of F(q) above q_last (NaN if none)."""
    c = np.polyfit(q, f, deg)
    r = np.roots(c)
    r = r[np.abs(r.imag) < 1e-9 * np.abs(r).max()].real
    r = r[r > q_last]
    return float(r.min()) if r.size else math.nan


def predict_zw(airspeeds_m_s, air_density_kg_m3, f1_hz, z1, f2_hz, z2, *, sd_f1=0.0, sd_z1=0.0,
               sd_f2=0.0, sd_z2=0.0, last: int = 5, draws: int = 400, level: float = 0.9,
               seed: int = 0) -> FlutterPrediction:
    """U_f from the ZW margin of the last ``last`` points (quadratic in q with 3 or more
    points, linear with 2). Arguments per point (arrays); sd_*: their standard deviations."""
    u = np.asarray(airspeeds_m_s, float)[-last:]
    n = u.size
    if n < 2:
        return FlutterPrediction(math.nan, math.nan, math.nan, n, "zw")
    rho = float(air_density_kg_m3)
    q = 0.5 * rho * u ** 2
    args = [np.broadcast_to(np.asarray(a, float), np.asarray(airspeeds_m_s, float).shape)[-last:]
            for a in (f1_hz, z1, f2_hz, z2, sd_f1, sd_z1, sd_f2, sd_z2)]
    mean, sd = args[:4], args[4:]
    deg = 2 if n >= 3 else 1
    scale = float(abs(flutter_margin(*mean)).max()) or 1.0
    qf = _zw_root(q, flutter_margin(*mean) / scale, q[-1], deg)
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(int(draws)):
        drawn = [m + s * rng.standard_normal(n) for m, s in zip(mean, sd)]
        samples.append(_zw_root(q, flutter_margin(*drawn) / scale, q[-1], deg))
    return _prediction(qf, np.array(samples), rho, n, level, "zw")


def _prediction(qf, samples_q, rho, n, level, method) -> FlutterPrediction:
    to_u = lambda qq: math.sqrt(2 * qq / rho) if math.isfinite(qq) else math.nan  # noqa: E731
    ok = np.isfinite(samples_q)
    if not ok.any():
        return FlutterPrediction(to_u(qf), math.nan, math.nan, n, method)
    us = np.sqrt(2 * samples_q[ok] / rho)
    a = (1 - level) / 2
    lo = float(np.quantile(us, a)) if ok.mean() > a else math.nan
    # draws with no crossing are flutter 'beyond the fit': they widen the upper bound
    miss = float((~ok).mean())
    hi = math.inf if miss >= a else float(np.quantile(us, min(1.0, (1 - a) / (1 - miss))))
    speed = to_u(qf) if math.isfinite(qf) else float(np.median(us))
    return FlutterPrediction(speed, lo, hi, n, method)


def predict_damping(airspeeds_m_s, damping, sd_damping=0.0, *, last: int = 4,
                    draws: int = 400, level: float = 0.9, seed: int = 0) -> FlutterPrediction:
    """U_f where a polynomial in U through the last points' damping ratios crosses zero."""
    u = np.asarray(airspeeds_m_s, float)[-last:]
    z = np.asarray(damping, float)[-last:]
    sd = np.broadcast_to(np.asarray(sd_damping, float), np.asarray(damping).shape)[-last:]
    n = u.size
    if n < 2:
        return FlutterPrediction(math.nan, math.nan, math.nan, n, "damping")
    deg = 2 if n >= 4 else 1

    def root(zz):
        r = np.roots(np.polyfit(u, zz, deg))
        r = r[np.abs(r.imag) < 1e-9].real
        r = r[r > u[-1]]
        return float(r.min()) if r.size else math.nan

    rng = np.random.default_rng(seed)
    samples = np.array([root(z + sd * rng.standard_normal(n)) for _ in range(int(draws))])
    # reuse the q-based helper with rho = 2 (q = U^2)
    return _prediction(root(z) ** 2 if math.isfinite(root(z)) else math.nan, samples ** 2, 2.0,
                       n, level, "damping")
