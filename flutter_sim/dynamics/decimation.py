"""Anti-aliasing filter and decimation of sample streams (the node's published topics).

The integrator samples at ``fs_in`` (2 kHz by default). The FM basis has a sixth mode at
2745 Hz (Table 1, distorted by the fictitious mass), above any practical Nyquist limit, so it
folds into the raw samples (to 745 Hz at 2 kHz). Before decimating by ``factor`` to
``fs_out = fs_in / factor`` a linear-phase FIR low-pass removes everything that would fold
into the passband [0, passband_hz]: stopband from ``fs_out - passband_hz``, so that content
in the transition band can only fold into [passband_hz, fs_out / 2], never below passband_hz.

The FIR is a Kaiser-window design (Kaiser 1974: order and beta from the attenuation A [dB]
and the transition width; ideal low-pass sinc taps times the window, unit DC gain; numpy
only, because importing scipy.signal costs the node ~1 s of start-up), odd length N = 2 D + 1
and symmetric, so output sample j is the filtered signal *at* input
sample j * factor (zero phase with respect to its stamp); it needs the inputs up to
j * factor + D. Before the first sample the input is held at its first value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AntiAliasFilter", "design_antialias", "Decimator"]


@dataclass(frozen=True)
class AntiAliasFilter:
    """taps: (2 D + 1,) symmetric FIR, unit DC gain; delay D [input samples]."""

    fs_in: float
    factor: int
    passband_hz: float
    stopband_hz: float
    attenuation_db: float
    taps: np.ndarray

    @property
    def delay(self) -> int:
        return (self.taps.size - 1) // 2

    @property
    def fs_out(self) -> float:
        return self.fs_in / self.factor

    @property
    def noise_gain(self) -> float:
        """Standard deviation of white noise after the filter, per unit before it."""
        return float(np.sqrt(np.sum(self.taps ** 2)))

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Complex gain at freq_hz, referred to the centre tap (real for a linear-phase FIR)."""
        k = np.arange(self.taps.size) - self.delay
        w = 2 * np.pi * np.asarray(freq_hz, dtype=float)[..., None] / self.fs_in
        return (self.taps * np.exp(-1j * w * k)).sum(axis=-1)


def design_antialias(fs_in: float, factor: int, passband_hz: float | None = None,
                     attenuation_db: float = 60.0) -> AntiAliasFilter:
    """The low-pass for decimation by ``factor``: passband [0, passband_hz] (default 0.3 fs_out),
    stopband from fs_out - passband_hz with ``attenuation_db``. factor 1: the identity."""
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"decimation factor {factor} must be >= 1")
    fs_out = fs_in / factor
    if factor == 1:
        return AntiAliasFilter(fs_in, 1, fs_in / 2, fs_in / 2, 0.0, np.ones(1))
    passband = 0.3 * fs_out if passband_hz is None else float(passband_hz)
    stop = fs_out - passband
    if not 0.0 < passband < stop:
        raise ValueError(f"passband {passband} Hz must lie below fs_out / 2 = {fs_out / 2} Hz")
    n, beta = _kaiser_order(attenuation_db, (stop - passband) / (0.5 * fs_in))
    n += 1 - n % 2   # odd: a centre tap, integer delay
    cutoff = 0.5 * (passband + stop) / (0.5 * fs_in)      # relative to Nyquist
    m = np.arange(n) - (n - 1) / 2
    taps = cutoff * np.sinc(cutoff * m) * np.kaiser(n, beta)
    taps = taps / taps.sum()
    return AntiAliasFilter(fs_in, factor, passband, stop, attenuation_db, taps)


def _kaiser_order(attenuation_db: float, width: float) -> tuple[int, float]:
    """Kaiser (1974): taps and beta for a stopband attenuation [dB] and a transition width
    as a fraction of the Nyquist frequency."""
    a = float(attenuation_db)
    if a > 50.0:
        beta = 0.1102 * (a - 8.7)
    elif a > 21.0:
        beta = 0.5842 * (a - 21.0) ** 0.4 + 0.07886 * (a - 21.0)
    else:
        beta = 0.0
    n = int(np.ceil((a - 7.95) / (2.285 * np.pi * width) + 1))
    return n, beta


class Decimator:
    """Streaming filter + decimation of c channels.

    push(x) takes the next (n, c) input samples and returns (outputs (m, c), indices (m,)):
    the output j sits at input sample index j * factor (from the first pushed sample, 0).
    """

    def __init__(self, filt: AntiAliasFilter, channels: int) -> None:
        self.filt = filt
        self.c = int(channels)
        self.buf = np.zeros((0, self.c))
        self.first = 0        # input index of buf[0] (negative while padded)
        self.next_out = 0     # the next output's input index
        self.started = False

    def push(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).reshape(-1, self.c)
        d, m = self.filt.delay, self.filt.factor
        if not self.started:
            if x.shape[0] == 0:
                return np.zeros((0, self.c)), np.zeros(0, dtype=np.int64)
            self.buf = np.repeat(x[:1], d, axis=0)   # hold the first value before t = 0
            self.first = -d
            self.started = True
        self.buf = np.concatenate([self.buf, x])
        last = self.first + self.buf.shape[0] - 1     # newest input index
        top = last - d                                # newest computable output position
        if top < self.next_out:
            return np.zeros((0, self.c)), np.zeros(0, dtype=np.int64)
        idx = np.arange(self.next_out, top + 1, m, dtype=np.int64)
        taps = self.filt.taps
        out = np.empty((idx.size, self.c))
        for i, pos in enumerate(idx):
            lo = pos - d - self.first
            out[i] = taps @ self.buf[lo:lo + taps.size]   # symmetric: no flip needed
        self.next_out = int(idx[-1]) + m
        keep = self.next_out - d - self.first            # inputs still needed from here on
        self.buf = self.buf[keep:]
        self.first += keep
        return out, idx
