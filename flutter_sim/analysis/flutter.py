"""Linear flutter of the fin: V-g (k-method), p-k with mode tracking, state-space eigenvalues.

The linear system is the basic case of Lee & Kim (1995): generalized mass GM (N, N) and the
linear stiffness K = GK0 + k_alpha p p^T (GK0 = ``basis.generalized_stiffness`` WITHOUT the
hinge spring, p = ``basis.pitch_row``, Eqs. 11-14 with f(alpha) = k_alpha alpha), loaded by the
generalized aerodynamic forces F = q Q(k) xi (Eq. 7), q = rho U^2 / 2, k = omega b / U, time
dependence e^{i omega t}.

* V-g (the paper's Table 2 "V-g"): with artificial structural damping K (1 + i g) and harmonic
  motion, (-omega^2 GM + K (1 + i g) - q Q(k)) xi = 0 and q = rho omega^2 b^2 / (2 k^2) give the
  eigenproblem K^-1 (GM + rho b^2 / (2 k^2) Q(k)) xi = lambda xi, lambda = (1 + i g) / omega^2.
  Q(k) is interpolated between the tabulated k_j by a cubic spline on a fine k grid; branches are
  tracked by eigenvector correlation; flutter is the lowest speed U = omega b / k where a
  branch's g crosses the structural damping g_s = 2 zeta from below.
* p-k (Hassig's form): Q(k) = Q_R + i Q_I enters as (s^2 GM + s (GC - q (b/U) Q_I / k) + K - q Q_R)
  xi = 0, real matrices; each mode's k is iterated to k = Im(s) b / U at every airspeed; flutter is
  where a mode's damping g = 2 Re(s) / Im(s) crosses zero from below. At the flutter point
  (Re s = 0) p-k and V-g solve the same equation, so their speeds agree to the k-interpolation.
* modes at one condition (``aeroelastic_modes``, ``ground_truth``): the poles of the same
  state space at one (U, rho, zeta), both with the hinge spring (outside the freeplay gap) and
  with k_alpha = 0 (inside it), each aeroelastic mode as frequency |Im s| / 2 pi [Hz] and
  damping ratio zeta = -Re s / |s|; the aerodynamic lag roots are left out.
* eig: the Roger state space of Eq. (18) (``flutter_sim.dynamics.statespace``) with the hinge
  spring closed in linearly; flutter is the first airspeed with a pole in the right half plane,
  found on a grid and refined by bisection (to 0.01 m/s by default). The Roger fit is what the
  time simulation integrates, so this is the linear stability the simulator sees (Table 2
  "Time (direct/FM/nominal)").

Units: SI; speeds [m/s], frequencies [Hz] in results (omega [rad/s] inside), b [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.linalg
import scipy.optimize

__all__ = [
    "FlutterResult",
    "linear_stiffness",
    "AeroInterpolant",
    "vg_flutter",
    "pk_flutter",
    "state_space_flutter",
    "linear_flutter",
    "matched_flutter",
    "MatchedFlutter",
    "METHODS",
    "AeroelasticMode",
    "aeroelastic_modes",
    "GroundTruth",
    "ground_truth",
]

METHODS = ("vg", "pk", "eig")
SEA_LEVEL_DENSITY = 1.225


@dataclass(frozen=True)
class FlutterResult:
    """A linear flutter point and the curves behind it.

    speed_m_s, frequency_hz, reduced_frequency (k = omega b / U): NaN when no flutter was found
    in the range searched. mode: index (0-based, into the curves' columns) of the branch/mode
    that goes unstable (vg, pk), of the unstable pole in the sorted pole list (eig); -1 for
    none. to_dict() reports it counted from 1 ("mode": 1 = the first branch; 0 = none).
    curves (for plots/flutter.py):
      vg:  reduced_frequency (nk,), airspeed_m_s (nk, N), damping_g (nk, N), frequency_hz (nk, N)
      pk:  airspeed_m_s (nU,), damping_g (nU, N), frequency_hz (nU, N), reduced_frequency (nU, N)
      eig: airspeed_m_s (nU,), poles (nU, n_states) complex [1/s], max_real_1_s (nU,)
    """

    method: str
    speed_m_s: float
    frequency_hz: float
    reduced_frequency: float
    mode: int
    air_density_kg_m3: float
    curves: dict = field(default_factory=dict, repr=False)

    @property
    def found(self) -> bool:
        return math.isfinite(self.speed_m_s)

    def to_dict(self) -> dict:
        """Plain JSON-able summary (no curves)."""
        return {"method": self.method, "speed_m_s": _num(self.speed_m_s),
                "frequency_hz": _num(self.frequency_hz),
                "reduced_frequency": _num(self.reduced_frequency), "mode": int(self.mode) + 1,
                "air_density_kg_m3": float(self.air_density_kg_m3)}


def _num(v: float) -> float | None:
    """A JSON number, None for NaN/inf."""
    return float(v) if math.isfinite(v) else None


_NONE = dict(speed_m_s=float("nan"), frequency_hz=float("nan"), reduced_frequency=float("nan"),
             mode=-1)


def linear_stiffness(basis) -> np.ndarray:
    """K = GK0 + k_alpha p p^T (N, N) [N m per unit modal coordinate] of a ModalBasis."""
    p = np.asarray(basis.pitch_row, dtype=float).reshape(-1)
    return np.asarray(basis.generalized_stiffness, dtype=float) + float(basis.k_alpha) * np.outer(p, p)


def _check_density(rho: float) -> float:
    rho = float(rho)
    if not (math.isfinite(rho) and rho > 0.0):
        raise ValueError(f"air density {rho!r} kg/m^3 must be finite and > 0")
    return rho


def _check_square(name: str, a, n: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or (n is not None and a.shape[0] != n):
        raise ValueError(f"{name} has shape {a.shape}; expected square ({n or 'N'}, {n or 'N'})")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite entries")
    return a


class AeroInterpolant:
    """Q(k) between tabulated reduced frequencies: cubic splines of the real and imaginary
    parts of every entry. reduced_frequencies (nk,) strictly increasing >= 0, matrices (nk, N, N)."""

    def __init__(self, reduced_frequencies, matrices):
        k = np.asarray(reduced_frequencies, dtype=float).reshape(-1)
        q = np.asarray(matrices, dtype=complex)
        if q.ndim != 3 or q.shape[0] != k.size or q.shape[1] != q.shape[2]:
            raise ValueError(f"aerodynamic matrices have shape {q.shape}; expected ({k.size}, N, N)")
        if k.size < 4:
            raise ValueError(f"need at least 4 tabulated reduced frequencies, got {k.size}")
        if np.any(k < 0.0) or np.any(np.diff(k) <= 0.0) or not np.all(np.isfinite(k)):
            raise ValueError(f"reduced frequencies {k.tolist()!r} must be >= 0 and strictly increasing")
        if not np.all(np.isfinite(q)):
            raise ValueError("aerodynamic matrices have non-finite entries")
        self.k = k
        self.k_min_positive = float(k[k > 0.0][0]) if np.any(k > 0.0) else float("nan")
        self.k_max = float(k[-1])
        self._re = scipy.interpolate.CubicSpline(k, q.real, axis=0)
        self._im = scipy.interpolate.CubicSpline(k, q.imag, axis=0)

    @property
    def n(self) -> int:
        return int(self._re.c.shape[-1])

    def __call__(self, k) -> np.ndarray:
        """Q at k (scalar -> (N, N), array -> (nk, N, N)) complex."""
        return self._re(k) + 1j * self._im(k)

    def imag_over_k(self, k: float) -> np.ndarray:
        """Q_I(k) / k (N, N); the k -> 0 limit is dQ_I/dk (Q_I(0) = 0 for a steady Q(0))."""
        if k < 1e-6:
            return self._im(0.0, 1)
        return self._im(k) / k


def _mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a_i^H b_j|^2 / (|a_i|^2 |b_j|^2) for column sets a (n, p), b (n, q) -> (p, q)."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / np.where(den > 0.0, den, 1.0)


def _match(prev_vec: np.ndarray, prev_w: np.ndarray, vec: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Permutation perm so that new column perm[i] continues old branch i (eigenvector
    correlation, frequency proximity as the tie-break)."""
    cost = 1.0 - _mac(prev_vec, vec)
    scale = np.where(np.isfinite(prev_w) & (prev_w > 0), prev_w, 1.0)[:, None]
    dw = np.abs(prev_w[:, None] - w[None, :]) / scale
    cost = cost + 0.1 * np.where(np.isfinite(dw), dw, 10.0)
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    perm = np.empty(prev_vec.shape[1], dtype=int)
    perm[rows] = cols
    return perm


# --------------------------------------------------------------------------- V-g

def _vg_eig(k: float, lu, mass: np.ndarray, aero: AeroInterpolant, rho: float, b: float):
    a = mass + (rho * b * b / (2.0 * k * k)) * aero(k)
    lam, vec = scipy.linalg.eig(scipy.linalg.lu_solve(lu, a))
    with np.errstate(invalid="ignore", divide="ignore"):
        omega = np.where(lam.real > 0.0, 1.0 / np.sqrt(np.abs(lam.real)), np.nan)
        g = np.where(lam.real > 0.0, lam.imag / lam.real, np.nan)
    return omega, g, vec


def vg_flutter(mass, stiffness, reduced_frequencies, matrices, half_chord_m: float,
               air_density_kg_m3: float = SEA_LEVEL_DENSITY, structural_damping_g: float = 0.0,
               n_k: int = 600, k_range: tuple[float, float] | None = None) -> FlutterResult:
    """V-g (k-method) flutter point. mass, stiffness (N, N) (stiffness WITH the hinge spring);
    reduced_frequencies (nk,), matrices (nk, N, N) complex with F = q Q(k) xi; half_chord_m b [m].

    The fine grid holds n_k reduced frequencies, geometric from the largest tabulated k down to
    the smallest positive one (or k_range = (k_lo, k_hi)), i.e. increasing airspeed.
    """
    m = _check_square("generalized mass", mass)
    kk = _check_square("stiffness", stiffness, m.shape[0])
    rho = _check_density(air_density_kg_m3)
    b = float(half_chord_m)
    if not (math.isfinite(b) and b > 0.0):
        raise ValueError(f"half_chord_m {half_chord_m!r} must be > 0")
    if n_k < 10:
        raise ValueError(f"n_k = {n_k!r} must be >= 10")
    aero = AeroInterpolant(reduced_frequencies, matrices)
    if aero.n != m.shape[0]:
        raise ValueError(f"aerodynamic matrices are {aero.n}x{aero.n}, the structure has {m.shape[0]} modes")
    lo, hi = k_range if k_range is not None else (aero.k_min_positive, aero.k_max)
    if not (0.0 < lo < hi):
        raise ValueError(f"k_range {(lo, hi)!r} must satisfy 0 < k_lo < k_hi")
    ks = np.geomspace(hi, lo, n_k)
    try:
        lu = scipy.linalg.lu_factor(kk)
    except (ValueError, np.linalg.LinAlgError) as exc:  # pragma: no cover - singular K
        raise ValueError(f"linear stiffness is singular: {exc}") from exc
    n = m.shape[0]
    omega = np.empty((n_k, n))
    g = np.empty((n_k, n))
    vecs = []
    prev = None
    for i, k in enumerate(ks):
        w, gi, v = _vg_eig(k, lu, m, aero, rho, b)
        if prev is None:
            order = np.argsort(np.where(np.isfinite(w), w, np.inf))
        else:
            order = _match(prev[0], prev[1], v, w)
        w, gi, v = w[order], gi[order], v[:, order]
        omega[i], g[i] = w, gi
        vecs.append(v)
        prev = (v, w)
    speed = omega * b / ks[:, None]
    gs = float(structural_damping_g)
    curves = dict(reduced_frequency=ks, airspeed_m_s=speed, damping_g=g,
                  frequency_hz=omega / (2 * np.pi))

    best = None
    for j in range(n):
        d = g[:, j] - gs
        ok = np.isfinite(d[:-1]) & np.isfinite(d[1:])
        idx = np.nonzero(ok & (d[:-1] < 0.0) & (d[1:] >= 0.0))[0]
        for i in idx:
            # refine on k between the bracketing grid points, following the branch by its vector
            ref = vecs[i][:, [j]]

            def f(k, ref=ref):
                w, gi, v = _vg_eig(k, lu, m, aero, rho, b)
                c = int(np.argmax(_mac(ref, v)[0]))
                return gi[c] - gs, w[c]
            try:
                k_f = scipy.optimize.brentq(lambda k: f(k)[0], ks[i + 1], ks[i], xtol=1e-10)
                w_f = f(k_f)[1]
            except ValueError:
                t = d[i] / (d[i] - d[i + 1])
                k_f = ks[i] + t * (ks[i + 1] - ks[i])
                w_f = omega[i, j] + t * (omega[i + 1, j] - omega[i, j])
            u_f = w_f * b / k_f
            if best is None or u_f < best[0]:
                best = (u_f, w_f, k_f, j)
            break  # first crossing of this branch (in k order, which is speed order along it)
    if best is None:
        return FlutterResult("vg", air_density_kg_m3=rho, curves=curves, **_NONE)
    u_f, w_f, k_f, j = best
    return FlutterResult("vg", float(u_f), float(w_f / (2 * np.pi)), float(k_f), int(j), rho, curves)


# --------------------------------------------------------------------------- p-k

def _pk_matrix(u: float, k: float, m_inv: np.ndarray, kk: np.ndarray, cc: np.ndarray,
               aero: AeroInterpolant, rho: float, b: float) -> np.ndarray:
    q = 0.5 * rho * u * u
    qk = aero(k)
    n = kk.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -m_inv @ (kk - q * qk.real)
    a[n:, n:] = -m_inv @ (cc - q * (b / u) * aero.imag_over_k(k))
    return a


def _pk_solve_mode(u, k0, ref_vec, m_inv, kk, cc, aero, rho, b, tol=1e-9, max_iter=60):
    """Iterate one mode's k at airspeed u: returns (s, k, displacement eigenvector)."""
    k = max(k0, 0.0)
    s_best = None
    for _ in range(max_iter):
        lam, vec = scipy.linalg.eig(_pk_matrix(u, k, m_inv, kk, cc, aero, rho, b))
        n = kk.shape[0]
        up = lam.imag >= 0.0
        cand = np.nonzero(up)[0]
        if cand.size == 0:
            cand = np.arange(lam.size)
        disp = vec[:n, cand]
        c = cand[int(np.argmax(_mac(ref_vec, disp)[0] - 1e-3 * np.abs(lam[cand].imag * b / u - k)))]
        s_best, v_best = lam[c], vec[:n, c]
        k_new = abs(s_best.imag) * b / u
        if abs(k_new - k) <= tol * max(1.0, k):
            k = k_new
            break
        k = k_new
    return s_best, k, v_best


def _default_airspeeds(mass, kk, b, n=200):
    w2 = np.sort(np.abs(scipy.linalg.eigvals(kk, mass).real))
    w = np.sqrt(w2)
    w_ref = w[1] if w.size > 1 else w[0]
    u_max = 6.0 * b * w_ref
    return np.linspace(u_max / n, u_max, n)


def pk_flutter(mass, stiffness, reduced_frequencies, matrices, half_chord_m: float,
               air_density_kg_m3: float = SEA_LEVEL_DENSITY, damping=None,
               airspeeds=None, speed_tolerance_m_s: float = 1e-3) -> FlutterResult:
    """p-k flutter point with mode tracking (Hassig's real form of Q(k)).

    mass, stiffness (N, N) (stiffness WITH the hinge spring), damping GC (N, N) or None;
    reduced_frequencies (nk,), matrices (nk, N, N) complex, F = q Q(k) xi; b [m].
    airspeeds: increasing grid [m/s] (default: 200 speeds up to 6 b omega_2). Each mode starts
    from its in-vacuo frequency at the first speed and is followed by eigenvector correlation;
    the crossing is refined by Brent's method on the mode's damping to speed_tolerance_m_s.
    """
    m = _check_square("generalized mass", mass)
    n = m.shape[0]
    kk = _check_square("stiffness", stiffness, n)
    cc = np.zeros((n, n)) if damping is None else _check_square("damping", damping, n)
    rho = _check_density(air_density_kg_m3)
    b = float(half_chord_m)
    if not (math.isfinite(b) and b > 0.0):
        raise ValueError(f"half_chord_m {half_chord_m!r} must be > 0")
    aero = AeroInterpolant(reduced_frequencies, matrices)
    if aero.n != n:
        raise ValueError(f"aerodynamic matrices are {aero.n}x{aero.n}, the structure has {n} modes")
    us = _default_airspeeds(m, kk, b) if airspeeds is None else np.asarray(airspeeds, dtype=float)
    if us.ndim != 1 or us.size < 2 or np.any(us <= 0.0) or np.any(np.diff(us) <= 0.0):
        raise ValueError("airspeeds must be a strictly increasing 1-D grid of positive speeds")
    m_inv = np.linalg.inv(m)
    w2, phi = scipy.linalg.eig(kk, m)
    order = np.argsort(np.abs(w2.real))
    w0 = np.sqrt(np.abs(w2.real[order]))
    phi = phi[:, order]

    nu = us.size
    g = np.full((nu, n), np.nan)
    f_hz = np.full((nu, n), np.nan)
    k_out = np.full((nu, n), np.nan)
    state = [(w0[j] * b / us[0], phi[:, [j]].astype(complex)) for j in range(n)]
    history = []
    for i, u in enumerate(us):
        row = []
        for j in range(n):
            k0, ref = state[j]
            s, k, v = _pk_solve_mode(u, k0, ref, m_inv, kk, cc, aero, rho, b)
            om = abs(s.imag)
            g[i, j] = 2.0 * s.real / om if om > 0 else (np.inf if s.real > 0 else -np.inf)
            f_hz[i, j] = om / (2 * np.pi)
            k_out[i, j] = k
            state[j] = (k, v[:, None])
            row.append((k, v[:, None]))
        history.append(row)
    curves = dict(airspeed_m_s=us, damping_g=g, frequency_hz=f_hz, reduced_frequency=k_out)

    best = None
    for j in range(n):
        d = g[:, j]
        ok = np.isfinite(d[:-1]) & np.isfinite(d[1:])
        idx = np.nonzero(ok & (d[:-1] < 0.0) & (d[1:] >= 0.0))[0]
        if idx.size == 0:
            continue
        i = int(idx[0])
        k0, ref = history[i][j]

        def damp(u, k0=k0, ref=ref):
            s, k, _ = _pk_solve_mode(u, k0, ref, m_inv, kk, cc, aero, rho, b)
            return s.real, s, k
        try:
            u_f = scipy.optimize.brentq(lambda u: damp(u)[0], us[i], us[i + 1],
                                        xtol=speed_tolerance_m_s)
        except ValueError:
            t = d[i] / (d[i] - d[i + 1])
            u_f = us[i] + t * (us[i + 1] - us[i])
        _, s, k = damp(u_f)
        if best is None or u_f < best[0]:
            best = (u_f, abs(s.imag), k, j)
    if best is None:
        return FlutterResult("pk", air_density_kg_m3=rho, curves=curves, **_NONE)
    u_f, om, k, j = best
    return FlutterResult("pk", float(u_f), float(om / (2 * np.pi)), float(k), int(j), rho, curves)


# --------------------------------------------------------------------------- state space

def _linear_poles(model, u: float, rho: float, damping_ratio):
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    ss = aeroelastic_state_space(model, u, rho, damping_ratio)
    a = linearized_matrix(ss, float(model.basis.k_alpha))
    return np.linalg.eigvals(a)


def _unstable(poles: np.ndarray) -> tuple[float, int]:
    """Largest real part [1/s] and its pole index; real parts within round-off of 0 count as 0."""
    i = int(np.argmax(poles.real))
    noise = 1e-10 * float(np.max(np.abs(poles)))
    re = float(poles.real[i])
    return (re if abs(re) > noise else 0.0), i


def state_space_flutter(model, air_density_kg_m3: float = SEA_LEVEL_DENSITY, airspeeds=None,
                        speed_tolerance_m_s: float = 0.01, damping_ratio: float | None = None
                        ) -> FlutterResult:
    """First airspeed with a right-half-plane pole of the linear Eq. (18) state space
    (hinge spring closed in: a - k_alpha hinge_input pitch_output^T), by a grid scan and
    bisection to speed_tolerance_m_s. model: an AeroelasticModel (basis, rfa). The frequency is
    |Im| of that pole; a real pole (static divergence) gives frequency 0.
    airspeeds default: 200 speeds up to 6 b omega_2 (b from the Roger fit).
    """
    rho = _check_density(air_density_kg_m3)
    if not (math.isfinite(speed_tolerance_m_s) and speed_tolerance_m_s > 0.0):
        raise ValueError(f"speed_tolerance_m_s = {speed_tolerance_m_s!r} must be > 0")
    b = float(model.rfa.reference_half_chord_m)
    if airspeeds is None:
        us = _default_airspeeds(np.asarray(model.basis.generalized_mass, dtype=float),
                                linear_stiffness(model.basis), b)
    else:
        us = np.asarray(airspeeds, dtype=float)
    if us.ndim != 1 or us.size < 2 or np.any(us <= 0.0) or np.any(np.diff(us) <= 0.0):
        raise ValueError("airspeeds must be a strictly increasing 1-D grid of positive speeds")
    poles = []
    max_re = np.empty(us.size)
    for i, u in enumerate(us):
        p = _linear_poles(model, u, rho, damping_ratio)
        poles.append(np.sort_complex(p))
        max_re[i] = _unstable(p)[0]
    curves = dict(airspeed_m_s=us, poles=np.array(poles), max_real_1_s=max_re)
    idx = np.nonzero(max_re > 0.0)[0]
    if idx.size == 0:
        return FlutterResult("eig", air_density_kg_m3=rho, curves=curves, **_NONE)
    i = int(idx[0])
    if i == 0:
        # unstable at the first speed already: report it, the range did not bracket the onset
        lo = hi = float(us[0])
    else:
        lo, hi = float(us[i - 1]), float(us[i])
        while hi - lo > speed_tolerance_m_s:
            mid = 0.5 * (lo + hi)
            if _unstable(_linear_poles(model, mid, rho, damping_ratio))[0] > 0.0:
                hi = mid
            else:
                lo = mid
    p = np.sort_complex(_linear_poles(model, hi, rho, damping_ratio))
    _, j = _unstable(p)
    om = abs(float(p[j].imag))
    return FlutterResult("eig", hi, om / (2 * np.pi), om * b / hi, j, rho, curves)


# --------------------------------------------------------------------------- model level

def linear_flutter(model, method: str = "vg", air_density_kg_m3: float = SEA_LEVEL_DENSITY,
                   gaf=None, airspeeds=None, **options) -> FlutterResult:
    """Flutter point of an AeroelasticModel (or anything with .basis, .rfa, .gaf) by method
    'vg' | 'pk' | 'eig'. gaf: GeneralizedAerodynamicForces (default model.gaf; needed by vg and
    pk). Structural damping: model.modal_damping_ratio zeta -> g_s = 2 zeta (vg), GC (pk, eig).
    options go to vg_flutter / pk_flutter / state_space_flutter.
    """
    if method not in METHODS:
        raise ValueError(f"flutter method {method!r} is not one of {', '.join(METHODS)}")
    if method == "eig":
        return state_space_flutter(model, air_density_kg_m3, airspeeds=airspeeds, **options)
    gaf = gaf if gaf is not None else getattr(model, "gaf", None)
    if gaf is None:
        raise ValueError(f"method {method!r} needs the tabulated aerodynamic forces (model.gaf is None)")
    basis = model.basis
    zeta = float(getattr(model, "modal_damping_ratio", 0.0) or 0.0)
    mass = np.asarray(basis.generalized_mass, dtype=float)
    kk = linear_stiffness(basis)
    k, q, b = gaf.reduced_frequencies, gaf.matrices, gaf.reference_half_chord_m
    if method == "vg":
        return vg_flutter(mass, kk, k, q, b, air_density_kg_m3, structural_damping_g=2.0 * zeta,
                          **options)
    cc = None
    if zeta > 0.0:
        from flutter_sim.dynamics.statespace import damping_matrix

        cc = damping_matrix(mass, basis.generalized_stiffness, basis.pitch_row, basis.k_alpha, zeta)
    return pk_flutter(mass, kk, k, q, b, air_density_kg_m3, damping=cc, airspeeds=airspeeds, **options)


# --------------------------------------------------------------------------- matched Mach

@dataclass(frozen=True)
class MatchedFlutter:
    """The flutter point at the Mach number of its own airspeed, M = U_f / a.

    result: the FlutterResult at that Mach number; mach: M; iterations: fixed-point steps;
    history: (U [m/s], M) per step, starting from the model's own Mach number.
    """

    result: FlutterResult
    mach: float
    speed_of_sound_m_s: float
    iterations: int
    history: tuple

    def to_dict(self) -> dict:
        out = self.result.to_dict()
        out.update(mach=float(self.mach), speed_of_sound_m_s=float(self.speed_of_sound_m_s),
                   iterations=int(self.iterations),
                   history=[[float(u), float(m)] for u, m in self.history])
        return out


def matched_flutter(model, method: str = "pk", air_density_kg_m3: float = SEA_LEVEL_DENSITY,
                    speed_of_sound_m_s: float | None = None, speed_tolerance_m_s: float = 0.01,
                    max_iterations: int = 30, **options) -> MatchedFlutter:
    """Iterate U_{n+1} = U_f(M_n), M_n = U_n / a to the matched flutter point.

    model: an AeroelasticModel with Mach tables (model.at_mach; aero.mach: matched).
    a: speed_of_sound_m_s (default the model's). The map is a contraction here (U_f changes by
    a few % over M = 0 .. 0.4, so dU_f/dU = (dU_f/dM) / a << 1): a few steps to 0.01 m/s.
    options go to linear_flutter (airspeeds, ...).
    """
    a = model.speed_of_sound_m_s if speed_of_sound_m_s is None else float(speed_of_sound_m_s)
    if a is None or not (math.isfinite(a) and a > 0.0):
        raise ValueError(f"matched flutter needs a speed of sound > 0 m/s, got {a!r}")
    mach = float(model.mach)
    history = []
    u_prev = math.nan
    for it in range(1, int(max_iterations) + 1):
        m_model = model.at_mach(mach)
        r = linear_flutter(m_model, method, air_density_kg_m3, gaf=m_model.gaf, **options)
        history.append((r.speed_m_s, mach))
        if not r.found:
            raise ValueError(f"no {method} flutter found at M = {mach:.4f} in the speeds searched")
        if abs(r.speed_m_s - u_prev) <= speed_tolerance_m_s:
            return MatchedFlutter(r, mach, a, it, tuple(history))
        u_prev = r.speed_m_s
        mach = r.speed_m_s / a
    raise ValueError(f"matched flutter did not converge in {max_iterations} steps: {history!r}")
# --------------------------------------------------------------------------- modes at one condition

#: a pole within this fraction of |s| of a lag rate -p_m is an aerodynamic lag root, not a mode
_LAG_ROOT_DISTANCE = 0.5


@dataclass(frozen=True)
class AeroelasticMode:
    """One aeroelastic mode at a condition: frequency |Im s| / 2 pi [Hz], damping ratio
    zeta = -Re s / |s| (> 0 decaying, < 0 growing; a real pole has frequency 0 and zeta = -+1),
    and the pole s = sigma + i omega itself [1/s]."""

    frequency_hz: float
    damping_ratio: float
    pole_real_1_s: float
    pole_imag_rad_s: float

    def to_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "pole_real_1_s": self.pole_real_1_s, "pole_imag_rad_s": self.pole_imag_rad_s}


