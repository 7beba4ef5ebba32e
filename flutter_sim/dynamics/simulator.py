"""Incremental time simulation of the fin (the ROS node and the sweeps drive this).

A Simulator holds the state x = [v, u, z] of Eq. (18) and advances it by blocks of samples at a
fixed output rate. Airspeed, density, damping and the hinge law can change between blocks
without touching the state (a wind-tunnel speed change: the aero lag states carry over).
Samples of a block are at t, t + h, ..., t + (n-1) h where t is the time before the call; the
state then moves to t + n h. On divergence (|alpha| above the bound) the block ends before the
offending sample, ``diverged`` is True, and the simulator stays stopped (empty blocks) until
``reset``. A *numerical fault* (the state or an output not finite: an overflow, which bounded
inputs never cause) is not divergence: the block ends with the last finite sample,
``numerical_fault`` is True (``diverged`` False), ``Simulator.fault`` says what, and the
simulator stays stopped likewise. No block ever holds a non-finite sample.

Input bounds (dynamics/input_bounds.py, ``Simulator.input_bounds``): the held command and hinge
disturbance are clamped to what the model takes (the setters return the value applied, so a
caller can warn), per-sample arrays likewise; a refused setter call leaves the simulator as it
was.

Inputs (all zero-order holds at the sample rate: the value of sample i is held over
[t_i, t_i + h)): the actuator command delta_c (``set_command``, with an ``actuator``), plus the
excitation generator's value at t_i (``set_excitation``), after the actuator's rate and
position limits; the hinge-moment disturbance M_d (``set_hinge_disturbance``); per-sample
arrays through ``advance(n, command=..., disturbance=...)``. They enter the state space as
augmentations (dynamics/augment.py) and the exact integrator stays exact. With no actuator
and a zero disturbance the plain Eq. (18) system runs, at the same cost as without inputs.

Gusts (dynamics/gusts.py, dynamics/gust_input.py; a model with a gust fit, model.gust_rfa):
continuous turbulence (``set_turbulence(model, sigma_m_s, length_m, seed)``: a shaping filter
driven by seeded white noise held over each sample) and discrete 1-cosine gusts
(``fire_gust(gradient_m, amplitude_m_s, start_s)``), whose start and end need not fall on a
sample: the sample that holds one is integrated in exact sub-steps split at it. The gust
velocity at the gust reference point is SampleBlock.gust_m_s.

Airspeed ramp (``set_airspeed_target``): the airspeed moves toward its target at a rate
[m/s per s], in quantised steps of AIRSPEED_QUANTUM_M_S (rate x RAMP_MIN_DWELL_S above 2 m/s
per s), continuously in the state (the aero
lag states carry over); each step's propagator is cached, so a repeated ramp is cheap.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from flutter_sim.dynamics.actuator import Actuator
from flutter_sim.dynamics.augment import HingeDisturbance, plant_state_space
from flutter_sim.dynamics.exact import ExactIntegrator
from flutter_sim.dynamics.gust_input import GUST_1COS, GUST_NOISE, GustAugmentation
from flutter_sim.dynamics.gusts import TURBULENCE_MODELS, OneMinusCosineGust, noise_stream
from flutter_sim.dynamics.input_bounds import input_bounds
from flutter_sim.dynamics.nonlinearity import Freeplay, Linear
from flutter_sim.dynamics.reference import integrate_reference
from flutter_sim.dynamics.statespace import aeroelastic_state_space

__all__ = ["FlightCondition", "SensorBlock", "SampleBlock", "Simulator", "simulate", "warm_up"]

INTEGRATORS = ("exact", "reference")
AIRSPEED_QUANTUM_M_S = 0.1     # airspeed step of a ramp [m/s]: 0.2 s apart at 0.5 m/s per s
#: a ramp's steps are at least this far apart in sim time [s]: at rates above 2 m/s per s the
#: step grows to rate x RAMP_MIN_DWELL_S, so a fast ramp builds at most 20 propagators per
#: simulated second (at 95 m/s per s a 0.1 m/s grid built ~950 per second and stalled a node)
RAMP_MIN_DWELL_S = 0.05
PROPAGATOR_CACHE = 16          # propagators kept (least recently used dropped): a ramp's steps


@dataclass(frozen=True)
class FlightCondition:
    """Airspeed U [m/s], air density rho [kg/m^3], Mach number M of the aerodynamics.

    The Simulator uses the model's Roger fit at M (model.at_mach: interpolated between Mach
    tables when the model has them, an error when M is not the model's own otherwise). For a
    matched-Mach model pass ``mach=model.mach_at(airspeed)`` = U / a."""

    airspeed_m_s: float
    air_density_kg_m3: float = 1.225
    mach: float = 0.0

    def __post_init__(self) -> None:
        u, rho = float(self.airspeed_m_s), float(self.air_density_kg_m3)
        if not math.isfinite(u) or u < 0.0:
            raise ValueError(f"airspeed_m_s={self.airspeed_m_s!r} must be finite and >= 0")
        if not math.isfinite(rho) or rho < 0.0:
            raise ValueError(f"air_density_kg_m3={self.air_density_kg_m3!r} must be finite and >= 0")
        if not 0.0 <= float(self.mach) < 1.0:
            raise ValueError(f"mach={self.mach!r} must be in [0, 1)")


@dataclass(frozen=True)
class SensorBlock:
    """One sensor point over a block, each (n,): displacement w [m] (+z), normal acceleration
    w'' [m/s^2], rate_x = d(w')/dy [rad/s], rate_y = -d(w')/dx [rad/s]."""

    displacement_m: np.ndarray
    normal_accel_m_s2: np.ndarray
    rate_x_rad_s: np.ndarray
    rate_y_rad_s: np.ndarray


@dataclass(frozen=True)
class SampleBlock:
    """Samples at a fixed rate: time [s], root pitch [rad], pitch rate [rad/s], hinge restoring
    moment f(alpha - delta) [N m], sensors, and whether the amplitude bound stopped the run.
    Inputs per sample (each (n,)): command_rad, the held actuator command delta_c after the
    limits (0 without an actuator); actuator_rad, the actuator position delta; disturbance_nm,
    the held hinge-moment disturbance; airspeed_m_s, the airspeed integrated over the sample;
    gust_m_s, the vertical gust velocity w_g at the gust reference point (0 without gusts).
    numerical_fault: the run stopped on a non-finite state or output (not divergence)."""

    time_s: np.ndarray
    pitch_rad: np.ndarray
    pitch_rate_rad_s: np.ndarray
    hinge_moment_nm: np.ndarray
    sensors: dict = field(default_factory=dict)
    diverged: bool = False
    command_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    actuator_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    disturbance_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    airspeed_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gust_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    numerical_fault: bool = False

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


class Simulator:
    """Stepping API over an AeroelasticModel.

    nonlinearity: a hinge law of flutter_sim.dynamics.nonlinearity (None: Linear(k_alpha)).
    structural_damping: modal damping ratio zeta (None: model.modal_damping_ratio).
    amplitude_bound_rad: |alpha| above it stops the run (divergence).
    integrator: 'exact' (production) or 'reference' (solve_ivp DOP853; no inputs).
    actuator: an Actuator (dynamics/actuator.py) between the command and the freeplay linkage,
    or None (no command input; the hinge moment is f(alpha)).
    """

    def __init__(self, model, condition: FlightCondition, nonlinearity=None,
                 sample_rate_hz: float = 2000.0, initial_pitch_rad: float = 0.0,
                 structural_damping: float | None = None, amplitude_bound_rad: float = 0.5,
                 integrator: str = "exact", actuator: Actuator | None = None):
        rate = float(sample_rate_hz)
        if not math.isfinite(rate) or rate <= 0.0:
            raise ValueError(f"sample_rate_hz={sample_rate_hz!r} must be > 0")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator={integrator!r}: choose one of {INTEGRATORS}")
        bound = float(amplitude_bound_rad)
        if not bound > 0.0:
            raise ValueError(f"amplitude_bound_rad={amplitude_bound_rad!r} must be > 0")
        if not isinstance(condition, FlightCondition):
            raise ValueError(f"condition must be a FlightCondition, got {condition!r}")
        self.model = model
        self.sample_rate_hz = rate
        self.sample_period_s = 1.0 / rate
        self.amplitude_bound_rad = bound
        self.integrator = integrator
        self._condition = condition
        self._nonlinearity = nonlinearity if nonlinearity is not None else Linear(
            float(model.basis.k_alpha))
        self._damping = model.modal_damping_ratio if structural_damping is None else float(
            structural_damping)
        if integrator == "exact" and not getattr(self._nonlinearity, "piecewise_linear", False):
            raise ValueError(f"the exact integrator needs a piecewise-linear hinge law, not "
                             f"{type(self._nonlinearity).__name__}; use integrator='reference'")
        if actuator is not None and not isinstance(actuator, Actuator):
            raise ValueError(f"actuator must be an Actuator or None, got {actuator!r}")
        if actuator is not None and integrator != "exact":
            raise ValueError("the reference integrator takes no inputs: use integrator='exact' "
                             "with an actuator")
        self.actuator = actuator
        self.input_bounds = input_bounds(model, bound)
        self.fault = ""                # what stopped the run on a numerical fault, else ""
        self._augs = ((actuator,) if actuator is not None else ()) + (HingeDisturbance(),)
        self._gust = None              # GustAugmentation once turbulence or a gust is asked for
        self._gusts: list = []         # pending/active 1-cosine gusts, by start time
        self._noise = None             # the turbulence noise stream
        self._sub_cache: dict = {}
        self._command = 0.0            # requested command delta_c [rad]
        self._command_time_s = 0.0     # sim time of the last set_command
        self._held_command = 0.0       # the last held command after the limits [rad]
        self._disturbance = 0.0        # [N m]
        self._excitation = None
        self._target_m_s = float(condition.airspeed_m_s)
        self._ramp_m_s2 = 0.0
        self._ss_cache: dict = {}
        self._prop_cache: dict = {}
        self._rebuild()
        self._output_rows()   # the sensor rows depend on the model only
        self.reset(initial_pitch_rad)

    # -- configuration ---------------------------------------------------------------------
    @property
    def condition(self) -> FlightCondition:
        return self._condition

    @property
    def nonlinearity(self):
        return self._nonlinearity

    @property
    def damping(self) -> float:
        return self._damping

    def set_condition(self, condition: FlightCondition) -> None:
        """A new condition now (a step in airspeed; it ends any ramp)."""
        if not isinstance(condition, FlightCondition):
            raise ValueError(f"condition must be a FlightCondition, got {condition!r}")
        old, self._condition = self._condition, condition
        try:
            self._rebuild()
        except ValueError:   # e.g. a Mach number outside the tables: keep the old condition
            self._condition = old
            self._rebuild()
            raise
        self._target_m_s = float(condition.airspeed_m_s)
        self._ramp_m_s2 = 0.0

    # -- inputs ----------------------------------------------------------------------------
    def set_command(self, delta_c_rad: float) -> float:
        """Actuator command delta_c [rad], held from the next sample (needs an actuator);
        clamped to +-input_bounds.pitch_command_rad. Returns the command applied."""
        if self.actuator is None:
            raise ValueError("set_command needs an actuator (Simulator(..., actuator=Actuator()))")
        v = float(delta_c_rad)
        if not math.isfinite(v):
            raise ValueError(f"delta_c_rad={delta_c_rad!r} must be finite")
        v, _ = self.input_bounds.clamp("pitch_command", v)
        self._command = v
        self._command_time_s = self.time_s
        return v

    def set_hinge_disturbance(self, moment_nm: float) -> float:
        """Hinge-moment disturbance M_d [N m] (positive nose up), held from the next sample;
        clamped to +-input_bounds.hinge_moment_nm. Returns the moment applied."""
        v = float(moment_nm)
        if not math.isfinite(v):
            raise ValueError(f"moment_nm={moment_nm!r} must be finite")
        v, _ = self.input_bounds.clamp("hinge_moment_disturbance", v)
        self._disturbance = v
        return v

    def set_excitation(self, excitation) -> None:
        """An excitation (dynamics/excitation.py) added to the command at the sample times
        (sim time since the episode start), or None (needs an actuator)."""
        if excitation is not None:
            if self.actuator is None:
                raise ValueError("an excitation on delta needs an actuator")
            if not callable(getattr(excitation, "value", None)):
                raise ValueError(f"excitation must have value(t), got {excitation!r}")
        self._excitation = excitation

    @property
    def excitation(self):
        return self._excitation

    def set_airspeed_target(self, target_m_s: float, rate_m_s2: float) -> None:
        """Move the airspeed toward target_m_s [m/s] at rate_m_s2 [m/s per s] (> 0; inf: at
        once), continuously in the state, in steps of AIRSPEED_QUANTUM_M_S."""
        u, r = float(target_m_s), float(rate_m_s2)
        if not math.isfinite(u) or u < 0.0:
            raise ValueError(f"target_m_s={target_m_s!r} must be finite and >= 0")
        if math.isnan(r) or not r > 0.0:
            raise ValueError(f"rate_m_s2={rate_m_s2!r} must be > 0 (inf: at once)")
        if math.isinf(r):
            c = self._condition
            self.set_condition(FlightCondition(u, c.air_density_kg_m3, c.mach))
            return
        self._target_m_s, self._ramp_m_s2 = u, r
        self._ramp_ideal = float(self._condition.airspeed_m_s)   # the unquantised airspeed

    @property
    def airspeed_target_m_s(self) -> float:
        return self._target_m_s

    # -- gusts ------------------------------------------------------------------------------
    def _set_gust(self, gust: GustAugmentation) -> None:
        """Install a (new) gust augmentation and carry the state over: every state but the
        turbulence filter's keeps its value (a new filter starts at rest)."""
        if self.model.gust_rfa is None:
            raise ValueError("this model has no gust fit (model.gust_rfa): build it with "
                             "system.build_aeroelastic_model")
        if self.integrator != "exact":
            raise ValueError("gusts need the exact integrator (integrator='exact')")
        old_plant, old_x, old_gust = self.plant, getattr(self, "_x", None), self._gust
        self._gust = gust
        try:
            self._rebuild()
        except Exception:     # refused: the simulator stays exactly as it was
            self._gust = old_gust
            self._rebuild()
            raise
        if old_x is None:
            return
        x = np.zeros(self.plant.n_states)
        nb = old_plant.base.n_states
        x[:nb] = old_x[:nb]
        for i, name in enumerate(old_plant.state_names):
            if name in self.plant.state_names and not name.startswith("gust_filter_"):
                x[self.plant.state_index(name)] = old_x[nb + i]
        self._x = x

    def set_turbulence(self, model: str, sigma_m_s: float = 1.0, length_m: float = 50.0,
                       seed: int = 0) -> None:
        """Continuous vertical turbulence from now on: model one of TURBULENCE_MODELS ('none'
        switches it off), intensity sigma_w [m/s], scale length L_w [m], the noise seed (the
        same seed gives the same run). A new call restarts the noise stream from its seed.
        'von_karman' and 'dryden' follow their spectra up to 0.42 x the sample rate (the hold
        of the noise compensated; dynamics/gusts.py); 'von_karman_campbell' is Campbell's
        filter (the package's von Karman before issue 15)."""
        if model not in TURBULENCE_MODELS:
            raise ValueError(f"turbulence model {model!r} is not one of {', '.join(TURBULENCE_MODELS)}")
        if model == "none":
            if self._gust is not None:
                self._set_gust(dataclasses.replace(self._gust, turbulence=None,
                                                   n_fractional=None))
            self._noise = None
            return
        from flutter_sim.dynamics.gusts import fractional_poles, turbulence_generator

        u = max(self._condition.airspeed_m_s, 1.0)
        h = self.sample_period_s
        # the noise is held over each sample: the filter compensates that hold; the fractional
        # factor's pole count is fixed here so that an airspeed ramp keeps the states
        n_frac = (fractional_poles(length_m, u, h) if model == "von_karman" else None)
        turbulence_generator(model, sigma_m_s, length_m, u, sample_period_s=h,
                             n_fractional=n_frac)
        self._noise = noise_stream(seed)
        self._noise_seed = seed
        base = (self._gust if self._gust is not None
                else GustAugmentation(self.model.gust_rfa, None, 1.0))
        self._set_gust(dataclasses.replace(base, turbulence=(model, float(sigma_m_s),
                                                             float(length_m)),
                                           sample_period_s=h, n_fractional=n_frac))

    @property
    def turbulence(self):
        """(model, sigma_m_s, length_m) or None."""
        return None if self._gust is None else self._gust.turbulence

    def fire_gust(self, gradient_m: float, amplitude_m_s: float, start_s: float | None = None
                  ) -> OneMinusCosineGust:
        """A 1-cosine gust of gradient distance H [m] and peak w0 [m/s] whose front reaches the
        gust reference point at start_s [s] of sim time (None: now). One gust at a time."""
        t0 = self.time_s if start_s is None else float(start_s)
        g = OneMinusCosineGust(float(gradient_m), float(amplitude_m_s), t0)
        if t0 < self.time_s:
            raise ValueError(f"start_s={start_s!r} is before the current time {self.time_s}")
        u = float(self._condition.airspeed_m_s)
        if not u > 0.0:
            raise ValueError(f"a 1-cosine gust needs an airspeed > 0 (it is convected at U; "
                             f"the airspeed is {u:g} m/s)")
        for old in self._gusts:
            if old.start_s + old.duration_s(u) > t0 and t0 + g.duration_s(u) > old.start_s:
                raise ValueError(f"a 1-cosine gust is still pending or running until "
                                 f"{old.start_s + old.duration_s(u):.6f} s")
        if self._gust is None:
            self._set_gust(GustAugmentation(self.model.gust_rfa, None, g.gradient_m))
        elif self._gust.gradient_m != g.gradient_m:
            self._set_gust(dataclasses.replace(self._gust, gradient_m=g.gradient_m))
        self._gusts.append(g)
        return g

    @staticmethod
    def _gust_duration(g, u: float) -> float:
        """2H/U [s]; at U = 0 the gust is not convected: it lasts (frozen) until U > 0."""
        return g.duration_s(u) if u > 0.0 else math.inf

    def _gust_events(self, t_from: float, t_to: float):
        """[(time, held value of 'gust_1cos_m_s' from then on)] inside [t_from, t_to)."""
        u = float(self._condition.airspeed_m_s)
        out = []
        for g in self._gusts:
            for te, val in ((g.start_s, 0.5 * g.amplitude_m_s),
                            (g.start_s + self._gust_duration(g, u), 0.0)):
                if t_from <= te < t_to:
                    out.append((te, val))
        return sorted(out)

    def _gust_value(self, t: float) -> float:
        """The held 1-cosine input at time t (w0/2 inside a gust, else 0)."""
        u = float(self._condition.airspeed_m_s)
        for g in self._gusts:
            if g.start_s <= t < g.start_s + self._gust_duration(g, u):
                return 0.5 * g.amplitude_m_s
        return 0.0

    def set_nonlinearity(self, nonlinearity) -> None:
        if self.integrator == "exact" and not getattr(nonlinearity, "piecewise_linear", False):
            raise ValueError(f"the exact integrator needs a piecewise-linear hinge law, not "
                             f"{type(nonlinearity).__name__}; use integrator='reference'")
        self._nonlinearity = nonlinearity
        self._rebuild()

    def set_damping(self, damping_ratio: float) -> None:
        z = float(damping_ratio)
        if not math.isfinite(z) or not 0.0 <= z < 1.0:
            raise ValueError(f"damping ratio {damping_ratio!r} not in [0, 1)")
        self._damping = z
        self._rebuild()

    def _rebuild(self) -> None:
        c = self._condition
        key = (float(c.airspeed_m_s), float(c.air_density_kg_m3), float(self._damping),
               float(c.mach))
        ss = self._ss_cache.get(key)
        model = None
        if ss is None:
            if len(self._ss_cache) > 4 * PROPAGATOR_CACHE:
                self._ss_cache.clear()
            model = self._model_at(key[3])
            ss = aeroelastic_state_space(model, key[0], key[1], damping_ratio=key[2])
            self._ss_cache[key] = ss
        self.ss = ss
        gust = self._gust
        if gust is not None and getattr(self.model, "mach_table", None) is not None:
            # matched Mach: the gust terms at the condition's Mach too (D_i interpolated, the
            # common lags: the same gust lag states)
            model = self._model_at(key[3]) if model is None else model
            if model.gust_rfa is not None and model.gust_rfa is not gust.gust_rfa:
                gust = dataclasses.replace(gust, gust_rfa=model.gust_rfa)
        augs = self._augs + ((gust,) if gust is not None else ())
        self.plant = plant_state_space(ss, augs)
        self._gust_row = (gust.gust_row(self.plant) if gust is not None
                          else np.zeros(self.plant.n_states))
        # the propagators are built at the next advance: several setters in a row cost one
        self._prop_key = key + (repr(self._nonlinearity), self.sample_period_s, repr(gust))
        self._region = None   # re-derived from alpha at the next step

    def _model_at(self, mach: float):
        """The model with its fits at Mach number ``mach`` (interpolated when matched)."""
        at_mach = getattr(self.model, "at_mach", None)
        return at_mach(mach) if at_mach is not None else self.model

    def _propagator(self, with_inputs: bool) -> ExactIntegrator:
        """The exact integrator of Eq. (18) alone, or of the plant with its held inputs."""
        key = self._prop_key + (with_inputs,)
        prop = self._prop_cache.pop(key, None)
        if prop is None:
            if len(self._prop_cache) >= PROPAGATOR_CACHE:   # least recently used goes
                self._prop_cache.pop(next(iter(self._prop_cache)))
            sys = self.plant.held() if with_inputs else self.ss
            if self._ramp_m_s2 > 0.0:
                # a ramp builds one propagator per speed step: on one BLAS thread the set-up's
                # small products run ~4x faster on a loaded 2-core machine. (Not for the other
                # builds: a threaded BLAS rounds differently, and chaotic cases follow round-off)
                with threadpool_limits(limits=1, user_api="blas"):
                    prop = ExactIntegrator(sys, self._nonlinearity, self.sample_period_s)
            else:
                prop = ExactIntegrator(sys, self._nonlinearity, self.sample_period_s)
        self._prop_cache[key] = prop                        # most recently used last
        return prop

    def _output_rows(self) -> None:
        n = self.ss.n_modes
        names = list(self.model.sensors)
        self._sensor_names = names
        if names:
            w = np.array([self.model.sensors[k].w for k in names])
            sx = np.array([self.model.sensors[k].slope_x for k in names])
            sy = np.array([self.model.sensors[k].slope_y for k in names])
        else:
            w = sx = sy = np.zeros((0, n))
        self._w, self._sx, self._sy = w, sx, sy

    # -- state -----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._step_count * self.sample_period_s

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    @property
    def diverged(self) -> bool:
        """The amplitude bound stopped the run (not a numerical fault)."""
        return self._diverged and not self.fault

    @property
    def stopped(self) -> bool:
        """Divergence or a numerical fault stopped the run (empty blocks until reset)."""
        return self._diverged

    def reset(self, initial_pitch_rad: float = 0.0) -> None:
        """Restart at t = 0 from a rigid pitch alpha0 [rad]: u = its modal coordinates, v = z = 0,
        the actuator at rest at 0. The commands, disturbance and excitation stay as set."""
        n = self.ss.n_modes
        x = np.zeros(self.plant.n_states)
        x[n:2 * n] = self.model.rigid_pitch_coordinates(initial_pitch_rad)
        self._held_command = 0.0
        self._command_time_s = 0.0
        self._gusts = []                       # their start times belong to the old clock
        if self._noise is not None:            # the same seed gives the same run again
            self._noise = noise_stream(self._noise_seed)
        self.set_state(x)

    def set_state(self, x: np.ndarray, time_s: float = 0.0) -> None:
        """Set the state [v, u, z, actuator states] and the clock [s] (rounded to a sample);
        without the actuator states (a state of Eq. 18 alone) the actuator starts at rest."""
        x = np.array(x, dtype=float).reshape(-1)
        n_plant = self.plant.n_states
        if x.shape[0] == self.ss.n_states < n_plant:
            x = np.concatenate([x, np.zeros(n_plant - x.shape[0])])
        if x.shape[0] != n_plant:
            raise ValueError(f"state has {x.shape[0]} entries, the model {n_plant}")
        if not np.isfinite(x).all():
            raise ValueError("state has non-finite entries")
        self._x = x
        self._step_count = int(round(float(time_s) / self.sample_period_s))
        self._diverged = False
        self.fault = ""
        self._region = None

    # -- stepping --------------------------------------------------------------------------
    def advance(self, n_samples: int, command=None, disturbance=None) -> SampleBlock:
        """The next n_samples samples (fewer, with diverged=True, when the bound is hit).

        command (n,) [rad]: per-sample requested commands instead of the held set_command
        value (the excitation is still added; the limits still apply); disturbance (n,) [N m]:
        per-sample disturbances instead of the held one. Both are zero-order holds."""
        n = int(n_samples)
        if n < 0:
            raise ValueError(f"n_samples={n_samples!r} must be >= 0")
        start = self._step_count
        if self._diverged or n == 0:
            return self._block(np.zeros((0, self.plant.n_states)), start, self._diverged,
                               None, None)
        h = self.sample_period_s
        t = h * np.arange(start, start + n)
        # None: no input at all (the plain Eq. 18 path), no ramp (one piece)
        u = self._input_sequence(n, t, command, disturbance)
        speeds = self._airspeed_sequence(n, t)
        bound = self.amplitude_bound_rad
        x = self._x
        if abs(float(self.plant.pitch_output @ x)) > bound:
            self._diverged = True
            return self._block(np.zeros((0, x.size)), start, True, None, None)
        edges = [0, n]
        if speeds is not None:       # pieces of constant (quantised) airspeed
            edges = [0] + (np.flatnonzero(np.diff(speeds) != 0.0) + 1).tolist() + [n]
        emitted = []
        diverged = False
        for i0, i1 in zip(edges[:-1], edges[1:]):
            if speeds is not None and speeds[i0] != self._condition.airspeed_m_s:
                c = self._condition
                self._condition = FlightCondition(float(speeds[i0]), c.air_density_kg_m3, c.mach)
                self._rebuild()
            after, diverged = self._integrate(x, i1 - i0, None if u is None else u[i0:i1],
                                              start + i0)
            k = after.shape[0]
            emitted.append(x[None, :])
            emitted.append(after[: min(k, i1 - i0 - 1)])
            if k:
                x = after[min(k, i1 - i0) - 1].copy()
            if diverged:
                break
        states = np.vstack(emitted)
        self._x = x
        if diverged:
            self._diverged = True
            done = states.shape[0] - 1
        else:
            done = n
        self._step_count = start + done
        m = states.shape[0]
        return self._block(states, start, self._diverged, None if u is None else u[:m],
                           None if speeds is None else speeds[:m])

    def _integrate(self, x, n, u, start):
        """n steps from x with inputs u (n, n_u) or None: (states after each step (k, n_plant),
        diverged). A sample that holds a 1-cosine gust's start or end is integrated in exact sub-steps
        split at those times (the held input changes there)."""
        h = self.sample_period_s
        events = self._gust_events(start * h, (start + n) * h) if self._gusts else []
        inner = [(te, val) for te, val in events if te > h * round(te / h) + 1e-12 * h
                 or te < h * round(te / h) - 1e-12 * h]
        if not inner or self.integrator != "exact":
            return self._integrate_plain(x, n, u, start)
        k = int(math.floor(inner[0][0] / h)) - start          # the sample that holds the event
        parts, diverged = [], False
        if k > 0:
            after, diverged = self._integrate_plain(x, k, u[:k], start)
            parts.append(after)
            if diverged or after.shape[0] < k:
                return np.vstack(parts), True
            x = after[-1].copy()
        x, diverged = self._sub_steps(x, u[k], start + k)
        parts.append(x[None, :])
        if diverged:
            return np.vstack(parts[:-1]) if len(parts) > 1 else np.zeros((0, x.size)), True
        if k + 1 < n:
            rest, diverged = self._integrate(x, n - k - 1, u[k + 1:], start + k + 1)
            parts.append(rest)
        return np.vstack(parts), diverged

    def _sub_steps(self, x, u_row, step):
        """One sample from t_step with the 1-cosine input switched at the events inside it."""
        h = self.sample_period_s
        t0 = step * h
        times = [te for te, _ in self._gust_events(t0, t0 + h)] + [t0 + h]
        j = self.plant.input_index(GUST_1COS)
        held = self.plant.held()
        bound = self.amplitude_bound_rad
        t, row = t0, np.array(u_row, dtype=float)
        for te in times:
            dt = te - t
            if dt > 1e-15 * h:
                key = self._prop_key + (round(dt / h, 15),)
                prop = self._sub_cache.get(key)
                if prop is None:
                    if len(self._sub_cache) >= PROPAGATOR_CACHE:
                        self._sub_cache.pop(next(iter(self._sub_cache)))
                    prop = ExactIntegrator(held, self._nonlinearity, dt)
                    self._sub_cache[key] = prop
                run = prop.run(np.concatenate([x, row]), 1, bound, region=self._region,
                               inputs=row[None, :])
                if run.diverged or run.states.shape[0] == 0:
                    return x, True
                x = run.states[0, :x.size].copy()
                self._region = run.region
            t = te
            row[j] = self._gust_value(te)
        return x, False

    def _integrate_plain(self, x, n, u, start):
        """n steps from x with inputs u (n, n_u): (states after each step (k, n_plant), diverged)."""
        bound = self.amplitude_bound_rad
        nb = self.ss.n_states
        if self.integrator == "exact":
            with_inputs = (self.actuator is not None or (u is not None and bool(np.any(u != 0.0)))
                           or bool(np.any(x[nb:] != 0.0)))
            prop = self._propagator(with_inputs)
            if with_inputs:
                xh = np.concatenate([x, u[0]])
                run = prop.run(xh, n, bound, region=self._region, inputs=u)
                after = run.states[:, :x.size]
            else:
                run = prop.run(x[:nb], n, bound, region=self._region)
                after = run.states
                if x.size > nb:   # appended states at rest and no input: they stay at rest
                    after = np.hstack([after, np.zeros((after.shape[0], x.size - nb))])
            self._region = run.region
            if run.diverged:
                self._classify_stop(prop, with_inputs, x, after, u, run.region)
            return after, run.diverged
        if u is not None and np.any(u != 0.0):
            raise ValueError("the reference integrator takes no inputs (use integrator='exact')")
        h = self.sample_period_s
        times = h * np.arange(start + 1, start + n + 1)
        ref = integrate_reference(self.ss, self._nonlinearity, x, start * h, times, bound)
        after, diverged = ref.states, ref.diverged
        finite = np.isfinite(after).all(axis=1)
        keep = finite & (np.abs(after @ self.ss.pitch_output) <= bound)
        if not keep.all():
            first = int(np.argmin(keep))
            if not finite[first]:
                self.fault = f"non-finite state at t = {times[first]:.6g} s (reference integrator)"
            after = after[:first]
            diverged = True
        return after, diverged

    def _classify_stop(self, prop, with_inputs, x, after, u, region) -> None:
        """The exact run stopped: divergence (the next state is finite, |alpha| past the bound)
        or a numerical fault (the next state is not finite: an overflow). One more step from
        the last finite state with no bound tells them apart (only on this rare path)."""
        k = after.shape[0]
        last = after[k - 1] if k else x
        nb = self.ss.n_states
        with np.errstate(all="ignore"):
            if with_inputs:
                j = min(k, u.shape[0] - 1)
                probe = prop.run(np.concatenate([last, u[j]]), 1, math.inf, region=region,
                                 inputs=u[j:j + 1])
            else:
                probe = prop.run(last[:nb], 1, math.inf, region=region)
        if probe.diverged or not np.isfinite(probe.states).all():
            self.fault = (f"non-finite state after t = {(self._step_count + k) * self.sample_period_s:.6g} s "
                          f"(overflow; max |state| before it {float(np.abs(last).max()):.3g})")

    def _input_sequence(self, n, t, command, disturbance) -> np.ndarray:
        """(n, n_u) held inputs in the plant's order, the command after the limits; None when
        there is no input at all (no actuator, no disturbance)."""
        plant = self.plant
        if (self.actuator is None and disturbance is None and self._disturbance == 0.0
                and self._gust is None):
            if command is not None:
                raise ValueError("command needs an actuator (Simulator(..., actuator=Actuator()))")
            return None
        u = np.zeros((n, plant.n_inputs))
        if disturbance is not None:
            d = np.asarray(disturbance, dtype=float).reshape(-1)
            if d.shape != (n,) or not np.isfinite(d).all():
                raise ValueError(f"disturbance must be {n} finite values [N m], got shape "
                                 f"{d.shape}")
            d = np.clip(d, *self.input_bounds.limits("hinge_moment_disturbance"))
        else:
            d = np.full(n, self._disturbance)
        u[:, plant.input_index("hinge_disturbance_nm")] = d
        if self._gust is not None:
            if self._noise is not None:
                u[:, plant.input_index(GUST_NOISE)] = (self._noise.standard_normal(n)
                                                       / math.sqrt(self.sample_period_s))
            if self._gusts:
                u[:, plant.input_index(GUST_1COS)] = [self._gust_value(float(ti)) for ti in t]
        act = self.actuator
        if act is None:
            if command is not None:
                raise ValueError("command needs an actuator (Simulator(..., actuator=Actuator()))")
            return u
        if command is not None:
            c = np.asarray(command, dtype=float).reshape(-1)
            if c.shape != (n,) or not np.isfinite(c).all():
                raise ValueError(f"command must be {n} finite values [rad], got shape {c.shape}")
            c = np.clip(c, *self.input_bounds.limits("pitch_command"))
            self._command, self._command_time_s = float(c[-1]), float(t[-1])
        else:
            c = np.full(n, self._command)
            if math.isfinite(act.command_timeout_s) and act.timeout_action == "zero":
                c[t >= self._command_time_s + act.command_timeout_s] = 0.0
        if self._excitation is not None:
            c = c + np.asarray(self._excitation.value(t), dtype=float)
        c = act.limit(c, self._held_command, self.sample_period_s)
        self._held_command = float(c[-1])
        u[:, plant.input_index("command_rad")] = c
        return u

    def _airspeed_sequence(self, n, t) -> np.ndarray:
        """(n,) the airspeed of each sample: the ramp toward the target, quantised; None when
        there is no ramp (the current airspeed throughout)."""
        u0 = float(self._condition.airspeed_m_s)
        tgt, rate = self._target_m_s, self._ramp_m_s2
        if rate <= 0.0 or u0 == tgt:
            return None
        q = max(AIRSPEED_QUANTUM_M_S, rate * RAMP_MIN_DWELL_S)
        step = math.copysign(rate * self.sample_period_s, tgt - u0)
        ideal = self._ramp_ideal + step * np.arange(1, n + 1)
        ideal = np.minimum(ideal, tgt) if tgt > u0 else np.maximum(ideal, tgt)
        speeds = np.round(ideal / q) * q
        # a target off the quantum grid: rounding must not carry the airspeed past it
        speeds = np.minimum(speeds, tgt) if tgt > u0 else np.maximum(speeds, tgt)
        at_end = ideal == tgt
        speeds[at_end] = tgt
        self._ramp_ideal = float(ideal[-1])
        if at_end[-1]:
            self._ramp_m_s2 = 0.0
        return speeds

    def _block(self, states: np.ndarray, start: int, diverged: bool, u, speeds) -> SampleBlock:
        # an overflow in the outputs is checked (and is a numerical fault), not warned about
        with np.errstate(over="ignore", invalid="ignore"):
            return self._block_checked(states, start, diverged, u, speeds)

    def _block_checked(self, states, start, diverged, u, speeds) -> SampleBlock:
        plant = self.plant
        m = states.shape[0]
        if u is None:
            u = np.zeros((m, plant.n_inputs))
        if speeds is None:
            speeds = np.full(m, float(self._condition.airspeed_m_s))
        n = self.ss.n_modes
        t = (start + np.arange(states.shape[0])) * self.sample_period_s
        alpha = states @ plant.pitch_output
        rate = states @ plant.pitch_rate_output
        f = np.asarray(self._nonlinearity.restoring_moment(states @ plant.switch_output),
                       dtype=float).reshape(-1)
        v = states[:, :n]
        q = states[:, n:2 * n]
        if states.shape[0]:
            acc = plant.derivative(states, f, u)[:, :n]
        else:
            acc = np.zeros((0, n))
        sensors = {}
        for i, name in enumerate(self._sensor_names):
            sensors[name] = SensorBlock(displacement_m=q @ self._w[i],
                                        normal_accel_m_s2=acc @ self._w[i],
                                        rate_x_rad_s=v @ self._sy[i],
                                        rate_y_rad_s=-(v @ self._sx[i]))
        if self.actuator is not None:
            cmd = u[:, plant.input_index("command_rad")].copy()
            delta = states[:, plant.state_index("actuator_rad")].copy()
        else:
            cmd, delta = np.zeros(m), np.zeros(m)
        gust = states @ self._gust_row
        dist = u[:, plant.input_index("hinge_disturbance_nm")].copy()
        speeds = np.asarray(speeds, dtype=float).copy()
        cols = [alpha, rate, f, cmd, delta, dist, speeds, gust]
        for sb in sensors.values():
            cols += [sb.displacement_m, sb.normal_accel_m_s2, sb.rate_x_rad_s, sb.rate_y_rad_s]
        finite = np.ones(m, dtype=bool)
        for c in cols:
            finite &= np.isfinite(c)
        if not finite.all():
            # an overflow in an output (the state was still finite): a numerical fault; only
            # the finite samples go out
            k = int(np.argmin(finite))
            self.fault = self.fault or (f"non-finite output at t = {t[k]:.6g} s (overflow; "
                                        f"max |state| {float(np.abs(states[k]).max()):.3g})")
            self._diverged = True
            self._step_count = start + k
            t, alpha, rate, f, cmd, delta, dist, speeds, gust = (
                c[:k] for c in (t, alpha, rate, f, cmd, delta, dist, speeds, gust))
            sensors = {name: SensorBlock(*(getattr(sb, fld)[:k] for fld in (
                "displacement_m", "normal_accel_m_s2", "rate_x_rad_s", "rate_y_rad_s")))
                for name, sb in sensors.items()}
        fault = bool(self.fault)
        return SampleBlock(time_s=t, pitch_rad=alpha, pitch_rate_rad_s=rate, hinge_moment_nm=f,
                           sensors=sensors, diverged=bool(diverged or self._diverged) and not fault,
                           command_rad=cmd, actuator_rad=delta, disturbance_nm=dist,
                           airspeed_m_s=speeds, gust_m_s=gust, numerical_fault=fault)


