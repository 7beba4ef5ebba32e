"""Exact piecewise-linear integrator vs the DOP853 reference, analytic solutions, invariants."""

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from flutter_sim.dynamics.exact import ExactIntegrator
from flutter_sim.dynamics.nonlinearity import Bilinear, CubicHardening, Freeplay, Linear
from flutter_sim.dynamics.reference import integrate_reference
from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix
from flutter_sim.analysis.regimes import classify_response
from typical_section import TypicalSection, typical_section_model

# a stiffer section (omega_alpha = 200 rad/s) so that 0.5 s holds several LCO cycles
SEC = TypicalSection(omega_alpha=200.0)
MODEL = typical_section_model(SEC)
H = 1.0 / 2000.0
GAP = np.deg2rad(0.5)


def _x0(model, ss, alpha0):
    x = np.zeros(ss.n_states)
    x[ss.n_modes:2 * ss.n_modes] = model.rigid_pitch_coordinates(alpha0)
    return x


def test_linear_case_matches_expm():
    """Linear hinge: both integrators reproduce x(t) = expm(A t) x0."""
    ss = aeroelastic_state_space(MODEL, 100.0, SEC.rho)
    a = linearized_matrix(ss, SEC.k_alpha)
    x0 = _x0(MODEL, ss, np.deg2rad(1.0))
    n = 1000
    times = H * np.arange(1, n + 1)
    exact = ExactIntegrator(ss, Linear(SEC.k_alpha), H).run(x0, n).states
    ref = integrate_reference(ss, Linear(SEC.k_alpha), x0, 0.0, times, rtol=1e-12).states
    for i in (0, 99, 499, 999):
        want = scipy.linalg.expm(a * times[i]) @ x0
        scale = np.abs(want).max()
        assert np.abs(exact[i] - want).max() < 1e-10 * scale
        assert np.abs(ref[i] - want).max() < 1e-8 * scale


def _lco_case():
    u_inf = 120.0        # between the flutter speeds of the gap (k = 0) and of the linear section
    ss = aeroelastic_state_space(MODEL, u_inf, SEC.rho)
    return ss, Freeplay(SEC.k_alpha, GAP), _x0(MODEL, ss, np.deg2rad(1.0))


def test_exact_matches_reference_on_freeplay_lco():
    """Acceptance: |alpha_exact - alpha_reference| < 1e-6 rad over 0.5 s of a freeplay LCO."""
    ss, nl, x0 = _lco_case()
    n = 1000
    ex = ExactIntegrator(ss, nl, H).run(x0, n, record_crossings=True)
    ref = integrate_reference(ss, nl, x0, 0.0, H * np.arange(1, n + 1), rtol=1e-12)
    a_ex, a_ref = ex.states @ ss.pitch_output, ref.states @ ss.pitch_output
    assert a_ex.shape == a_ref.shape == (n,)
    assert np.abs(a_ex - a_ref).max() < 1e-6
    assert len(ex.crossings) == len(ref.crossing_times_s) >= 8
    t_ex = np.array([c.step * H + c.tau_s for c in ex.crossings])
    assert np.abs(t_ex - ref.crossing_times_s).max() < 1e-9
    # and it is an LCO (a longer run, classified by the regimes module)
    long = ExactIntegrator(ss, nl, H).run(x0, 8000).states @ ss.pitch_output
    est = classify_response(H * np.arange(1, 8001), long, freeplay_rad=GAP)
    assert est.regime == "lco"


def test_crossings_land_on_the_corners():
    """The state at each located crossing has alpha = +-s to machine precision."""
    ss, nl, x0 = _lco_case()
    run = ExactIntegrator(ss, nl, H).run(x0, 2000, record_crossings=True)
    assert len(run.crossings) > 10
    for c in run.crossings:
        assert abs(c.boundary_rad) == GAP
        assert abs(c.alpha_rad - c.boundary_rad) < 1e-12 * GAP
        assert abs(c.region_to - c.region_from) == 1
        assert 0.0 <= c.tau_s <= H


