"""The anti-aliasing filter and decimator of the node's published topics
(flutter_sim/dynamics/decimation.py), against the closed form of a sine through an FIR."""

import numpy as np
import pytest

from flutter_sim.dynamics.decimation import Decimator, design_antialias

FS, M = 2000, 5          # the node's defaults: 2 kHz integration, 400 Hz published
F_FM6 = 2745.346         # Table 1, FM sixth mode [Hz]: at 2 kHz it folds to 745 Hz


def test_design_meets_its_bands():
    f = design_antialias(FS, M, 140.0)
    assert f.stopband_hz == 260.0 and f.taps.size % 2 == 1
    assert np.allclose(f.taps, f.taps[::-1])                 # linear phase
    pass_gain = np.abs(f.response(np.linspace(0, 140, 141)))
    assert np.all(np.abs(pass_gain - 1) < 2e-3)               # ripple of a 60 dB Kaiser design
    stop_gain = np.abs(f.response(np.linspace(260, 1000, 741)))
    assert stop_gain.max() < 10 ** (-58 / 20)
    # the response is real: zero phase with respect to the output's stamp
    assert np.allclose(f.response(np.array([114.0])).imag, 0.0, atol=1e-12)


def test_streaming_decimator_keeps_the_passband_and_removes_the_folded_fm_mode():
    """A 114 Hz sine (the flutter frequency, Table 2) and the FM sixth mode as the 2 kHz
    samples see it (folded to 745 Hz): after the decimator, in whatever pieces the input
    comes, the first is unchanged (same phase at the output stamps), the second is < -60 dB."""
    f = design_antialias(FS, M, 140.0)
    t = np.arange(4 * FS) / FS
    x = np.column_stack([np.sin(2 * np.pi * 114.0 * t), np.sin(2 * np.pi * F_FM6 * t)])
    dec = Decimator(f, 2)
    rng = np.random.default_rng(1)
    outs, idxs, k = [], [], 0
    while k < t.size:
        n = int(rng.integers(1, 40))
        o, i = dec.push(x[k:k + n])
        outs.append(o)
        idxs.append(i)
        k += n
    out, idx = np.concatenate(outs), np.concatenate(idxs)
    assert np.array_equal(idx, np.arange(idx.size) * M)
    steady = idx > 2 * f.delay
    want = np.sin(2 * np.pi * 114.0 * t[idx[steady]]) * abs(f.response(np.array([114.0]))[0])
    assert np.max(np.abs(out[steady, 0] - want)) < 1e-9
    assert np.max(np.abs(out[steady, 1])) < 10 ** (-60 / 20)
    # without the filter, plain decimation keeps the fold at full amplitude
    assert np.max(np.abs(x[::M, 1])) > 0.5


def test_identity_without_decimation():
    f = design_antialias(FS, 1)
    out, idx = Decimator(f, 1).push(np.arange(5.0))
    assert np.array_equal(out[:, 0], np.arange(5.0)) and np.array_equal(idx, np.arange(5))


def test_bad_bands_are_refused():
    with pytest.raises(ValueError, match="passband"):
        design_antialias(FS, M, 210.0)
