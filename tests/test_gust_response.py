"""Gusts through the time-domain model, against independent frequency-domain solutions.

Acceptance (issue 9):
- 1-cosine gust, linear case (s = 0, 120 m/s): peak root pitch and peak tip accelerations of
  the simulation within 2 % of the FFT of the gust times the transfer function built from the
  tabulated DLM Q(k), Q_hg(k) directly (flutter_sim/analysis/gust_response.py; not the Roger fits);
- the gust state space stable from 20 m/s to 0.95 U_f;
- turbulence: the root-pitch PSD follows |H(i omega)|^2 Phi_w(omega) within 10 % in octave
  bands from 20 to 400 Hz at 120 and 135 m/s. The noise is held over each 0.5 ms sample; its
  ZOH multiplies the spectrum by sinc^2(omega h / 2) (0.875 at 400 Hz), which the prediction
  carries; the aliasing of the samples adds at most 4 % near 400 Hz (3.0 % measured; checked
  here against the exact spectrum of the sampled discrete system);
- with freeplay and turbulence the corners are located to machine precision, and the same
  seed gives the same run.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from flutter_sim import config
from flutter_sim.analysis import flutter
from flutter_sim.analysis import gust_response as gr
from flutter_sim.aero.gaf import generalized_matrices_with_gust
from flutter_sim.dynamics.exact import ExactIntegrator
from flutter_sim.dynamics.gust_input import GUST_NOISE
from flutter_sim.dynamics.gusts import OneMinusCosineGust, noise_stream, zoh_factor
from flutter_sim.dynamics.nonlinearity import Freeplay
from flutter_sim.dynamics.simulator import FlightCondition, Simulator
from flutter_sim.system import build_aeroelastic_model

RHO = 1.225
RATE = 2000.0


@pytest.fixture(scope="module")
def model():
    return build_aeroelastic_model(config.load_fin_config(), "fm", n_modes=6)


@pytest.fixture(scope="module")
def table(model):
    """The DLM on a denser k grid up to the sampling's Nyquist (k = 4.1 at 120 m/s)."""
    cfg = config.load_fin_config()
    ks = np.concatenate([np.linspace(0.0, 3.0, 31), np.linspace(3.25, 4.5, 6)])
    q, g = generalized_matrices_with_gust(model.fin, model.basis.shapes_full, cfg.aero, ks)
    return gr.GustTable(ks, q, g)


def _outputs(model):
    b = model.basis
    return np.column_stack([b.pitch_row, model.sensors["leading_edge"].w,
                            model.sensors["trailing_edge"].w])


def test_one_minus_cosine_gust_matches_the_tabulated_frequency_domain_solution(model, table):
    u, h, amp, t0 = 120.0, 1.0, 1.0, 0.0123   # t0 and the end 2H/U off the sample grid
    sim = Simulator(model, FlightCondition(u, RHO), None, RATE, 0.0)
    sim.fire_gust(h, amp, t0)
    blk = sim.advance(int(0.4 * RATE))
    gust = OneMinusCosineGust(h, amp, t0)
    np.testing.assert_allclose(blk.gust_m_s, gust.velocity(blk.time_s, u), atol=1e-12)
    got = np.array([np.abs(blk.pitch_rad).max(),
                    np.abs(blk.sensors["leading_edge"].normal_accel_m_s2).max(),
                    np.abs(blk.sensors["trailing_edge"].normal_accel_m_s2).max()])
    dt = 1 / RATE
    t = dt * np.arange(int(2.0 * RATE))      # the response has died out by 2 s (no wrap)
    rows = _outputs(model)

    def transfer(evaluators):
        def f(om):
            xi = gr.gust_transfer(model, u, RHO, om, *evaluators)
            return (xi @ rows) * np.array([1.0, -1.0, -1.0])[None, :] * np.where(
                np.arange(3) == 0, 1.0, om[:, None] ** 2)
        return f
    ref = gr.response_to_gust_history(transfer(gr.tabulated_evaluators(table)), dt,
                                      gust.velocity(t, u))[:blk.time_s.size]
    want = np.abs(ref).max(axis=0)
    assert np.all(np.abs(got / want - 1) < 0.02), got / want        # 0.015, 0.03, 0.11 % measured
    # and the time model realises its Roger fits: 5e-4 here is the aliasing of the FFT on the
    # sample grid (an 8x finer FFT grid takes it to 1e-5)
    rfa = gr.response_to_gust_history(transfer(gr.rfa_evaluators(model)), dt,
                                      gust.velocity(t, u))[:blk.time_s.size]
    assert np.all(np.abs(got / np.abs(rfa).max(axis=0) - 1) < 1e-3)


