"""The plant: one fin's episode logic as a plain object stepped in sim time (no ROS).

:class:`Plant` holds what a run of the fin is, whoever drives it (``sim_node`` in real time,
an offline loop, a test):

* the model (built once) and, per episode, the Simulator (Eq. 18 with the freeplay of Eq. 12,
  :mod:`flutter_sim.dynamics.simulator`) with its inputs: the held command and hinge
  disturbance, the excitation generator, turbulence and 1-cosine gusts, the airspeed ramp;
* the sensor noise (seeded), the anti-aliasing and decimation and the full-rate chunks
  (:class:`flutter_sim.plant.outputs.OutputQueue`);
* the live regime monitor (:class:`flutter_sim.analysis.regimes.RegimeMonitor`, called in
  :meth:`Plant.classify` only) and the linear ground truth at the current condition;
* episode start, reset and divergence; the real-time pacing and the falling-behind
  accounting (:class:`flutter_sim.plant.pacing.Pacer`) when a real-time driver asks for it
  (:meth:`Plant.advance`).

Settings are the node's parameters by name (:data:`flutter_sim.ros.parameters.PARAMETERS`,
plain data: SI units, degrees only in ``*_deg`` names). :meth:`Plant.apply` takes a set of
changes at once (unchanged values are no-ops; one restart at most); :meth:`Plant.schedule`
queues changes at sim times, applied exactly at the sample whose time reaches them.

Beyond the node's parameters the plant takes the settings of :data:`OFFLINE_SETTINGS`
(``flutter-sim simulate``'s options that the node has no parameter for: integrator, preload,
divergence bound, no actuator, an explicit excitation, a command/disturbance profile).

Offline: ``plant.integrate(n)`` then ``plant.take_all()`` give every sample (what the node
publishes on ``sample_block``). Events (start, restart, diverged, falling_behind, ...) and
log lines are queued on ``plant.events`` / ``plant.logs`` for the driver to send and drained
by it.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from threadpoolctl import ThreadpoolController

from flutter_sim.plant.outputs import INPUT_COLUMNS, Due, OutputQueue, sensor_channels
from flutter_sim.plant.pacing import MAX_BATCH_SAMPLES, Pacer, StampBase

__all__ = ["Plant", "sensor_channels", "OFFLINE_SETTINGS", "held"]

#: integrate this far ahead of the clock, beyond the filter's half length [wall s]
_LEAD_S = 0.01
#: window of the live regime monitor [s]
MONITOR_WINDOW_S = 0.5
#: the quiet twin's length [sim s]: T of issue 15 (the settled call is the same at T, 2T, 4T;
#: tests/test_regime_rules.py), half the offline default: 0.5-1 s of CPU per condition
TWIN_S = 8.0
#: the setting kinds (PARAMETERS[name].apply) that need a new episode
_RESTART_KINDS = {"restart", "fixed"}
#: plant settings beyond the node's parameters (plain data, fixed for a Plant's life), with
#: their defaults (the node's behaviour):
#:   integrator          'exact' or 'reference' (DOP853, no inputs: needs actuator False)
#:   preload_deg         offset of the freeplay gap's centre [deg] (Eq. 12 shifted)
#:   amplitude_bound_deg |alpha| that stops the run as divergent [deg]; 0: 50 x max(alpha0, s)
#:   actuator            False: no actuator states at all (the plain Eq. 18 plant)
#:   excitation_spec     None, or make_excitation's keyword arguments (kind, amplitude_rad,
#:                       f0_hz, f1_hz, start_s, duration_s, frequencies_hz) in place of the
#:                       excitation_* parameters; start_s counts from the arming time
#:   command_profile     None, or (times_s (m,), command_rad (m,), disturbance_nm (m,) or
#:                       None): each value held from its time on (zero before the first row),
#:                       the per-sample requested command / disturbance of every sample
#:   record_blocks       True: keep the Simulator's blocks (:meth:`Plant.record`), offline
OFFLINE_SETTINGS = {"integrator": "exact", "preload_deg": 0.0, "amplitude_bound_deg": 0.0,
                    "actuator": True, "excitation_spec": None, "command_profile": None,
                    "record_blocks": False}


class Plant:
    """One fin, stepped in sim time. ``settings``: parameter name -> value (all of
    PARAMETERS); ``model``: an AeroelasticModel to reuse (else built from fin_config);
    ``external``: paced by an external clock (use_sim_time) rather than the wall clock."""

    def __init__(self, settings: dict, model=None, external: bool = False,
                 warm: bool = True, settle_runner=None) -> None:
        self.extra = {**OFFLINE_SETTINGS,
                      **{k: v for k, v in settings.items() if k in OFFLINE_SETTINGS}}
        self.p = {k: v for k, v in settings.items() if k not in OFFLINE_SETTINGS}
        self.blocks: list = []   # the Simulator's blocks (record_blocks)
        self.external = bool(external)
        # RegimeMonitor's settle_runner: the settled batch call off the caller's thread (the
        # node's worker); None: inline (offline runs, deterministic)
        self.settle_runner = settle_runner
        self.events: list[tuple[str, dict]] = []
        self.logs: list[tuple[str, str]] = []
        self._build_model(model, warm)
        self._blas = ThreadpoolController()   # (see _integrate)
        self.channels = sensor_channels(self.sensor_names)
        self.rng = np.random.default_rng(self.p["noise_seed"])
        self.run_sim_s = 0.0            # sim time taken in this run (every episode) [s]
        self.run_behind_episodes = 0    # falling-behind episodes of finished episodes
        self.run_slipped_s = 0.0
        self._schedule: list[tuple[int, dict, object]] = []
        self._flutter_cache: dict = {}
        self.card = None                # flutter_sim.plant.test_card.CardRun when test_card is set
        self._card_events: list = []    # card events held until their sample is published
        self._user_duration_s = float(self.p.get("duration_s", 0.0))
        self.start_episode()

    # -- set-up --------------------------------------------------------------------------------
    def _build_model(self, model, warm: bool) -> None:
        from flutter_sim.config import config_to_mapping, default_fin_config_path, load_fin_config
        from flutter_sim.dynamics.simulator import warm_up
        from flutter_sim.system import build_aeroelastic_model

        t0 = time.monotonic()
        self.fin_path = Path(self.p["fin_config"] or default_fin_config_path())
        self.fin_cfg = load_fin_config(self.fin_path)
        basis = self.p["basis"]
        if self.fin_cfg.structure_source == "mode_table":  # the table's modes are the basis
            basis = "direct"
        if self.fin_cfg.support.kind == "clamped":  # no pitch DOF: only the direct basis exists
            basis = "direct"
            self.logs.append(("warning", "clamped root in the fin config: no pitch DOF, no "
                              "freeplay; streaming the linear fin (root_pitch stays 0, "
                              "freeplay_deg and basis are ignored)"))
        self.basis = basis
        self.model = model if model is not None else build_aeroelastic_model(self.fin_cfg, basis=basis)
        if warm:   # numba kernels, before any clock starts
            warm_up(self.model, float(self.p["sample_rate_hz"]))
        self.fin_mapping = config_to_mapping(self.fin_cfg)
        self.sensor_names = list(self.model.sensors) or list(self.fin_cfg.sensors)
        self.build_s = time.monotonic() - t0

    # -- settings ------------------------------------------------------------------------------
    @property
    def lockstep(self) -> bool:
        """command_wait_s > 0: co-simulation, one sample per controller reply, full rate."""
        return float(self.p["command_wait_s"]) > 0.0

    @property
    def publish_rate_hz(self) -> int:
        """Rate of the decimated stream [Hz] (the sample rate in lockstep)."""
        return self.fs if self.lockstep else int(self.p["publish_rate_hz"])

    @property
    def forced(self) -> bool:
        """The response is driven (turbulence, excitation or a command/disturbance other than
        0), not a free response from the initial condition: the regime monitor's hook."""
        sim = self.sim
        return (self.p["turbulence_model"] != "none" or self.p["excitation_type"] != "none"
                or sim.turbulence is not None or self._driven)

    def condition(self):
        from flutter_sim.dynamics.simulator import FlightCondition

        u = float(self.p["airspeed"])
        # matched Mach (aero.mach: matched): M = U / a, the Simulator interpolates the fit
        return FlightCondition(airspeed_m_s=u, air_density_kg_m3=float(self.p["air_density"]),
                               mach=self.model.mach_at(u))

    def _nonlinearity(self):
        from flutter_sim.dynamics.nonlinearity import Freeplay

        return Freeplay(self.model.basis.k_alpha, math.radians(self.p["freeplay_deg"]),
                        preload_rad=math.radians(self.extra["preload_deg"]))

    def _excitation(self, armed_at_s: float):
        """The excitation armed at armed_at_s [s]: excitation_spec if given, else the
        excitation_* parameters (flutter_sim.ros.parameters.excitation_from)."""
        from flutter_sim.dynamics.excitation import make_excitation
        from flutter_sim.ros.parameters import excitation_from

        spec = self.extra["excitation_spec"]
        if spec is None:
            return excitation_from(self.p, armed_at_s)
        spec = dict(spec)
        spec["start_s"] = float(armed_at_s) + float(spec.get("start_s", 0.0))
        return make_excitation(**spec)

    def check(self, name: str, value) -> str | None:
        """A reason the model cannot take ``value`` for ``name`` (beyond the table's range)."""
        if name == "test_card":
            from flutter_sim.plant.test_card import check_card

            return check_card(str(value), self.p)
        if name == "air_density" and not float(value) > 0.0:   # FlightCondition needs rho > 0
            return f"air_density {value!r}: must be > 0 kg/m^3 (no air, no aerodynamics)"
        if name in ("airspeed", "air_density"):   # the fin's physical bounds
            reason = self.sim.input_bounds.check(name, value)
            if reason:
                return reason
        if name == "airspeed":
            try:  # matched Mach: the Mach number U / a must lie inside the aero tables
                self.model.at_mach(self.model.mach_at(float(value)))
            except ValueError as exc:
                return f"airspeed {value!r}: {exc}"
        return None

    def apply(self, changes: dict) -> dict:
        """Apply a set of setting changes at once, from the current sample. Values equal to
        the current ones are dropped (no-ops). Returns the changes that took effect; a restart
        kind (or a change of lockstep, or a halted episode) starts one new episode."""
        from flutter_sim.ros.parameters import PARAMETERS

        changed = {k: v for k, v in changes.items() if k in PARAMETERS and self.p.get(k) != v}
        if not changed:
            return {}
        was_lockstep = self.lockstep
        self.p.update(changed)
        kinds = {PARAMETERS[n].apply for n in changed}
        if "duration_s" in changed and not self.p.get("test_card"):
            self._user_duration_s = float(self.p["duration_s"])
        if "noise" in kinds:
            if "noise_seed" in changed:
                self.rng = np.random.default_rng(self.p["noise_seed"])
        if kinds & _RESTART_KINDS or self.halted or self.lockstep != was_lockstep:
            self.restart_pending = "restart"
            return changed
        if "live" in kinds:
            self._apply_condition()
            self.sim.set_nonlinearity(self._nonlinearity())
            self.sim.set_damping(float(self.p["modal_damping_ratio"]))
            self.sim.amplitude_bound_rad = self.amplitude_bound_rad()
            self.monitor.mark_change()
            self._monitor_condition()
        if "excite" in kinds:
            self.sim.set_excitation(self._excitation(self.sim.time_s))
        if "gust" in kinds:
            self._apply_turbulence()
        if "timing" in kinds and not self.pacer.external:
            now = time.monotonic()
            self.pacer.set_factor(float(self.p["real_time_factor"]), now,
                                  max(self.pacer.due_wall(now) - 1, 0))
        return changed

    def schedule(self, changes_at: list[tuple]) -> None:
        """Queue setting changes at sim times of this episode [s]: each applies (as
        :meth:`apply`) at the first sample whose time is >= its time; integration splits its
        batches there, so the result does not depend on how the driver batches. Restart kinds
        are refused (a schedule runs inside one episode). An entry (t, changes, hook) also
        calls hook(plant, sample_index) after its changes (a test card's point start)."""
        from flutter_sim.ros.parameters import PARAMETERS

        for item in changes_at:
            t, changes = item[0], item[1]
            hook = item[2] if len(item) > 2 else None
            bad = [k for k in changes if PARAMETERS[k].apply in _RESTART_KINDS]
            if bad or not math.isfinite(t) or t < 0.0:
                raise ValueError(f"schedule at {t!r} s: {', '.join(bad) or 'time'} cannot be "
                                 "scheduled (restart settings, or a time that is not >= 0)")
            self._schedule.append((int(math.ceil(t * self.fs - 1e-9)), dict(changes), hook))
        self._schedule.sort(key=lambda item: item[0])

    def _apply_condition(self) -> None:
        """Airspeed and density: a step, or with airspeed_rate > 0 a ramp toward airspeed."""
        from flutter_sim.dynamics.simulator import FlightCondition

        rate = float(self.p["airspeed_rate"])
        rho = float(self.p["air_density"])
        cur = self.sim.condition
        if rate > 0.0:
            if cur.air_density_kg_m3 != rho:
                self.sim.set_condition(FlightCondition(cur.airspeed_m_s, rho))
            self.sim.set_airspeed_target(float(self.p["airspeed"]), rate)
        elif (cur.airspeed_m_s, cur.air_density_kg_m3) != (float(self.p["airspeed"]), rho):
            self.sim.set_condition(self.condition())

    def _apply_turbulence(self) -> None:
        kind = self.p["turbulence_model"]
        if kind == "none" and self.sim.turbulence is None:
            return          # no gust states at all: the plain (cheaper) plant
        self.sim.set_turbulence(kind, float(self.p["turbulence_sigma_m_s"]),
                                float(self.p["turbulence_length_m"]),
                                int(self.p["turbulence_seed"]))

    # -- inputs --------------------------------------------------------------------------------
    def set_command(self, delta_rad: float) -> float:
        """The actuator command [rad], held from the next sample; clamped to the fin's bound
        (dynamics.input_bounds). Returns the value applied."""
        applied = self.sim.set_command(float(delta_rad))
        self._driven = self._driven or delta_rad != 0.0
        return applied

    def set_disturbance(self, moment_nm: float) -> float:
        """The hinge-moment disturbance [N m], held from the next sample; clamped to the fin's
        bound. Returns the value applied."""
        applied = self.sim.set_hinge_disturbance(float(moment_nm))
        self._driven = self._driven or moment_nm != 0.0
        return applied

    def fire_gust(self, gradient_m: float, amplitude_m_s: float, start_s: float | None = None):
        """A 1-cosine gust from the next sample, or from sim time start_s [s] (the Simulator's
        GustEvent; ValueError if refused, the plant unchanged)."""
        g = self.sim.fire_gust(gradient_m, amplitude_m_s, start_s)
        self._driven = True
        return g

    # -- episodes ------------------------------------------------------------------------------
    def start_episode(self, event: str = "start") -> None:
        """A new run from the initial condition at sample 0 (unanchored: no stamps yet)."""
        from flutter_sim.analysis.regimes import RegimeMonitor
        from flutter_sim.dynamics.simulator import Simulator
        from flutter_sim.ros.parameters import actuator_from

        if getattr(self, "pacer", None) is not None:
            self.run_behind_episodes += self.pacer.behind_episodes
            self.run_slipped_s += self.pacer.total_slipped_s
        self._load_card()
        self.fs = int(self.p["sample_rate_hz"])
        self.queue = OutputQueue(len(self.channels), self.fs, self.fs // self.publish_rate_hz)
        self.sim = Simulator(self.model, self.condition(), self._nonlinearity(),
                             sample_rate_hz=self.fs,
                             initial_pitch_rad=math.radians(self.p["initial_pitch_deg"]),
                             structural_damping=float(self.p["modal_damping_ratio"]),
                             amplitude_bound_rad=self.amplitude_bound_rad(),
                             integrator=self.extra["integrator"],
                             actuator=actuator_from(self.p) if self.extra["actuator"] else None)
        self.sim.set_excitation(self._excitation(0.0))
        profile = self.extra["command_profile"]
        self._driven = profile is not None and any(
            np.any(np.asarray(c) != 0.0) for c in profile[1:] if c is not None)
        self.blocks = []
        self._apply_turbulence()
        self.monitor = RegimeMonitor(self.fs, window_s=MONITOR_WINDOW_S,
                                     freeplay_rad=math.radians(self.p["freeplay_deg"]),
                                     settle_runner=self.settle_runner)
        self._monitor_condition()
        self.pending_pitch: list[np.ndarray] = []
        self.halted = False
        self.regime = None
        self.published = 0            # samples of this episode taken (due and sent)
        self.stamps: StampBase | None = None
        self.pacer = Pacer(self.fs, float(self.p["real_time_factor"]), time.monotonic(),
                           external=self.external)
        self.episode_event = event
        self.restart_pending = None
        self._schedule = []
        self._card_events = []
        if self.card is not None:      # every episode flies the card from its first point
            self.schedule(self.card.schedule(self.fs))
        self._last_take = time.monotonic()

    def _load_card(self) -> None:
        """test_card set: (re)load the card, take its run settings, and end the run at the
        card's end (duration_s: this episode's start plus the card's length, or the user's
        duration_s if sooner). Empty: no card, the user's duration_s back."""
        path = str(self.p.get("test_card", "") or "")
        if not path:
            if self.card is not None:
                self.p["duration_s"] = self._user_duration_s
            self.card = None
            return
        from flutter_sim.plant.test_card import load_card_run

        if self.card is None or self.card.path != path:
            self.card = load_card_run(path)
            self.logs.append(("info", f"test card {self.card.card.name!r} ({path}): "
                              f"{len(self.card.steps)} points, {self.card.length_s:g} s; "
                              f"freeplay_deg, air_density, sample_rate_hz, airspeed, "
                              f"turbulence and excitation follow the card"))
        self.p.update(self.card.episode_settings())
        end = self.run_sim_s + self.card.length_s
        user = self._user_duration_s
        self.p["duration_s"] = min(end, user) if user > 0.0 else end

    @property
    def integrated(self) -> int:
        return self.pacer.integrated

    def warm(self) -> None:
        """The work of the first blocks before the clock is anchored: the new Simulator's
        propagators (first call), the lead integrated ahead."""
        if self.pacer.integrated == 0 and not self.halted:
            self.integrate(max(self.lead(), 1))

    def anchor(self, now_ns: int, last_stamp_ns: int = -1) -> None:
        """Anchor the episode's stamps at ``now_ns`` (never at or before the last stamp sent
        in wall pacing); mid-episode the samples not yet taken take the new base."""
        if last_stamp_ns >= 0 and not self.external:
            now_ns = max(now_ns, last_stamp_ns + 1_000_000_000 // self.fs)
        self.stamps = StampBase(self.fs, now_ns, self.published)
        self.pacer.external = self.external
        self.pacer.start(time.monotonic(), self.published)

    def rewarm(self, clock_now_ns=None) -> float:
        """After a live change: integrate the next chunk now (the Simulator rebuilds its
        propagators at the new condition on its first call: 50-250 ms on this machine), then
        resume the clock from here, as an episode start does (warm, then anchor): the sim
        pauses for the rebuild instead of falling behind. In wall pacing the samples not yet
        sent are stamped from the clock's time now (clock_now_ns(); a sim clock of our own,
        publish_clock, just pauses). Returns the pause [wall s] (0 when nothing was rebuilt
        or the clock is external)."""
        if self.halted or self.stamps is None or self.lockstep:
            return 0.0
        t0 = time.monotonic()
        self.integrate(1)
        paused = time.monotonic() - t0
        if self.external or paused < 0.01:
            return 0.0
        now = time.monotonic()
        self.pacer.anchor(now, self.published)
        now_ns = clock_now_ns() if clock_now_ns is not None else None
        if now_ns is not None and not self.p["publish_clock"]:
            last = self.stamps.stamp(self.published - 1) if self.published else -1
            self.stamps = StampBase(self.fs, max(now_ns, last + 10**9 // self.fs),
                                    self.published)
        return paused

    def _resume_after(self, paused: float, clock_now_ns=None) -> None:
        if self.external or self.stamps is None or paused < 0.01:
            return
        self.pacer.anchor(time.monotonic(), self.published)
        now_ns = clock_now_ns() if clock_now_ns is not None else None
        if now_ns is not None and not self.p["publish_clock"]:
            last = self.stamps.stamp(self.published - 1) if self.published else -1
            self.stamps = StampBase(self.fs, max(now_ns, last + 10**9 // self.fs),
                                    self.published)

    def lead(self) -> int:
        """Samples integrated ahead of the clock: the filter's half length plus one chunk;
        none in lockstep."""
        if self.lockstep:
            return 0
        return self.queue.delay + self.chunk()

    def chunk(self) -> int:
        """Samples per Simulator call: the plant integrates in chunks that start at multiples
        of this index, whoever drives it and however its requests fall, so a real-time run
        and an offline run with the same settings make the same calls and give the same bits
        (the exact integrator's round-off depends on where a call starts: ~1e-12 relative).
        _LEAD_S of wall time at factor 1 (20 samples at 2 kHz: the per-call cost, ~0.1 ms,
        stays a few % of a core), longer at higher factors, 1 in lockstep."""
        if self.lockstep:
            return 1
        f = 1.0 if self.external else float(self.p["real_time_factor"])
        return max(1, min(int(math.ceil(_LEAD_S * min(max(f, 1.0), 4.0) * f * self.fs)),
                          MAX_BATCH_SAMPLES))

    def integrate(self, n: int) -> int:
        """Integrate at least n samples, up to the next chunk boundary (:meth:`chunk`; fewer
        at a divergence). A scheduled change is applied before the sample it is due at (the
        call splits there). Returns the number integrated."""
        done = 0
        c = self.chunk()
        target = -(-(self.pacer.integrated + int(n)) // c) * c
        while self.pacer.integrated < target and not self.halted:
            i = self.pacer.integrated
            if self._schedule and self._schedule[0][0] <= i:
                _, changes, hook = self._schedule.pop(0)
                changed = self.apply(changes)
                if changed and hook is None:
                    self.events.append(("parameters", {"changed": changed, "scheduled": True}))
                if hook is not None:
                    hook(self, i)
                    self._hooked = True
                continue
            stop = (i // c + 1) * c
            if self._schedule:
                stop = min(stop, self._schedule[0][0])
            k = self._integrate(stop - i)
            done += k
            if k == 0:
                break
        return done

    def _integrate(self, n: int) -> int:
        profile = self.extra["command_profile"]
        # one BLAS thread for the Simulator's calls: in blocks of 1000 samples (flat out) its
        # products are large enough for OpenBLAS to start its second thread, which then
        # spins, a whole core for no speed (flat out 1.86 cores of the node's process for
        # 49-51x, 1.03 with one thread for 52x; the Simulator alone likewise). The node and
        # an offline run step the same plant, so both get the same round-off
        with self._blas.limit(limits=1, user_api="blas"):
            if profile is None:
                block = self.sim.advance(n)
            else:   # the profile's held values at this call's sample times
                t = (self.pacer.integrated + np.arange(n)) / self.fs
                times, cmd, dist = profile
                block = self.sim.advance(n, command=held(times, cmd, t),
                                         disturbance=None if dist is None else held(times, dist, t))
        k = len(block.time_s)
        finite = np.isfinite(block.pitch_rad) & np.isfinite(block.pitch_rate_rad_s)
        if not finite.all():
            k = int(np.argmin(finite))  # keep the finite prefix only: nothing bogus goes out
        if k:
            cols = [block.pitch_rad, block.pitch_rate_rad_s, block.hinge_moment_nm]
            for s in self.sensor_names:
                sb = block.sensors[s]
                cols += [sb.normal_accel_m_s2, sb.rate_x_rad_s, sb.rate_y_rad_s]
            rows = np.column_stack([np.asarray(c[:k], dtype=float) for c in cols])
            std = float(self.p["noise_std"])
            if std > 0.0:
                rows = rows + self.rng.normal(0.0, std, rows.shape)
            # the inputs as applied (no sensor noise)
            inputs = [block.command_rad, block.actuator_rad, block.disturbance_nm,
                      block.airspeed_m_s, block.gust_m_s]
            if all(len(c) >= k for c in inputs):
                inputs = np.column_stack([np.asarray(c[:k], dtype=float) for c in inputs])
            else:
                inputs = np.zeros((k, len(INPUT_COLUMNS)))
                inputs[:, 3] = self.sim.condition.airspeed_m_s
            self.queue.push(np.hstack([rows, inputs]))
            self.pending_pitch.append(np.asarray(block.pitch_rad[:k], dtype=float))
        if self.extra["record_blocks"]:
            self.blocks.append((block, k))
        self.pacer.advanced(k)
        if block.diverged or self.sim.stopped or k < len(block.time_s):
            self.halted = True   # divergence, or a numerical fault (sim.fault says which)
            if self.card is not None:   # the knock-off: the point and the card end here
                self.card.diverged(self, max(self.pacer.integrated - 1, 0))
        return k

    def _release_card_events(self) -> None:
        """Card events whose sample has been published (its stamp is final) go to
        ``events`` with time_s (ROS time of the sample) and sim_time_s; all of them once the
        plant halted (its samples are flushed at once)."""
        if self.card is None:
            return
        for kind, extra in [e for e in self.events if "sample_index" in e[1]]:
            self._card_events.append((kind, extra))
        self.events = [e for e in self.events if "sample_index" not in e[1]]
        keep = []
        for kind, extra in self._card_events:
            i = extra["sample_index"]
            if self.stamps is not None and (i < self.published or self.halted):
                extra = dict(extra, time_s=self.stamps.stamp(i) * 1e-9, sim_time_s=i / self.fs)
                self.events.append((kind, extra))
            else:
                keep.append((kind, extra))
        self._card_events = keep

    # -- the samples out -----------------------------------------------------------------------
    def take(self, due: int, flush: bool = False, cap: int | None = None) -> Due:
        """The outputs and chunks due (index < due; with flush the partial last chunk too)."""
        if self.stamps is None or (due <= self.published and not flush):
            return Due(np.zeros((0, self.queue.out_rows.shape[1])), np.zeros(0, np.int64), [],
                       self.queue.now_ns)
        due, got = self.queue.take(due, self.stamps, flush=flush, max_outputs=cap)
        if due > self.published:
            self.run_sim_s += (due - self.published) / self.fs
            self.published = due
        return got

    def record(self):
        """Offline (record_blocks): the Simulator's samples of this episode so far as one
        SampleBlock (every field, the sensors' displacements too; no sensor noise)."""
        from flutter_sim.dynamics.simulator import SampleBlock

        parts = [(b, k) for b, k in self.blocks if k]

        def cat(get):
            arrays = [np.asarray(get(b))[:k] for b, k in parts]
            if not arrays or any(a.size < k for a, (_, k) in zip(arrays, parts)):
                return np.zeros(0)
            return np.concatenate(arrays)

        names = list(parts[0][0].sensors) if parts else []
        sensors = {}
        for s in names:
            first = parts[0][0].sensors[s]
            sensors[s] = type(first)(**{f: cat(lambda b, f=f: getattr(b.sensors[s], f))
                                        for f in vars(first)})
        fields = ("time_s", "pitch_rad", "pitch_rate_rad_s", "hinge_moment_nm", "command_rad",
                  "actuator_rad", "disturbance_nm", "airspeed_m_s", "gust_m_s")
        return SampleBlock(**{f: cat(lambda b, f=f: getattr(b, f)) for f in fields},
                           sensors=sensors, diverged=bool(self.halted and not self.sim.fault),
                           numerical_fault=bool(self.sim.fault))

    def take_all(self) -> Due:
        """Offline: everything integrated, stamped from 0 at sample 0 if not anchored."""
        if self.stamps is None:
            self.anchor(0)
        return self.take(self.pacer.integrated, flush=True)

    def flush(self) -> Due:
        """Everything integrated, up to the run's end (the end of an episode)."""
        end = self.end_index
        upto = self.pacer.integrated if end is None else min(self.pacer.integrated, end)
        return self.take(upto, flush=True)

    def due(self, now_wall: float, clock_ns: int | None = None, after_wait: bool = False) -> int:
        """The samples due now: up to the external clock's time clock_ns [ns] (use_sim_time),
        else from the wall clock [steady s]. after_wait: a lockstep wait for the controller has
        just ended; the sim paused for it, which is not falling behind (wall pacing resumes
        from the sample awaited)."""
        if clock_ns is not None:
            return max(self.stamps.index_at(clock_ns) + 1, 0)
        due = self.pacer.due_wall(now_wall)
        if after_wait and due > self.published + 1:
            self.pacer.anchor(now_wall, self.published)
            due = self.pacer.due_wall(now_wall)
        return due

    def advance(self, now_wall: float, due: int, controlled: bool = False,
                clock_now_ns=None) -> Due | None:
        """One real-time step: account the samples due (``due``, from the wall clock or the
        external clock) against those sent, integrate to due + lead in bounded batches, take
        what is due (the clock stepping by output samples, the backlog capped). Events go to
        ``self.events``. clock_now_ns(): the driver's clock, to re-stamp after a slip."""
        due, event, dropped = self.pacer.account(now_wall, due, self.published)
        if event is not None:
            self.events.append((event.kind, {"event": event}))
        if dropped and not self.p["publish_clock"] and clock_now_ns is not None:
            # the clock ran on while the plant could not: the samples not yet sent are stamped
            # from the clock's time now (the sim paused for the slip, as an overrun of a
            # real-time loop does), so stamps stay near the clock
            now_ns = clock_now_ns()
            last = self.stamps.stamp(self.published - 1) if self.published else -1
            if now_ns is not None:
                # the clock's time at now_wall, when the sample became due (a busy machine
                # may have preempted this step since: stamps later than that would go out early)
                now_ns -= int((time.monotonic() - now_wall) * 1e9)
                self.stamps = StampBase(self.fs, max(now_ns, last + 10**9 // self.fs),
                                        self.published)
        lead = self.lead()
        want = due + lead
        duration = float(self.p["duration_s"])
        end = None
        if duration > 0.0:
            # the run's remaining samples, counted from those already published
            end = self.published + int(round((duration - self.run_sim_s) * self.fs))
            want = min(want, end)
            due = min(due, end)
        n = min(want - self.pacer.integrated, self.pacer.limit())
        if controlled:
            n = min(n, 1)   # one sample, then the controller's reply
        # integrate in batches of at least half the lead (per-call cost), or to the end
        if n > 0 and (n >= max(min(lead // 2, self.pacer.limit()), 1)
                      or self.pacer.integrated + n == end or self.pacer.integrated < due):
            self._hooked = False
            t0 = time.monotonic()
            self.integrate(n)
            if self._hooked and not self.halted:
                # a card point started: the Simulator rebuilt its propagators at the new
                # airspeed inside this call; a pause (as rewarm after a live change), not
                # falling behind
                self._resume_after(time.monotonic() - t0, clock_now_ns)
            if self.halted:
                self._release_card_events()
                return None
        due = min(due, self.pacer.integrated)
        if due > 0 and not (end is not None and due >= end):
            m = self.queue.decimation
            due = ((due - 1) // m) * m + 1      # the clock steps by output samples
        # at the run's end every sample goes (the outputs past it are never computable)
        got = self.take(due, flush=end is not None and due >= end, cap=self._cap())
        self._release_card_events()
        return got

    def _cap(self) -> int | None:
        """At most twice the outputs due over the wall time since the last take (one tick
        normally, at most two at factor <= 1): a backlog after a stall leaves at up to twice
        the rate, not in a burst that overflows subscribers' queues. None with an external
        clock (it sets the pace)."""
        now = time.monotonic()
        # a late tick catches up to 2 periods' worth (bursts beyond that overflow the depth-5
        # queue of a best-effort sensor-QoS reader); above factor 1 bursts are inherent (many
        # outputs per tick), there the whole elapsed time counts
        limit = 1.0 if self.pacer.factor > 1.0 else 2.0 * self.tick_period
        span = max(self.tick_period, min(now - self._last_take, limit))
        self._last_take = now
        if self.external:
            return None
        return max(2, int(math.ceil(2.0 * self.pacer.factor * span * self.publish_rate_hz)))

    #: the driver's tick period [wall s] (the cap of :meth:`advance` scales with it)
    tick_period = 1.0 / 400.0

    def finished(self) -> bool:
        """duration_s > 0 and reached."""
        duration = float(self.p["duration_s"])
        return duration > 0.0 and self.run_sim_s >= duration - 0.5 / self.fs

    @property
    def end_index(self) -> int | None:
        duration = float(self.p["duration_s"])
        if duration <= 0.0:
            return None
        return self.published + int(round((duration - self.run_sim_s) * self.fs))

    # -- regime and ground truth ---------------------------------------------------------------
    def classify(self, diverged: bool = False):
        """The live regime monitor over the pitch integrated since the last call (the one
        place RegimeMonitor is called). Returns (estimate or None, regime changed)."""
        block = np.concatenate(self.pending_pitch) if self.pending_pitch else np.zeros(0)
        self.pending_pitch = []
        self.monitor.set_forced(self.forced)   # a fired gust or a command drives it from now on
        est = self.monitor.update(block, diverged=diverged)
        if est is None:
            return None, False
        changed = est.regime != self.regime
        self.regime = est.regime
        return est, changed

    def reference_job(self):
        """(token, job) for the quiet twin of the current condition: job() is the settled
        label (analysis.regimes.settled_label over TWIN_S, 0.5-1 s of CPU: run it off the
        stepping thread); hand its result to :meth:`take_reference` with the token. (None, None) when
        the twin is not the run's own trajectory's reference (a clamped fin, an external
        integrator)."""
        from functools import partial

        from flutter_sim.analysis.regimes import settled_label

        if self.extra["integrator"] != "exact" or self.model.basis.k_alpha == 0.0:
            return None, None
        job = partial(settled_label, self.model, float(self.p["airspeed"]),   # a ramp's target
                      float(self.p["air_density"]), math.radians(self.p["freeplay_deg"]),
                      math.radians(self.p["initial_pitch_deg"]),
                      structural_damping=float(self.p["modal_damping_ratio"]),
                      preload_rad=math.radians(self.extra["preload_deg"]),
                      sample_rate_hz=float(self.fs), duration_s=TWIN_S)
        return self.monitor.condition_token, job

    def take_reference(self, token: int, call) -> bool:
        """The quiet twin's settled label (:meth:`reference_job`) for the live monitor;
        ignored (False) when the condition changed since the token was taken."""
        return self.monitor.set_reference(call, token)

    def halt_report(self) -> tuple[str, str, dict]:
        """(event, log text, event fields) of a halted episode: a numerical fault (overflow,
        a non-finite state: never reported as flutter) or divergent flutter at the bound."""
        u = float(self.p["airspeed"])
        if self.sim.fault:
            return ("numerical_fault",
                    f"numerical fault at {u:g} m/s: {self.sim.fault}; integration stopped, "
                    f"nothing non-finite published; reset or change a parameter",
                    {"reason": self.sim.fault})
        return ("diverged",
                f"divergent flutter at {u:g} m/s (|alpha| reached "
                f"{math.degrees(self.sim.amplitude_bound_rad):g} deg): integration stopped; "
                f"reset or change a parameter to resume", {})

    def amplitude_bound_rad(self) -> float:
        """|alpha| past which the run has escaped: the one bound of simulate, the sweep and the
        node (analysis.regimes.divergence_bound_rad: 50 x max(alpha0, s)), or
        amplitude_bound_deg when > 0."""
        from flutter_sim.analysis.regimes import divergence_bound_rad

        if self.extra["amplitude_bound_deg"] > 0.0:
            return math.radians(self.extra["amplitude_bound_deg"])
        return divergence_bound_rad(math.radians(self.p["initial_pitch_deg"]),
                                    math.radians(self.p["freeplay_deg"]))

    def _monitor_condition(self) -> None:
        """Tell the live monitor what the model says about the condition (linear hinge, outer
        region's growth rate: < 0 below U_f) and whether inputs drive the run."""
        from flutter_sim.analysis.conditions import outer_region_growth_rate

        s = math.radians(self.p["freeplay_deg"])
        self.monitor.set_freeplay(s)
        self.monitor.set_condition(linear=(s == 0.0), outer_growth_1_s=outer_region_growth_rate(
            self.model, float(self.p["airspeed"]), float(self.p["air_density"]),
            float(self.p["modal_damping_ratio"])))
        self.monitor.set_forced(self.forced)

    def truth_key(self) -> tuple:
        c = self.sim.condition
        return (float(c.airspeed_m_s), float(c.air_density_kg_m3),
                float(self.p["modal_damping_ratio"]))

    def ground_truth(self, key: tuple):
        """The linear ground truth (flutter_sim.analysis.flutter.ground_truth) at key =
        (airspeed [m/s], density [kg/m^3], damping ratio); the flutter point is computed once
        per (density, damping)."""
        from flutter_sim.analysis.flutter import ground_truth, state_space_flutter

        flutter = self._flutter_cache.get(key[1:])
        if flutter is None:
            flutter = state_space_flutter(self.model, key[1], damping_ratio=key[2],
                                          airspeeds=np.arange(5.0, 400.0 + 1e-9, 5.0))
            self._flutter_cache[key[1:]] = flutter
        return ground_truth(self.model, key[0], key[1], key[2], flutter=flutter)

    def stats(self, wall0: float | None = None, cpu0: float | None = None) -> dict:
        """Whole-run figures (a reset does not zero them); with the steady wall time and the
        process CPU time at which stepping began [s], the wall and CPU time since then and
        their ratios: achieved real-time factor, fraction of a core."""
        out = {"sim_s": self.run_sim_s,
               "behind_episodes": self.run_behind_episodes + self.pacer.behind_episodes,
               "slipped_s": self.run_slipped_s + self.pacer.total_slipped_s}
        if wall0 is not None and cpu0 is not None:
            wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
            out.update(wall_s=wall, cpu_s=cpu,
                       achieved_factor=self.run_sim_s / wall if wall > 0 else 0.0,
                       cpu_fraction=cpu / wall if wall > 0 else 0.0,
                       real_time_factor=self.p["real_time_factor"], sample_rate_hz=self.fs,
                       publish_rate_hz=self.publish_rate_hz)
        return out


def held(times_s, values, at_s) -> np.ndarray:
    """Zero-order hold: at each time of at_s the value of the last row of (times_s, values)
    whose time is <= it (1e-12 s of slack for round-off), 0 before the first row."""
    times_s, values = np.asarray(times_s, dtype=float), np.asarray(values, dtype=float)
    idx = np.searchsorted(times_s, np.asarray(at_s, dtype=float) + 1e-12, side="right") - 1
    return np.where(idx >= 0, values[np.maximum(idx, 0)], 0.0)
