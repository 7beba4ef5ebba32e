"""Physical bounds of the inputs the model of Eq. (18) can take, derived from the fin.

The model is a small-angle one: the aerodynamics (DLM / Roger fit) are linear in the motion
and the gust angle, and the run stops (divergence) when |alpha| passes the amplitude bound
alpha_max. An input that by itself, statically, would carry the fin past alpha_max is outside
the model, and one far outside it overflows the integrator (1e308 N m gives inf in one sample).
So, with k_alpha the root pitch stiffness [N m/rad] of the fin (Lee & Kim 1995, Table 1):

* pitch command |delta_c| <= alpha_max: the actuator commands the linkage angle, and a static
  command beyond alpha_max puts alpha beyond it (alpha follows delta through the freeplay);
* hinge-moment disturbance |M_d| <= k_alpha alpha_max [N m]: the moment that holds the root
  spring, alone, at alpha_max (120 N m/rad x 10 deg = 20.9 N m for the paper's fin);
* airspeed 0 <= U <= U_max [m/s]: U_max = the speed of sound when the Mach number follows the
  airspeed (the doublet-lattice aerodynamics are subsonic), else ``AIRSPEED_MAX_M_S`` (400 m/s:
  the node's declared range, beyond the paper's 0-250 m/s);
* air density 0 <= rho <= ``AIR_DENSITY_MAX_KG_M3`` (sea level x 2: no atmosphere is denser);
* gust velocity |w_g| <= U tan(alpha_max) [m/s]: a gust angle w_g / U inside the small-angle
  range (1-cosine amplitude w0, 3 sigma of turbulence); at U = 0 no gust is convected.

Callers (the ROS plant, the CLI) refuse or clamp with ``check`` / ``clamp`` and say which input
and value; the Simulator clamps its held inputs itself (``Simulator.set_command`` and
``set_hinge_disturbance`` return the value applied) so that no driver can overflow it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["InputBounds", "input_bounds", "AIRSPEED_MAX_M_S", "AIR_DENSITY_MAX_KG_M3",
           "DEFAULT_AMPLITUDE_BOUND_RAD"]

AIRSPEED_MAX_M_S = 400.0
AIR_DENSITY_MAX_KG_M3 = 2.45
#: the ROS node's amplitude bound alpha_max (10 deg)
DEFAULT_AMPLITUDE_BOUND_RAD = math.radians(10.0)


@dataclass(frozen=True)
class InputBounds:
    """The largest inputs the model takes (see the module doc), each in SI units:
    pitch_command_rad [rad], hinge_moment_nm [N m], airspeed_max_m_s [m/s] (min 0),
    air_density_max_kg_m3 [kg/m^3] (min 0), gust_angle_max_rad [rad] (|w_g| / U)."""

    pitch_command_rad: float
    hinge_moment_nm: float
    airspeed_max_m_s: float
    air_density_max_kg_m3: float
    gust_angle_max_rad: float

    def gust_velocity_max_m_s(self, airspeed_m_s: float) -> float:
        """|w_g| max at airspeed U [m/s]: U tan(gust_angle_max_rad) (0 at U = 0)."""
        return max(float(airspeed_m_s), 0.0) * math.tan(self.gust_angle_max_rad)

    def limits(self, name: str, airspeed_m_s: float | None = None) -> tuple[float, float]:
        """(low, high) of an input: 'pitch_command' [rad], 'hinge_moment_disturbance' [N m],
        'airspeed' [m/s], 'air_density' [kg/m^3], 'gust_velocity' [m/s] (needs airspeed_m_s)."""
        if name == "pitch_command":
            return -self.pitch_command_rad, self.pitch_command_rad
        if name == "hinge_moment_disturbance":
            return -self.hinge_moment_nm, self.hinge_moment_nm
        if name == "airspeed":
            return 0.0, self.airspeed_max_m_s
        if name == "air_density":
            return 0.0, self.air_density_max_kg_m3
        if name == "gust_velocity":
            if airspeed_m_s is None:
                raise ValueError("gust_velocity bounds need the airspeed")
            w = self.gust_velocity_max_m_s(airspeed_m_s)
            return -w, w
        raise ValueError(f"no bounds for input {name!r} (pitch_command, hinge_moment_disturbance, "
                         f"airspeed, air_density, gust_velocity)")

    def check(self, name: str, value, airspeed_m_s: float | None = None) -> str | None:
        """None when ``value`` is finite and inside the bounds of input ``name``, else the reason
        (naming the input and the value), for a refusal."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"{name}: {value!r} is not a number"
        if not math.isfinite(v):
            return f"{name}: {value!r} is not finite"
        lo, hi = self.limits(name, airspeed_m_s)
        if not lo <= v <= hi:
            return (f"{name}: {v!r} is outside the model's range [{lo:.6g}, {hi:.6g}] "
                    f"(flutter_sim.dynamics.input_bounds)")
        return None

    def clamp(self, name: str, value, airspeed_m_s: float | None = None
              ) -> tuple[float, str | None]:
        """(the value clamped into the bounds, the warning naming input and value or None).
        A non-finite value raises ValueError (there is nothing to clamp it to)."""
        v = float(value)
        if math.isnan(v):
            raise ValueError(f"{name}: {value!r} is not a number")
        lo, hi = self.limits(name, airspeed_m_s)
        c = min(max(v, lo), hi)
        if c == v:
            return c, None
        return c, (f"{name}: {v!r} is outside the model's range [{lo:.6g}, {hi:.6g}]; "
                   f"clamped to {c:.6g}")


def input_bounds(model, amplitude_bound_rad: float = DEFAULT_AMPLITUDE_BOUND_RAD) -> InputBounds:
    """The InputBounds of an AeroelasticModel (its root stiffness k_alpha, its Mach handling)
    for the amplitude bound alpha_max [rad] of the run (at most pi/2 is used)."""
    a = float(amplitude_bound_rad)
    if not a > 0.0:
        raise ValueError(f"amplitude_bound_rad={amplitude_bound_rad!r} must be > 0")
    # a run without a bound (inf: the sweeps) takes inputs up to 90 deg, where any reading
    # of a pitch angle ends
    a = min(a, 0.5 * math.pi)
    k_alpha = float(model.basis.k_alpha)
    sound = getattr(model, "speed_of_sound_m_s", None)
    u_max = float(sound) if sound is not None and getattr(model, "matched", False) else AIRSPEED_MAX_M_S
    return InputBounds(pitch_command_rad=a, hinge_moment_nm=k_alpha * a,
                       airspeed_max_m_s=min(u_max, AIRSPEED_MAX_M_S),
                       air_density_max_kg_m3=AIR_DENSITY_MAX_KG_M3,
                       gust_angle_max_rad=min(a, math.radians(89.0)))
