"""The flight condition a model is analysed at: its Mach number at an airspeed, the model at
that Mach number, and the growth rate of its outer linear region (Eq. 18 with k_alpha closed in).

Shared by the sweeps, escape times, bifurcation diagrams and Lyapunov exponents, so none of them
imports another for it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["flight_mach", "model_at_flight_mach", "outer_region_growth_rate"]


def outer_region_growth_rate(model, airspeed_m_s: float, air_density_kg_m3: float = 1.225,
                             structural_damping: float | None = None) -> float:
    """Largest real part [1/s] of the eigenvalues of the outer linear region: Eq. (18) with the
    hinge spring k_alpha closed in (the linear system; its sign change is the state-space
    flutter speed U_f).

    Why it decides boundedness: the freeplay moment is f(alpha) = k_alpha alpha - k_alpha
    sat_s(alpha), with |sat_s| <= s (the clipped pitch). So x' = A_out x + b k_alpha sat_s(alpha)
    is the outer linear system driven by a bounded input: when A_out is stable every response
    stays bounded, |x(t)| <= |e^{A_out t}| |x0| + k_alpha s |b| int_0^inf |e^{A_out t}| dt, and
    can only settle into damped, lco or chaotic motion. Divergence needs A_out unstable."""
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix

    u = float(airspeed_m_s)
    ss = aeroelastic_state_space(model_at_flight_mach(model, u), u, float(air_density_kg_m3),
                                 damping_ratio=structural_damping)
    a_out = linearized_matrix(ss, float(model.basis.k_alpha))
    return float(np.max(np.linalg.eigvals(a_out).real))


def flight_mach(model, airspeed_m_s: float) -> float:
    """The Mach number the model flies at U (U / a when matched; its own otherwise)."""
    mach_at = getattr(model, "mach_at", None)
    return float(mach_at(airspeed_m_s)) if mach_at is not None else 0.0


def model_at_flight_mach(model, airspeed_m_s: float):
    """The model with its Roger fit at the Mach number of airspeed U (as the Simulator flies)."""
    at_mach = getattr(model, "at_mach", None)
    return at_mach(flight_mach(model, airspeed_m_s)) if at_mach is not None else model