def _structural_poles(poles: np.ndarray, lag_rates: np.ndarray, n_modes: int) -> list[complex]:
    """The N aeroelastic poles among the (2 + M) N of Eq. (18), one per mode (Im >= 0).

    Lag roots sit near -p_m (each lag state obeys z_m' = xi - p_m z_m); a structural pole lies at
    least |s| away from every -p_m when lightly damped. A real pair (the free-hinge pitch mode
    inside the gap: statically unstable, s = +-c U) counts as one mode, represented by its
    larger real part (the one that decides stability)."""
    p = poles[poles.imag >= -1e-9 * np.max(np.abs(poles))]
    mag = np.maximum(np.abs(p), 1e-300)
    if lag_rates.size:
        dist = np.min(np.abs(p[:, None] + lag_rates[None, :]), axis=1) / mag
    else:
        dist = np.full(p.size, np.inf)
    cand = p[dist > _LAG_ROOT_DISTANCE]
    cplx = sorted((s for s in cand if abs(s.imag) > 1e-9 * abs(s)), key=lambda s: s.imag)
    real = sorted((complex(s.real, 0.0) for s in cand if abs(s.imag) <= 1e-9 * abs(s)),
                  key=lambda s: -s.real)
    modes = list(cplx)
    while real and len(modes) < n_modes:
        modes.append(real.pop(0))
        # its partner (the other root of the same mode) is the next real one of the pair
        if real and len(modes) + len(real) > n_modes:
            real.pop(0)
    if len(modes) < n_modes:  # heavily damped: fill from the least lag-like of what is left
        rest = p[np.argsort(-dist)]
        for s in rest:
            if len(modes) >= n_modes:
                break
            if not any(abs(s - q) < 1e-9 * max(abs(s), 1.0) for q in modes):
                modes.append(complex(s))
    return sorted(modes[:n_modes], key=lambda s: (abs(s.imag), -s.real))


