"""Gust models (dynamics/gusts.py): spectra, the shaping filters against the exact spectra,
seeded white noise through them, and the 1-cosine generator.

References: MIL-F-8785C (1980), Sec. 3.7.2 (also MIL-HDBK-1797, App. A): the Dryden and von
Karman vertical spectra, one-sided in omega [rad/s] with integral sigma_w^2,

    Dryden:     Phi_w = sigma^2 L/(pi U) (1 + 3 (L w/U)^2) / (1 + (L w/U)^2)^2
    von Karman: Phi_w = sigma^2 L/(pi U) (1 + 8/3 (1.339 L w/U)^2) / (1 + (1.339 L w/U)^2)^(11/6)

written out below (:func:`_phi_w`) independently of the package; C. W. Campbell, AIAA J.
24(1), 62-66 (1986): the third-order rational approximation kept as 'von_karman_campbell'.
Acceptance (issue 15): 'von_karman' and 'dryden' give band power / Phi_w within 5 % in each
of 6 log bands from 0.1 Hz to 0.4 x the sample rate, and sigma within 2 % (issue 9: sigma
within 2 % over a long run).
"""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from flutter_sim.dynamics import gusts


def _phi_w(model, omega, sigma, length, airspeed):
    """MIL-F-8785C vertical spectra [(m/s)^2/(rad/s)] (module docstring)."""
    om = np.asarray(omega, dtype=float)
    if model == "dryden":
        x = (length * om / airspeed) ** 2
        return sigma ** 2 * length / (np.pi * airspeed) * (1 + 3 * x) / (1 + x) ** 2
    x = (1.339 * length * om / airspeed) ** 2
    return sigma ** 2 * length / (np.pi * airspeed) * (1 + 8 / 3 * x) / (1 + x) ** (11 / 6)


def _sinc2(omega, dt):
    """The time-averaged spectrum of white noise held over dt per unit of the white one:
    |(1 - e^{-i w dt}) / (i w dt)|^2 = (sin(w dt/2) / (w dt/2))^2."""
    x = 0.5 * np.asarray(omega, dtype=float) * dt
    return (np.sin(x) / x) ** 2


def test_spectra_integrate_to_sigma_squared():
    for spec, name in ((gusts.von_karman_spectrum, "von_karman"), (gusts.dryden_spectrum, "dryden")):
        var = scipy.integrate.quad(lambda w: spec(w, 2.0, 50.0, 120.0), 0, np.inf, limit=400)[0]
        assert var == pytest.approx(4.0, rel=1e-4)
        w = np.geomspace(1e-3, 1e4, 50)
        np.testing.assert_allclose(spec(w, 2.0, 50.0, 120.0), _phi_w(name, w, 2.0, 50.0, 120.0),
                                   rtol=1e-13)


def test_campbell_option_is_campbells_filter():
    """'von_karman_campbell': Campbell's H(s) behind the band limiter 1 / (1 + s / w_b), as
    published; within 5 % of von Karman up to tau w = 10, then rolling off as w^-2."""
    sigma, L, u = 1.5, 50.0, 120.0
    tau = L / u
    gen = gusts.turbulence_generator("von_karman_campbell", sigma, L, u)
    w = np.logspace(-2, 3, 60) / tau
    ts = 1j * w * tau
    h = (sigma * np.sqrt(L / u) * (1 + 2.7478 * ts + 0.3398 * ts ** 2)
         / (1 + 2.9958 * ts + 1.9754 * ts ** 2 + 0.1539 * ts ** 3) / (1 + 1j * w / (2 * np.pi * 2000)))
    np.testing.assert_allclose(gen.frequency_response(w)[:, 0], h, rtol=1e-9)
    low = w * tau <= 10
    ratio = gen.spectrum(w[low]) / _phi_w("von_karman", w[low], sigma, L, u)
    assert np.abs(ratio - 1).max() < 0.05, ratio          # 4.5 % measured (Campbell: 5 %)
    far = gen.spectrum([1000 / tau])[0] / _phi_w("von_karman", 1000 / tau, sigma, L, u)
    assert 0.2 < far < 0.4
    # the sample period does not change it (no hold compensation: the old filter, bit for bit)
    held = gusts.turbulence_generator("von_karman_campbell", sigma, L, u, sample_period_s=5e-4)
    np.testing.assert_array_equal(held.a, gen.a)
    np.testing.assert_array_equal(held.rows, gen.rows)


