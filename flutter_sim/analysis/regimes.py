"""Classification of a root-pitch response into the paper's regimes.

**The settled call** -- the one every consumer uses (flutter-sim simulate, the sweep, bag
analysis, the node's settled label) -- is :func:`classify_record` (:func:`classify_case` runs
a case and calls it, :func:`settled_label` is the node's one call). It decides from the
dynamics: escape, the decay/growth of the swing envelope with its standard error, lambda_1
with its 95 % interval, the return to a Poincare section (period and amplitude), forced runs
(see its docstring and docs/regimes.md). What follows describes :func:`classify_response`, the
look of one window: the live monitor's window label and the sweep's stopping checks.

Lee & Kim (1995), "Nonlinear flutter analysis" (Figs. 5-9), use four words for the settled
response of the fin with root pitch freeplay:

* ``damped``    -- the response decays, or it settles into a *sustained small oscillation*
                   (Fig. 9 counts those as damped stable motion);
* ``lco``       -- a bounded motion "consisting of a limited number of cycles and amplitudes";
* ``chaotic``   -- a bounded, random-like motion "including continual jump behaviour";
* ``divergent`` -- flutter in the paper's sense: a divergent oscillation.

The classifier works on a record of the pitch angle alpha(t) [rad] sampled at (nearly) uniform
times. It looks at the *settled* tail of the record (the last ``settle_fraction`` of it) and
decides, in this order:

1. ``divergent`` when the integrator reported divergence or the record holds non-finite
   values (the statistics are still those of the finite part);
2. ``damped`` when the oscillation amplitude (half the peak-to-peak over the window) is small
   against the initial pitch or against the freeplay half-gap s;
3. ``divergent`` / ``damped`` when the envelope ln|extremum - mean| follows a straight line in
   time (a linear-like mode) that rises / falls clearly over the window, or when the four
   quarter-window amplitudes rise / fall steadily; a growth whose slope dies away towards the
   end of the window (the envelope bends over) is *not* divergent: it approaches a limit cycle;
4. for a system declared linear (``linear=True``: no freeplay) what is left is near-neutral and
   called by the sign of the envelope trend -- a linear system has no LCO and no chaos;
5. otherwise the motion is bounded and sustained: ``lco`` when the sequence of its turning
   points (swings smaller than a tenth of the peak-to-peak ignored) repeats with a short period
   (a periodic orbit passes the same few peak values in the same order over and over), or when
   it does not but the Gottwald-Melbourne 0-1 test for chaos gives K well below 1; ``chaotic``
   when K is near 1 (aperiodic: quasi-periodic motion on a short window reads as chaotic too).

The 0-1 test (G. A. Gottwald and I. Melbourne, "On the implementation of the 0-1 test for
chaos", SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145) is run on the sequence of successive
extrema of alpha(t), a discrete map of the flow, which avoids the oversampling problem of
running it on the raw samples; the correlation form with the oscillatory term removed and the
median over several frequencies c in (pi/5, 4 pi/5) is used.

:class:`RegimeMonitor` does the same on a sliding window fed block by block (the ROS node calls
it at ~10 Hz with a few hundred samples per call); one call on a 1000-sample window costs
about 1-2 ms (bench/bench_sweep.py reports it).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from functools import partial

import numpy as np

__all__ = [
    "REGIMES",
    "RegimeEstimate",
    "RegimeThresholds",
    "classify_response",
    "zero_one_test",
    "RegimeMonitor",
    "large_amplitude_growth_rate",
    "SETTLED_REGIMES",
    "DIVERGENCE_BOUND_FACTOR",
    "divergence_bound_rad",
    "CallRules",
    "RegimeCall",
    "classify_record",
    "classify_case",
    "settled_label",
    "lyapunov_of_record",
]

#: the regime words, in the order the maps colour them: the paper's four, then quasi-periodic
#: motion (no return to a Poincare section, lambda_1 = 0) and a forced response (inputs drive
#: the fin); indices of the first four are unchanged
REGIMES = ("damped", "lco", "chaotic", "divergent", "quasi_periodic", "forced")


@dataclass(frozen=True)
class RegimeEstimate:
    """One classification.

    regime: 'damped' | 'lco' | 'chaotic' | 'divergent'
    amplitude_rad: half the peak-to-peak pitch over the analysed window [rad]
    frequency_hz: dominant frequency of the analysed window [Hz] (0 when there is no oscillation)
    growth_rate_1_s: slope of log |extremum - mean| against time [1/s] (> 0 growing)
    confidence: 0..1, how far the deciding statistic lies from its threshold (0.5 = on it)
    statistics: the numbers behind the call (names in :func:`classify_response`)
    settled: (RegimeMonitor) the call is the settled call of the record since the last change
        (:func:`classify_record` on it agreed over the last checks): it will not change while
        the condition holds
    settled_regime: (RegimeMonitor) the latest settled call's word (None: none yet)
    forced: (RegimeMonitor) the run is driven by inputs; unforced_regime: what the unforced
        system does at this condition (from :meth:`RegimeMonitor.set_reference`; None: unknown)
    """

    regime: str
    amplitude_rad: float
    frequency_hz: float
    growth_rate_1_s: float
    confidence: float
    statistics: dict[str, float] = field(default_factory=dict)
    settled: bool = False
    settled_regime: str | None = None
    forced: bool = False
    unforced_regime: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RegimeThresholds:
    """The thresholds of the decision rules (dimensionless unless stated).

    small_fraction_of_initial: 'sustained small oscillation' when amplitude < this x initial pitch
    small_fraction_of_freeplay: ... or when amplitude < this x the freeplay half-gap s
    growth_ratio: divergent when the quarter-window amplitudes rise monotonically by more than this
    decay_ratio: damped when they fall monotonically below this
    recurrence_tolerance: LCO when the extrema sequence repeats with a period of at most
        max_lco_period extrema (max_lco_period / 2 cycles) to within this x the peak-to-peak
        amplitude: 'a limited number of cycles and amplitudes'
    trend_ratio, trend_r2: an envelope fit ln|extremum - mean| ~ sigma t with R^2 >= trend_r2 whose
        change over the window exceeds trend_ratio (either way) is a linear-like growth or decay
    saturation_fraction: a growing envelope whose slope at the window's end (quadratic fit) is
        below this fraction of its mean slope is saturating: it approaches a limit cycle
    chaos_k: 0-1 test K above this is chaotic (K -> 0 regular, K -> 1 chaotic)
    swing_fraction: turning points of swings smaller than this x the peak-to-peak amplitude are
        ignored (higher-mode wiggles)
    min_extrema: fewer extrema than this in the window cannot be called LCO or chaos
    """

    small_fraction_of_initial: float = 0.05
    small_fraction_of_freeplay: float = 0.5
    growth_ratio: float = 2.0
    decay_ratio: float = 0.5
    recurrence_tolerance: float = 0.05
    trend_ratio: float = 1.25
    saturation_fraction: float = 0.35
    trend_r2: float = 0.75
    max_lco_period: int = 16
    chaos_k: float = 0.5
    min_extrema: int = 8
    swing_fraction: float = 0.1

    def __post_init__(self) -> None:
        for name in ("small_fraction_of_initial", "small_fraction_of_freeplay", "recurrence_tolerance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"RegimeThresholds.{name} = {v!r} must be finite and >= 0")
        if not self.growth_ratio > 1.0:
            raise ValueError(f"RegimeThresholds.growth_ratio = {self.growth_ratio!r} must be > 1")
        if not 0.0 < self.decay_ratio < 1.0:
            raise ValueError(f"RegimeThresholds.decay_ratio = {self.decay_ratio!r} must be in (0, 1)")
        if not 0.0 <= self.saturation_fraction < 1.0:
            raise ValueError(f"RegimeThresholds.saturation_fraction = {self.saturation_fraction!r} "
                             f"must be in [0, 1)")
        if not self.trend_ratio > 1.0 or not 0.0 < self.trend_r2 < 1.0:
            raise ValueError(f"RegimeThresholds: trend_ratio = {self.trend_ratio!r} must be > 1 and "
                             f"trend_r2 = {self.trend_r2!r} in (0, 1)")
        if not 0.0 < self.chaos_k < 1.0:
            raise ValueError(f"RegimeThresholds.chaos_k = {self.chaos_k!r} must be in (0, 1)")
        if self.max_lco_period < 1 or self.min_extrema < 3:
            raise ValueError(f"RegimeThresholds: max_lco_period = {self.max_lco_period!r} must be "
                             f">= 1 and min_extrema = {self.min_extrema!r} >= 3")


_DEFAULT_THRESHOLDS = RegimeThresholds()


# --------------------------------------------------------------------------- building blocks

def zero_one_test(series, n_frequencies: int = 24) -> float:
    """Gottwald-Melbourne 0-1 test for chaos on a scalar sequence phi(j), j = 1..N.

    Returns the median over c in (pi/5, 4 pi/5) of K_c = corr(n, D_c(n)), n = 1..n_cut, where
    p_c + i q_c = cumsum(phi(j) e^{i j c}), M_c(n) the mean square displacement of (p_c, q_c)
    and D_c(n) = M_c(n) - <phi>^2 (1 - cos n c)/(1 - cos c) (Gottwald & Melbourne 2009, Eqs.
    (2.1)-(2.6) and (3.1)). K near 0: regular (periodic or quasi-periodic); near 1: chaotic.
    A fixed grid of c keeps it deterministic. Needs N >= 16.
    """
    phi = np.asarray(series, dtype=float).ravel()
    n = phi.size
    if n < 16:
        raise ValueError(f"zero_one_test: need at least 16 values, got {n}")
    if not np.all(np.isfinite(phi)):
        raise ValueError("zero_one_test: the series holds non-finite values")
    spread = np.std(phi)
    if spread == 0.0:
        return 0.0  # a constant sequence is the simplest periodic orbit
    phi = phi / spread
    # a grid offset by an irrational fraction avoids c landing on resonances 2 pi p / q
    frac = (np.arange(n_frequencies) + 0.5 * (math.sqrt(5.0) - 1.0)) / n_frequencies
    c = np.pi / 5.0 + (3.0 * np.pi / 5.0) * frac
    j = np.arange(1, n + 1)
    z = np.cumsum(phi[None, :] * np.exp(1j * np.outer(c, j)), axis=1)  # (nc, N)
    n_cut = max(n // 10, min(n // 3, 20))
    lags = np.arange(1, n_cut + 1)
    m = np.empty((c.size, n_cut))
    for i, lag in enumerate(lags):
        d = z[:, lag:] - z[:, :-lag]
        m[:, i] = np.mean(d.real ** 2 + d.imag ** 2, axis=1)
    mean_phi = phi.mean()
    osc = mean_phi ** 2 * (1.0 - np.cos(np.outer(c, lags))) / (1.0 - np.cos(c))[:, None]
    dmat = m - osc
    lag_c = lags - lags.mean()
    dc = dmat - dmat.mean(axis=1, keepdims=True)
    denom = np.sqrt(np.sum(lag_c ** 2) * np.sum(dc ** 2, axis=1))
    kc = np.where(denom > 0.0, (dc @ lag_c) / np.where(denom > 0.0, denom, 1.0), 0.0)
    return float(np.clip(np.median(kc), -1.0, 1.0))


def _extrema(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices and parabola-refined values of the strict local extrema of x (interior samples)."""
    d = np.diff(x)
    s = np.sign(d)
    # carry the last nonzero slope sign across flat runs so plateaus do not hide an extremum
    nz = s != 0
    if not np.any(nz):
        return np.empty(0, dtype=int), np.empty(0)
    idx = np.where(nz, np.arange(s.size), 0)
    np.maximum.accumulate(idx, out=idx)
    s = s[idx]
    first = np.argmax(nz)
    s[:first] = s[first]
    turn = np.nonzero(s[1:] * s[:-1] < 0)[0] + 1  # sample index of the turning point
    if turn.size == 0:
        return turn, np.empty(0)
    y0, y1, y2 = x[turn - 1], x[turn], x[turn + 1]
    den = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den != 0.0, 0.5 * (y0 - y2) / den, 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    values = y1 - 0.25 * (y0 - y2) * delta  # vertex of the parabola through the three samples
    return turn, values