def test_coarse_output_keeps_the_fine_solution():
    """The output rate does not change the trajectory (corners are located inside steps,
    several per step): 40 Hz samples equal the 4 kHz run at the same times."""
    ss, nl, x0 = _lco_case()
    fine = ExactIntegrator(ss, nl, 1 / 4000).run(x0, 4000).states @ ss.pitch_output
    coarse_run = ExactIntegrator(ss, nl, 1 / 40).run(x0, 40, record_crossings=True)
    coarse = coarse_run.states @ ss.pitch_output
    assert np.abs(coarse - fine[99::100]).max() < 1e-9
    steps = [c.step for c in coarse_run.crossings]
    assert max(np.bincount(steps)) >= 2


def _graze_case(airspeed_m_s):
    """A free oscillation from rest at alpha = 0 (1 rad/s) whose first pitch peak pokes 1e-7 rad
    beyond a bilinear corner in the middle of output step 1 ([h, 2h]); both step ends lie inside.
    Returns (ss, nl, x0, h, corner)."""
    ss = aeroelastic_state_space(MODEL, airspeed_m_s, SEC.rho)
    a_lin = linearized_matrix(ss, SEC.k_alpha)
    x0 = np.zeros(ss.n_states)
    x0[:ss.n_modes] = MODEL.rigid_pitch_coordinates(1.0)
    alpha = lambda t: float(ss.pitch_output @ (scipy.linalg.expm(a_lin * t) @ x0))
    t_grid = np.linspace(1e-4, 0.05, 400)
    vals = np.array([alpha(t) for t in t_grid])
    j = int(np.argmax(np.diff(vals) < 0))                        # first maximum
    res = scipy.optimize.minimize_scalar(lambda t: -alpha(t),
                                         bracket=(t_grid[j - 1], t_grid[j], t_grid[j + 1]),
                                         tol=1e-12)
    t_peak, a_peak = res.x, -res.fun
    corner = a_peak - 1e-7
    nl = Bilinear(20.0 * SEC.k_alpha, SEC.k_alpha, corner)
    h = 2.0 * t_peak / 3.0              # the peak sits in the middle of step 1
    return ss, nl, x0, h, corner


def test_grazing_a_corner_within_one_step():
    """The peak of a free oscillation pokes 1e-7 rad beyond a corner in the middle of an output
    step while both step ends lie inside: the short excursion must be found (reference: the
    DOP853 integrator sampled finely around the peak)."""
    ss, nl, x0, h, corner = _graze_case(0.0)
    ex = ExactIntegrator(ss, nl, h).run(x0, 3, record_crossings=True)
    a_ends = ex.states[:2] @ ss.pitch_output
    assert np.all(np.abs(a_ends) < corner)
    assert len(ex.crossings) == 2 and {c.step for c in ex.crossings} == {1}
    ref = integrate_reference(ss, nl, x0, 0.0, h * np.arange(1, 4), rtol=1e-13, atol=1e-16)
    assert len(ref.crossing_times_s) == 2
    assert np.abs(ex.states - ref.states).max() < 1e-9 * np.abs(x0).max()


def _energy(ss, x, nl_potential):
    n = ss.n_modes
    v, u = x[..., :n], x[..., n:2 * n]
    gm = MODEL.basis.generalized_mass
    gk = MODEL.basis.generalized_stiffness
    alpha = u @ MODEL.basis.pitch_row
    return (0.5 * np.einsum("...i,ij,...j", v, gm, v) + 0.5 * np.einsum("...i,ij,...j", u, gk, u)
            + nl_potential(alpha))


