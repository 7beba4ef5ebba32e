"""Gust and turbulence models as linear generators: continuous turbulence (von Karman, Dryden)
from seeded white noise, and discrete 1-cosine gusts.

Every model is a linear system in its own states x_g (the piecewise-linear aeroelastic system
keeps them as extra states, so the exact integrator stays exact at the freeplay corners):

    x_g' = a x_g + noise_input eta(t),     [w_g, w_g', w_g''] = rows @ x_g + noise_feedthrough eta

w_g [m/s] is the vertical gust (positive up) at the gust reference point x_g of the aero model
(aero/gust.py); its first two time derivatives [m/s^2, m/s^3] are what the Roger gust terms
need (aero/rfa.py RogerGustFit: D2 multiplies w_g', D3 multiplies w_g''). Every generator has
relative degree >= 2, so w_g and w_g' are states only; w_g'' may take the held noise directly
(noise_feedthrough[2]), which the held-input form of the plant carries exactly.

Spectra are one-sided in circular frequency omega [rad/s] with integral_0^inf Phi dw = sigma^2.
docs/turbulence.md has the measured accuracy and the command that regenerates it.
eta is white noise of unit intensity (E eta(t) eta(t + tau) = delta(tau)); a filter H(s) then
makes a process of one-sided spectrum |H(i omega)|^2 / pi. In a simulation eta is held over
each sample dt (zero-order hold) at the values n_k / sqrt(dt), n_k ~ N(0, 1) from a seeded
numpy PCG64 stream; its time-averaged spectrum is then sinc^2(omega dt / 2) times the white one
(:func:`zoh_factor`), which a prediction must carry near the Nyquist frequency.

Models (U airspeed [m/s], sigma_w [m/s], L_w [m], tau = L_w / U; spectra of MIL-F-8785C):
- Dryden vertical: Phi = sigma^2 L/(pi U) (1 + 3 (tau w)^2) / (1 + (tau w)^2)^2.
- von Karman vertical: Phi = sigma^2 L/(pi U) (1 + 8/3 (1.339 tau w)^2) / (1 + (1.339 tau w)^2)^(11/6).

'von_karman' and 'dryden' (issue 15) follow these to BAND_TOP = 0.42 x the sample rate for
noise held over each sample (the simulator's case), as the cascade H = sigma sqrt(L/U) C K G:
- C(s dt), the hold compensator: |C|^2 = 1 / sinc^2(w dt / 2) within 0.16 % up to 0.42 / dt,
  a zero pair at 0.64 / dt and two pole pairs near the Nyquist frequency (ZOH_COMPENSATOR,
  fitted once by bench/bench_turbulence.py --fit-compensator in the normalised frequency
  w dt); it cuts above the Nyquist frequency, so the samples alias little back (their exact
  band powers stay within 1 %), and its poles stay below 4.3 / dt (at 2 kHz the FM basis'
  fastest pole, 7.1 / dt, still sets the exact integrator's sub-steps);
- K(t s) = (1 + z t s) / ((1 + (1 - e) t s)(1 + (1 + e) t s)), the exact rational part of the
  spectrum: Dryden t = tau, z = sqrt(3) (K is the whole of Dryden); von Karman t = 1.339 tau,
  z = sqrt(8/3). The double pole is split by e = +-5 % (the exact integrator works in
  eigenvector coordinates, which a Jordan block lacks; the hang first seen at +-1 % in one
  freeplay case was a corner chatter at round-off, now guarded in dynamics/exact/kernels.py);
  that moves the spectrum by < 0.6 %;
- G(t s), von Karman only: the fractional factor (1 + (1.339 tau w)^2)^(1/6) that is left, as a
  biproper minimum-phase filter on 2 to 12 real poles (about 2.2 per decade from x = 2 to
  twice the band's top, x = 1.339 tau w). Its power is fitted at each build by linear least
  squares with fixed poles (relative error; it also absorbs the split poles and C's residual),
  then factored: the zeros are eigenvalues of a diagonal-plus-rank-one matrix. Within 0.75 %
  of von Karman from 0 to 0.4 x the sample rate. A build takes a few ms.
Relative degree 3: w_g, w_g', w_g'' are all states (noise_feedthrough zero). States, in order:
[C (4), K (2), G (von Karman)]. Why this and not a spectral (FFT) method for held noise: the
filter is a linear system in the plant's states, so the exact integrator stays exact at the
freeplay corners, blocks of any length give the same numbers, and the node streams it.
With sample_period_s None (continuous white noise, no hold) C is replaced by the band limiter
1 / (1 + s / w_b) and the models follow their spectra up to 0.1 w_b / (2 pi).

'von_karman_campbell' is the package's von Karman before issue 15, unchanged: the third-order
rational approximation of C. W. Campbell, "Monte Carlo turbulence simulation using rational
approximations to von Karman spectra", AIAA J. 24(1), 62-66 (1986),
  H(s) = sigma sqrt(L/U) (1 + 2.7478 tau s + 0.3398 (tau s)^2)
                         / (1 + 2.9958 tau s + 1.9754 (tau s)^2 + 0.1539 (tau s)^3),
behind the band limiter 1 / (1 + s / w_b), w_b = 2 pi f_b (default f_b = 2 kHz). It follows
von Karman within 5 % for tau w <= 10 and then rolls off as w^-2 (von Karman: w^-5/3): at
120 m/s, L 50 m it has 0.81, 0.51, 0.27 of the band power in 9-40, 40-179, 179-800 Hz and
0.44 at the fin's flutter frequency; sigma 0.981 of the request. For comparisons with old
runs (same seed, same numbers).

- 1-cosine (discrete) gust of gradient distance H [m] and amplitude w0 [m/s] starting at t0:
  w_g = (w0/2) (1 - cos(pi U (t - t0) / H)) for 0 <= t - t0 <= 2H/U, else 0; generated by a
  constant state and an oscillator at w_c = pi U / H, switched on and off at the two times.
  The delay of the gust front across the chord is in the aero model's e^{-ik(x - x_g)/b}.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["TURBULENCE_MODELS", "GustGenerator", "OneMinusCosineGust", "von_karman_spectrum",
           "dryden_spectrum", "turbulence_generator", "one_minus_cosine_generator",
           "noise_stream", "zoh_factor", "discretize", "gust_velocity_samples", "VON_KARMAN_CONSTANT",
           "FILTER_MODELS", "BAND_TOP", "band_top_hz", "fractional_poles", "zoh_compensator_power"]

TURBULENCE_MODELS = ("none", "von_karman", "dryden", "von_karman_campbell")
FILTER_MODELS = TURBULENCE_MODELS[1:]
VON_KARMAN_CONSTANT = 1.339
#: Campbell (1986) third-order approximation: numerator, denominator in powers of tau s
_CAMPBELL_NUM = (1.0, 2.7478, 0.3398)
_CAMPBELL_DEN = (1.0, 2.9958, 1.9754, 0.1539)
_DRYDEN_SPLIT = 0.05
DEFAULT_BAND_LIMIT_HZ = 2_000.0
#: the exact models follow their spectra up to BAND_TOP x the sample rate (held noise)
BAND_TOP = 0.42
#: the zero-order-hold compensator C(s dt) = (1 + (s dt / wz)^2) / ((1 + 2 z1 s dt / w1 +
#: (s dt / w1)^2)(1 + 2 z2 s dt / w2 + (s dt / w2)^2)): (wz, w1, z1, w2, z2), fitted by
#: bench/bench_turbulence.py --fit-compensator (|C|^2 sinc^2 = 1 within 0.16 % to 0.42 / dt,
#: and the aliases of what it passes above the Nyquist frequency small)
ZOH_COMPENSATOR = (4.0175, 4.2133, 0.56584, 3.3917, 0.13539)
FRACTIONAL_POLES_PER_DECADE = 2.2
MAX_FRACTIONAL_POLES = 12


def _positive(name: str, value) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} = {value!r} must be finite and > 0")
    return v


def von_karman_spectrum(omega, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """One-sided von Karman vertical gust spectrum [(m/s)^2 / (rad/s)] at omega [rad/s]."""
    u = _positive("airspeed_m_s", airspeed_m_s)
    L = _positive("length_m", length_m)
    x = (VON_KARMAN_CONSTANT * L / u * np.asarray(omega, dtype=float)) ** 2
    return float(sigma_m_s) ** 2 * L / (np.pi * u) * (1 + 8.0 / 3.0 * x) / (1 + x) ** (11.0 / 6.0)


def dryden_spectrum(omega, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """One-sided Dryden vertical gust spectrum [(m/s)^2 / (rad/s)] at omega [rad/s]."""
    u = _positive("airspeed_m_s", airspeed_m_s)
    L = _positive("length_m", length_m)
    x = (L / u * np.asarray(omega, dtype=float)) ** 2
    return float(sigma_m_s) ** 2 * L / (np.pi * u) * (1 + 3 * x) / (1 + x) ** 2


@dataclass(frozen=True, eq=False)
class GustGenerator:
    """x_g' = a x_g + noise_input eta, [w_g, w_g', w_g''] = rows @ x_g (module docstring).

    a: (n, n) [1/s]; noise_input: (n,) (zeros for a deterministic gust); rows: (3, n);
    noise_feedthrough: (3,) the direct part of [w_g, w_g', w_g''] per unit eta ([0, 0, d]);
    name: 'von_karman' | 'dryden' | 'one_minus_cosine'; airspeed_m_s: the U it was built for
    (the turbulence time scale L/U and the 1-cosine frequency depend on it).
    """

    a: np.ndarray
    noise_input: np.ndarray
    rows: np.ndarray
    name: str
    airspeed_m_s: float
    noise_feedthrough: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def n_states(self) -> int:
        return int(self.a.shape[0])

    def frequency_response(self, omega) -> np.ndarray:
        """(nw, 3) complex: w_g, w_g', w_g'' per unit eta at s = i omega."""
        om = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        return np.array([self.rows @ np.linalg.solve(1j * w * eye - self.a, self.noise_input)
                         + self.noise_feedthrough for w in om])

    def spectrum(self, omega) -> np.ndarray:
        """One-sided spectrum of w_g [(m/s)^2/(rad/s)] this generator makes from unit white noise."""
        return np.abs(self.frequency_response(omega)[:, 0]) ** 2 / np.pi

    def sampled_spectrum(self, omega, dt_s: float) -> np.ndarray:
        """One-sided spectrum of the samples w_g(k dt) when eta is held over dt (exact: the ZOH
        of the noise and the aliasing of the samples both included), for omega below pi / dt.

        Phi_d(omega) = |c (e^{i omega dt} - phi)^{-1} gamma|^2 / pi with phi, gamma of
        :func:`discretize`; it tends to :meth:`spectrum` as omega dt -> 0.
        """
        phi, gamma = discretize(self, dt_s)
        om = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        g = np.array([self.rows[0] @ np.linalg.solve(np.exp(1j * w * dt_s) * eye - phi, gamma)
                      for w in om])
        return np.abs(g) ** 2 / np.pi


def _filter_states(num, den, tau: float):
    """Controllable canonical form of num(tau s) / den(tau s) (den of higher degree):
    (a, b, c) with y = c x, x' = a x + b u; states scaled by tau so a ~ 1/tau."""
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    n = den.size - 1
    # in sigma = tau s: y/u = sum num_j sigma^j / sum den_j sigma^j; normalise den_n = 1
    dn = den / den[-1]
    nn = np.zeros(n)
    nn[:num.size] = num / den[-1]
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -dn[:-1]
    b = np.zeros(n)
    b[-1] = 1.0
    return a / tau, b / tau, nn  # x' = (a x + b u) / tau in real time


def _series(first, second):
    """The cascade u -> first -> second of two (a, b, c, d) blocks: (a, b, c, d)."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = a1
    a[n1:, :n1] = np.outer(b2, c1)
    a[n1:, n1:] = a2
    b = np.concatenate([b1, b2 * d1])
    c = np.concatenate([d2 * c1, c2])
    return a, b, c, d1 * d2


def _second_order(omega_n: float, zeta: float, zero_omega: float | None = None):
    """(a, b, c, d) of 1 / (1 + 2 zeta s/w_n + (s/w_n)^2), times (1 + (s/w_z)^2) with a zero
    pair at +-i w_z when zero_omega is given (then biproper)."""
    wn = float(omega_n)
    a = np.array([[0.0, wn], [-wn, -2.0 * zeta * wn]])   # x1 = y, x2 = y' / w_n
    b = np.array([0.0, wn])
    c = np.array([1.0, 0.0])
    if zero_omega is None:
        return a, b, c, 0.0
    r = (wn / float(zero_omega)) ** 2                      # y + y''/w_z^2 = (1 - r) x1 - 2 zeta r x2 + r u
    return a, b, np.array([1.0 - r, -2.0 * zeta * r]), r


def zoh_compensator_power(omega, dt_s: float) -> np.ndarray:
    """|C(i omega)|^2 of the zero-order-hold compensator (module docstring, ZOH_COMPENSATOR):
    about 1 / sinc^2(omega dt / 2) up to 0.42 / dt [Hz], falling beyond."""
    s = 1j * np.asarray(omega, dtype=float) * float(dt_s)
    wz, w1, z1, w2, z2 = ZOH_COMPENSATOR
    val = (1 + (s / wz) ** 2) / ((1 + 2 * z1 * s / w1 + (s / w1) ** 2)
                                 * (1 + 2 * z2 * s / w2 + (s / w2) ** 2))
    return np.abs(val) ** 2


def _zoh_compensator(dt_s: float):
    """(a, b, c, d) of the ZOH compensator C(s dt) (ZOH_COMPENSATOR) in real time: the
    lightly damped pair first (strictly proper), then the pair with the zeros (biproper)."""
    wz, w1, z1, w2, z2 = ZOH_COMPENSATOR
    h = float(dt_s)
    return _series(_second_order(w2 / h, z2), _second_order(w1 / h, z1, wz / h))


def _fractional_fit(target, x_lo: float, x_hi: float, x_top: float, n_poles: int):
    """A biproper minimum-phase G(x s) with |G(i x)|^2 ~ target(x) on 0 <= x <= x_top.

    The power is fitted as c0 + sum_i c_i / (x^2 + p_i^2) on poles p_i log-spaced over
    [x_lo, x_hi] by linear least squares of the relative error (a log grid); its zeros in
    x^2 are the eigenvalues of diag(-p^2) - c 1^T / c0 (the zeros of a rational with these
    poles and feedthrough c0), and the left-half-plane root of each gives G's zero:
    G = sqrt(c0) prod (s - s_j) / prod (s + p_i), s in units of x. Returns (p, residues
    rho_i of G = sqrt(c0) (1 + sum rho_i / (s + p_i)), sqrt(c0), the fitted power, the zeros
    s_j)."""
    p = np.geomspace(x_lo, x_hi, n_poles) if n_poles > 1 else np.array([x_lo])
    x = np.geomspace(1e-3 * min(1.0, x_lo), 30.0 * max(x_top, x_hi), 700)
    # above the band the target continues as the bare fractional power (smooth), to 3 x_top,
    # then stays flat with a small weight (G is biproper: it ends flat anyway)
    ext = 3.0 * x_top
    t_top = float(target(np.array([x_top]))[0])
    xc = np.minimum(x, ext)
    t = np.where(x <= x_top, target(np.minimum(x, x_top)),
                 t_top * ((1 + xc ** 2) / (1 + x_top ** 2)) ** (1.0 / 6.0))
    w = np.where(x <= x_top, 1.0, np.where(x <= ext, 0.3, 0.03))
    m = np.hstack([np.ones((x.size, 1)), 1.0 / (x[:, None] ** 2 + p[None, :] ** 2)])
    m = m / t[:, None] * w[:, None]
    scale = np.linalg.norm(m, axis=0)
    coef = np.linalg.lstsq(m / scale, w, rcond=None)[0] / scale
    c0, c = float(coef[0]), coef[1:]
    if not c0 > 0.0:
        raise ArithmeticError(f"fractional fit: feedthrough {c0!r} not > 0")
    lam = np.linalg.eigvals(np.diag(-p ** 2) - np.outer(c, np.ones(p.size)) / c0)
    zeros = -np.sqrt(-lam.astype(complex))                 # Re <= 0: minimum phase
    rho = np.array([np.prod(-pi - zeros) / np.prod(np.delete(p, i) - pi)
                    for i, pi in enumerate(p)])
    if np.abs(rho.imag).max() > 1e-8 * np.abs(rho).max():
        raise ArithmeticError("fractional fit: complex residues")

    def power(xx):
        xx = np.asarray(xx, dtype=float)
        return c0 + (c[None, :] / (xx[..., None] ** 2 + p ** 2)).sum(axis=-1)
    return p, rho.real, np.sqrt(c0), power, zeros


def fractional_poles(length_m: float, airspeed_m_s: float, sample_period_s: float | None,
                     band_limit_hz: float = DEFAULT_BAND_LIMIT_HZ) -> int:
    """How many poles the von Karman fractional factor (1 + (1.339 L w / U)^2)^(1/6) gets:
    FRACTIONAL_POLES_PER_DECADE over the decades of its fit (:func:`_fractional_span`), plus
    one, at least 2 and at most MAX_FRACTIONAL_POLES."""
    x_lo, x_hi, _ = _fractional_span(_positive("length_m", length_m)
                                     / _positive("airspeed_m_s", airspeed_m_s),
                                     sample_period_s, band_limit_hz)
    n = int(np.ceil(FRACTIONAL_POLES_PER_DECADE * np.log10(x_hi / x_lo))) + 1
    return int(min(max(n, 2), MAX_FRACTIONAL_POLES))


def band_top_hz(sample_period_s: float | None,
                band_limit_hz: float = DEFAULT_BAND_LIMIT_HZ) -> float:
    """The top of the band the exact models follow [Hz]: BAND_TOP x the sample rate for noise
    held over sample_period_s; for continuous noise behind the limiter (sample_period_s
    None) a tenth of band_limit_hz (where the limiter takes 1 % off the spectrum)."""
    if sample_period_s is None:
        return 0.1 * float(band_limit_hz)
    return BAND_TOP / float(sample_period_s)


def _fractional_span(tau: float, sample_period_s, band_limit_hz):
    """(x_lo, x_hi, x_top) of the fractional fit in x = 1.339 tau w: poles from x = 2 (clear
    of the core's poles at x ~ 1) to 2 x_top (x_top: the band's top), and below 6 / dt (so
    that the exact integrator needs no extra sub-steps at 2 kHz: the FM basis' fastest pole
    is 7.1 / dt there)."""
    t = VON_KARMAN_CONSTANT * tau
    x_top = t * 2 * np.pi * band_top_hz(sample_period_s, band_limit_hz)
    x_hi = max(2.0 * x_top, 4.0)
    if sample_period_s is not None:
        x_hi = min(x_hi, 6.0 * t / float(sample_period_s))
    x_lo = min(2.0, 0.5 * x_hi)
    return x_lo, x_hi, x_top


def turbulence_generator(model: str, sigma_m_s: float, length_m: float, airspeed_m_s: float,
                         band_limit_hz: float = DEFAULT_BAND_LIMIT_HZ,
                         sample_period_s: float | None = None,
                         n_fractional: int | None = None) -> GustGenerator:
    """The shaping filter of ``model`` (TURBULENCE_MODELS but 'none'); module docstring.

    'von_karman', 'dryden': the exact spectra up to :func:`band_top_hz` for noise held over
    sample_period_s [s] (the simulator's case: the hold compensated), or, with
    sample_period_s None, for continuous white noise behind the band limiter at
    band_limit_hz. States, driven in this order: [compensator (4) or limiter (1), core (2),
    fractional factor (von Karman: n_fractional)]. n_fractional: the fractional factor's pole
    count (None: :func:`fractional_poles`; a caller that rebuilds the filter at other
    airspeeds keeps the state count by passing the first one).
    'von_karman_campbell': Campbell's third-order filter behind the limiter at band_limit_hz
    (the package's 'von_karman' before issue 15, bit for bit; no hold compensation), states
    [limiter, filter (3)].
    """
    if model not in FILTER_MODELS:
        raise ValueError(f"turbulence model {model!r} is not one of {', '.join(FILTER_MODELS)}")
    sigma = float(sigma_m_s)
    if not np.isfinite(sigma) or sigma < 0.0:
        raise ValueError(f"sigma_m_s = {sigma_m_s!r} must be finite and >= 0")
    L = _positive("length_m", length_m)
    u = _positive("airspeed_m_s", airspeed_m_s)
    fb = _positive("band_limit_hz", band_limit_hz)
    wb = 2 * np.pi * fb
    h = None if sample_period_s is None else _positive("sample_period_s", sample_period_s)
    tau = L / u
    gain = sigma * np.sqrt(L / u)
    if model == "von_karman_campbell":
        return _campbell_generator(sigma, L, u, wb)
    limiter = (np.array([[-wb]]), np.array([wb]), np.array([1.0]), 0.0)
    e = _DRYDEN_SPLIT
    t = VON_KARMAN_CONSTANT * tau if model == "von_karman" else tau
    zero = np.sqrt(8.0 / 3.0) if model == "von_karman" else np.sqrt(3.0)
    # the core: (1 + z t s) / ((1 + (1 - e) t s)(1 + (1 + e) t s)), the double pole split
    af, bf, cf = _filter_states((1.0, zero), (1.0, 2.0, 1.0 - e * e), t)
    chain = _series(limiter if h is None else _zoh_compensator(h), (af, bf, cf, 0.0))
    if model == "von_karman":
        chain = _series(chain, _fractional_block(L, u, h, fb, n_fractional))
    a, bvec, c, d = chain
    c = gain * c
    # w = c x (d = 0: no eta in w); w' = c a x + (c b) eta; w'' = c a^2 x + (c a b) eta. The
    # chain has relative degree 2 behind the limiter, 3 behind the compensator: c b = 0 and,
    # with the compensator, c a b = 0 (up to the round-off of the products)
    rows = np.vstack([c, c @ a, c @ a @ a])
    feed = np.array([0.0, 0.0, float(c @ a @ bvec)])
    size = np.abs(c) @ np.abs(a) @ np.abs(a) @ np.abs(bvec)
    if d != 0.0 or abs(float(c @ bvec)) > 1e-12 * float(np.abs(c) @ np.abs(a) @ np.abs(bvec)):
        raise AssertionError("turbulence_generator: eta feeds w_g or w_g' directly")
    if h is not None:
        if abs(feed[2]) > 1e-9 * size:
            raise AssertionError("turbulence_generator: eta feeds w_g'' behind the compensator")
        feed[2] = 0.0
    return GustGenerator(a=a, noise_input=bvec, rows=rows, name=model, airspeed_m_s=u,
                         noise_feedthrough=feed)


def _campbell_generator(sigma, L, u, wb) -> GustGenerator:
    """Campbell's filter behind the limiter: the construction (and the numbers) of the
    package's 'von_karman' before issue 15. States [zeta, filter states]: zeta' = w_b (eta -
    zeta), the filter driven by zeta."""
    tau = L / u
    af, bf, cf = _filter_states(_CAMPBELL_NUM, _CAMPBELL_DEN, tau)
    gain = sigma * np.sqrt(L / u)
    nf = af.shape[0]
    n = 1 + nf
    a = np.zeros((n, n))
    a[0, 0] = -wb
    a[1:, 1:] = af
    a[1:, 0] = bf
    noise = np.zeros(n)
    noise[0] = wb
    c = np.zeros(n)
    c[1:] = gain * cf
    rows = np.vstack([c, c @ a, c @ a @ a])
    feed = np.array([0.0, 0.0, float(c @ a @ noise)])
    return GustGenerator(a=a, noise_input=noise, rows=rows, name="von_karman_campbell",
                         airspeed_m_s=u, noise_feedthrough=feed)


def _fractional_block(L, u, h, band_limit_hz, n_fractional):
    """(a, b, c, d) of the von Karman fractional factor G: fitted (:func:`_fractional_fit`) so
    that the chain before it (compensator or limiter, core) times G makes the exact von
    Karman spectrum, the hold's sinc^2 included; realised as local sections
    (:func:`_local_sections`).""" 
    tau = L / u
    t = VON_KARMAN_CONSTANT * tau
    x_lo, x_hi, x_top = _fractional_span(tau, h, band_limit_hz)
    n = fractional_poles(L, u, h, band_limit_hz) if n_fractional is None else int(n_fractional)
    if n < 1:
        raise ValueError(f"n_fractional = {n_fractional!r} must be >= 1")
    e = _DRYDEN_SPLIT
    fb = 2 * np.pi * float(band_limit_hz)

    def target(x):
        # what the chain before G makes, in closed form: core (split poles) x compensator or
        # limiter (x the hold's sinc^2), per unit sigma^2 L / U
        om = np.asarray(x, dtype=float) / t
        core = (1 + 8.0 / 3.0 * x ** 2) / ((1 + ((1 - e) * x) ** 2) * (1 + ((1 + e) * x) ** 2))
        front = (1.0 / (1 + (om / fb) ** 2) if h is None
                 else zoh_compensator_power(om, h) * zoh_factor(om, h))
        return np.pi * von_karman_spectrum(om, 1.0, L, u) * u / L / (core * front)
    from threadpoolctl import threadpool_limits

    # one BLAS thread: the fit rounds the same in every process (the node and an offline
    # Simulator build bit-identical filters whatever their thread pools)
    with threadpool_limits(limits=1, user_api="blas"):
        p, _, g0, _, zeros = _fractional_fit(target, x_lo, x_hi, x_top, n)
    return _local_sections(p / t, zeros / t, g0)


def _local_sections(poles, zeros, gain):
    """(a, b, c, d) of gain prod (s - z_j) / prod (s + p_i) (as many zeros as poles, real
    poles ascending) as a cascade of local biproper sections: each zero (a complex pair
    together) beside the nearest unused poles, so that every section's own partial fractions
    are of order one. (One parallel form over all the poles has residues that cancel by
    orders of magnitude; the exact integrator's region switches then leave the pitch off a
    freeplay corner by more than its round-off guard, and it chatters there.)"""
    zs = sorted(zeros, key=lambda z: (abs(z), -z.imag))
    used = np.zeros(poles.size, dtype=bool)
    blocks = []
    k = 0
    while k < len(zs):
        z = zs[k]
        pair = abs(z.imag) > 1e-12 * abs(z) and k + 1 < len(zs)
        take = 2 if pair else 1
        free = np.flatnonzero(~used)
        near = free[np.argsort(np.abs(np.log(poles[free] / abs(z))))[:take]]
        used[near] = True
        pp = np.sort(poles[near])
        if take == 1:
            zr = -float(z.real)                        # (s + zr) / (s + p)
            blocks.append((np.array([[-pp[0]]]), np.array([1.0]), np.array([zr - pp[0]]), 1.0))
        else:
            b1, b0 = -2.0 * float(z.real), float(abs(z)) ** 2   # (s^2 + b1 s + b0) / ((s+p1)(s+p2))
            p1, p2 = pp
            r1 = (p1 * p1 - b1 * p1 + b0) / (p2 - p1)
            r2 = (p2 * p2 - b1 * p2 + b0) / (p1 - p2)
            blocks.append((np.diag([-p1, -p2]), np.ones(2), np.array([r1, r2]), 1.0))
        k += take
    a, b, c, d = blocks[0]
    for blk in blocks[1:]:
        a, b, c, d = _series((a, b, c, d), blk)
    return a, b, gain * c, gain * d


@dataclass(frozen=True)
class OneMinusCosineGust:
    """A discrete 1-cosine gust: gradient distance H [m] (half the gust length), amplitude w0
    [m/s] (the peak), start time t0 [s] (the front reaches the gust reference point)."""

    gradient_m: float
    amplitude_m_s: float
    start_s: float

    def __post_init__(self) -> None:
        _positive("gradient_m", self.gradient_m)
        if not np.isfinite(self.amplitude_m_s):
            raise ValueError(f"amplitude_m_s = {self.amplitude_m_s!r} must be finite")
        if not np.isfinite(self.start_s) or self.start_s < 0:
            raise ValueError(f"start_s = {self.start_s!r} must be finite and >= 0")

    def duration_s(self, airspeed_m_s: float) -> float:
        return 2.0 * self.gradient_m / _positive("airspeed_m_s", airspeed_m_s)

    def velocity(self, t, airspeed_m_s: float) -> np.ndarray:
        """w_g(t) [m/s] at the gust reference point (closed form)."""
        t = np.asarray(t, dtype=float) - self.start_s
        om = np.pi * airspeed_m_s / self.gradient_m
        inside = (t >= 0.0) & (t <= self.duration_s(airspeed_m_s))
        return np.where(inside, 0.5 * self.amplitude_m_s * (1.0 - np.cos(om * t)), 0.0)

    def state_at_start(self) -> np.ndarray:
        """The generator state (3,) at t0: [w0/2, w0/2, 0] (w_g = 0, w_g' = 0)."""
        h = 0.5 * self.amplitude_m_s
        return np.array([h, h, 0.0])


def one_minus_cosine_generator(gust: OneMinusCosineGust, airspeed_m_s: float) -> GustGenerator:
    """States [c, x_c, x_s]: c' = 0, x_c' = -w_c x_s, x_s' = w_c x_c (w_c = pi U / H), so from
    :meth:`OneMinusCosineGust.state_at_start` w_g = c - x_c, w_g' = w_c x_s, w_g'' = w_c^2 x_c.
    The state is set at t0 and zeroed at t0 + 2H/U (the caller's events)."""
    om = np.pi * _positive("airspeed_m_s", airspeed_m_s) / gust.gradient_m
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -om], [0.0, om, 0.0]])
    rows = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, om], [0.0, om * om, 0.0]])
    return GustGenerator(a=a, noise_input=np.zeros(3), rows=rows, name="one_minus_cosine",
                         airspeed_m_s=float(airspeed_m_s))