def aeroelastic_modes(model, airspeed_m_s: float, air_density_kg_m3: float = SEA_LEVEL_DENSITY,
                      damping_ratio: float | None = None,
                      k_alpha: float | None = None) -> tuple[AeroelasticMode, ...]:
    """The N linear aeroelastic modes of an AeroelasticModel at one condition, lowest frequency
    first: poles of Eq. (18) with the linear hinge k (default the model's k_alpha; 0 is the fin
    inside its freeplay gap) closed in, a - k hinge_input pitch_output^T, lag roots left out.

    airspeed_m_s U >= 0 [m/s], air_density_kg_m3 rho >= 0, damping_ratio zeta (None: the
    model's). Frequencies [Hz], damping ratios zeta = -Re s / |s|."""
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    ss = aeroelastic_state_space(model, airspeed_m_s, air_density_kg_m3, damping_ratio)
    k = float(model.basis.k_alpha) if k_alpha is None else float(k_alpha)
    if not math.isfinite(k) or k < 0.0:
        raise ValueError(f"k_alpha {k_alpha!r} N m/rad must be finite and >= 0")
    poles = np.linalg.eigvals(linearized_matrix(ss, k))
    out = []
    for s in _structural_poles(poles, np.asarray(ss.lag_rates_1_s, dtype=float), ss.n_modes):
        mag = abs(s)
        zeta = -s.real / mag if mag > 0.0 else 0.0
        out.append(AeroelasticMode(float(abs(s.imag) / (2 * np.pi)), float(zeta), float(s.real),
                                   float(abs(s.imag))))
    return tuple(out)