def test_in_vacuo_freeplay_conserves_energy():
    """U = 0, no damping: the exact integrator (rigid pitch mode free inside the gap: a
    defective A) conserves the mechanical energy with the freeplay potential k (|a|-s)^2 / 2."""
    ss = aeroelastic_state_space(MODEL, 0.0, SEC.rho)
    nl = Freeplay(SEC.k_alpha, GAP)
    x0 = _x0(MODEL, ss, np.deg2rad(2.0))
    pot = lambda a: 0.5 * SEC.k_alpha * np.clip(np.abs(a) - GAP, 0.0, None) ** 2
    run = ExactIntegrator(ss, nl, H).run(x0, 4000, record_crossings=True)
    e = _energy(ss, run.states, pot)
    e0 = _energy(ss, x0, pot)
    assert len(run.crossings) > 10
    assert np.abs(e - e0).max() < 1e-11 * e0


def test_cubic_only_by_reference_and_conserves_energy():
    nl = CubicHardening(SEC.k_alpha, 40.0 * SEC.k_alpha)
    ss = aeroelastic_state_space(MODEL, 0.0, SEC.rho)
    with pytest.raises(ValueError, match="piecewise-linear"):
        ExactIntegrator(ss, nl, H)
    x0 = _x0(MODEL, ss, np.deg2rad(5.0))
    ref = integrate_reference(ss, nl, x0, 0.0, H * np.arange(1, 401), rtol=1e-12)
    pot = lambda a: 0.5 * SEC.k_alpha * a ** 2 + 10.0 * SEC.k_alpha * a ** 4
    e = _energy(ss, ref.states, pot)
    e0 = _energy(ss, x0, pot)
    assert np.abs(e - e0).max() < 1e-8 * e0
    # hardening raises the pitch frequency above the linear one: fewer samples per period
    lin = integrate_reference(ss, Linear(SEC.k_alpha), x0, 0.0, H * np.arange(1, 401),
                              rtol=1e-12).states @ ss.pitch_output
    cub = ref.states @ ss.pitch_output
    first_zero = lambda a: int(np.argmax(np.sign(a) != np.sign(a[0])))
    assert first_zero(cub) < first_zero(lin)


@pytest.mark.parametrize("integrator", ["exact", "reference"])
def test_divergence_stops_cleanly(integrator):
    """Above the linear flutter speed both stop at the amplitude bound, without NaN."""
    ss = aeroelastic_state_space(MODEL, 1.3 * 2.17 * SEC.b * SEC.omega_alpha, SEC.rho)
    nl = Freeplay(SEC.k_alpha, GAP)
    x0 = _x0(MODEL, ss, np.deg2rad(1.0))
    bound = 0.3
    n = 20000
    if integrator == "exact":
        run = ExactIntegrator(ss, nl, H).run(x0, n, bound)
        states, diverged = run.states, run.diverged
    else:
        run = integrate_reference(ss, nl, x0, 0.0, H * np.arange(1, n + 1), bound)
        states, diverged = run.states, run.diverged
    assert diverged
    assert 0 < states.shape[0] < n
    assert np.isfinite(states).all()
    alpha = states @ ss.pitch_output
    assert np.abs(alpha).max() <= bound
    assert np.abs(alpha).max() > 0.5 * bound


def test_fin_exact_matches_reference_and_lands_on_corners():
    """Acceptance on the fin itself (FM basis, 6 modes, 4 lags: 36 states): U = 130 m/s,
    rigid pitch alpha0 = 0.1 deg, gap s = 0.05 alpha0 (the paper's Fig. 6 case, an LCO).
    Over 0.5 s at 2 kHz the two integrators agree within 1e-6 rad (measured ~3e-8, the
    reference's own tolerance error) and every located crossing sits on +-s within 1e-12 s."""
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm", cache_dir=False)
    ss = aeroelastic_state_space(model, 130.0, 1.225)
    assert ss.n_states == 36
    alpha0 = np.deg2rad(0.1)
    gap = 0.05 * alpha0
    nl = Freeplay(model.basis.k_alpha, gap)
    x0 = _x0(model, ss, alpha0)
    n = 1000
    ex = ExactIntegrator(ss, nl, H).run(x0, n, 0.5, record_crossings=True)
    ref = integrate_reference(ss, nl, x0, 0.0, H * np.arange(1, n + 1), 0.5, rtol=1e-12)
    assert ex.states.shape == ref.states.shape == (n, 36)
    assert np.abs((ex.states - ref.states) @ ss.pitch_output).max() < 1e-6
    assert len(ex.crossings) > 100
    assert max(abs(c.alpha_rad - c.boundary_rad) for c in ex.crossings) < 1e-12 * gap