def _swings(x: np.ndarray, idx: np.ndarray, values: np.ndarray,
            min_swing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Alternating maxima/minima of x whose swing from the previous kept turning point is at
    least min_swing (a zig-zag filter over the local extrema idx/values). Returns the kept
    indices, values and an is-maximum flag per kept point."""
    if idx.size == 0:
        return idx, values, np.zeros(0, dtype=bool)
    is_max = x[idx] >= x[np.maximum(idx - 1, 0)]
    if min_swing <= 0.0:
        return idx, values, is_max
    keep_i: list[int] = []
    cand = 0
    for j in range(1, idx.size):
        if is_max[j] == is_max[cand]:
            # same kind: the more extreme one is the better candidate
            if (values[j] > values[cand]) == bool(is_max[cand]) and values[j] != values[cand]:
                cand = j
        elif abs(values[j] - values[cand]) >= min_swing:
            keep_i.append(cand)
            cand = j
    keep_i.append(cand)
    k = np.asarray(keep_i, dtype=int)
    return idx[k], values[k], is_max[k]


def _recurrence(values: np.ndarray, max_period: int, scale: float,
                tol: float) -> tuple[int, float]:
    """Smallest period P <= max_period (in extrema) with recurrence error <= tol, else the period
    of least error; the error is the 90th percentile of |e[i+P] - e[i]| / scale. A periodic orbit
    repeats its extrema exactly; the percentile tolerates a few extrema perturbed by sampling."""
    best_p, best = 0, float("inf")
    if scale <= 0.0:
        return 1, 0.0
    for p in range(1, min(max_period, values.size // 3) + 1):
        d = np.abs(values[p:] - values[:-p])
        k = int(0.9 * (d.size - 1))
        err = float(np.partition(d, k)[k]) / scale   # the 90th percentile (lower rank)
        if err <= tol:
            return p, err
        if err < best:
            best_p, best = p, err
    return best_p, best


def _dominant_frequency(x: np.ndarray, dt: float) -> tuple[float, float]:
    """FFT peak frequency [Hz] (parabolic interpolation on the log magnitude) and the spectral
    entropy of the power spectrum normalised to 0..1 (1 = white, 0 = one line)."""
    n = x.size
    if n < 8:
        return 0.0, 0.0
    w = np.hanning(n)
    spec = np.abs(np.fft.rfft((x - x.mean()) * w)) ** 2
    spec[0] = 0.0
    total = spec.sum()
    if total <= 0.0:
        return 0.0, 0.0
    i = int(np.argmax(spec))
    shift = 0.0
    if 0 < i < spec.size - 1:
        a, b, c = np.log(spec[i - 1:i + 2] + 1e-300)
        den = a - 2.0 * b + c
        if den != 0.0:
            shift = float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    freq = (i + shift) / (n * dt)
    p = spec[1:] / total
    p = p[p > 0.0]
    entropy = float(-np.sum(p * np.log(p)) / math.log(max(spec.size - 1, 2)))
    return float(freq), entropy


def _half_range(x: np.ndarray) -> float:
    return 0.5 * float(np.max(x) - np.min(x)) if x.size else 0.0


def _confidence(margin: float) -> float:
    """Map a margin (0 = on the threshold, 1 = far from it) to 0.5..1."""
    return float(0.5 + 0.5 * min(max(margin, 0.0), 1.0))


# --------------------------------------------------------------------------- classification

def _classify(t: np.ndarray, x: np.ndarray, start: int, initial_amplitude: float,
              freeplay: float, diverged: bool, th: RegimeThresholds,
              linear: bool = False) -> RegimeEstimate:
    stats: dict[str, float] = {"initial_amplitude_rad": float(initial_amplitude),
                               "freeplay_rad": float(freeplay), "samples": float(x.size)}
    if diverged or not np.all(np.isfinite(x)):
        bad = np.nonzero(~np.isfinite(x))[0]
        n_ok = int(bad[0]) if bad.size else x.size
        if n_ok >= 16:
            # describe the finite part as usual; the call itself is not in doubt
            frac = start / x.size
            est = _classify(t[:n_ok], x[:n_ok], min(int(frac * n_ok), n_ok - 8),
                            initial_amplitude, freeplay, False, th, linear)
            est.statistics["diverged_flag"] = 1.0 if diverged else 0.0
            return RegimeEstimate("divergent", est.amplitude_rad, est.frequency_hz,
                                  est.growth_rate_1_s, 1.0, est.statistics)
        finite = x[np.isfinite(x)]
        amp = float(np.max(np.abs(finite))) if finite.size else float("inf")
        stats["diverged_flag"] = 1.0 if diverged else 0.0
        return RegimeEstimate("divergent", amp, 0.0, 0.0, 1.0, stats)

    w = x[start:]
    tw = t[start:]
    dt = float(np.median(np.diff(t)))
    amp = _half_range(w)
    mean = float(np.mean(w))
    freq, entropy = _dominant_frequency(w, dt)
    quarters = np.array_split(w, 4)
    qa = np.array([_half_range(q) for q in quarters])
    ext_idx, ext_val = _extrema(w)
    raw_extrema = ext_idx.size
    # keep the turning points of swings of at least a tenth of the peak-to-peak amplitude: the
    # small wiggles of the higher modes would otherwise scramble the sequence of cycles
    ext_idx, ext_val, is_max = _swings(w, ext_idx, ext_val, th.swing_fraction * 2.0 * amp)
    growth, fit_r2 = 0.0, 0.0
    end_slope = float("nan")
    if ext_idx.size >= 3:
        dev = np.abs(ext_val - mean)
        ok = dev > 0.0
        if np.count_nonzero(ok) >= 3:
            te, le = tw[ext_idx[ok]], np.log(dev[ok])
            slope, icpt = np.polyfit(te, le, 1)
            growth = float(slope)
            ss_tot = float(np.sum((le - le.mean()) ** 2))
            ss_res = float(np.sum((le - (slope * te + icpt)) ** 2))
            fit_r2 = 1.0 - ss_res / ss_tot if ss_tot > 0.0 else 0.0
            if te.size >= 6 and not linear:
                # a growth that dies away (the log envelope bends over) approaches a limit cycle
                tc = te - tw[0]
                c2, c1, _ = np.polyfit(tc, le, 2)
                end_slope = float(c1 + 2.0 * c2 * (tw[-1] - tw[0]))
    span = float(tw[-1] - tw[0])
    saturating = bool(growth > 0.0 and math.isfinite(end_slope)
                      and end_slope < th.saturation_fraction * growth)
    stats.update(envelope_fit_r2=fit_r2, envelope_log_change=growth * span,
                 envelope_end_slope_1_s=end_slope, saturating=float(saturating))
    if qa[0] > 0.0:
        quarter_ratio = float(qa[3] / qa[0])
    else:
        quarter_ratio = float("inf") if qa[3] > 0.0 else 1.0
    stats.update(amplitude_rad=amp, mean_rad=mean, spectral_entropy=entropy,
                 extrema=float(ext_idx.size), raw_extrema=float(raw_extrema),
                 quarter_ratio=quarter_ratio)
    for i, q in enumerate(qa):
        stats[f"quarter{i + 1}_amplitude_rad"] = float(q)

    small = th.small_fraction_of_initial * initial_amplitude
    if freeplay > 0.0:
        small = max(small, th.small_fraction_of_freeplay * freeplay)
    stats["small_amplitude_rad"] = small

    rising = bool(np.all(np.diff(qa) > 0.0))
    falling = bool(np.all(np.diff(qa) < 0.0))
    log_change = growth * span               # ln(envelope at the end / at the start), fitted
    trend = math.log(th.trend_ratio)
    clean = fit_r2 >= th.trend_r2
    # 1. a sustained small oscillation (or none at all) counts as damped
    if amp <= small:
        margin = 1.0 - amp / small if small > 0 else 1.0
        return RegimeEstimate("damped", amp, freq, growth, _confidence(margin), stats)
    # 2. an exponential envelope (a linear-like response): growing -> divergent, decaying -> damped
    if clean and abs(log_change) >= trend and not (log_change > 0 and saturating):
        margin = min(abs(log_change) / trend - 1.0, (fit_r2 - th.trend_r2) / (1.0 - th.trend_r2))
        return RegimeEstimate("divergent" if log_change > 0 else "damped", amp, freq, growth,
                              _confidence(margin), stats)
    # 3. steady growth or decay of the quarter-window amplitudes, confirmed by the envelope fit
    if (rising and qa[3] > th.growth_ratio * qa[0] and growth > 0.0 and fit_r2 >= 0.5
            and not saturating):
        ratio = qa[3] / qa[0] if qa[0] > 0 else float("inf")
        margin = 1.0
        if math.isfinite(ratio):
            margin = math.log(ratio / th.growth_ratio) / math.log(th.growth_ratio)
        return RegimeEstimate("divergent", amp, freq, growth, _confidence(margin), stats)
    if falling and qa[3] < th.decay_ratio * qa[0]:
        margin = math.log(th.decay_ratio * qa[0] / max(qa[3], 1e-300)) / math.log(1.0 / th.decay_ratio)
        return RegimeEstimate("damped", amp, freq, growth, _confidence(margin), stats)
    # 4. a linear system has no limit cycles and no chaos: what is left is near-neutral
    if linear:
        margin = min(abs(log_change) / trend, 1.0)
        return RegimeEstimate("divergent" if log_change > 0 else "damped", amp, freq, growth,
                              _confidence(margin) - 0.25, stats)

    # 5. bounded and sustained: periodic (few amplitudes) or chaotic (continual jumps)
    n_ext = ext_idx.size
    if n_ext < th.min_extrema:
        # too few turning points for a periodic/chaotic call: a slow drift that has come to rest
        # (quiet last quarter) is damped, anything else a slow bounded oscillation
        if qa[3] <= max(small, th.decay_ratio * amp):
            return RegimeEstimate("damped", amp, freq, growth, 0.5, stats)
        return RegimeEstimate("lco", amp, freq, growth, 0.5, stats)
    peak_cv = float(np.std(ext_val[ext_val > mean]) / amp) if np.any(ext_val > mean) else 0.0
    stats["peak_spread"] = peak_cv
    period, recurrence = _recurrence(ext_val, th.max_lco_period, 2.0 * amp, th.recurrence_tolerance)
    stats["period_extrema"] = float(period)
    stats["recurrence_error"] = recurrence
    if recurrence <= th.recurrence_tolerance:
        # the extrema repeat with a short period: a limit cycle of few cycles and amplitudes
        margin = 1.0 - recurrence / th.recurrence_tolerance if th.recurrence_tolerance > 0 else 1.0
        stats["k_01"] = 0.0
        return RegimeEstimate("lco", amp, freq, growth, _confidence(margin), stats)
    # the 0-1 test on the maxima and on the minima separately (each a return map of the flow);
    # the interleaved sequence would carry the trivial max/min alternation as a period-2 part
    parts = [ext_val[is_max], ext_val[~is_max]]
    parts = [p for p in parts if p.size >= 16]
    if parts:
        k01 = float(np.mean([zero_one_test(p) for p in parts]))
    else:
        k01 = zero_one_test(ext_val) if n_ext >= 16 else 0.5
    stats["k_01"] = k01
    if k01 > th.chaos_k:
        margin = (k01 - th.chaos_k) / (1.0 - th.chaos_k)
        return RegimeEstimate("chaotic", amp, freq, growth, _confidence(margin), stats)
    margin = (th.chaos_k - k01) / th.chaos_k
    return RegimeEstimate("lco", amp, freq, growth, _confidence(margin), stats)


def _check_record(time_s, pitch_rad) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(time_s, dtype=float).ravel()
    x = np.asarray(pitch_rad, dtype=float).ravel()
    if t.size != x.size:
        raise ValueError(f"classify_response: time_s has {t.size} samples, pitch_rad {x.size}")
    if t.size < 8:
        raise ValueError(f"classify_response: need at least 8 samples, got {t.size}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise ValueError("classify_response: time_s must be finite and strictly increasing")
    return t, x


def classify_response(time_s, pitch_rad, *, freeplay_rad: float = 0.0, diverged: bool = False,
                      settle_fraction: float = 0.5, initial_pitch_rad: float | None = None,
                      thresholds: RegimeThresholds | None = None,
                      linear: bool = False) -> RegimeEstimate:
    """Classify a finished pitch record alpha(t) (the paper's regime words, Figs. 5-9).

    time_s: (n,) strictly increasing [s]; pitch_rad: (n,) [rad]; freeplay_rad: half-gap s of
    Eq. (12) [rad]; diverged: the integrator hit its amplitude bound. The last
    ``settle_fraction`` of the record is analysed (the paper classifies "when the motion is
    considered to be settled down"). ``initial_pitch_rad`` is the reference for 'small'
    (default: the largest |alpha| in the first tenth of the record). ``linear=True`` states
    that the system is linear (no freeplay, linear hinge): its response is a sum of modes, so a
    sustained motion is called by the sign of its envelope trend (damped or divergent) and never
    lco or chaotic.

    statistics keys: initial_amplitude_rad, freeplay_rad, samples, amplitude_rad, mean_rad,
    spectral_entropy (0 = one line .. 1 = white), extrema, quarter_ratio and
    quarter{1..4}_amplitude_rad (half peak-to-peak per quarter of the window),
    small_amplitude_rad (the 'sustained small oscillation' bound), envelope_fit_r2 and
    envelope_log_change (fit of ln|extremum - mean| against t over the window),
    envelope_end_slope_1_s and saturating (1: the growth dies away), and for sustained motion
    peak_spread, period_extrema, recurrence_error, k_01 (0-1 test).
    """
    t, x = _check_record(time_s, pitch_rad)
    if not (math.isfinite(freeplay_rad) and freeplay_rad >= 0.0):
        raise ValueError(f"classify_response: freeplay_rad = {freeplay_rad!r} must be >= 0")
    if not 0.0 <= settle_fraction < 1.0:
        raise ValueError(f"classify_response: settle_fraction = {settle_fraction!r} must be in [0, 1)")
    th = thresholds or _DEFAULT_THRESHOLDS
    if initial_pitch_rad is None:
        head = x[: max(1, x.size // 10)]
        head = head[np.isfinite(head)]
        a0 = float(np.max(np.abs(head))) if head.size else 0.0
    else:
        if not math.isfinite(initial_pitch_rad):
            raise ValueError(f"classify_response: initial_pitch_rad = {initial_pitch_rad!r} is not finite")
        a0 = abs(float(initial_pitch_rad))
    start = min(int(settle_fraction * x.size), x.size - 8)
    return _classify(t, x, start, a0, float(freeplay_rad), bool(diverged), th, bool(linear))


def large_amplitude_growth_rate(window_peaks_rad, window_s: float,
                                freeplay_rad: float = 0.0) -> tuple[float, float]:
    """Growth rate of the envelope extrapolated to infinite amplitude, sigma_inf [1/s], and its
    standard error [1/s], from the peaks P_j = max |alpha| over consecutive windows of
    window_s [s] each (window_peaks_rad: (n,) [rad], n >= 4, all > 0).

    Why: with root freeplay of half-gap s (Eq. 12) a slowly varying oscillation of amplitude A
    sees the describing-function stiffness k_eq = k_alpha (1 - (2/pi)(asin d + d sqrt(1 - d^2)))
    with d = s/A, i.e. k_eq ~ k_alpha (1 - 4 d / pi) for A >> s; its growth rate is then
    sigma(A) ~ sigma_lin + c s/A, where sigma_lin is the growth rate of the linear system
    (large amplitudes see the linear hinge). Regressing the window rates
    r_j = ln(P_j / P_{j-1}) / window_s on s / sqrt(P_j P_{j-1}) and taking the intercept gives
    sigma_lin from the record itself: > 0 means the growth never stops (divergent flutter),
    <= 0 that it saturates (a limit cycle of finite amplitude). With s = 0 (linear hinge) the
    intercept is the mean rate. The intercept's standard error is inf when the amplitudes
    span too narrow a range of s/A to extrapolate.
    """
    p = np.asarray(window_peaks_rad, dtype=float).ravel()
    if p.size < 4:
        raise ValueError(f"large_amplitude_growth_rate: need at least 4 window peaks, got {p.size}")
    if not (np.all(np.isfinite(p)) and np.all(p > 0.0)):
        raise ValueError("large_amplitude_growth_rate: window peaks must be finite and > 0")
    if not (math.isfinite(window_s) and window_s > 0.0):
        raise ValueError(f"large_amplitude_growth_rate: window_s = {window_s!r} must be > 0")
    if not (math.isfinite(freeplay_rad) and freeplay_rad >= 0.0):
        raise ValueError(f"large_amplitude_growth_rate: freeplay_rad = {freeplay_rad!r} must be >= 0")
    r = np.log(p[1:] / p[:-1]) / window_s
    n = r.size
    if freeplay_rad == 0.0:
        se = float(np.std(r, ddof=1) / math.sqrt(n))
        return float(np.mean(r)), se
    d = freeplay_rad / np.sqrt(p[1:] * p[:-1])
    dc = d - d.mean()
    sxx = float(np.sum(dc ** 2))
    if sxx <= (1e-9 * max(float(np.max(d)), 1e-300)) ** 2 * n:
        return float(np.mean(r)), float("inf")
    slope = float(np.sum(dc * (r - r.mean())) / sxx)
    icpt = float(r.mean() - slope * d.mean())
    resid = r - (icpt + slope * d)
    s2 = float(np.sum(resid ** 2)) / (n - 2)
    se = math.sqrt(s2 * (1.0 / n + d.mean() ** 2 / sxx))
    return icpt, se


# =========================================================================== the settled call
#
# One classifier for every consumer (flutter-sim simulate, the sweep, bag analysis, the node's
# settled label): :func:`classify_record` decides from the dynamics of the record -- escape,
# the decay or growth of the swing envelope with its standard error, the largest Lyapunov
# exponent with its confidence interval, the return of the orbit to a Poincare section --
# not from how one window looks. :func:`classify_case` runs the paper's case (rigid pitch
# alpha0, freeplay s) and calls it; :func:`settled_label` is the one call the node needs.

#: every word a settled call can carry: the paper's four, then quasi-periodic motion (a torus:
#: lambda_1 = 0, no return to the section) and a forced response (inputs drive the fin)
SETTLED_REGIMES = REGIMES

#: the runs count as divergent once |alpha| exceeds this many times max(alpha0, s) (the sweep's
#: bound since the Fig. 9/10 maps; simulate and the node use the same rule)
DIVERGENCE_BOUND_FACTOR = 50.0
#: the reference pitch of the bound when neither alpha0 nor s is given (the paper's alpha0)
_BOUND_REFERENCE_RAD = math.radians(0.1)


def divergence_bound_rad(alpha0_rad: float, freeplay_rad: float = 0.0) -> float:
    """The amplitude bound [rad] past which a run has escaped (divergent):
    DIVERGENCE_BOUND_FACTOR x max(|alpha0|, s), with the paper's alpha0 = 0.1 deg when both are
    0 (a forced run from rest). One rule for simulate, the sweep and the node, so that escape
    times agree between them."""
    a, s = abs(float(alpha0_rad)), float(freeplay_rad)
    if not (math.isfinite(a) and math.isfinite(s) and s >= 0.0):
        raise ValueError(f"divergence_bound_rad: alpha0_rad = {alpha0_rad!r}, freeplay_rad = "
                         f"{freeplay_rad!r} must be finite (s >= 0)")
    ref = max(a, s)
    return DIVERGENCE_BOUND_FACTOR * (ref if ref > 0.0 else _BOUND_REFERENCE_RAD)


@dataclass(frozen=True)
class CallRules:
    """Thresholds of :func:`classify_record` (dimensionless unless stated).

    envelope_t: |slope| / standard error of the fit ln a_k ~ sigma t (a_k: the swings' half
    amplitudes) above which the envelope decays or grows at all; envelope_ratio: ... and it
    changes by more than this factor over the analysed window; still_fraction: a decay or
    growth whose slope at the window's end (quadratic fit) is below this fraction of its mean
    slope is levelling off (toward a limit cycle), not a decay/growth; rest_fraction: swings
    below this x the initial pitch (or s) are at rest (damped); section_tolerance: the orbit
    returns to the Poincare section (90th percentile of |m_(i+P) - m_i| below this x the
    peak-to-peak amplitude, for the maxima and the minima); max_period: longest period tried
    (section crossings); min_crossings: fewer section crossings cannot be called periodic,
    quasi-periodic or chaotic; chaos_k: the 0-1 test value above which an aperiodic record
    without a Lyapunov estimate is called chaotic (at most 0.6 confidence).
    """

    envelope_t: float = 3.0
    envelope_ratio: float = 1.25
    still_fraction: float = 0.35
    rest_fraction: float = 1e-6
    section_tolerance: float = 0.05
    max_period: int = 16
    min_crossings: int = 8
    chaos_k: float = 0.5
    swing_fraction: float = 0.1


_DEFAULT_RULES = CallRules()


@dataclass(frozen=True)
class RegimeCall:
    """The settled call of one run (:func:`classify_record`).

    regime: a SETTLED_REGIMES word; settled: the motion has settled into it (False: still
    growing toward a limit cycle, or too short to tell); confidence 0.5..1; reason: the rule
    that decided, in words; amplitude_rad: half the peak-to-peak pitch of the analysed window
    [rad]; mean_rad: its mean [rad]; frequency_hz: dominant frequency [Hz]; period_s and
    period_loops: for lco, the orbit's period [s] and its number of loops (returns to the
    Poincare section alpha' = 0, alpha'' < 0 per period: 1 = period-1, 2 = period-2, ...);
    decay_rate_1_s: for damped, the envelope's decay rate -sigma [1/s] (> 0);
    growth_rate_1_s, growth_se_1_s: the envelope slope sigma [1/s] and its standard error;
    lyapunov_1_s, lyapunov_ci_1_s: lambda_1 and the half-width of its 95 % interval [1/s] (NaN:
    not measured); forced: inputs drive the run; unforced_regime: what the unforced system
    does at this condition (forced runs; None: unknown); escape_time_s: when the run left the
    amplitude bound [s] (NaN: it did not); statistics: the numbers behind the call.
    """

    regime: str
    settled: bool
    confidence: float
    reason: str
    amplitude_rad: float = float("nan")
    mean_rad: float = float("nan")
    frequency_hz: float = float("nan")
    period_s: float = float("nan")
    period_loops: int = 0
    decay_rate_1_s: float = float("nan")
    growth_rate_1_s: float = float("nan")
    growth_se_1_s: float = float("nan")
    lyapunov_1_s: float = float("nan")
    lyapunov_ci_1_s: float = float("nan")
    forced: bool = False
    unforced_regime: str | None = None
    escape_time_s: float = float("nan")
    statistics: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready (NaN -> None); amplitude also in degrees."""
        d = asdict(self)
        d["amplitude_deg"] = math.degrees(self.amplitude_rad)
        for k, v in list(d.items()):
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        d["statistics"] = {k: (v if math.isfinite(v) else None)
                           for k, v in self.statistics.items()}
        return d


def _lyapunov_pair(lyapunov) -> tuple[float, float]:
    """(lambda_1, CI half-width) from a LyapunovResult, a (value, half-width) pair or None."""
    if lyapunov is None:
        return float("nan"), float("nan")
    if hasattr(lyapunov, "lambda1_1_s"):
        return float(lyapunov.lambda1_1_s), float(lyapunov.ci_1_s)
    lam, ci = lyapunov
    return float(lam), float(ci)


def _lyapunov_sign(lam: float, ci: float) -> int:
    if not (math.isfinite(lam) and math.isfinite(ci)):
        return 0
    return 1 if lam - ci > 0.0 else (-1 if lam + ci < 0.0 else 0)


def _section_return(t: np.ndarray, values: np.ndarray, is_max: np.ndarray, scale: float,
                    max_period: int, tol: float) -> tuple[int, float, float]:
    """t, values, is_max: times [s], values and kind of the swing-filtered extrema.
    Smallest period P (in loops) after which the orbit returns to the Poincare section
    alpha' = 0, alpha'' < 0 (the maxima) and to alpha' = 0, alpha'' > 0 (the minima) within
    tol x scale (90th percentile of |m_(i+P) - m_i|), with that error and the period [s] (P
    times the mean time between crossings). The repeat must hold at the lag of P and at the
    multiple of P nearest half the record (a torus near a resonance drifts). (0, best error, NaN) when no P <= max_period returns."""
    best = float("inf")
    tm, vm = t[is_max], values[is_max]
    vn = values[~is_max]
    for p in range(1, max_period + 1):
        if vm.size < 3 * p or vn.size < 3 * p:
            break
        errs = []
        for v in (vm, vn):
            d = np.abs(v[p:] - v[:-p])
            k = int(0.9 * (d.size - 1))
            errs.append(float(np.partition(d, k)[k]) / scale)
        err = max(errs)
        if err <= tol:
            # a periodic orbit repeats after any multiple of P; a torus near a resonance
            # (a rotation number close to p/q) passes at P but drifts: its error grows with
            # the lag, so the repeat is checked again across half the record
            # (with twice the tolerance: a limit cycle still converging drifts slowly too)
            far = max(1, (min(vm.size, vn.size) // 2) // p) * p
            far_err = 0.0
            for v in (vm, vn):
                d = np.abs(v[far:] - v[:-far])
                if d.size:
                    k = int(0.9 * (d.size - 1))
                    far_err = max(far_err, float(np.partition(d, k)[k]) / scale)
            if far_err > 2.0 * tol:
                err = max(err, 0.5 * far_err)
        if err <= tol:
            # P times the mean spacing of the section crossings (over hundreds of loops the
            # sample quantisation of each crossing time averages out)
            return p, err, float(p * (tm[-1] - tm[0]) / (tm.size - 1))
        best = min(best, err)
    return 0, best, float("nan")


def _envelope(t: np.ndarray, ext_idx: np.ndarray, ext_val: np.ndarray):
    """Swing half amplitudes a_k = |e_(k+1) - e_k| / 2 at the mid times, and the fit
    ln a_k ~ sigma t: (sigma [1/s], its standard error, end slope of a quadratic fit [1/s],
    ln(a_end / a_start) fitted)."""
    if ext_idx.size < 4:
        return float("nan"), float("inf"), float("nan"), 0.0
    a = 0.5 * np.abs(np.diff(ext_val))
    tm = 0.5 * (t[ext_idx[1:]] + t[ext_idx[:-1]])
    ok = a > 0.0
    if np.count_nonzero(ok) < 4:
        return float("nan"), float("inf"), float("nan"), 0.0
    ta, la = tm[ok], np.log(a[ok])
    tc = ta - ta.mean()
    sxx = float(np.sum(tc ** 2))
    if sxx <= 0.0:
        return float("nan"), float("inf"), float("nan"), 0.0
    sigma = float(np.sum(tc * (la - la.mean())) / sxx)
    resid = la - la.mean() - sigma * tc
    se = math.sqrt(float(np.sum(resid ** 2)) / max(ta.size - 2, 1) / sxx)
    end = float("nan")
    if ta.size >= 6:
        c2, c1, _ = np.polyfit(ta - ta[0], la, 2)
        end = float(c1 + 2.0 * c2 * (ta[-1] - ta[0]))
    return sigma, se, end, sigma * float(ta[-1] - ta[0])


def classify_record(time_s, pitch_rad, *, freeplay_rad: float = 0.0,
                    initial_pitch_rad: float | None = None, diverged: bool = False,
                    linear: bool = False, lyapunov=None, outer_growth_1_s: float | None = None,
                    forced: bool = False, unforced=None, settle_fraction: float = 0.5,
                    rules: CallRules | None = None) -> RegimeCall:
    """The settled regime of a finished pitch record alpha(t), from its dynamics.

    time_s, pitch_rad: (n,) [s], [rad], n >= 16; the last (1 - settle_fraction) is analysed.
    freeplay_rad: half gap s [rad]; initial_pitch_rad: alpha0 (default: max |alpha| over the
    first tenth); diverged: the run left its amplitude bound (:func:`divergence_bound_rad`);
    linear: the hinge is linear (no freeplay): the response is a sum of modes;
    lyapunov: the largest Lyapunov exponent over the analysed window, a
    flutter_sim.analysis.lyapunov.LyapunovResult or (lambda_1, CI half-width) [1/s], or None;
    outer_growth_1_s: growth rate of the linear outer region (< 0: below U_f, the response
    is bounded); forced: inputs (turbulence, excitation, commands) drive the run;
    unforced: what the unforced system does at this condition (a RegimeCall or a word).

    The rules, in order (docs/regimes.md):

    1. **divergent** -- the run escaped (diverged or non-finite samples).
    2. **forced** -- a driven run is a forced response, whatever its look; unforced_regime
       carries the unforced system's call (never chaotic for a linear fin: it has none).
    3. **damped** -- the motion decays: the swings are at rest (below rest_fraction x alpha0),
       or their envelope ln a_k falls with a slope sigma < 0 beyond envelope_t standard errors,
       by more than envelope_ratio over the window and still falling at its end, or lambda_1 <
       0 beyond its interval with the envelope falling at least half as fast (an attracting
       equilibrium). Reported decay rate -sigma (or
       -lambda_1). Never when lambda_1 > 0 beyond its interval.
    4. **growth** -- the envelope grows the same way: divergent (linear fin, or above U_f: an
       exponential flutter growth that has not yet escaped, settled = False), or below U_f a
       growth toward a limit cycle: lco, settled = False.
    5. a linear fin is damped (sigma <= 0, near neutral) or divergent: no lco, no chaos.
    6. **chaotic** -- lambda_1 > 0 beyond its 95 % interval.
    7. **lco** -- the orbit returns to the Poincare section after P loops (maxima and minima
       repeat within section_tolerance x the peak-to-peak): period P, period_s, amplitude.
    8. **quasi_periodic** -- bounded, sustained, not returning, lambda_1 within its interval
       of 0. Without a Lyapunov estimate the 0-1 test decides between quasi_periodic and a
       provisional chaotic (confidence <= 0.6, reason says so).
    """
    th = rules or _DEFAULT_RULES
    t = np.asarray(time_s, dtype=float).ravel()
    x = np.asarray(pitch_rad, dtype=float).ravel()
    if t.size != x.size:
        raise ValueError(f"classify_record: time_s has {t.size} samples, pitch_rad {x.size}")
    if t.size < 16:
        raise ValueError(f"classify_record: need at least 16 samples, got {t.size}")
    if not (math.isfinite(freeplay_rad) and freeplay_rad >= 0.0):
        raise ValueError(f"classify_record: freeplay_rad = {freeplay_rad!r} must be >= 0")
    if not 0.0 <= settle_fraction < 1.0:
        raise ValueError(f"classify_record: settle_fraction = {settle_fraction!r} must be in [0, 1)")
    lam, ci = _lyapunov_pair(lyapunov)
    lsign = _lyapunov_sign(lam, ci)
    unforced_word = getattr(unforced, "regime", unforced)
    finite = np.isfinite(x)
    base = dict(lyapunov_1_s=lam, lyapunov_ci_1_s=ci, forced=bool(forced),
                unforced_regime=unforced_word)
    if diverged or not finite.all():
        n_ok = int(np.argmin(finite)) if not finite.all() else x.size
        xs = x[:n_ok]
        amp = _half_range(xs)
        return RegimeCall("divergent", True, 1.0, "the run left the amplitude bound (escape)",
                          amplitude_rad=amp, mean_rad=float(xs.mean()) if xs.size else math.nan,
                          escape_time_s=float(t[max(n_ok - 1, 0)]), **base)
    if initial_pitch_rad is None:
        a0 = float(np.max(np.abs(x[: max(1, x.size // 10)])))
    else:
        a0 = abs(float(initial_pitch_rad))
    start = min(int(settle_fraction * x.size), x.size - 16)
    tw, w = t[start:], x[start:]
    amp = _half_range(w)
    mean = float(w.mean())
    freq, entropy = _dominant_frequency(w, float(np.median(np.diff(tw))))
    ext_idx, ext_val = _extrema(w)
    ext_idx, ext_val, is_max = _swings(w, ext_idx, ext_val, th.swing_fraction * 2.0 * amp)
    sigma, se, end_slope, log_change = _envelope(tw, ext_idx, ext_val)
    stats = {"initial_amplitude_rad": a0, "freeplay_rad": float(freeplay_rad),
             "window_s": float(tw[-1] - tw[0]), "crossings": float(np.count_nonzero(is_max)),
             "envelope_log_change": log_change, "envelope_end_slope_1_s": end_slope,
             "spectral_entropy": entropy}
    common = dict(amplitude_rad=amp, mean_rad=mean, frequency_hz=freq, growth_rate_1_s=sigma,
                  growth_se_1_s=se, statistics=stats, **base)
    if forced:
        why = "inputs drive the run: a forced response"
        if unforced_word is not None:
            why += f"; the unforced system at this condition is {unforced_word}"
        return RegimeCall("forced", True, 1.0, why, **common)
    ref = max(a0, float(freeplay_rad))
    if amp <= th.rest_fraction * ref or amp == 0.0:
        rate = -lam if math.isfinite(lam) else (-sigma if math.isfinite(sigma) else math.nan)
        return RegimeCall("damped", True, 1.0, "at rest (no motion left)",
                          decay_rate_1_s=rate, **common)
    t_stat = abs(sigma) / se if (math.isfinite(sigma) and se > 0.0) else (
        math.inf if math.isfinite(sigma) and sigma != 0.0 else 0.0)
    trend = math.log(th.envelope_ratio)
    still = (math.isnan(end_slope) or (end_slope / sigma >= th.still_fraction
                                       if sigma != 0.0 else False))
    decaying = (math.isfinite(sigma) and sigma < 0.0 and t_stat >= th.envelope_t
                and log_change <= -trend and still)
    growing = (math.isfinite(sigma) and sigma > 0.0 and t_stat >= th.envelope_t
               and log_change >= trend and still)
    stats["envelope_t"] = t_stat
    conf_env = _confidence(min(t_stat / th.envelope_t - 1.0, abs(log_change) / trend - 1.0))
    if decaying and lsign <= 0:
        return RegimeCall("damped", True, conf_env,
                          f"the swing envelope decays at {-sigma:.4g} 1/s",
                          decay_rate_1_s=-lam if math.isfinite(lam) else -sigma, **common)
    if growing:
        if linear or not (outer_growth_1_s is not None and outer_growth_1_s < 0.0):
            return RegimeCall("divergent", False, conf_env,
                              f"the envelope grows at {sigma:.4g} 1/s (no escape yet)", **common)
        return RegimeCall("lco", False, 0.5 + 0.25 * (conf_env - 0.5) * 2.0,
                          f"below U_f the envelope grows at {sigma:.4g} 1/s toward a limit "
                          f"cycle", **common)
    if linear:
        if math.isfinite(sigma) and sigma > 0.0:
            return RegimeCall("divergent", False, 0.5, "linear fin, near neutral, growing",
                              **common)
        return RegimeCall("damped", True, 0.5, "linear fin, near neutral, not growing",
                          decay_rate_1_s=-sigma if math.isfinite(sigma) else math.nan, **common)
    n_cross = int(np.count_nonzero(is_max))
    if lsign > 0:
        margin = (lam - ci) / ci if ci > 0 else 1.0
        return RegimeCall("chaotic", True, _confidence(margin),
                          f"lambda_1 = {lam:.4g} +- {ci:.2g} 1/s > 0", **common)
    if lsign < 0 and not decaying and math.isfinite(sigma) and sigma <= 0.5 * lam:
        # an attracting equilibrium: the envelope falls too (a limit cycle being approached
        # has lambda_1 -> 0- over a short window but a level envelope)
        margin = (-lam - ci) / ci if ci > 0 else 1.0
        return RegimeCall("damped", True, _confidence(margin),
                          f"lambda_1 = {lam:.4g} +- {ci:.2g} 1/s < 0: an attracting "
                          f"equilibrium", decay_rate_1_s=-lam, **common)
    if n_cross < th.min_crossings:
        return RegimeCall("lco", False, 0.5, f"only {n_cross} section crossings: too short "
                          f"to tell", **common)
    p, err, period_s = _section_return(tw[ext_idx], ext_val, is_max, 2.0 * amp, th.max_period,
                                       th.section_tolerance)
    stats["section_error"] = err
    if p:
        margin = 1.0 - err / th.section_tolerance
        return RegimeCall("lco", True, _confidence(margin),
                          f"period-{p} orbit: returns to the Poincare section after {p} "
                          f"loop{'s' if p > 1 else ''}", period_s=period_s, period_loops=p,
                          **common)
    if math.isfinite(lam):
        return RegimeCall("quasi_periodic", True, 0.5 + 0.5 * min(1.0, err / th.section_tolerance - 1.0),
                          f"no return to the section, lambda_1 = {lam:.3g} +- {ci:.2g} 1/s "
                          f"holds 0", **common)
    maxima, minima = ext_val[is_max], ext_val[~is_max]
    parts = [v for v in (maxima, minima) if v.size >= 16]
    k01 = float(np.mean([zero_one_test(v) for v in parts])) if parts else 0.0
    stats["k_01"] = k01
    if k01 > th.chaos_k:
        return RegimeCall("chaotic", True, min(0.6, _confidence((k01 - th.chaos_k) / (1 - th.chaos_k))),
                          f"no lambda_1 measured; 0-1 test K = {k01:.2f} (provisional)", **common)
    return RegimeCall("quasi_periodic", True, 0.5, f"no return to the section, 0-1 test "
                      f"K = {k01:.2f}, no lambda_1 measured", **common)


def lyapunov_of_record(ss, nonlinearity, x0, duration_s: float, sample_rate_hz: float,
                       settle_fraction: float = 0.5, bound_rad: float = math.inf):
    """lambda_1 with its interval over the analysed window [settle_fraction T, T] of the run
    from the state x0 (n_states,): the exact tangent map along the same trajectory
    (flutter_sim.analysis.lyapunov.TangentMap). Returns a LyapunovResult."""
    from flutter_sim.analysis.lyapunov import TangentMap

    tm = TangentMap(ss, nonlinearity, 1.0 / float(sample_rate_hz))
    return tm.exponents(x0, float(duration_s), transient_s=settle_fraction * float(duration_s),
                        amplitude_bound_rad=bound_rad)


def classify_case(model, airspeed_m_s: float, freeplay_rad: float, alpha0_rad: float,
                  duration_s: float, *, air_density_kg_m3: float = 1.225,
                  structural_damping: float | None = None, sample_rate_hz: float = 2000.0,
                  preload_rad: float = 0.0, settle_fraction: float = 0.5,
                  lyapunov: bool = True, return_record: bool = False):
    """Run the paper's case (rigid pitch alpha0 [rad], freeplay half-gap s [rad], no inputs)
    for duration_s [s] and call it (:func:`classify_record`, lambda_1 over the analysed
    window from the tangent map). Returns the RegimeCall, or (call, time_s, pitch_rad) with
    return_record. The quiet twin of a forced run, and the settled label of the node."""
    from flutter_sim.analysis.conditions import flight_mach, outer_region_growth_rate
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator

    u = float(airspeed_m_s)
    s = float(freeplay_rad)
    hinge = Freeplay(float(model.basis.k_alpha), s, preload_rad=float(preload_rad))
    bound = divergence_bound_rad(alpha0_rad, s)
    sim = Simulator(model, FlightCondition(u, air_density_kg_m3, mach=flight_mach(model, u)),
                    hinge, sample_rate_hz=sample_rate_hz, initial_pitch_rad=alpha0_rad,
                    structural_damping=structural_damping, amplitude_bound_rad=bound)
    x0 = np.array(sim.state, dtype=float)
    n = int(round(duration_s * sim.sample_rate_hz)) + 1
    block = sim.advance(n)
    outer = outer_region_growth_rate(model, u, air_density_kg_m3, structural_damping)
    linear = s == 0.0 and preload_rad == 0.0
    lyap = None
    if lyapunov and not block.diverged and len(block) >= 16:
        lyap = lyapunov_of_record(sim.ss, hinge, x0, float(block.time_s[-1]),
                                  sim.sample_rate_hz, settle_fraction)
    call = classify_record(block.time_s, block.pitch_rad, freeplay_rad=s,
                           initial_pitch_rad=alpha0_rad, diverged=bool(block.diverged),
                           linear=linear, lyapunov=lyap, outer_growth_1_s=outer,
                           settle_fraction=settle_fraction)
    if return_record:
        return call, block.time_s, block.pitch_rad
    return call


#: how long the node's quiet twin runs [s] (the settled label): 2 T of the acceptance grid
SETTLED_TWIN_S = 16.0


def settled_label(model, airspeed_m_s: float, air_density_kg_m3: float, freeplay_rad: float,
                  alpha0_rad: float, *, structural_damping: float | None = None,
                  preload_rad: float = 0.0, duration_s: float = SETTLED_TWIN_S,
                  sample_rate_hz: float = 2000.0) -> RegimeCall:
    """The node's settled label at its current condition in one call: the quiet twin (the
    unforced run from the rigid pitch alpha0) classified by :func:`classify_case`. About
    0.5-2 s of CPU for 16 s (run it off the publishing thread)."""
    return classify_case(model, airspeed_m_s, freeplay_rad, alpha0_rad, duration_s,
                         air_density_kg_m3=air_density_kg_m3,
                         structural_damping=structural_damping, preload_rad=preload_rad,
                         sample_rate_hz=sample_rate_hz)


class RegimeMonitor:
    """The live classification: the batch rules on a sliding window of the latest ``window_s``
    seconds, fed block by block, with the rules a live display needs so that it does not flap,
    and the settled call (:func:`classify_record`) of the record since the last change, which
    the estimate converges to (``settled``, see :meth:`update`; :meth:`set_reference` gives it
    the quiet twin's lambda_1, :meth:`set_forced` says inputs drive the run).

    ``update(pitch_block, diverged)`` appends a block of samples (at ``sample_rate_hz``) and
    returns the *published* estimate, or None while there is no call yet. The published call
    follows these rules (docs/node.md, "Regime rules"):

    * **divergent only on a halt.** ``divergent`` comes only with ``diverged=True`` (the run
      stopped at the amplitude bound), at once, with confidence 1, and latches until
      :meth:`reset`. A window whose envelope grows while the run goes on is a sustained motion
      of unknown bound: it is called ``lco`` with ``statistics["growing"] = 1``.
    * **enough motion to judge.** No call before the window holds ``window_s`` of samples taken
      after ``settle_s`` from the start (the initial transient is not the settled motion the
      paper classifies), nor, after :meth:`mark_change` (a live parameter change), before a
      whole window lies after the change; until then the previous call stands. ``chaotic``
      further needs at least 2 x 16 swing-filtered extrema in the window (the 0-1 test on the
      maxima and on the minima, 16 values each); with fewer it is called ``lco``.
    * **minimum dwell.** A new call replaces the published one only after it was the window's
      call in ``min_updates`` consecutive updates spanning at least ``dwell_s`` of samples, and
      in at least ``majority`` of the last ``history`` updates (a chaotic orbit has windows
      between its jumps that look periodic or quiet: they do not flip the call).
    * **amplitude hysteresis.** Between ``damped`` (a sustained small oscillation) and the
      sustained regimes the amplitude threshold has a band: once ``lco``/``chaotic`` is
      published, a small amplitude counts as ``damped`` only below ``hysteresis`` x the small
      bound, and once ``damped`` is published ``lco`` needs above 1 / ``hysteresis`` x it.

    The published confidence is the mean window confidence of the published call over the last
    ``history`` eligible updates times the fraction of them that agreed with it.
    ``statistics`` carries the window's numbers plus ``window_regime`` (index in REGIMES of the
    latest window's own call), ``growing``, ``agreement`` and ``held`` (1 when the window's
    call differs from the published one). The reference 'initial' amplitude is the largest
    |alpha| in the first ``initial_s`` seconds (or ``initial_pitch_rad`` when given).
    """

    def __init__(self, sample_rate_hz: float, window_s: float = 0.5, freeplay_rad: float = 0.0,
                 *, initial_s: float | None = None, initial_pitch_rad: float | None = None,
                 thresholds: RegimeThresholds | None = None, settle_s: float | None = None,
                 dwell_s: float = 0.25, min_updates: int = 3, hysteresis: float = 0.8,
                 history: int = 10, majority: float = 0.6, forced: bool = False,
                 record_s: float = 32.0, settle_record_s: float = 8.0,
                 settle_every_s: float = 1.0, settle_checks: int = 3,
                 linear: bool | None = None, outer_growth_1_s: float | None = None,
                 settle_runner=None):
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
            raise ValueError(f"RegimeMonitor: sample_rate_hz = {sample_rate_hz!r} must be > 0")
        if not (math.isfinite(window_s) and window_s > 0.0):
            raise ValueError(f"RegimeMonitor: window_s = {window_s!r} must be > 0")
        n = int(round(window_s * sample_rate_hz))
        if n < 16:
            raise ValueError(f"RegimeMonitor: window_s * sample_rate_hz = {n} samples; need >= 16")
        if not (math.isfinite(freeplay_rad) and freeplay_rad >= 0.0):
            raise ValueError(f"RegimeMonitor: freeplay_rad = {freeplay_rad!r} must be >= 0")
        settle = window_s if settle_s is None else float(settle_s)
        if not (math.isfinite(settle) and settle >= 0.0):
            raise ValueError(f"RegimeMonitor: settle_s = {settle_s!r} must be >= 0")
        if not (math.isfinite(dwell_s) and dwell_s >= 0.0):
            raise ValueError(f"RegimeMonitor: dwell_s = {dwell_s!r} must be >= 0")
        if int(min_updates) < 1 or int(history) < 1:
            raise ValueError(f"RegimeMonitor: min_updates = {min_updates!r} and history = "
                             f"{history!r} must be >= 1")
        if not 0.0 < majority <= 1.0:
            raise ValueError(f"RegimeMonitor: majority = {majority!r} must be in (0, 1]")
        if not 0.0 < hysteresis <= 1.0:
            raise ValueError(f"RegimeMonitor: hysteresis = {hysteresis!r} must be in (0, 1]")
        self.sample_rate_hz = float(sample_rate_hz)
        self.window_s = float(window_s)
        self.freeplay_rad = float(freeplay_rad)
        self.thresholds = thresholds or _DEFAULT_THRESHOLDS
        self._n = n
        self._settle_n = int(round(settle * sample_rate_hz))
        self._dwell_n = int(round(dwell_s * sample_rate_hz))
        self._min_updates = int(min_updates)
        self._hysteresis = float(hysteresis)
        self._history_len = int(history)
        self._majority = float(majority)
        init = 0.1 * window_s if initial_s is None else float(initial_s)
        if not (math.isfinite(init) and init > 0.0):
            raise ValueError(f"RegimeMonitor: initial_s = {initial_s!r} must be > 0")
        self._n_init = max(1, int(round(init * sample_rate_hz)))
        self._fixed_initial = None if initial_pitch_rad is None else abs(float(initial_pitch_rad))
        self._buf = np.zeros(2 * n)  # linear buffer, compacted when full: no per-call reallocation
        for name, v in (("record_s", record_s), ("settle_record_s", settle_record_s),
                        ("settle_every_s", settle_every_s)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"RegimeMonitor: {name} = {v!r} must be > 0")
        if settle_record_s > record_s:
            raise ValueError(f"RegimeMonitor: settle_record_s = {settle_record_s!r} must be <= "
                             f"record_s = {record_s!r}")
        if int(settle_checks) < 1:
            raise ValueError(f"RegimeMonitor: settle_checks = {settle_checks!r} must be >= 1")
        self._rec_n = int(round(record_s * sample_rate_hz))
        self._settle_rec_n = max(16, int(round(settle_record_s * sample_rate_hz)))
        self._settle_every_n = max(1, int(round(settle_every_s * sample_rate_hz)))
        self._settle_checks = int(settle_checks)
        self._linear = linear
        self._outer = outer_growth_1_s
        self._forced = bool(forced)
        self._reference: RegimeCall | None = None
        self._rec = np.zeros(2 * self._rec_n)
        # settle_runner(job, done): runs job() (a settled call, 10-100 ms of CPU) elsewhere and
        # calls done(result) there; None: inline. A result is applied at the next update if
        # its record is still the current one (the generation), so a live publisher never
        # waits for the batch call (the node: a worker thread).
        self._runner = settle_runner
        self._results: deque = deque()
        self._busy = False
        self._generation = 0         # of the record (the settled call's input)
        self._condition = 0          # of the condition (the quiet twin's reference)
        self.reset()

    def reset(self, initial_pitch_rad: float | None = None) -> None:
        """Forget the window, the calls, the initial amplitude and the divergence latch."""
        if initial_pitch_rad is not None:
            self._fixed_initial = abs(float(initial_pitch_rad))
        self._condition += 1
        self._len = 0
        self._seen = 0
        self._initial = 0.0
        self._diverged = False
        self._eligible_from = self._settle_n + self._n   # samples seen before the first call
        self._pending: str | None = None
        self._pending_samples = 0
        self._pending_updates = 0
        self._history: list[tuple[str, float]] = []
        self.published: str | None = None
        self.window: RegimeEstimate | None = None     # the latest window's own call
        self.last: RegimeEstimate | None = None       # the latest published estimate
        self._reset_record()

    # ----------------------------------------------------------------- the settled call
    def _reset_record(self) -> None:
        self._generation += 1        # a settled call of an earlier record is dropped
        self._rec_len = 0
        self._rec_seen = 0            # samples since the last change (the record's start)
        self._rec_dropped = 0         # of which dropped off the front (record_s cap)
        self._next_settle = self._settle_rec_n
        self._calls: list[str] = []
        self.settled_call: RegimeCall | None = None   # the latest batch call of the record
        self.settled: bool = False

    def set_forced(self, forced: bool) -> None:
        """Inputs drive the run (turbulence, excitation, commands) or no longer do: the
        published call is ``forced`` while they do (a driven fin is a forced response, not
        chaos). A change restarts the record of the settled call."""
        if bool(forced) != self._forced:
            self._forced = bool(forced)
            self._reset_record()

    @property
    def since_change_s(self) -> float:
        """Sim time since the record's start (the last change, reset or forced change) [s]."""
        return self._rec_seen / self.sample_rate_hz

    @property
    def condition_token(self) -> int:
        """Changes with every parameter change (:meth:`mark_change`) and reset:
        pass it to :meth:`set_reference` with a reference computed elsewhere meanwhile."""
        return self._condition

    def set_reference(self, call: RegimeCall | None, token: int | None = None) -> None:
        """The settled label of the current condition from its quiet twin
        (:func:`settled_label`): its lambda_1 and interval feed the record's settled call (the
        unforced run from alpha0 is the twin's trajectory), and a forced run reports its
        regime as unforced_regime. None forgets it (call after a parameter change). token
        (:attr:`condition_token` when the twin was started): a reference of a condition that
        has changed since is ignored; returns whether it was taken."""
        if token is not None and token != self._condition:
            return False
        self._reference = call
        return True

    def set_condition(self, *, linear: bool | None = None,
                      outer_growth_1_s: float | None = None) -> None:
        """What the model says about the current condition: linear hinge, and the outer
        region's growth rate (< 0: below U_f, bounded response)."""
        self._linear = linear
        self._outer = outer_growth_1_s

    def _append_record(self, block: np.ndarray) -> None:
        m = self._rec_n
        self._rec_seen += block.size
        if block.size >= m:
            self._rec[:m] = block[-m:]
            self._rec_dropped = self._rec_seen - m
            self._rec_len = m
            return
        if self._rec_len + block.size > self._rec.size:
            keep = m - block.size
            self._rec[:keep] = self._rec[self._rec_len - keep: self._rec_len]
            self._rec_len = keep
        self._rec[self._rec_len: self._rec_len + block.size] = block
        self._rec_len += block.size
        if self._rec_len > m:
            # the record holds the latest record_s: the first samples fall off
            drop = self._rec_len - m
            self._rec[:m] = self._rec[drop: self._rec_len]
            self._rec_len = m
            self._rec_dropped += drop

    def _settle(self, diverged: bool) -> None:
        """Re-run the batch call on the record every settle_every_s once it is long enough."""
        if self._rec_seen < self._next_settle and not diverged:
            return
        self._next_settle = self._rec_seen + self._settle_every_n
        x = self._rec[: self._rec_len]
        if x.size < 16:
            return
        if self._runner is not None and not diverged and self._busy:
            return                   # the last batch call is still running: skip this one
        t = (self._rec_dropped + np.arange(x.size)) / self.sample_rate_hz
        ref = self._reference
        lyap = None
        if ref is not None and math.isfinite(ref.lyapunov_1_s):
            lyap = (ref.lyapunov_1_s, ref.lyapunov_ci_1_s)
        a0 = self._fixed_initial if self._fixed_initial is not None else self._initial
        linear = self.freeplay_rad == 0.0 if self._linear is None else self._linear
        job = partial(classify_record, t, x.copy(), freeplay_rad=self.freeplay_rad,
                      initial_pitch_rad=a0, diverged=diverged, linear=linear, lyapunov=lyap,
                      outer_growth_1_s=self._outer, forced=self._forced,
                      unforced=None if ref is None else ref.regime)
        gen = self._generation
        if self._runner is None or diverged:   # a halt: the final call at once
            self._take_settled(job())
            return
        self._busy = True

        def done(call, gen=gen):
            self._results.append((gen, call))   # deque.append: safe from another thread

        self._runner(job, done)

    def _drain_settled(self) -> None:
        while self._results:
            gen, call = self._results.popleft()
            self._busy = False
            if gen == self._generation and isinstance(call, RegimeCall):
                self._take_settled(call)

    def _take_settled(self, call: "RegimeCall") -> None:
        self.settled_call = call
        self._calls = (self._calls + [call.regime])[-self._settle_checks:]
        self.settled = bool(call.settled and len(self._calls) == self._settle_checks
                            and all(c == call.regime for c in self._calls))

    def _with_settled(self, est: RegimeEstimate | None) -> RegimeEstimate | None:
        """The published estimate with the settled fields; once settled, the settled call's
        word and confidence replace the live window's."""
        call = self.settled_call
        unforced = None if self._reference is None else self._reference.regime
        if self._forced:
            amp = est.amplitude_rad if est is not None else (
                call.amplitude_rad if call is not None else float("nan"))
            freq = est.frequency_hz if est is not None else float("nan")
            stats = dict(est.statistics) if est is not None else {}
            return RegimeEstimate("forced", amp, freq, 0.0, 1.0, stats, settled=self.settled,
                                  settled_regime="forced" if self.settled else None,
                                  forced=True, unforced_regime=unforced)
        if est is None:
            return None
        if self.settled and call is not None:
            return replace(est, regime=call.regime, confidence=call.confidence, settled=True,
                           settled_regime=call.regime, unforced_regime=unforced)
        return replace(est, settled=False,
                       settled_regime=call.regime if call is not None else None,
                       unforced_regime=unforced)

    def mark_change(self) -> None:
        """A live parameter change: the published call stands until a whole window lies after
        it (the window before mixes two conditions); the settled call starts a new record
        (and forgets the reference: set the new condition's with :meth:`set_reference`)."""
        self._eligible_from = max(self._eligible_from, self._seen + self._n)
        self._reset_record()
        self._condition += 1
        self._reference = None
        self._pending, self._pending_samples, self._pending_updates = None, 0, 0

    def set_freeplay(self, freeplay_rad: float) -> None:
        if not (math.isfinite(freeplay_rad) and freeplay_rad >= 0.0):
            raise ValueError(f"RegimeMonitor: freeplay_rad = {freeplay_rad!r} must be >= 0")
        self.freeplay_rad = float(freeplay_rad)

    @property
    def samples_in_window(self) -> int:
        return min(self._len, self._n)

    def _append(self, block: np.ndarray) -> None:
        head = block[: max(0, self._n_init - self._seen)]
        head = head[np.isfinite(head)]
        if head.size:
            self._initial = max(self._initial, float(np.max(np.abs(head))))
        self._seen += block.size
        if block.size >= self._n:
            self._buf[: self._n] = block[-self._n:]
            self._len = self._n
            return
        if self._len + block.size > self._buf.size:
            keep = self._n - block.size
            self._buf[:keep] = self._buf[self._len - keep: self._len]
            self._len = keep
        self._buf[self._len: self._len + block.size] = block
        self._len += block.size

    def _candidate(self, est: RegimeEstimate) -> tuple[str, bool]:
        """The live word for a window's batch call (divergent only on a halt) and whether the
        window's envelope grows."""
        st = est.statistics
        growing = est.regime == "divergent"
        cand = "lco" if growing else est.regime
        if cand == "chaotic" and st.get("extrema", 0.0) < 32:
            cand = "lco"    # too few turning points to call aperiodic
        small = st.get("small_amplitude_rad", 0.0)
        amp = est.amplitude_rad
        if self.published in ("lco", "chaotic") and cand == "damped" and small > 0.0:
            # a small sustained motion: damped only clearly below the bound
            if amp > self._hysteresis * small and st.get("quarter_ratio", 1.0) >= self.thresholds.decay_ratio:
                cand = self.published
        elif self.published == "damped" and cand in ("lco", "chaotic") and not growing:
            if small > 0.0 and amp < small / self._hysteresis:
                cand = "damped"
        return cand, growing

    def update(self, pitch_block, diverged: bool = False) -> RegimeEstimate | None:
        """Append pitch samples [rad] (1-D) and return the published estimate (or None).

        The estimate carries ``settled``: the batch call (:func:`classify_record`) of the
        record since the last change (the latest record_s of it), re-run every
        settle_every_s once settle_record_s of it are in, agreed over settle_checks runs and
        settled itself; from then on the estimate's regime and confidence are that call's, so
        the live label converges to the settled one. While forced (:meth:`set_forced`) the
        regime is ``forced``."""
        block = np.asarray(pitch_block, dtype=float).ravel()
        self._drain_settled()
        if block.size:
            self._append(block)
            self._append_record(block)
        self._settle(bool(diverged or self._diverged))
        n_have = min(self._len, self._n)
        x = self._buf[self._len - n_have: self._len]
        a0 = self._fixed_initial if self._fixed_initial is not None else self._initial
        if diverged or self._diverged:
            first = not self._diverged
            self._diverged = True
            if first or self.last is None or self.last.regime != "divergent":
                if n_have >= 16:
                    est = _classify(np.arange(n_have) / self.sample_rate_hz, x, 0, a0,
                                    self.freeplay_rad, True, self.thresholds)
                else:
                    est = RegimeEstimate("divergent", float(np.max(np.abs(x))) if n_have else
                                         float("inf"), 0.0, 0.0, 1.0, {"diverged_flag": 1.0})
                self.published = "divergent"
                stats = dict(est.statistics, window_regime=float(REGIMES.index("divergent")),
                             growing=0.0, agreement=1.0, held=0.0)
                self.last = RegimeEstimate("divergent", est.amplitude_rad, est.frequency_hz,
                                           est.growth_rate_1_s, 1.0, stats)
            return self._publish(self.last)
        if self._seen < self._eligible_from or n_have < self._n:
            return self._publish(self.last)
        t = np.arange(n_have) / self.sample_rate_hz
        est = _classify(t, x, 0, a0, self.freeplay_rad, False, self.thresholds)
        self.window = est
        cand, growing = self._candidate(est)
        self._history = (self._history + [(cand, est.confidence)])[-self._history_len:]
        if cand == self.published:
            self._pending, self._pending_samples, self._pending_updates = None, 0, 0
        else:
            if cand == self._pending:
                self._pending_samples += block.size
                self._pending_updates += 1
            else:
                self._pending, self._pending_samples, self._pending_updates = cand, block.size, 1
            votes = sum(1 for r, _ in self._history if r == cand)
            if (self._pending_updates >= self._min_updates
                    and self._pending_samples >= self._dwell_n
                    and votes >= self._majority * len(self._history)):
                self.published = cand
                self._pending, self._pending_samples, self._pending_updates = None, 0, 0
        if self.published is None:
            return self._publish(None)
        agree = [c for r, c in self._history if r == self.published]
        agreement = len(agree) / len(self._history)
        confidence = float(np.mean(agree)) * agreement if agree else 0.0
        stats = dict(est.statistics, window_regime=float(REGIMES.index(est.regime)),
                     growing=float(growing), agreement=agreement,
                     held=float(cand != self.published))
        return self._publish(RegimeEstimate(self.published, est.amplitude_rad, est.frequency_hz,
                                            est.growth_rate_1_s, confidence, stats))

    def _publish(self, est: RegimeEstimate | None) -> RegimeEstimate | None:
        out = self._with_settled(est)
        if out is not None:
            self.last = out
        return out