def test_gust_state_space_is_stable_from_20_m_s_to_095_flutter(model):
    uf = flutter.linear_flutter(model, "vg", RHO).speed_m_s
    for u in np.linspace(20.0, 0.95 * uf, 12):
        sim = Simulator(model, FlightCondition(u, RHO), None, RATE, 0.0)
        sim.set_turbulence("von_karman", 1.0, 50.0, 0)
        sim.fire_gust(1.0, 1.0)
        plant = sim.plant
        a = plant.a - model.basis.k_alpha * np.outer(plant.hinge_input, plant.switch_output)
        ev = np.linalg.eigvals(a)
        wc = np.pi * u / 1.0
        osc = np.abs(np.abs(ev.imag) - wc) < 1e-6 * wc
        # the 1-cosine oscillator (+-i w_c) is the generator itself, at rest outside a gust
        assert osc.sum() == 2 and np.abs(ev[osc].real).max() < 1e-6 * wc
        assert ev[~osc].real.max() < 0.0, (u, ev[~osc][np.argmax(ev[~osc].real)])


def _sampled_pitch_spectrum(sim, model, om):
    """The exact one-sided spectrum of the sampled pitch of the linear plant (ZOH noise)."""
    plant = sim.plant
    a = plant.a - model.basis.k_alpha * np.outer(plant.hinge_input, plant.switch_output)
    n = a.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = a / RATE
    big[:n, n] = plant.input_matrix[:, plant.input_index(GUST_NOISE)] / RATE
    e = scipy.linalg.expm(big)
    g = np.array([plant.pitch_output @ np.linalg.solve(np.exp(1j * w / RATE) * np.eye(n)
                                                       - e[:n, :n], e[:n, n]) for w in om])
    return np.abs(g) ** 2 / np.pi


@pytest.mark.parametrize("airspeed", [120.0, 135.0])
def test_root_pitch_psd_follows_the_linear_prediction(model, airspeed):
    sim = Simulator(model, FlightCondition(airspeed, RHO), None, RATE, 0.0)
    sim.set_turbulence("von_karman", 1.0, 50.0, 7)
    # 400 s: the band holding the lightly damped flutter mode (its peak ~1 Hz wide) gets ~400
    # independent looks, so its estimate scatters by ~5 % (1 sd); the other bands by < 2 %.
    # (At 200 s this seed gave 0.88 in the 80-160 Hz band at one speed: scatter, not bias.)
    pitch = sim.advance(int(400 * RATE)).pitch_rad[int(RATE):]
    f, psd = scipy.signal.welch(pitch, fs=RATE, nperseg=2 ** 14)   # 0.12 Hz: resolves the peaks
    fd = np.linspace(19.0, 401.0, 12000)
    om = 2 * np.pi * fd
    gen = sim._gust.generator(airspeed)
    h = gr.gust_transfer(model, airspeed, RHO, om, *gr.rfa_evaluators(model)) @ \
        model.basis.pitch_row
    predicted = np.abs(h) ** 2 * gen.spectrum(om) * zoh_factor(om, 1 / RATE)   # per rad/s
    exact = _sampled_pitch_spectrum(sim, model, om[::40])
    # aliasing at 400 Hz: 4.0 % at 120 m/s (exact, not scatter), 3.0 % at 135 m/s
    assert np.abs(exact / predicted[::40] - 1).max() < 0.04
    _, sim_bands = gr.octave_band_means(f, psd / (2 * np.pi), 20.0, 400.0)
    bands, pred_bands = gr.octave_band_means(fd, predicted, 20.0, 400.0)
    assert len(bands) == 5 and bands[-1] == (320.0, 400.0)
    ratio = sim_bands / pred_bands
    assert np.abs(ratio - 1).max() < 0.10, ratio