@pytest.mark.parametrize("law", [Freeplay(SEC.k_alpha, GAP, preload_rad=0.4 * GAP),
                                 Bilinear(SEC.k_alpha, 0.2 * SEC.k_alpha, GAP,
                                          preload_rad=-0.3 * GAP)])
def test_preload_and_bilinear_match_reference(law):
    """The other piecewise-linear laws (offset gap, soft inner stiffness) on the LCO case."""
    ss, _, x0 = _lco_case()
    n = 1000
    ex = ExactIntegrator(ss, law, H).run(x0, n, record_crossings=True)
    ref = integrate_reference(ss, law, x0, 0.0, H * np.arange(1, n + 1), rtol=1e-12)
    assert len(ex.crossings) == len(ref.crossing_times_s) >= 2
    assert np.abs((ex.states - ref.states) @ ss.pitch_output).max() < 1e-6
    for c in ex.crossings:
        assert abs(c.alpha_rad - c.boundary_rad) < 1e-12 * GAP


def _expm_stepping(ss, nl, x0, h, n_steps, fine=512):
    """Straightforward reference: each region's flow from expm of the augmented matrix, alpha
    sampled every h / fine, every sign change located by brentq on expm(A_aug tau) [x; 1]."""
    n = ss.n_states
    p = ss.pitch_output
    augs = []
    for reg in nl.regions:
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = ss.a - reg.slope * np.outer(ss.hinge_input, ss.pitch_output)
        aug[:n, n] = -reg.intercept * ss.hinge_input
        augs.append(aug)
    sub = [scipy.linalg.expm(aug * h / fine) for aug in augs]
    y = np.append(x0, 1.0)
    r = nl.region_index(p @ x0)
    out, times = [], []
    t_total = 0.0
    for k in range(n_steps):
        tau_left = h                    # time left in this output step
        while tau_left > 0.0:
            reg = nl.regions[r]
            lo, hi = reg.lower_rad, reg.upper_rad
            dist = lambda yy: min(p @ yy[:n] - lo, hi - p @ yy[:n])
            step = h / fine
            seg = [y]
            hit = None
            t = 0.0
            while t < tau_left - 1e-15 * h:
                dt = min(step, tau_left - t)
                nxt = sub[r] @ seg[-1] if dt == step else scipy.linalg.expm(augs[r] * dt) @ seg[-1]
                if dist(nxt) <= 0.0:
                    y_a = seg[-1]
                    f = lambda s, y_a=y_a: dist(scipy.linalg.expm(augs[r] * s) @ y_a)
                    s_root = scipy.optimize.brentq(f, 0.0, dt, xtol=1e-17, rtol=1e-15)
                    hit = (t + s_root, scipy.linalg.expm(augs[r] * s_root) @ y_a,
                           r - 1 if p @ nxt[:n] <= lo else r + 1)
                    break
                seg.append(nxt)
                t += dt
            if hit is None:
                y = seg[-1]
                tau_left = 0.0
            else:
                t_hit, y, r = hit
                times.append(t_total + h - tau_left + t_hit)
                tau_left -= t_hit
        t_total += h
        out.append(y[:n].copy())
    return np.array(out), np.array(times)