def test_hold_compensator_undoes_the_zero_order_hold():
    """|C(i w dt)|^2 sinc^2(w dt / 2) = 1 within 0.2 % up to 0.42 / dt (0.16 % fitted), and
    the compensator cuts above the Nyquist frequency (the power it lets alias back)."""
    dt = 5e-4
    om = 2 * np.pi * np.linspace(0.1, 0.42 / dt, 2000)
    got = gusts.zoh_compensator_power(om, dt) * _sinc2(om, dt)
    assert np.abs(got - 1).max() < 2e-3
    above = 2 * np.pi * np.linspace(0.6 / dt, 2.0 / dt, 500)
    assert (gusts.zoh_compensator_power(above, dt) * _sinc2(above, dt)).max() < 0.03


CASES = [(120.0, 50.0, 2000.0), (120.0, 10.0, 2000.0), (200.0, 1.0, 2000.0),
         (30.0, 500.0, 2000.0), (120.0, 50.0, 10000.0), (120.0, 50.0, 500.0)]


@pytest.mark.parametrize("model", ["von_karman", "dryden"])
@pytest.mark.parametrize("airspeed, length, rate", CASES)
def test_shaping_filters_follow_the_exact_spectra(model, airspeed, length, rate):
    """The time-averaged spectrum of w_g(t) behind held noise, |H|^2 sinc^2 / pi, against the
    MIL-F-8785C spectrum from 0 to 0.4 x the sample rate: within 1 % everywhere (0.75 %
    measured: the fractional factor's ripple and the split double pole's 0.57 %)."""
    dt = 1.0 / rate
    gen = gusts.turbulence_generator(model, 1.3, length, airspeed, sample_period_s=dt)
    om = 2 * np.pi * np.concatenate([[1e-4], np.geomspace(1e-3, 0.4 * rate, 800)])
    ratio = gen.spectrum(om) * _sinc2(om, dt) / _phi_w(model, om, 1.3, length, airspeed)
    assert np.abs(ratio - 1).max() < 0.01, (ratio.min(), ratio.max())
    ev = np.linalg.eigvals(gen.a)
    assert ev.real.max() < 0
    # its fastest pole stays below 6 / dt: at 2 kHz the FM basis' fastest (7.1 / dt) sets the
    # exact integrator's sub-steps, not the gust filter
    assert np.abs(ev).max() * dt < 6.0
    # the rows give w_g' and w_g'' as derivatives of w_g; no noise in them (relative degree 3)
    # (at 1 - 300 Hz: at the lowest frequencies w_g'' is a round-off-sized difference of rows)
    wt = 2 * np.pi * np.array([1.0, 10.0, 100.0, 300.0])
    h = gen.frequency_response(wt)
    np.testing.assert_allclose(h[:, 1], 1j * wt * h[:, 0], rtol=1e-7)
    np.testing.assert_allclose(h[:, 2], -(wt ** 2) * h[:, 0], rtol=1e-7)
    assert np.all(gen.noise_feedthrough == 0.0)


@pytest.mark.parametrize("model", ["von_karman", "dryden"])
def test_continuous_noise_design_follows_the_exact_spectra(model):
    """Without a sample period (continuous white noise), behind the limiter at 2 kHz: the
    exact spectra within 1 % up to a tenth of the limiter's corner."""
    gen = gusts.turbulence_generator(model, 1.0, 50.0, 120.0)
    om = 2 * np.pi * np.geomspace(1e-3, 0.1 * 2000.0, 600)
    ratio = gen.spectrum(om) / _phi_w(model, om, 1.0, 50.0, 120.0)
    assert np.abs(ratio - 1).max() < 0.01, (ratio.min(), ratio.max())