def noise_stream(seed: int) -> np.random.Generator:
    """The seeded normal stream of a turbulence run (PCG64): draw ``standard_normal(n) /
    sqrt(dt)`` for n samples of unit-intensity white noise held over dt. Drawing a long run
    in blocks gives the same numbers as drawing it at once."""
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed {seed!r} must be a whole number >= 0")
    return np.random.Generator(np.random.PCG64(int(seed)))


def zoh_factor(omega, dt_s: float) -> np.ndarray:
    """sinc^2(omega dt / 2): the time-averaged spectrum of white noise held over dt, per unit of
    the continuous white spectrum."""
    x = 0.5 * np.asarray(omega, dtype=float) * float(dt_s)
    return np.sinc(x / np.pi) ** 2


def discretize(gen: GustGenerator, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold step of a generator: x_{k+1} = phi x_k + gamma eta_k, with
    phi = e^{a dt} and gamma = int_0^dt e^{a s} ds noise_input (Van Loan's block exponential)."""
    import scipy.linalg

    dt = _positive("dt_s", dt_s)
    n = gen.n_states
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = gen.a * dt
    big[:n, n] = gen.noise_input * dt
    e = scipy.linalg.expm(big)
    return e[:n, :n], e[:n, n]


def gust_velocity_samples(gen: GustGenerator, eta: np.ndarray, dt_s: float) -> np.ndarray:
    """w_g at t_k = k dt (k = 0 .. n-1) from rest, for ZOH noise eta (n,): the generator alone
    (a check of the model and its spectrum; the simulator carries the same states in the full
    aeroelastic system).

    In the eigenvector coordinates of the exact step (x_{k+1} = phi x_k + gamma eta_k, phi =
    V diag(lam) V^-1): one first-order recursion per eigenvalue (scipy.signal.lfilter), w_k =
    Re(rows[0] V q_k). (A transfer-function form of a filter whose poles span decades loses
    its accuracy in the polynomial coefficients.)"""
    import scipy.signal

    phi, gamma = discretize(gen, dt_s)
    lam, v = np.linalg.eig(phi)
    b = np.linalg.solve(v, gamma.astype(complex))
    cv = gen.rows[0] @ v
    e = np.asarray(eta, dtype=float)
    w = np.zeros(e.size)
    for lk, bk, ck in zip(lam, b, cv):
        if lk.imag < 0.0:           # its conjugate's term carries it (twice the real part)
            continue
        q = scipy.signal.lfilter([0.0, 1.0], [1.0, -lk], bk * e)
        w += (ck * q).real * (2.0 if lk.imag > 0.0 else 1.0)
    return w