def test_modal_path_equals_expm_stepping_on_the_chattering_fin():
    """The production (modal) path and a plain expm stepping agree on the fin at 130 m/s,
    s = 0.05 alpha0, where the pitch chatters across the gap corners (several crossings per
    output step, and a graze pair 6.5 us apart that 64 samples per step would miss): states
    within 1e-8 of their scale (measured ~1e-9, the stepping's own round-off), crossing times
    within 1e-12 s. The leaf path (matrix exponentials and Taylor leaves) agrees too."""
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm", cache_dir=False)
    ss = aeroelastic_state_space(model, 130.0, 1.225)
    alpha0 = np.deg2rad(0.1)
    nl = Freeplay(model.basis.k_alpha, 0.05 * alpha0)
    x0 = _x0(model, ss, alpha0)
    n = 30
    fast = ExactIntegrator(ss, nl, H)
    assert fast.method == "modal"
    run = fast.run(x0, n, record_crossings=True)
    want, t_want = _expm_stepping(ss, nl, x0, H, n)
    scale = np.abs(want).max(axis=0)
    assert len(run.crossings) == t_want.size >= 80
    assert np.max(np.abs(run.states - want) / scale) < 1e-8
    t_fast = np.array([c.step * H + c.tau_s for c in run.crossings])
    assert np.abs(t_fast - t_want).max() < 1e-12
    leaves = ExactIntegrator(ss, nl, H, method="leaves").run(x0, 1000).states
    assert np.max(np.abs(fast.run(x0, 1000).states - leaves) / np.abs(leaves).max(axis=0)) < 1e-8


def test_method_choice():
    """The modal path where every A_r diagonalises well (airflow: the lags make A_r
    invertible); the leaf path in vacuo, where the gap region's rigid pitch mode is a Jordan
    block and the outer regions have no equilibrium (z' = u with p_m = 0)."""
    ss, nl, _ = _lco_case()
    assert ExactIntegrator(ss, nl, H).method == "modal"
    assert ExactIntegrator(ss, nl, H, method="leaves").method == "leaves"
    vac = aeroelastic_state_space(MODEL, 0.0, SEC.rho)
    assert ExactIntegrator(vac, Freeplay(SEC.k_alpha, GAP), H).method == "leaves"
    with pytest.raises(ValueError, match="method"):
        ExactIntegrator(ss, nl, H, method="rk4")


def test_modal_path_finds_a_graze_inside_one_step():
    """As test_grazing_a_corner_within_one_step, in airflow (U = 60 m/s, the modal path): the
    first pitch peak exceeds the corner by 1e-7 rad in the middle of an output step whose ends
    lie inside; both crossings are found and the states match the plain expm stepping (DOP853
    checks events only at its step ends and can step over so short an excursion)."""
    ss, nl, x0, h, corner = _graze_case(60.0)
    integ = ExactIntegrator(ss, nl, h)
    assert integ.method == "modal"
    ex = integ.run(x0, 3, record_crossings=True)
    assert np.all(np.abs(ex.states[:2] @ ss.pitch_output) < corner)
    assert len(ex.crossings) == 2 and {c.step for c in ex.crossings} == {1}
    want, t_want = _expm_stepping(ss, nl, x0, h, 3)
    assert t_want.size == 2
    t_ex = np.array([c.step * h + c.tau_s for c in ex.crossings])
    assert np.abs(t_ex - t_want).max() < 1e-12
    assert np.abs(ex.states - want).max() < 1e-9 * np.abs(x0).max()


@pytest.mark.parametrize("law", [Freeplay(SEC.k_alpha, GAP), Linear(SEC.k_alpha)])
def test_unbounded_divergence_ends_finite_without_warnings(law):
    """No amplitude bound above the flutter speed: the state grows until float overflow; the
    run then stops with diverged=True, every returned state finite and no RuntimeWarning."""
    import warnings

    ss = aeroelastic_state_space(MODEL, 1.3 * 2.17 * SEC.b * SEC.omega_alpha, SEC.rho)
    integ = ExactIntegrator(ss, law, 1.0 / 100.0)
    assert integ.method == "modal"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = integ.run(_x0(MODEL, ss, np.deg2rad(1.0)), 200000)
    assert run.diverged and 0 < run.states.shape[0] < 200000
    assert np.isfinite(run.states).all()
    assert np.abs(run.states @ ss.pitch_output).max() > 1e200