@pytest.mark.parametrize("kind", ["dryden", "von_karman"])
def test_freeplay_corners_exact_and_seeded_runs_repeat_under_turbulence(model, kind):
    # von Karman (issue 15): its filter's many poles made the region switch leave the pitch
    # ~1e-13 rad beyond a corner while moving in, and the modal kernel chattered there
    # (every seed at 130 m/s before the fix in dynamics/exact/kernels.py)
    s = np.deg2rad(0.01)
    nl = Freeplay(model.basis.k_alpha, s)
    runs = []
    for seed in (3, 3, 4):
        sim = Simulator(model, FlightCondition(130.0, RHO), nl, RATE, np.deg2rad(0.02))
        sim.set_turbulence(kind, 1.0, 30.0, seed)
        runs.append(sim.advance(2000))
    np.testing.assert_array_equal(runs[0].pitch_rad, runs[1].pitch_rad)
    np.testing.assert_array_equal(runs[0].gust_m_s, runs[1].gust_m_s)
    assert np.abs(runs[0].pitch_rad - runs[2].pitch_rad).max() > 1e-6
    # the corners: the same plant and held noise through the integrator, crossings recorded
    plant = sim.plant
    held = plant.held()
    integ = ExactIntegrator(held, nl, 1 / RATE)
    u = np.zeros((2000, plant.n_inputs))
    u[:, plant.input_index(GUST_NOISE)] = noise_stream(4).standard_normal(2000) / np.sqrt(1 / RATE)
    x0 = np.zeros(held.n_states)
    n = model.n_modes
    x0[n:2 * n] = model.rigid_pitch_coordinates(np.deg2rad(0.02))
    run = integ.run(x0, 2000, 0.5, record_crossings=True, inputs=u)
    assert len(run.crossings) > 20
    assert max(abs(abs(c.alpha_rad) - s) for c in run.crossings) < 1e-12 * max(1.0, s / 1e-4)
    np.testing.assert_allclose(run.states[:-1, :plant.n_states] @ plant.pitch_output,
                               runs[2].pitch_rad[1:], rtol=0, atol=1e-14 * s)


def test_the_fin_sees_the_exact_spectrum_and_a_ramp_keeps_the_filter(model):
    """Issue 15: the gust velocity in the simulator's state space is the shaping filter's, so
    the fin is driven by the exact spectrum: the simulated w_g equals the filter alone on the
    same held noise (to round-off), and that filter's spectrum (hold included) is von Karman's
    (MIL-F-8785C, written here) within 1 % over the flutter band 100 - 135 Hz (the Campbell
    filter gave 0.44 there). An airspeed ramp rebuilds the filter at each speed step with
    the same states (its fractional factor's pole count is fixed when turbulence starts)."""
    from flutter_sim.dynamics import gusts

    u, sigma, length = 120.0, 1.0, 50.0
    sim = Simulator(model, FlightCondition(u, RHO), None, RATE, 0.0)
    sim.set_turbulence("von_karman", sigma, length, 5)
    blk = sim.advance(4000)
    gen = sim._gust.generator(u)
    eta = noise_stream(5).standard_normal(4000) / np.sqrt(1 / RATE)
    alone = gusts.gust_velocity_samples(gen, eta, 1 / RATE)
    np.testing.assert_allclose(blk.gust_m_s, alone, rtol=0, atol=1e-9 * np.abs(alone).max())
    om = 2 * np.pi * np.linspace(100.0, 135.0, 50)
    x = (1.339 * length * om / u) ** 2
    phi = sigma ** 2 * length / (np.pi * u) * (1 + 8 / 3 * x) / (1 + x) ** (11 / 6)
    ratio = gen.spectrum(om) * zoh_factor(om, 1 / RATE) / phi
    assert np.abs(ratio - 1).max() < 0.01, ratio
    n_states = sim.plant.n_states
    sim.set_airspeed_target(u + 0.4, 400.0)          # 0.2 m/s per sample: two speed steps
    ramp = sim.advance(4)
    assert ramp.airspeed_m_s[-1] > u and sim.plant.n_states == n_states
    assert np.all(np.isfinite(ramp.gust_m_s))