@dataclass(frozen=True)
class GroundTruth:
    """What a flutter monitor should find at one condition (the linear truth).

    modes_gap_closed: modes with the hinge spring k_alpha (the fin outside its freeplay gap);
    modes_gap_open: modes with k_alpha = 0 (inside the gap); both lowest frequency first.
    flutter_mode: index (0-based, for modes_gap_closed[...]) of the mode that flutters: the one
    nearest in frequency to the flutter frequency (the least damped one when there is no
    flutter point); flutter_mode_number is the same mode counted from 1, as every output
    (to_dict, key_values, the CLI, the node's ground_truth topic) and the config's
    reference_mode count it.
    flutter_speed_m_s, flutter_frequency_hz: the linear flutter point (state-space poles, the
    model the simulator integrates) at this density and damping; NaN when none below the scan.
    margin_m_s = U_f - U (> 0: below flutter)."""

    airspeed_m_s: float
    air_density_kg_m3: float
    damping_ratio: float
    modes_gap_closed: tuple
    modes_gap_open: tuple
    flutter_speed_m_s: float
    flutter_frequency_hz: float

    @property
    def margin_m_s(self) -> float:
        return self.flutter_speed_m_s - self.airspeed_m_s

    @property
    def flutter_mode(self) -> int:
        if math.isfinite(self.flutter_frequency_hz):
            return int(np.argmin([abs(m.frequency_hz - self.flutter_frequency_hz)
                                  for m in self.modes_gap_closed]))
        return int(np.argmin([m.damping_ratio for m in self.modes_gap_closed]))

    @property
    def flutter_mode_number(self) -> int:
        """The flutter mode counted from 1 (mode 1 = the lowest frequency)."""
        return self.flutter_mode + 1

    def to_dict(self) -> dict:
        """JSON-ready; flutter_mode counts from 1 (as config reference_mode and the modes'
        numbers in key_values)."""
        return {"airspeed_m_s": self.airspeed_m_s, "air_density_kg_m3": self.air_density_kg_m3,
                "damping_ratio": self.damping_ratio,
                "flutter_speed_m_s": _num(self.flutter_speed_m_s),
                "flutter_frequency_hz": _num(self.flutter_frequency_hz),
                "margin_m_s": _num(self.margin_m_s), "flutter_mode": self.flutter_mode_number,
                "modes_gap_closed": [m.to_dict() for m in self.modes_gap_closed],
                "modes_gap_open": [m.to_dict() for m in self.modes_gap_open]}

    def key_values(self) -> list[tuple[str, float]]:
        """Flat labelled numbers (the ROS topic's diagnostic_msgs key/values): airspeed_m_s,
        ..., flutter_speed_m_s, flutter_frequency_hz, margin_m_s, flutter_mode, then per mode
        i = 1..N gap_closed/mode_<i>/frequency_hz, .../damping_ratio, .../pole_real_1_s and
        the same under gap_open/mode_<i>/ (flutter_mode counts from 1 here)."""
        d = self.to_dict()
        out = [(k, d[k]) for k in ("airspeed_m_s", "air_density_kg_m3", "damping_ratio",
                                   "flutter_speed_m_s", "flutter_frequency_hz", "margin_m_s")]
        out.append(("flutter_mode", float(self.flutter_mode_number)))
        for label, modes in (("gap_closed", self.modes_gap_closed), ("gap_open", self.modes_gap_open)):
            for i, m in enumerate(modes, start=1):
                out.append((f"{label}/mode_{i}/frequency_hz", m.frequency_hz))
                out.append((f"{label}/mode_{i}/damping_ratio", m.damping_ratio))
                out.append((f"{label}/mode_{i}/pole_real_1_s", m.pole_real_1_s))
        return [(k, float("nan") if v is None else float(v)) for k, v in out]