def _log_band_ratios(w, rate, model, sigma, length, airspeed, f_lo, f_hi, n_bands=6):
    """Band power of the Welch PSD over the band integral of Phi_w, in n log bands."""
    f, s = scipy.signal.welch(w, fs=rate, nperseg=2 ** 16)        # 0.03 Hz bins
    edges = np.geomspace(f_lo, f_hi, n_bands + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        want = np.trapezoid(2 * np.pi * _phi_w(model, 2 * np.pi * f[band], sigma, length,
                                               airspeed), f[band])
        out.append(np.trapezoid(s[band], f[band]) / want)
    return np.array(out)


@pytest.mark.parametrize("model", ["von_karman", "dryden"])
def test_seeded_turbulence_has_sigma_and_spectrum_of_the_model(model):
    """Seeded held noise through the filter, 8 seeds x 300 s at 2 kHz (the full 20 x 300 s is
    bench/bench_turbulence.py, docs/turbulence.md): Welch band power / Phi_w in 6 log bands
    0.1 - 800 Hz. Tolerance per band: 2 % (the filter's exact band error, <= 0.9 %, plus the
    samples' aliasing) + 3 standard errors of the mean over the seeds (the estimator's
    scatter: ~3 % in the lowest band, where 300 s hold ~100 independent looks at 0.1 - 0.45
    Hz per seed; < 0.3 % in the top ones). sigma of all samples within 2 %."""
    sigma, length, u, rate = 1.0, 50.0, 120.0, 2000.0
    dt = 1 / rate
    gen = gusts.turbulence_generator(model, sigma, length, u, sample_period_s=dt)
    n, skip = int(300 * rate), int(10 * rate)            # 10 s: 24 L/U, the start from rest
    ratios, var = [], []
    for seed in range(8):
        eta = gusts.noise_stream(seed).standard_normal(n + skip) / np.sqrt(dt)
        w = gusts.gust_velocity_samples(gen, eta, dt)[skip:]
        ratios.append(_log_band_ratios(w, rate, model, sigma, length, u, 0.1, 0.4 * rate))
        var.append(np.mean(w ** 2))
    r = np.array(ratios)
    mean, se = r.mean(axis=0), r.std(axis=0, ddof=1) / np.sqrt(r.shape[0])
    assert np.all(np.abs(mean - 1) < 0.02 + 3 * se), (mean, se)
    assert np.all(se[3:] < 0.01)                         # the estimator resolves the top bands
    assert np.sqrt(np.mean(var)) == pytest.approx(sigma, rel=0.02)
    # the same seed gives the same numbers, in blocks as at once; another seed others
    rng = gusts.noise_stream(3)
    blocks = np.concatenate([rng.standard_normal(700), rng.standard_normal(300)])
    np.testing.assert_array_equal(blocks, gusts.noise_stream(3).standard_normal(1000))
    assert not np.allclose(gusts.noise_stream(4).standard_normal(1000), blocks)
    again = gusts.turbulence_generator(model, sigma, length, u, sample_period_s=dt)
    np.testing.assert_array_equal(again.a, gen.a)
    np.testing.assert_array_equal(again.rows, gen.rows)


def test_samples_follow_the_exact_sampled_spectrum():
    """The sample recursion (gust_velocity_samples) against the directly iterated exact step
    x_{k+1} = phi x_k + gamma eta_k, and the Welch PSD of its samples against the exact spectrum
    of the sampled system (hold and aliasing included) in octave bands 4 - 512 Hz."""
    sigma, length, u, dt = 1.0, 10.0, 120.0, 1 / 2000
    gen = gusts.turbulence_generator("von_karman", sigma, length, u, sample_period_s=dt)
    eta = gusts.noise_stream(3).standard_normal(4000) / np.sqrt(dt)
    phi, gamma = gusts.discretize(gen, dt)
    x, ref = np.zeros(gen.n_states), np.zeros(eta.size)
    for k in range(eta.size):
        ref[k] = gen.rows[0] @ x
        x = phi @ x + gamma * eta[k]
    got = gusts.gust_velocity_samples(gen, eta, dt)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * np.abs(ref).max())
    eta = gusts.noise_stream(5).standard_normal(1_000_000) / np.sqrt(dt)
    w = gusts.gust_velocity_samples(gen, eta, dt)[2000:]
    f, s = scipy.signal.welch(w, fs=1 / dt, nperseg=2 ** 14)
    got = []
    for lo in 4.0 * 2.0 ** np.arange(7):
        band = (f >= lo) & (f < 2 * lo)
        want = np.trapezoid(2 * np.pi * gen.sampled_spectrum(2 * np.pi * f[band], dt), f[band])
        got.append(np.trapezoid(s[band], f[band]) / want)
    # 500 s: >= 2000 independent looks per band from 4 Hz up, ~2-3 % scatter (1 sd)
    assert np.abs(np.array(got) - 1).max() < 0.08, got


