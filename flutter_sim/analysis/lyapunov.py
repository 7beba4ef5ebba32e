"""Lyapunov exponents of the piecewise-linear aeroelastic system, from its exact tangent map.

The freeplay system of Eq. (18) is linear in each region r of the hinge law,
x' = A_r x + c_r with A_r = a - k_r b p^T, c_r = -f0_r b. Its tangent dynamics are therefore
exact too: inside region r a perturbation dx evolves by the region's matrix exponential,
dx(t) = e^{A_r t} dx(0), and at a located switching crossing (p^T x = boundary) it jumps by the
saltation matrix (Aizerman & Gantmacher 1958; Leine & Nijmeijer 2004, Sec. 7.3)

    S = I + (f+ - f-) n^T / (n^T f-),   n = p (the gradient of the switching function),

f-/f+ the vector fields before/after the crossing at the crossing state. For a continuous
hinge law (freeplay, bilinear: f(alpha) continuous at the corners) f+ = f- there and S = I; the
tangent map still switches from e^{A_r t} to e^{A_r' t} exactly at the crossing time, located to
machine precision by the integrator. The crossings come from the integrator's public API,
``ExactIntegrator.run(..., record_crossings=True)``.

The exponents are the average growth rates of k orthonormal tangent vectors, re-orthonormalised
by QR every ``renormalize_s`` (Benettin, Galgani, Giorgilli & Strelcyn 1980; Shimada & Nagashima
1979): lambda_i = (1 / T) sum ln |R_ii| over the record after the transient. Units 1/s.

Also here, for validation of the same QR machinery on a smooth flow, the Lorenz system with its
variational equations (RK4, compiled): lambda_1 = 0.9056 at sigma = 10, rho = 28, beta = 8/3
(Sprott, *Chaos and Time-Series Analysis*, Oxford 2003, Table A.1 / p. 116).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from flutter_sim.dynamics.exact import ExactIntegrator

__all__ = ["LyapunovResult", "TangentMap", "lorenz_exponents", "freeplay_case_exponents",
           "batch_means_interval", "exponents_to_precision"]

_MAX_COND = 1e8       # eigenvector condition number accepted for the modal region propagator


@dataclass(frozen=True)
class LyapunovResult:
    """exponents_1_s: (k,) Lyapunov exponents [1/s], largest first; averaging_s: time they are
    averaged over [s] (after transient_s); crossings: switching crossings in the record;
    diverged: the amplitude bound was hit (the averages stop there); escape_time_s: when
    (NaN: never); fitted_largest_1_s: lambda_1 as the least-squares slope of the accumulated
    ln |R_11| against time (insensitive to the bounded wobble of the end point); history_time_s, history_1_s: running estimate of lambda_1 [1/s] at the
    renormalisation times after the transient (convergence)."""

    exponents_1_s: np.ndarray
    averaging_s: float
    transient_s: float
    crossings: int = 0
    diverged: bool = False
    escape_time_s: float = float("nan")
    fitted_largest_1_s: float = float("nan")
    history_time_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    history_1_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    ci_1_s: float = float("nan")
    batches: int = 0

    @property
    def largest_1_s(self) -> float:
        """The end-point estimate (sum ln |R_11| / averaging time) [1/s]."""
        return float(self.exponents_1_s[0]) if self.exponents_1_s.size else float("nan")

    @property
    def lambda1_1_s(self) -> float:
        """The headline lambda_1 [1/s]: the fitted slope (the end point when there is none)."""
        f = self.fitted_largest_1_s
        return float(f) if math.isfinite(f) else self.largest_1_s

    @property
    def interval_1_s(self) -> tuple[float, float]:
        """95 % confidence interval of lambda_1 [1/s] (NaN, NaN when unknown)."""
        return (self.lambda1_1_s - self.ci_1_s, self.lambda1_1_s + self.ci_1_s)

    def sign(self) -> int:
        """+1 / -1 when lambda_1 is positive / negative beyond its interval, 0 when the interval
        holds 0 (or is unknown)."""
        lo, hi = self.interval_1_s
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return 0
        return 1 if lo > 0.0 else (-1 if hi < 0.0 else 0)

    def to_dict(self, history: bool = False) -> dict:
        def num(v):
            return float(v) if math.isfinite(v) else None
        lo, hi = self.interval_1_s
        d = {"lambda1_1_s": num(self.lambda1_1_s), "lambda1_ci95_half_width_1_s": num(self.ci_1_s),
             "lambda1_interval_1_s": [num(lo), num(hi)], "batches": int(self.batches),
             "exponents_1_s": [float(v) for v in self.exponents_1_s],
             "largest_1_s": num(self.largest_1_s), "averaging_s": self.averaging_s,
             "transient_s": self.transient_s, "crossings": int(self.crossings),
             "diverged": bool(self.diverged), "escape_time_s": num(self.escape_time_s),
             "fitted_largest_1_s": num(self.fitted_largest_1_s)}
        if history:
            d["history_time_s"] = self.history_time_s.tolist()
            d["history_1_s"] = self.history_1_s.tolist()
        return d


#: two-sided 97.5 % Student t quantiles t_(0.975, nu), nu = 3..30 (beyond: 1.96 + 2.4/nu)
_T975 = {3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
         11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110, 18: 2.101,
         19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042}


def _t975(nu: int) -> float:
    if nu in _T975:
        return _T975[nu]
    if nu < 30:
        return _T975[max(k for k in _T975 if k <= nu)]
    return 1.96 + 2.4 / nu


def batch_means_interval(times_s, cumulative, n_batches: int = 10,
                         min_batch_s: float = 0.1) -> tuple[float, int]:
    """Half-width [1/s] of the 95 % confidence interval of lambda_1 by batch means, and the
    number of batches.

    times_s (n,), cumulative (n,): the accumulated ln |R_11| after the transient at the
    renormalisation times. The averaging span is cut into n_batches equal batches (fewer when a
    batch would be shorter than min_batch_s: a batch must span several oscillation cycles so
    the wobble of the tangent vector over a cycle does not dominate); each batch's growth rate
    r_b (the least-squares slope of C(t) over the batch) is one sample of lambda_1, and the
    interval is
    t_(0.975, B-1) s_r / sqrt(B) (the batch-means method of simulation output analysis; Law &
    Kelton, *Simulation Modeling and Analysis*, Sec. 9.5.3). NaN with fewer than 4 batches.
    """
    t = np.asarray(times_s, dtype=float)
    c = np.asarray(cumulative, dtype=float)
    if t.size < 5 or not (np.all(np.isfinite(c)) and np.all(np.isfinite(t))):
        return float("nan"), 0
    span = float(t[-1] - t[0])
    nb = int(min(n_batches, math.floor(span / min_batch_s), (t.size - 1) // 2))
    if nb < 4:
        return float("nan"), max(nb, 0)
    edges = np.searchsorted(t, t[0] + span * np.arange(nb + 1) / nb - 1e-12)
    edges = np.clip(edges, 0, t.size - 1)
    dt = t[edges[1:]] - t[edges[:-1]]
    if np.any(dt <= 0.0):
        return float("nan"), 0
    # each batch's rate is the least-squares slope of C(t) inside it (like the headline's
    # fit): the end points would carry the bounded wobble of ln |R_11| over a cycle
    rates = np.empty(nb)
    for b in range(nb):
        sl = slice(edges[b], edges[b + 1] + 1)
        tb, cb = t[sl], c[sl]
        tc = tb - tb.mean()
        rates[b] = float(np.sum(tc * (cb - cb.mean())) / np.sum(tc ** 2))
    return float(_t975(nb - 1) * np.std(rates, ddof=1) / math.sqrt(nb)), nb


class _QRAccumulator:
    """Sums ln |R_ii| of successive QR re-orthonormalisations after the transient."""

    def __init__(self, k: int, transient_s: float):
        self.sums = np.zeros(k)
        self.transient_s = float(transient_s)
        self.t_start = None
        self.t_last = None
        self.times: list = []
        self.lam1: list = []
        self.cum1: list = []

    def add(self, q: np.ndarray, t: float) -> np.ndarray:
        qn, r = np.linalg.qr(q)
        d = np.diag(r)
        # keep the orientation continuous (QR signs are arbitrary)
        sign = np.where(d < 0.0, -1.0, 1.0)
        qn = qn * sign
        if t > self.transient_s:
            if self.t_start is None:
                # the growth since the previous renormalisation counts from there
                self.t_start = self.t_last if self.t_last is not None else 0.0
            with np.errstate(divide="ignore"):
                self.sums += np.log(np.abs(d))
            span = t - self.t_start
            self.times.append(t)
            self.lam1.append(self.sums[0] / span if span > 0 else float("nan"))
            self.cum1.append(self.sums[0])
        self.t_last = t
        return qn

    def result(self, **kw) -> LyapunovResult:
        if self.t_start is None or self.t_last is None or self.t_last <= self.t_start:
            ex = np.full(self.sums.size, np.nan)
            span = 0.0
        else:
            span = self.t_last - self.t_start
            ex = self.sums / span
        order = np.argsort(-ex) if np.all(np.isfinite(ex)) else np.arange(ex.size)
        fitted = float("nan")
        if len(self.times) >= 3:
            # slope of the accumulated ln|R_11| against time: the bounded wobble of a vector
            # turning in a complex-pair subspace averages out instead of biasing the end point
            fitted = float(np.polyfit(np.array(self.times), np.array(self.cum1), 1)[0])
        ci, nb = batch_means_interval(np.array(self.times), np.array(self.cum1))
        return LyapunovResult(exponents_1_s=ex[order], averaging_s=float(span),
                              transient_s=self.transient_s, fitted_largest_1_s=fitted,
                              ci_1_s=ci, batches=nb,
                              history_time_s=np.array(self.times),
                              history_1_s=np.array(self.lam1), **kw)


class _RegionFlow:
    """x' = A x + c in one region: e^{A t} applied to tangent vectors and to states.

    Modal (A = V diag(lam) V^-1, well conditioned and nonsingular) or, failing that, scipy's
    expm of the augmented matrix [[A, c], [0, 0]] t."""

    def __init__(self, a: np.ndarray, c: np.ndarray):
        self.a = a
        self.c = c
        n = a.shape[0]
        self.modal = False
        try:
            lam, v = scipy.linalg.eig(a)
            if np.isfinite(lam).all() and np.linalg.cond(v) < _MAX_COND and np.min(np.abs(lam)) > 0:
                self.lam, self.v = lam, v
                self.vinv = np.linalg.inv(v)
                self.xeq = -np.linalg.solve(a, c)
                self.modal = True
        except (np.linalg.LinAlgError, ValueError):
            pass
        if not self.modal:
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = a
            aug[:n, n] = c
            self.aug = aug

    def tangent(self, q: np.ndarray, t: float) -> np.ndarray:
        """e^{A t} q, q (n, k)."""
        if t == 0.0:
            return q
        if self.modal:
            return (self.v @ (np.exp(self.lam * t)[:, None] * (self.vinv @ q))).real
        return scipy.linalg.expm(self.a * t) @ q

    def state(self, x: np.ndarray, t: float) -> np.ndarray:
        """x(t) from x(0) = x."""
        if t == 0.0:
            return x
        if self.modal:
            return self.xeq + (self.v @ (np.exp(self.lam * t) * (self.vinv @ (x - self.xeq)))).real
        e = scipy.linalg.expm(self.aug * t)
        return e[:-1, :-1] @ x + e[:-1, -1]

    def field(self, x: np.ndarray) -> np.ndarray:
        return self.a @ x + self.c


class TangentMap:
    """Exact tangent map of a piecewise-linear system on ExactIntegrator's trajectory.

    ss: anything with a, hinge_input, pitch_output, pitch_rate_output (a LinearStateSpace, or
    a small system of the same form); nonlinearity: a piecewise-linear law (has .regions);
    sample_period_s: the integrator's output period [s] (the trajectory is exact whatever it is;
    it sets how often states come back from the integrator)."""

    def __init__(self, ss, nonlinearity, sample_period_s: float = 5e-4):
        self.integrator = ExactIntegrator(ss, nonlinearity, sample_period_s)
        self.h = self.integrator.h
        a, b, p = (np.asarray(ss.a, float), np.asarray(ss.hinge_input, float),
                   np.asarray(ss.pitch_output, float))
        self.n = a.shape[0]
        self.p = p
        self.flows = [_RegionFlow(a - r.slope * np.outer(b, p), -r.intercept * b)
                      for r in nonlinearity.regions]

    def saltation(self, x: np.ndarray, region_from: int, region_to: int) -> np.ndarray | None:
        """S = I + (f+ - f-) p^T / (p^T f-) at the crossing state x; None when f+ = f- (a
        continuous field: S = I)."""
        fm = self.flows[region_from].field(x)
        fp = self.flows[region_to].field(x)
        df = fp - fm
        if not np.any(np.abs(df) > 1e-13 * max(1.0, float(np.max(np.abs(fm))))):
            return None
        den = float(self.p @ fm)
        if den == 0.0:
            raise FloatingPointError("grazing crossing (p^T f- = 0): the saltation matrix is singular")
        return np.eye(self.n) + np.outer(df, self.p) / den

    def exponents(self, x0: np.ndarray, duration_s: float, *, n_exponents: int = 1,
                  transient_s: float = 0.0, amplitude_bound_rad: float = math.inf,
                  renormalize_s: float = 0.01, seed: int = 0, chunk_steps: int = 2000,
                  progress=None, initial_frame: str = "modal") -> LyapunovResult:
        """The n_exponents largest exponents [1/s] along the trajectory from x0 over duration_s,
        averaged after transient_s. Deterministic for a given seed (the initial tangent frame).
        progress: optional callable(time_s) after each chunk. initial_frame: 'modal' (default)
        starts the first tangent vector on the least stable eigenvector of the initial
        region's matrix (the real part of the pair): in a region the tangent flow is linear, so
        it starts aligned with the direction that dominates there instead of spending the
        transient on the decay of the other modes (1/(lambda_1 - lambda_2), ~2 s between the
        fin's two slowest modes at 100-130 m/s); 'random': a random orthonormal frame."""
        n = self.n
        k = int(n_exponents)
        if not 1 <= k <= n:
            raise ValueError(f"n_exponents={n_exponents!r} must be in 1..{n}")
        d = float(duration_s)
        if not (math.isfinite(d) and d > 0.0):
            raise ValueError(f"duration_s={duration_s!r} must be > 0")
        tr = float(transient_s)
        if not (math.isfinite(tr) and 0.0 <= tr < d):
            raise ValueError(f"transient_s={transient_s!r} must be in [0, duration_s)")
        dr = float(renormalize_s)
        if not (math.isfinite(dr) and dr > 0.0):
            raise ValueError(f"renormalize_s={renormalize_s!r} must be > 0")
        h = self.h
        integ = self.integrator
        total = int(round(d / h))
        if initial_frame not in ("modal", "random"):
            raise ValueError(f"initial_frame={initial_frame!r}: 'modal' or 'random'")
        rng = np.random.default_rng(seed)
        x = np.array(x0, dtype=float).reshape(-1)
        r = integ.region_of(x)
        start = rng.standard_normal((n, k))
        if initial_frame == "modal":
            lam_r, vec = np.linalg.eig(self.flows[r].a)
            v = vec[:, int(np.argmax(lam_r.real))]
            v0 = v.real if np.linalg.norm(v.real) > 1e-12 * np.linalg.norm(v) else v.imag
            start[:, 0] = v0 / np.linalg.norm(v0)
        q, _ = np.linalg.qr(start)
        acc = _QRAccumulator(k, tr)
        tq = 0.0                 # time of q
        xref, tref = x, 0.0      # a known state (in region r) and its time
        next_renorm = dr
        done = 0
        n_cross = 0
        diverged = False
        escape = float("nan")

        def advance_to(t_target):
            nonlocal q, tq, next_renorm
            while next_renorm <= t_target:
                q = self.flows[r].tangent(q, next_renorm - tq)
                tq = next_renorm
                q = acc.add(q, tq)
                next_renorm += dr
            q = self.flows[r].tangent(q, t_target - tq)
            tq = t_target

        while done < total:
            m = min(chunk_steps, total - done)
            run = integ.run(x, m, amplitude_bound_rad, region=r, record_crossings=True)
            t0 = done * h
            states = run.states
            for c in run.crossings:
                tc = t0 + c.step * h + c.tau_s
                if c.region_from != r:
                    raise RuntimeError(f"crossing from region {c.region_from}, tangent map in {r}")
                advance_to(tc)
                ts = t0 + c.step * h            # the sample state at the start of that step
                if ts > tref:
                    xref, tref = (x if c.step == 0 else states[c.step - 1]), ts
                xc = self.flows[r].state(xref, tc - tref)
                s = self.saltation(xc, r, c.region_to)
                if s is not None:
                    q = s @ q
                r = c.region_to
                xref, tref = xc, tc
                n_cross += 1
            k_done = states.shape[0]
            t_end = t0 + k_done * h
            advance_to(t_end)
            if k_done:
                x = states[-1]
                xref, tref = x, t_end
            r = run.region
            done += k_done
            if progress is not None:
                progress(t_end)
            if run.diverged or k_done < m:
                diverged = True
                escape = t_end
                break
        if tq > (acc.t_last or 0.0):
            q = acc.add(q, tq)
        return acc.result(crossings=n_cross, diverged=diverged, escape_time_s=escape)


def freeplay_case_exponents(model, airspeed_m_s: float, freeplay_rad: float,
                            duration_s: float, *, alpha0_rad: float = math.radians(0.1),
                            air_density_kg_m3: float = 1.225, n_exponents: int = 1,
                            transient_s: float | None = None, sample_rate_hz: float = 2000.0,
                            amplitude_bound_rad: float | None = None,
                            structural_damping: float | None = None, seed: int = 0,
                            progress=None) -> LyapunovResult:
    """Exponents of one case of the fin (the paper's start: rigid pitch alpha0, freeplay half
    gap s, Eq. 12), as the sweeps run it. transient_s: default half the record;
    amplitude_bound_rad: default flutter_sim.analysis.regimes.divergence_bound_rad (the bound
    of simulate, the sweeps and the node)."""
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.statespace import aeroelastic_state_space
    from flutter_sim.analysis.conditions import model_at_flight_mach

    u = float(airspeed_m_s)
    ss = aeroelastic_state_space(model_at_flight_mach(model, u), u, float(air_density_kg_m3),
                                 damping_ratio=structural_damping)
    hinge = Freeplay(float(model.basis.k_alpha), float(freeplay_rad))
    tm = TangentMap(ss, hinge, 1.0 / float(sample_rate_hz))
    x0 = np.zeros(ss.n_states)
    nm = ss.n_modes
    x0[nm:2 * nm] = model.rigid_pitch_coordinates(alpha0_rad)
    from flutter_sim.analysis.regimes import divergence_bound_rad

    bound = (divergence_bound_rad(alpha0_rad, freeplay_rad) if amplitude_bound_rad is None
             else amplitude_bound_rad)
    tr = 0.5 * duration_s if transient_s is None else transient_s
    return tm.exponents(x0, duration_s, n_exponents=n_exponents, transient_s=tr,
                        amplitude_bound_rad=bound, seed=seed, progress=progress)


def exponents_to_precision(run, duration_s: float, ci_target_1_s: float,
                           max_duration_s: float = 128.0) -> tuple[LyapunovResult, bool]:
    """Run ``run(duration_s) -> LyapunovResult`` with the duration doubled until the 95 %
    half-width of lambda_1 is at most ci_target_1_s [1/s] or the next duration would exceed
    max_duration_s [s]. Returns the last result and whether the target was reached. The
    half-width of a batch-means interval falls like 1 / sqrt(duration) for a mixing (chaotic)
    motion, so each doubling narrows it by about 1 / sqrt(2)."""
    if not (math.isfinite(ci_target_1_s) and ci_target_1_s > 0.0):
        raise ValueError(f"ci_target_1_s = {ci_target_1_s!r} must be > 0")
    if not (math.isfinite(max_duration_s) and max_duration_s >= duration_s > 0.0):
        raise ValueError(f"max_duration_s = {max_duration_s!r} must be >= duration_s = "
                         f"{duration_s!r} > 0")
    d = float(duration_s)
    while True:
        res = run(d)
        ok = math.isfinite(res.ci_1_s) and res.ci_1_s <= ci_target_1_s
        if ok or res.diverged or 2.0 * d > max_duration_s:
            return res, ok
        d *= 2.0


# --------------------------------------------------------------------------- Lorenz (smooth check)

@njit(cache=True)
def _lorenz_rhs(y, sigma, rho, beta, k, out):
    x1, x2, x3 = y[0], y[1], y[2]
    out[0] = sigma * (x2 - x1)
    out[1] = x1 * (rho - x3) - x2
    out[2] = x1 * x2 - beta * x3
    for j in range(k):          # tangent vectors: J(x) v
        v1, v2, v3 = y[3 + 3 * j], y[4 + 3 * j], y[5 + 3 * j]
        out[3 + 3 * j] = sigma * (v2 - v1)
        out[4 + 3 * j] = (rho - x3) * v1 - v2 - x1 * v3
        out[5 + 3 * j] = x2 * v1 + x1 * v2 - beta * v3


@njit(cache=True)
def _lorenz_rk4(y, dt, steps, sigma, rho, beta, k):
    n = y.size
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    for _ in range(steps):
        _lorenz_rhs(y, sigma, rho, beta, k, k1)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt * k1[i]
        _lorenz_rhs(tmp, sigma, rho, beta, k, k2)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt * k2[i]
        _lorenz_rhs(tmp, sigma, rho, beta, k, k3)
        for i in range(n):
            tmp[i] = y[i] + dt * k3[i]
        _lorenz_rhs(tmp, sigma, rho, beta, k, k4)
        for i in range(n):
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return y


def lorenz_exponents(duration: float = 1000.0, *, sigma: float = 10.0, rho: float = 28.0,
                     beta: float = 8.0 / 3.0, n_exponents: int = 3, dt: float = 0.005,
                     renormalize: float = 0.5, transient: float = 50.0,
                     x0=(1.0, 1.0, 20.0), seed: int = 0) -> LyapunovResult:
    """Lyapunov exponents of the Lorenz system (time unit of the equations, not seconds) by the
    same QR accumulation as the tangent map, on RK4 variational equations."""
    k = int(n_exponents)
    if not 1 <= k <= 3:
        raise ValueError(f"n_exponents={n_exponents!r} must be in 1..3")
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((3, k)))
    acc = _QRAccumulator(k, transient)
    y = np.empty(3 + 3 * k)
    y[:3] = x0
    steps = max(1, int(round(renormalize / dt)))
    t = 0.0
    for _ in range(int(round(duration / (steps * dt)))):
        y[3:] = q.T.reshape(-1)
        y = _lorenz_rk4(y, dt, steps, sigma, rho, beta, k)
        t += steps * dt
        q = acc.add(y[3:].reshape(k, 3).T.copy(), t)
    return acc.result()
