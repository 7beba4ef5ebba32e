"""LCO / flutter onset detection on the live stream: amplitude growth of a sustained
narrow-band oscillation.

The band-passed root pitch is cut into frames of ``frame_s``; each frame's RMS is compared to a
baseline, a high percentile (``percentile``) of the frame RMS over a trailing window (``baseline_s``, ending ``guard_s``
before the frame, so a growth does not raise its own baseline). The alarm rises when
``consecutive`` frames in a row exceed ``ratio`` x baseline and the last of them is narrow
band (the share of the frame's power within +-``band_hz`` of its spectral peak exceeds
``narrowband_min``), and falls when the RMS has stayed below the threshold for ``clear_s``.

Why 3 x the 95th percentile: a damped mode in turbulence has a Rayleigh envelope (RMS sigma),
whose 95th percentile is 2.45 sigma. Within a test point 2 x that (4.9 sigma, P = exp(-4.9^2 /
2) = 6e-6) would do, but the baseline at a point's start is the previous point's, and a step
toward the boundary raises the stationary level: on the freeplay card (von Karman, issue 15's
exact filter) the 130 m/s frame RMS has twice the median of the 120 m/s one (damping lower, and
the freeplay softens the pitch stiffness at amplitudes of a few half-gaps), and its frames
reached 2.13 x the baseline: a false alarm at 2. Three times tolerates a level step of 1.5 at
4.9 sigma (2 at 3.7 sigma); the growth above U_f crosses 3 x within 0.45 s of the point's
start there (0.55 s with the ``consecutive`` frames), inside the 1 s of issue 16. Measured
(flutter_sim/monitor/onset.py frames, the cards of config/test_cards/): the largest frame
ratio at a damped point is 2.13 (freeplay card) and 1.93 (default card, 100-136 m/s, 0.3 deg).

A percentile and not the median: a periodic excitation (a Schroeder multisine sweeps its band once per period) drives the
resonance in short bursts, which the percentile takes into the baseline.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = ["OnsetDetector", "OnsetSettings", "Alarm"]


@dataclass(frozen=True)
class OnsetSettings:
    frame_s: float = 0.05
    baseline_s: float = 4.0
    guard_s: float = 1.0
    ratio: float = 3.0
    percentile: float = 95.0
    consecutive: int = 3
    narrowband_min: float = 0.5
    band_hz: float = 10.0
    clear_s: float = 2.0


@dataclass(frozen=True)
class Alarm:
    """An alarm edge: time [s] of the last sample of the frame that raised (or cleared) it,
    the frame RMS and the baseline [rad], raised (True) or cleared (False)."""

    time_s: float
    rms: float
    baseline: float
    raised: bool


class OnsetDetector:
    """Streaming detector over one signal at sample rate fs [Hz]; push(times, values) returns
    the alarm edges of the frames completed."""

    def __init__(self, fs_hz: float, settings: OnsetSettings = OnsetSettings()) -> None:
        self.fs = float(fs_hz)
        self.s = settings
        self.n_frame = max(8, int(round(settings.frame_s * self.fs)))
        n_base = int(round(settings.baseline_s / settings.frame_s))
        self.n_guard = int(round(settings.guard_s / settings.frame_s))
        self.history: deque = deque(maxlen=n_base + self.n_guard)
        self.buf = np.zeros(0)
        self.tbuf = np.zeros(0)
        self.above = 0
        self.below_s = 0.0
        self.alarm = False

    def _narrowband(self, x: np.ndarray) -> float:
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2
        f = np.fft.rfftfreq(x.size, 1 / self.fs)
        k = int(np.argmax(spec))
        return float(spec[np.abs(f - f[k]) <= self.s.band_hz].sum() / max(spec.sum(), 1e-300))

    def push(self, times_s: np.ndarray, values: np.ndarray) -> list:
        self.buf = np.concatenate([self.buf, np.asarray(values, float)])
        self.tbuf = np.concatenate([self.tbuf, np.asarray(times_s, float)])
        edges = []
        while self.buf.size >= self.n_frame:
            x, t = self.buf[:self.n_frame], float(self.tbuf[self.n_frame - 1])
            self.buf, self.tbuf = self.buf[self.n_frame:], self.tbuf[self.n_frame:]
            rms = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
            past = list(self.history)[:-self.n_guard] if self.n_guard else list(self.history)
            # no call before a full baseline (the start from rest is no reference)
            full = len(self.history) == self.history.maxlen
            base = float(np.percentile(past, self.s.percentile)) if full and past else math.nan
            high = math.isfinite(base) and rms > self.s.ratio * base
            self.above = self.above + 1 if high else 0
            if not self.alarm and self.above >= self.s.consecutive \
                    and self._narrowband(x) >= self.s.narrowband_min:
                self.alarm = True
                self.below_s = 0.0
                edges.append(Alarm(t, rms, base, True))
            elif self.alarm:
                self.below_s = 0.0 if high else self.below_s + self.s.frame_s
                if self.below_s >= self.s.clear_s:
                    self.alarm = False
                    edges.append(Alarm(t, rms, base, False))
            if not self.alarm:   # an oscillation that raised the alarm is not the baseline
                self.history.append(rms)
        return edges
