"""AGARD 445.6 weakened model 3: the published experiment, and our p-k at its test points.

Experimental data (weakened model 3 in air, the subsonic points), Yates, NASA TM-100492 (1987)
= AGARD R-765 (1985), the table of flutter results, as transcribed with its units in the
SDPMflut distribution (G. Dimitriadis, 2024, ``flutter_SDPM_AGARD.py``): Mach, density
[slug/ft^3 x 1e-3], mass ratio mu, flutter speed [ft/s], flutter speed index, flutter
frequency [rad/s] with omega_alpha = 239.3 rad/s. Converted here to SI (1 slug/ft^3 =
515.37882 kg/m^3, 1 ft = 0.3048 m). The M = 0.338 point the issue mentions is not in that
transcription, and could not be found here: it is left out rather than invented.

Measured natural frequencies of the first four modes (first bending, first torsion, second
bending, second torsion): 9.60, 38.10, 50.70, 98.50 Hz (Yates 1987, weakened model 3; the
often-quoted 9.5992, 38.1650, 48.3482, 91.5448 Hz are Yates's FE model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TestPoint", "EXPERIMENT", "MEASURED_FREQUENCIES_HZ", "OMEGA_ALPHA_RAD_S",
           "validate"]

SLUG_FT3 = 515.37882   # kg/m^3
FT = 0.3048            # m
OMEGA_ALPHA_RAD_S = 239.3
MEASURED_FREQUENCIES_HZ = (9.60, 38.10, 50.70, 98.50)


@dataclass(frozen=True)
class TestPoint:
    mach: float
    density_kg_m3: float
    mass_ratio: float
    speed_m_s: float
    flutter_speed_index: float
    frequency_ratio: float


def _point(mach, rho_slug_e3, mu, v_ft_s, fsi, omega_f):
    return TestPoint(mach, rho_slug_e3 * 1e-3 * SLUG_FT3, mu, v_ft_s * FT, fsi,
                     omega_f / OMEGA_ALPHA_RAD_S)


#: subsonic test points of the weakened model 3 in air (see the module docstring)
EXPERIMENT = (
    _point(0.499, 0.830, 33.465, 565.8, 0.4459, 128.1),
    _point(0.678, 0.404, 68.753, 759.1, 0.4174, 113.0),
    _point(0.901, 0.193, 143.920, 973.4, 0.3700, 101.1),
    _point(0.954, 0.123, 225.820, 1008.4, 0.3059, 91.1),
    _point(0.957, 0.123, 225.820, 1013.8, 0.3076, 87.3),
    _point(0.960, 0.123, 225.820, 1020.2, 0.3095, 87.9),
)


def validate(cfg, points=EXPERIMENT, speed_max_m_s: float = 700.0, cache_dir=None,
             progress=None) -> list[dict]:
    """p-k at every test point's Mach and density: ours against the experiment.

    cfg: the AGARD 445.6 FinConfig (with ``references``). Returns one dict per point. The speed
    scan starts at 50 m/s: below it the modes' reduced frequencies leave the tabulated k.

    ``fsi_error`` and ``frequency_ratio_error`` compare the reduced results, each side referred
    to its own wing: Yates reduces the experiment by the test article's measured first torsion
    (239.3 rad/s) and mass; ours are reduced by the model's own first torsion and mass
    (config ``references``), as the similarity parameters require. ``speed_error`` and
    ``frequency_error`` compare the dimensional flutter speed and frequency with the measured
    ones (f = ratio x 239.3 rad/s / 2 pi): they carry the model's torsion and mass errors too.
    """
    from flutter_sim.analysis.flutter import linear_flutter
    from flutter_sim.analysis.speed_index import reduced_flutter_results
    from flutter_sim.system import build_aeroelastic_model

    rows = []
    for p in points:
        c = cfg.replace(**{"aero.mach": p.mach})
        model = build_aeroelastic_model(c, "direct", cache_dir=cache_dir)
        r = linear_flutter(model, "pk", air_density_kg_m3=p.density_kg_m3,
                           airspeeds=np.arange(50.0, speed_max_m_s + 1e-9, 2.5))
        red = reduced_flutter_results(c.references, c.planform, model.fin.total_mass,
                                      model.basis.frequencies_hz, r.speed_m_s, r.frequency_hz,
                                      p.density_kg_m3)
        row = {"mach": p.mach, "density_kg_m3": p.density_kg_m3,
               "speed_m_s": r.speed_m_s, "frequency_hz": r.frequency_hz,
               "flutter_speed_index": red["flutter_speed_index"],
               "frequency_ratio": red["frequency_ratio"], "mass_ratio": red["mass_ratio"],
               "experiment": p.__dict__}
        if r.found:
            row["fsi_error"] = red["flutter_speed_index"] / p.flutter_speed_index - 1.0
            row["frequency_ratio_error"] = red["frequency_ratio"] / p.frequency_ratio - 1.0
            row["speed_error"] = r.speed_m_s / p.speed_m_s - 1.0
            row["frequency_error"] = (r.frequency_hz / (p.frequency_ratio * OMEGA_ALPHA_RAD_S
                                                        / (2.0 * np.pi)) - 1.0)
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows
