"""The gust input of the aeroelastic state space: an augmentation (dynamics/augment.py).

Roger's gust terms (aero/rfa.py RogerGustFit, the lags k_m of the motion fit, p_m = (U/b) k_m):
with the gust angle w_g / U at the gust reference point, p -> (b/U) d/dt as in Eq. (18),

    F_g = q [(D1 + sum D_m) w_g/U + (b/U) D2 w_g'/U + (b/U)^2 D3 w_g''/U - sum_m p_m D_m z_g,m]
    z_g,m' = w_g / U - p_m z_g,m                           (one scalar gust lag state per lag)

and F_g adds M_hat^{-1} F_g to the velocity rows of Eq. (18). w_g, w_g', w_g'' come from the
gust generators (dynamics/gusts.py) as rows of their states, plus, in w_g'', the held inputs
themselves (the turbulence filter's noise feedthrough; for the 1-cosine gust
w_g'' = w_c^2 (w0/2 on - w_g)):

- turbulence: the shaping filter's states, driven by the held input 'gust_noise' (unit-
  intensity white noise held over each sample, N(0, 1) / sqrt(h));
- 1-cosine gust: y'' = w_c^2 (g - y), w_g = y, w_c = pi U / H, driven by the held input
  'gust_1cos_m_s' = w0 / 2 while the gust lasts (t0 <= t < t0 + 2H/U) and 0 otherwise. A step
  of g from rest gives y = (w0/2)(1 - cos w_c (t - t0)), and its step back at t0 + 2H/U leaves
  y = y' = 0: the whole gust, with both switching times honoured exactly by the simulator.

At U = 0 nothing is convected past the fin (Taylor's frozen field): the same states are
appended, frozen (zero rows), with no force (q = 0) and no input driving them, so a change of
airspeed to or from 0 keeps the state vector and carries it over.

States appended, in order: the turbulence filter's (when on), 'gust_y_m_s', 'gust_dy_m_s2',
'gust_lag_1' .. 'gust_lag_M'. Inputs appended: 'gust_noise', 'gust_1cos_m_s'.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flutter_sim.dynamics import gusts

__all__ = ["GustAugmentation", "GUST_NOISE", "GUST_1COS"]

GUST_NOISE = "gust_noise"
GUST_1COS = "gust_1cos_m_s"


@dataclass(frozen=True)
class GustAugmentation:
    """gust_rfa: the model's RogerGustFit; turbulence: None or (model, sigma_m_s, length_m)
    with model one of gusts.FILTER_MODELS; gradient_m: H of the 1-cosine generator [m] (its
    frequency w_c = pi U / H); band_limit_hz: the band limiter's corner (Campbell's filter,
    or continuous noise); sample_period_s: the hold of the noise [s] (the exact models
    compensate it; None: continuous noise); n_fractional: the von Karman fractional factor's
    pole count (None: from the airspeed; the simulator fixes it when turbulence starts, so
    an airspeed ramp keeps the state count)."""

    gust_rfa: object
    turbulence: tuple | None = None
    gradient_m: float = 1.0
    band_limit_hz: float = gusts.DEFAULT_BAND_LIMIT_HZ
    sample_period_s: float | None = None
    n_fractional: int | None = None

    def generator(self, airspeed_m_s: float):
        """The turbulence GustGenerator at this airspeed (> 0), or None."""
        if self.turbulence is None:
            return None
        model, sigma, length = self.turbulence
        return gusts.turbulence_generator(model, sigma, length, airspeed_m_s, self.band_limit_hz,
                                          sample_period_s=self.sample_period_s,
                                          n_fractional=self.n_fractional)

    def _frozen(self, plant):
        """The augmentation at U = 0: the same states and inputs, all frozen, no force."""
        nt = 0 if self.turbulence is None else self.generator(1.0).n_states   # U-independent
        m = np.asarray(self.gust_rfa.lags).size
        plant = plant.with_inputs((GUST_NOISE, GUST_1COS))
        k = nt + 2 + m
        names = tuple(f"gust_filter_{i}" for i in range(nt)) + (
            "gust_y_m_s", "gust_dy_m_s2") + tuple(f"gust_lag_{i + 1}" for i in range(m))
        return plant.with_states(names, np.zeros((k, k)))

    def augment(self, plant):
        ss = plant.base
        u_inf = float(ss.airspeed_m_s)
        if not u_inf > 0.0:
            return self._frozen(plant)
        fit = self.gust_rfa
        d = np.asarray(fit.coefficients, dtype=float)           # (3 + M, N)
        lags = np.asarray(fit.lags, dtype=float)
        m = lags.size
        n = ss.n_modes
        b = float(fit.reference_half_chord_m)
        q = float(ss.dynamic_pressure_pa)
        rates = lags * (u_inf / b)
        gen = self.generator(u_inf)
        nt = 0 if gen is None else gen.n_states
        wc = np.pi * u_inf / float(self.gradient_m)
        plant = plant.with_inputs((GUST_NOISE, GUST_1COS))
        nu = plant.n_inputs
        j_noise, j_cos = plant.input_index(GUST_NOISE), plant.input_index(GUST_1COS)
        k = nt + 2 + m
        # rows of w_g, w_g', w_g'' on the new states (k,) and on the inputs (nu,)
        rows = np.zeros((3, k))
        rows_u = np.zeros((3, nu))
        if gen is not None:
            rows[:, :nt] = gen.rows
            rows_u[:, j_noise] = gen.noise_feedthrough
        rows[0, nt], rows[1, nt + 1], rows[2, nt] = 1.0, 1.0, -wc * wc
        rows_u[2, j_cos] = wc * wc
        a_new = np.zeros((k, k))
        b_new = np.zeros((k, nu))
        if gen is not None:
            a_new[:nt, :nt] = gen.a
            b_new[:nt, j_noise] = gen.noise_input
        a_new[nt, nt + 1] = 1.0
        a_new[nt + 1, nt] = -wc * wc
        b_new[nt + 1, j_cos] = wc * wc
        for i in range(m):
            a_new[nt + 2 + i, :] += rows[0] / u_inf
            a_new[nt + 2 + i, nt + 2 + i] -= rates[i]
        # generalized gust force per unit of [w, w', w''] and of each gust lag state
        k0 = q * (d[0] + d[3:].sum(axis=0)) / u_inf
        k1 = q * b * d[1] / u_inf ** 2
        k2 = q * b * b * d[2] / u_inf ** 3
        force = np.outer(k0, rows[0]) + np.outer(k1, rows[1]) + np.outer(k2, rows[2])  # (N, k)
        force[:, nt + 2:] -= q * (d[3:] * rates[:, None]).T
        force_u = np.outer(k1, rows_u[1]) + np.outer(k2, rows_u[2])                    # (N, nu)
        mass = np.asarray(ss.mass_hat, dtype=float)
        to_old = np.zeros((plant.n_states, k))
        to_old[:n] = np.linalg.solve(mass, force)
        names = tuple(f"gust_filter_{i}" for i in range(nt)) + (
            "gust_y_m_s", "gust_dy_m_s2") + tuple(f"gust_lag_{i + 1}" for i in range(m))
        plant = plant.with_states(names, a_new, to_old=to_old, inputs=b_new)
        extra = np.zeros((plant.n_states, nu))
        extra[:n] = np.linalg.solve(mass, force_u)
        plant = replace(plant, input_matrix=plant.input_matrix + extra)
        return plant

    def gust_row(self, plant) -> np.ndarray:
        """(n_states,) the row of w_g [m/s] (turbulence plus 1-cosine) on the plant's states."""
        row = np.zeros(plant.n_states)
        row[plant.state_index("gust_y_m_s")] = 1.0
        if not float(plant.base.airspeed_m_s) > 0.0:
            return row          # no turbulence convected at U = 0 (frozen filter states)
        gen = self.generator(float(plant.base.airspeed_m_s))
        if gen is not None:
            i0 = plant.state_index("gust_filter_0")
            row[i0:i0 + gen.n_states] = gen.rows[0]
        return row
