"""Reduced flutter results of the field: flutter speed index and frequency ratio.

    FSI = U_f / (b_s omega_alpha sqrt(mu)),   mu = m / (rho V),   ratio = omega_f / omega_alpha

(Yates, AGARD R-765 / NASA TM-100492, 1987: b_s the streamwise semi-root chord, omega_alpha the
circular frequency of the first torsion mode, m the wing's mass and V the volume of the
conical frustum with the streamwise root and tip chords as base diameters and the semispan as
height, V = pi s (c_r^2 + c_r c_t + c_t^2) / 12.) config.References names them.
"""

from __future__ import annotations

import math

from flutter_sim.config import Planform, References

__all__ = ["frustum_volume", "reduced_flutter_results"]


def frustum_volume(planform: Planform) -> float:
    """Yates's frustum volume [m^3] of a planform: pi s (c_r^2 + c_r c_t + c_t^2) / 12."""
    cr, ct, s = planform.root_chord_m, planform.tip_chord_m, planform.span_m
    return math.pi * s * (cr * cr + cr * ct + ct * ct) / 12.0


def reduced_flutter_results(refs: References, planform: Planform, fin_mass_kg: float,
                            mode_frequencies_hz, speed_m_s: float, frequency_hz: float,
                            air_density_kg_m3: float) -> dict:
    """FSI, frequency ratio and what they are referred to (a JSON-able dict)."""
    volume = frustum_volume(planform) if refs.volume == "frustum" else float(refs.volume_m3)
    mass = float(fin_mass_kg if refs.mass_kg is None else refs.mass_kg)
    f_alpha = (float(mode_frequencies_hz[refs.reference_mode - 1])
               if refs.reference_frequency_hz is None else float(refs.reference_frequency_hz))
    omega_alpha = 2.0 * math.pi * f_alpha
    mu = mass / (air_density_kg_m3 * volume)
    found = math.isfinite(speed_m_s)
    return {
        "flutter_speed_index": (speed_m_s / (refs.semi_root_chord_m * omega_alpha * math.sqrt(mu))
                                if found else None),
        "frequency_ratio": frequency_hz / f_alpha if found else None,
        "mass_ratio": mu,
        "semi_root_chord_m": refs.semi_root_chord_m,
        "reference_mode": refs.reference_mode,
        "omega_alpha_rad_s": omega_alpha,
        "volume_m3": volume,
        "volume": refs.volume,
        "mass_kg": mass,
    }