def test_one_minus_cosine_generator_reproduces_the_closed_form():
    g = gusts.OneMinusCosineGust(gradient_m=0.6, amplitude_m_s=2.0, start_s=0.01)
    u = 120.0
    gen = gusts.one_minus_cosine_generator(g, u)
    t = np.linspace(0.0, g.duration_s(u), 50)
    import scipy.linalg

    x = np.array([scipy.linalg.expm(gen.a * tt) @ g.state_at_start() for tt in t])
    wg, dwg, ddwg = (x @ gen.rows.T).T
    om = np.pi * u / 0.6
    np.testing.assert_allclose(wg, g.velocity(t + 0.01, u), atol=1e-12)
    np.testing.assert_allclose(dwg, np.sin(om * t) * om, atol=1e-9 * om)
    np.testing.assert_allclose(ddwg, np.cos(om * t) * om ** 2, atol=1e-9 * om ** 2)
    assert g.velocity(0.01 + g.duration_s(u) / 2, u) == pytest.approx(2.0)
    assert g.velocity([0.0, 0.01 + 1.01 * g.duration_s(u)], u).tolist() == [0.0, 0.0]


def test_bad_gust_arguments_are_named():
    with pytest.raises(ValueError, match="length_m"):
        gusts.turbulence_generator("dryden", 1.0, -5.0, 100.0)
    with pytest.raises(ValueError, match="kolmogorov"):
        gusts.turbulence_generator("kolmogorov", 1.0, 5.0, 100.0)
    with pytest.raises(ValueError, match="sample_period_s"):
        gusts.turbulence_generator("von_karman", 1.0, 5.0, 100.0, sample_period_s=0.0)
    with pytest.raises(ValueError, match="gradient_m"):
        gusts.OneMinusCosineGust(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="seed"):
        gusts.noise_stream(-1)


def test_filter_is_bit_identical_in_another_process_with_other_blas_threads():
    """Same seed -> bit-identical runs across processes (the node against an offline
    Simulator): the fitted von Karman filter does not depend on the BLAS thread pool."""
    import os
    import subprocess
    import sys

    code = ("import sys, numpy as np; from flutter_sim.dynamics import gusts; "
            "g = gusts.turbulence_generator('von_karman', 1.0, 50.0, 120.0, sample_period_s=5e-4); "
            "sys.stdout.write((g.a.tobytes() + g.rows.tobytes() + g.noise_input.tobytes()).hex())")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="2", OMP_NUM_THREADS="2", MKL_NUM_THREADS="2")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, timeout=120).stdout
    g = gusts.turbulence_generator("von_karman", 1.0, 50.0, 120.0, sample_period_s=5e-4)
    assert out == (g.a.tobytes() + g.rows.tobytes() + g.noise_input.tobytes()).hex()