def ground_truth(model, airspeed_m_s: float, air_density_kg_m3: float = SEA_LEVEL_DENSITY,
                 damping_ratio: float | None = None, flutter: FlutterResult | None = None,
                 airspeeds=None) -> GroundTruth:
    """The linear truth at one condition: modes outside and inside the gap and the flutter
    point. flutter: a state_space_flutter result for the same density and damping (a caller
    that changes only the airspeed passes it on; None: computed here, on ``airspeeds``)."""
    zeta = float(model.modal_damping_ratio if damping_ratio is None else damping_ratio)
    if flutter is None:
        flutter = state_space_flutter(model, air_density_kg_m3, airspeeds=airspeeds,
                                      damping_ratio=zeta)
    if (abs(flutter.air_density_kg_m3 - air_density_kg_m3) > 1e-12 * max(air_density_kg_m3, 1.0)
            or flutter.method != "eig"):
        raise ValueError(f"flutter result ({flutter.method}, rho {flutter.air_density_kg_m3}) does "
                         f"not belong to rho {air_density_kg_m3} kg/m^3 state-space poles")
    closed = aeroelastic_modes(model, airspeed_m_s, air_density_kg_m3, zeta)
    opened = aeroelastic_modes(model, airspeed_m_s, air_density_kg_m3, zeta, k_alpha=0.0)
    return GroundTruth(float(airspeed_m_s), float(air_density_kg_m3), zeta, closed, opened,
                       float(flutter.speed_m_s), float(flutter.frequency_hz))