def simulate(model, condition: FlightCondition, nonlinearity=None, duration_s: float = 1.0,
             sample_rate_hz: float = 2000.0, initial_pitch_rad: float = 0.0,
             structural_damping: float | None = None, amplitude_bound_rad: float = 0.5,
             integrator: str = "exact") -> SampleBlock:
    """One run from a rigid pitch alpha0 over duration_s [s]: a single SampleBlock."""
    d = float(duration_s)
    if not math.isfinite(d) or d <= 0.0:
        raise ValueError(f"duration_s={duration_s!r} must be > 0")
    sim = Simulator(model, condition, nonlinearity, sample_rate_hz, initial_pitch_rad,
                    structural_damping, amplitude_bound_rad, integrator)
    return sim.advance(int(round(d * sim.sample_rate_hz)) + 1)


def warm_up(model, sample_rate_hz: float = 2000.0) -> float:
    """Load (or, the first time after an install, compile) the exact integrator's numba kernels
    with one short freeplay run of ``model``; returns the time it took [s].

    A real-time caller (the ROS node) does this before its clock starts, so the one-off cost,
    0.2 s from numba's cache or a few seconds on a fresh install, never stalls the stream."""
    t0 = time.perf_counter()
    alpha0 = 1e-3  # [rad]; the freeplay is a tenth of it, so the run crosses corners
    k_alpha = float(model.basis.k_alpha)
    simulate(model, FlightCondition(100.0, 1.225), Freeplay(k_alpha, 0.1 * alpha0),
             duration_s=0.01, sample_rate_hz=sample_rate_hz, initial_pitch_rad=alpha0)
    # the held-input paths (a command that changes every sample), corners and linear law
    for nl in (Freeplay(k_alpha, 0.1 * alpha0), Linear(k_alpha)):
        sim = Simulator(model, FlightCondition(100.0, 1.225), nl, sample_rate_hz,
                        initial_pitch_rad=alpha0, actuator=Actuator())
        sim.advance(20, command=np.linspace(0.0, alpha0, 20))
    return time.perf_counter() - t0
