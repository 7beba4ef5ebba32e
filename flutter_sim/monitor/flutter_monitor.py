"""The reference flutter monitor, ROS-free: fed sample_block rows, it returns estimate rows.

Pipeline (the same for ``flutter-sim monitor BAG`` and the ``flutter_monitor`` node):

1. Channels: root pitch alpha [rad] and every tip normal acceleration [m/s^2] of sample_block
   (sensor noise included: what a test sees), band-passed 20-220 Hz (4th-order Butterworth,
   streaming) and decimated to about 500 Hz; airspeed from ``inputs.airspeed_m_s`` (air data).
2. Test points: a new point starts when the airspeed moves by more than 0.5 m/s; the first
   ``settle_s`` after it are skipped (the step's transient).
3. Every ``update_s`` of a point's data (from ``min_window_s`` on, the window growing up to
   ``max_window_s``): SSI-cov (monitor/ssi.py) on the window, channels scaled to unit
   variance; modes from the stabilisation diagram. At an excited point (the measured actuator
   position moves) the critical mode comes from the input-output estimate instead
   (monitor/frf.py: H1 over whole periods of the excitation, common-denominator fit). The critical mode is the least damped
   mode in the band at the first point, then the mode nearest in frequency to the previous
   point's critical mode (tracking); its partner for the ZW margin is tracked the same way
   (at the first point: the nearest mode below it). Uncertainty: the window is also cut into
   ``segments`` parts identified alone; the standard deviation of the mean of their values.
4. At a point's end: its final estimate (``final`` = 1) and the flutter prediction over the
   points so far (monitor/margin.py: ZW margin, damping extrapolation).
5. The onset detector (monitor/onset.py) on the band-passed pitch: an alarm edge is a row of
   its own at once.

Estimate rows follow the convention of monitor/estimates.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from flutter_sim.monitor.estimates import ESTIMATE_COLUMNS
from flutter_sim.monitor.margin import predict_damping, predict_zw
from flutter_sim.monitor.onset import OnsetDetector, OnsetSettings
from flutter_sim.monitor.ssi import ssi_cov, stable_modes

__all__ = ["MonitorSettings", "FlutterMonitor", "PointResult"]


@dataclass(frozen=True)
class MonitorSettings:
    band_hz: tuple = (20.0, 220.0)
    target_rate_hz: float = 500.0
    critical_band_hz: tuple = (50.0, 200.0)
    settle_s: float = 1.0
    min_window_s: float = 4.0
    max_window_s: float = 30.0
    update_s: float = 2.0
    block_rows: int = 40
    max_order: int = 40
    segments: int = 4
    airspeed_step_m_s: float = 0.5
    air_density_kg_m3: float = 1.225
    #: input-output estimate at excited points: the excitation's period [s] (a multisine on
    #: a 1 / io_period_s line grid), the fit band [Hz] and the fit order
    io_period_s: float = 4.0
    io_band_hz: tuple = (60.0, 170.0)
    io_order: int = 4
    onset: OnsetSettings = field(default_factory=OnsetSettings)


@dataclass(frozen=True)
class PointResult:
    """A point's final identification: airspeed [m/s], critical (f [Hz], zeta) with standard
    deviations, its ZW partner mode likewise (NaN if not found), end time [s]."""

    airspeed_m_s: float
    f_hz: float
    f_sd: float
    zeta: float
    zeta_sd: float
    f2_hz: float
    f2_sd: float
    zeta2: float
    zeta2_sd: float
    end_s: float


def _pick(modes, target_hz, lo_hz, hi_hz):
    cand = [m for m in modes if lo_hz <= m.frequency_hz <= hi_hz and m.damping_ratio > 0.0]
    if not cand:
        return None
    if target_hz is None:
        return min(cand, key=lambda m: m.damping_ratio)
    best = min(cand, key=lambda m: abs(m.frequency_hz - target_hz))
    return best if abs(best.frequency_hz - target_hz) <= 0.08 * target_hz else None


class FlutterMonitor:
    """Streaming monitor. ``push(rows, columns)`` takes sample_block rows (the column names
    of its dim[1] label) and returns the estimate rows completed (dicts over
    ESTIMATE_COLUMNS); ``finish()`` closes the current point."""

    def __init__(self, settings: MonitorSettings = MonitorSettings()) -> None:
        self.s = settings
        self.columns = None
        self.points: list = []
        self.point_index = -1
        self.u_point = None
        self.point_t0 = None
        self.buf = []            # decimated rows of the current point after settle
        self.buf_t = []
        self.last_update_n = 0
        self.crit_hz = None      # tracked critical-mode frequency
        self.partner_hz = None
        self.alarm = False
        self.prediction = (math.nan, math.nan, math.nan)
        self.prediction_damping = (math.nan, math.nan, math.nan)
        self.last_estimate = None
        self.t_last = math.nan

    # -- set-up on the first rows -------------------------------------------------------------
    def _setup(self, columns, t):
        self.columns = list(columns)
        idx = {c: i for i, c in enumerate(self.columns)}
        self.i_sec, self.i_nsec = idx["stamp_sec"], idx["stamp_nanosec"]
        self.i_u = idx["inputs.airspeed_m_s"]
        self.i_ch = [idx["root_pitch.position"]] + [
            i for c, i in idx.items() if c.startswith("tip_accel/")
            and c.endswith(".linear_acceleration.z")]
        # the measured actuator position delta last: the input of the input-output estimate
        self.i_ch.append(idx["inputs.actuator_rad"])
        dt = float(np.median(np.diff(t))) if t.size > 1 else 5e-4
        self.fs = 1.0 / dt
        self.dec = max(1, int(round(self.fs / self.s.target_rate_hz)))
        self.fs_d = self.fs / self.dec
        hi = min(self.s.band_hz[1], 0.45 * self.fs_d)
        self.sos = signal.butter(4, [self.s.band_hz[0], hi], btype="bandpass", fs=self.fs,
                                 output="sos")
        self.zi = np.repeat(signal.sosfilt_zi(self.sos)[:, :, None], len(self.i_ch), axis=2) * 0.0
        self.phase = 0
        self.onset = OnsetDetector(self.fs_d, self.s.onset)

    # -- streaming ---------------------------------------------------------------------------
    def push(self, rows: np.ndarray, columns) -> list:
        rows = np.asarray(rows, dtype=float)
        if rows.size == 0:
            return []
        if self.columns is None:
            c = list(columns)
            tt = rows[:, c.index("stamp_sec")] + rows[:, c.index("stamp_nanosec")] * 1e-9
            self._setup(columns, tt)
        t = rows[:, self.i_sec] + rows[:, self.i_nsec] * 1e-9
        u = rows[:, self.i_u]
        y, self.zi = signal.sosfilt(self.sos, rows[:, self.i_ch], axis=0, zi=self.zi)
        keep = (np.arange(rows.shape[0]) + self.phase) % self.dec == 0
        self.phase = (self.phase + rows.shape[0]) % self.dec
        yd, td, ud = y[keep], t[keep], u[keep]
        out = []
        for e in self.onset.push(td, yd[:, 0]):
            self.alarm = e.raised
            out.append(self._row(e.time_s, self._u_now(ud), final=0.0, est=self.last_estimate))
        # split at airspeed changes (test point boundaries)
        start = 0
        for k in range(td.size):
            if self.u_point is None or abs(ud[k] - self.u_point) > self.s.airspeed_step_m_s:
                out += self._take(yd[start:k], td[start:k])
                if self.u_point is not None:
                    out += self._close_point()
                self.u_point, self.point_t0 = float(ud[k]), float(td[k])
                self.point_index += 1
                self.buf, self.buf_t, self.last_update_n = [], [], 0
                start = k
        out += self._take(yd[start:], td[start:])
        if td.size:
            self.t_last = float(td[-1])
        return out

    def _u_now(self, ud):
        return float(ud[-1]) if ud.size else (self.u_point or math.nan)

    def _take(self, y, t) -> list:
        if not t.size:
            return []
        m = t >= self.point_t0 + self.s.settle_s
        if m.any():
            self.buf.append(y[m])
            self.buf_t.append(t[m])
        n = sum(b.shape[0] for b in self.buf)
        if n / self.fs_d >= self.s.min_window_s and \
                (n - self.last_update_n) / self.fs_d >= self.s.update_s:
            self.last_update_n = n
            est = self._identify()
            self.last_estimate = est
            return [self._row(float(self.buf_t[-1][-1]), self.u_point, 0.0, est)]
        return []

    def finish(self) -> list:
        """Close the current point (the end of a run): its final estimate."""
        return self._close_point() if self.u_point is not None else []

    # -- identification ----------------------------------------------------------------------
    def _window(self):
        y = np.concatenate(self.buf) if self.buf else np.zeros((0, len(self.i_ch)))
        n_max = int(self.s.max_window_s * self.fs_d)
        return y[-n_max:]

    def _modes(self, y):
        y = y[:, :-1]
        sd = y.std(axis=0)
        sd[sd == 0] = 1.0
        d = ssi_cov(y / sd, 1.0 / self.fs_d, self.s.block_rows, self.s.max_order,
                    f_range_hz=(self.s.band_hz[0], 0.48 * self.fs_d))
        return stable_modes(d)

    def _identify(self):
        """(f, f_sd, zeta, zeta_sd, f2, f2_sd, zeta2, zeta2_sd) of the current window."""
        from threadpoolctl import threadpool_limits

        # small matrices: one BLAS thread (a threaded BLAS spins on a busy 2-core machine)
        with threadpool_limits(1):
            return self._identify_window()

    def _identify_window(self):
        y = self._window()
        lo, hi = self.s.critical_band_hz
        if y.shape[0] < 4 * self.s.block_rows:
            return None
        modes = self._modes(y)
        crit = _pick(modes, self.crit_hz, lo, hi)
        if crit is None:
            return None
        partner_target = self.partner_hz
        below = [m for m in modes if lo <= m.frequency_hz < 0.97 * crit.frequency_hz
                 and m.damping_ratio > 0]
        partner = (_pick(modes, partner_target, lo, hi) if partner_target is not None else
                   (max(below, key=lambda m: m.frequency_hz) if below else None))
        excited = float(np.abs(y[:, -1]).max()) > 0.0
        io = self._io(y, crit.frequency_hz) if excited else None
        if io is not None:
            crit = io
            io_p = self._io(y, partner.frequency_hz, 0.08) if partner is not None else None
            partner = io_p if io_p is not None else partner
        segs = np.array_split(y, self.s.segments)
        vals = []
        for seg in segs:
            try:
                ms = self._modes(seg)
            except ValueError:
                continue
            c = self._io(seg, crit.frequency_hz) if io is not None else _pick(
                ms, crit.frequency_hz, lo, hi)
            p = None
            if partner is not None:
                p = (self._io(seg, partner.frequency_hz, 0.08) if io is not None else None) \
                    or _pick(ms, partner.frequency_hz, lo, hi)
            vals.append((c.frequency_hz if c else math.nan, c.damping_ratio if c else math.nan,
                         p.frequency_hz if p else math.nan, p.damping_ratio if p else math.nan))
        v = np.array(vals, dtype=float).reshape(-1, 4)

        def sd(col, fallback):
            # standard deviation of the mean of the segments' values, times the ratio of the
            # Student t to the normal 95 % quantile for their few degrees of freedom (3 for
            # 4 segments: 2.35 / 1.645), so that normal draws give intervals of t width
            x = v[:, col][np.isfinite(v[:, col])]
            if x.size < 2:
                return fallback
            from scipy.stats import t as student_t

            return float(x.std(ddof=1) / math.sqrt(x.size)
                         * student_t.ppf(0.95, x.size - 1) / 1.6448536)

        return (crit.frequency_hz, sd(0, crit.frequency_spread_hz), crit.damping_ratio,
                sd(1, max(crit.damping_spread, 0.3 * crit.damping_ratio)),
                partner.frequency_hz if partner else math.nan,
                sd(2, partner.frequency_spread_hz) if partner else math.nan,
                partner.damping_ratio if partner else math.nan,
                sd(3, 0.3 * partner.damping_ratio) if partner else math.nan)

    def _io(self, y, near_hz, tol=0.03):
        """The input-output estimate (monitor/frf.py) of the mode nearest near_hz, as a
        ModeEstimate, or None."""
        from flutter_sim.monitor.frf import io_modes
        from flutter_sim.monitor.ssi import ModeEstimate

        seg = self.s.io_period_s
        if y.shape[0] < seg * self.fs_d:
            return None
        sd = y[:, :-1].std(axis=0)
        sd[sd == 0] = 1.0
        n = int(y.shape[0] // int(round(seg * self.fs_d)) * int(round(seg * self.fs_d)))
        ms = io_modes(y[-n:, -1], y[-n:, :-1] / sd, self.fs_d, self.s.io_band_hz,
                      order=self.s.io_order, segment_s=seg)
        if not ms:
            return None
        f, z = min(ms, key=lambda m: abs(m[0] - near_hz))
        if abs(f - near_hz) > tol * near_hz or z <= 0.0:
            return None
        return ModeEstimate(f, z, 0.0, 0.0, 1, np.zeros(0))

    def _close_point(self) -> list:
        est = self._identify()
        t_end = float(self.buf_t[-1][-1]) if self.buf_t else self.t_last
        self.buf, self.buf_t = [], []
        if est is None:
            return [self._row(t_end, self.u_point, 1.0, None)]
        pr = PointResult(self.u_point, *est, end_s=t_end)
        self.points.append(pr)
        self.crit_hz = pr.f_hz
        if math.isfinite(pr.f2_hz):
            self.partner_hz = pr.f2_hz
        self._predict()
        self.last_estimate = est
        return [self._row(t_end, self.u_point, 1.0, est)]

    def _predict(self) -> None:
        pts = self.points
        u = np.array([p.airspeed_m_s for p in pts])
        rho = self.s.air_density_kg_m3
        ok = np.array([math.isfinite(p.f2_hz) and math.isfinite(p.zeta2) for p in pts])
        if ok.sum() >= 2:
            sel = [p for p, k in zip(pts, ok) if k]
            zw = predict_zw([p.airspeed_m_s for p in sel], rho,
                            [p.f2_hz for p in sel], [p.zeta2 for p in sel],
                            [p.f_hz for p in sel], [p.zeta for p in sel],
                            sd_f1=[p.f2_sd for p in sel], sd_z1=[p.zeta2_sd for p in sel],
                            sd_f2=[p.f_sd for p in sel], sd_z2=[p.zeta_sd for p in sel],
                            seed=len(pts))
            self.prediction = (zw.speed_m_s, zw.lo_m_s, zw.hi_m_s)
        if len(pts) >= 2:
            dp = predict_damping(u, [p.zeta for p in pts], [p.zeta_sd for p in pts],
                                 seed=len(pts))
            self.prediction_damping = (dp.speed_m_s, dp.lo_m_s, dp.hi_m_s)

    def _row(self, t, u, final, est) -> dict:
        e = est if est is not None else (math.nan,) * 8
        vals = [t, u if u is not None else math.nan, float(self.point_index),
                e[0], e[1], e[2], e[3], e[4], e[6], *self.prediction, *self.prediction_damping,
                1.0 if self.alarm else 0.0, final]
        return dict(zip(ESTIMATE_COLUMNS, (float(x) for x in vals)))
