"""``sim_node``: the fin's aeroelastic response streamed on ROS 2 topics and recorded to a bag.

The Simulator (flutter_sim.dynamics.simulator) integrates at ``sample_rate_hz``; pacing
(flutter_sim.ros.pacing) says which samples are due against the clock; publishing
(flutter_sim.ros.publishing) sends them: ``root_pitch`` and ``tip_accel/*`` anti-aliased and
decimated to ``publish_rate_hz``, evenly paced, and every integrated sample in
``sample_block``. This module holds the parameters, the services and the wiring.

Time (ROS time throughout: header stamps, bag log times, /clock):
  default          an episode is anchored at the node clock's time when it starts; sim time
                   advances at real_time_factor x wall time (at factor 1 stamps track the
                   wall clock)
  publish_clock    the node is the clock source: /clock carries sim time, stamps follow it
  use_sim_time     the node follows an external /clock in lockstep (co-simulation); it warns
                   while no /clock arrives. Settable at start and at runtime.
The node integrates a little ahead of the clock (the anti-aliasing filter's half length plus
one batch) and publishes each output sample when the clock reaches its stamp.

Topics (relative names: ``--ros-args -r __ns:=/fin2`` runs a second fin beside the first):
  root_pitch            sensor_msgs/JointState, joint ``root_pitch``: position alpha [rad],
                        velocity [rad/s], effort = hinge restoring moment f(alpha) [N m]
  tip_accel/<sensor>    sensor_msgs/Imu per configured sensor: linear_acceleration.z normal
                        acceleration [m/s^2], angular_velocity.x/.y rotation rates [rad/s]
                        (d/dt of dw/dy and -dw/dx, the plate's small rotations), no
                        orientation (orientation_covariance[0] = -1, REP 145), frame_id = sensor
  sample_block          std_msgs/Float64MultiArray: every integrated sample (see publishing)
  regime                std_msgs/String, transient local, the latest classification
  run_events            std_msgs/String, transient local: JSON {"event", "time_s",
                        "sim_time_s", "episode_start_s", "parameters"} at each start / restart
                        / parameter change / divergence / falling behind / time source change
  /diagnostics          diagnostic_msgs/DiagnosticArray, ~10 Hz: OK damped, WARN lco/chaotic,
                        ERROR divergent; amplitude, frequency, growth rate, airspeed, gap ratio,
                        achieved real-time factor, time behind
  /clock                rosgraph_msgs/Clock when publish_clock is true
  inputs                sensor_msgs/JointState per root_pitch message (same stamp): the
                        command, actuator position, hinge disturbance and airspeed applied
                        at that sample (messages.inputs_template); every sample's inputs are
                        the last columns of sample_block
  ground_truth          diagnostic_msgs/DiagnosticArray, transient local: the linear modes and
                        flutter margin at the current condition (flutter.ground_truth), on a
                        change and at 1 Hz
Subscriptions: pitch_command (std_msgs/Float64, rad: the actuator command, held from the next
integrated sample on) and hinge_moment_disturbance (std_msgs/Float64, N m). command_wait_s > 0
steps in lockstep with a pitch_command publisher (one sample, then its reply): then root_pitch
and tip_accel/* go out at the full sample rate (no decimation) and nothing is integrated ahead
of the clock, so the controller answers each integrated sample.
Service ``~/reset`` (std_srvs/Trigger). The sim clock starts once root_pitch and tip_accel/*
have subscribers (plus 0.3 s for the match to settle) or after DISCOVERY_GRACE_S (1.5 s).

The bag (parameters record, record_dir) holds all of these and ``/parameter_events``
(rcl_interfaces/ParameterEvent, one per accepted change) plus the fin config and parameters
as MCAP metadata records.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from flutter_sim.ros.pacing import Pacer, StampBase
from flutter_sim.ros.parameters import (PARAMETERS, actuator_from, coerce, descriptor,
                                        excitation_from, validate, validate_together)
from flutter_sim.ros.publishing import Streams
from flutter_sim.analysis.regimes import REGIMES

__all__ = ["SimNode", "main", "AMPLITUDE_BOUND_RAD", "DuplicateNodeError"]

#: the tick runs at the publish rate (one output sample per tick), within these bounds [Hz]
_TICK_HZ_MIN, _TICK_HZ_MAX = 200.0, 1000.0
#: integrate this far ahead of the clock, beyond the filter's half length [wall s] ...
_LEAD_S = 0.01
#: use_sim_time: warn when no /clock has come for this long, and again at this period [s]
CLOCK_WAIT_WARN_S = 2.0
#: a node with this node's name found during this long after start: refuse to run [s]
_DUPLICATE_CHECK_S = 8.0
#: the Simulator stops an episode when |alpha| reaches this (divergent flutter) [rad]
AMPLITUDE_BOUND_RAD = math.radians(10.0)
_CLASSIFY_PERIOD_S = 0.1   # wall time between regime updates
_TRUTH_PERIOD_S = 1.0      # wall time between ground-truth repeats
_TRUTH_MIN_PERIOD_S = 0.25  # ... and at most this often while the condition changes (a ramp)
#: before the clock starts, wait up to this long (wall) for subscribers of root_pitch and
#: tip_accel/* to be discovered, so a subscriber started first sees the run from sample 0
DISCOVERY_GRACE_S = 1.5
_LEVELS = {"damped": DiagnosticStatus.OK, "lco": DiagnosticStatus.WARN,
           "chaotic": DiagnosticStatus.WARN, "divergent": DiagnosticStatus.ERROR}


class DuplicateNodeError(RuntimeError):
    """Another node with this node's fully qualified name runs on the graph."""


class SimNode(Node):
    """The simulation node; see the module docstring for its interface."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_node", **kwargs)
        self._declare_parameters()
        self.p = {name: self.get_parameter(name).value for name in PARAMETERS}
        for name, value in self.p.items():
            reason = validate(name, value)
            if reason:
                raise ValueError(reason)
        reason = validate_together(self.p)
        if reason:
            raise ValueError(reason)
        self.finished = False
        self.exit_code = 0
        if self.p["publish_clock"] and self._use_sim_time():
            raise ValueError("publish_clock and use_sim_time are both true: a node cannot follow "
                             "the /clock it publishes; set one of them false")
        self._t_start = time.monotonic()
        self._build_model()
        self._check_duplicate()     # discovery had the model build's time to find it
        self.fs = int(self.p["sample_rate_hz"])
        self.out = Streams(self, self.sensor_names, bool(self.p["publish_clock"]),
                           float(self.p["noise_std"]), self.fs, self._publish_rate())
        self.recorder = None
        if self.p["record"]:
            self._open_bag()
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/fire_gust", self._on_fire_gust)
        # inputs: the latest value is what counts (a zero-order hold at the sample rate)
        self.create_subscription(Float64, "pitch_command", self._on_command, 10)
        self.create_subscription(Float64, "hinge_moment_disturbance", self._on_disturbance, 10)
        self._bad_input_warned = False
        self._awaiting_since = None   # lockstep (command_wait_s): wall time a reply is awaited since
        self._late_replies = 0
        self._waited_since = None     # lockstep: wall time of the sample whose reply came last
        self._lockstep_wait_s = 0.0   # wall time from samples to their replies (not behind)
        self._controllers = (0, -math.inf)   # (publishers of pitch_command, wall time counted)
        self._flutter_cache: dict = {}
        self._truth_key = None
        self._truth_sent = -math.inf
        self.add_pre_set_parameters_callback(self._pre_set)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self.rng = np.random.default_rng(self.p["noise_seed"])
        self.run_sim_s = 0.0          # sim time published in this run [s]
        self.last_stamp_ns = -1       # the node clock at the last publish (Streams.now_ns) [ns]
        self.clock_ns = None          # publish_clock: the sim clock [ns]
        self.sim_time_active = self._use_sim_time()
        self._clock_wait_since = None
        self._clock_warned_at = None
        self._clock_publishers_warned = 1
        self._last_graph_check = 0.0
        self.started = False
        self._start_episode("start")
        self._grace_end = time.monotonic() + DISCOVERY_GRACE_S
        self._seen_subscribers = None
        self.stats_wall0 = time.monotonic()
        self.stats_cpu0 = time.process_time()
        self.stats_samples0 = 0
        from rclpy.clock import Clock, ClockType

        # a steady timer: with use_sim_time a ROS-time timer would wait for /clock silently
        tick_hz = min(max(float(self._publish_rate()), _TICK_HZ_MIN), _TICK_HZ_MAX)
        self._tick_period = 1.0 / tick_hz
        self._last_publish = time.monotonic()
        self.timer = self.create_timer(self._tick_period, self._tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- set-up --------------------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        # --params-file may give 130 for a double: convert the override before declaring
        overrides = getattr(self, "_parameter_overrides", {})
        for name, par in list(overrides.items()):
            value = coerce(name, par.value)
            if value is not par.value:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, value)
        for spec in PARAMETERS.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))

    def _use_sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    def _check_duplicate(self) -> None:
        """Refuse to run beside a node of the same fully qualified name (their streams would
        mix and one ``param set`` would change both)."""
        me = (self.get_name(), self.get_namespace())
        same = [nn for nn in self.get_node_names_and_namespaces() if nn == me]
        if len(same) > 1:
            raise DuplicateNodeError(
                f"a node named {self.get_fully_qualified_name()} already runs on ROS_DOMAIN_ID "
                f"{self.context.get_domain_id()}; start this one under another name or "
                f"namespace (--ros-args -r __node:=<name> or -r __ns:=/<ns>)")

    def _build_model(self) -> None:
        from flutter_sim.config import config_to_mapping, default_fin_config_path, load_fin_config
        from flutter_sim.dynamics.simulator import warm_up
        from flutter_sim.system import build_aeroelastic_model

        t0 = time.monotonic()
        # empty: the packaged fin.yaml (source tree, colcon share directory or pip prefix)
        self.fin_path = Path(self.p["fin_config"] or default_fin_config_path())
        self.fin_cfg = load_fin_config(self.fin_path)
        basis = self.p["basis"]
        if self.fin_cfg.structure_source == "mode_table":  # the table's modes are the basis
            basis = "direct"
        if self.fin_cfg.support.kind == "clamped":  # no pitch DOF: only the direct basis exists
            basis = "direct"
            self.get_logger().warning("clamped root in the fin config: no pitch DOF, no freeplay; "
                                      "streaming the linear fin (root_pitch stays 0, freeplay_deg "
                                      "and basis are ignored)")
        self.model = build_aeroelastic_model(self.fin_cfg, basis=basis)
        warm_up(self.model, float(self.p["sample_rate_hz"]))  # numba kernels, before the clock starts
        self.fin_mapping = config_to_mapping(self.fin_cfg)
        self.sensor_names = list(self.model.sensors) or list(self.fin_cfg.sensors)
        self.get_logger().info(f"model ready in {time.monotonic() - t0:.2f} s "
                               f"({self.model.n_modes} modes, basis {basis}, fin config {self.fin_path})")

    def _open_bag(self) -> None:
        import yaml
        from flutter_sim.bag.recorder import BagRecorder

        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
        base = self.get_fully_qualified_name().strip("/").replace("/", "_")
        root = Path(self.p["record_dir"]).expanduser()
        bag_dir = root / f"{base}_{stamp}"
        k = 1
        while bag_dir.exists():
            k += 1
            bag_dir = root / f"{base}_{stamp}_{k}"
        params_json = json.dumps(self.p, sort_keys=True)
        self.recorder = BagRecorder(bag_dir, custom_data={"flutter_sim.parameters": params_json,
                                                          "flutter_sim.fin_digest": self.model.digest,
                                                          "flutter_sim.time_source": self._time_mode()})
        self.out.add_bag_topics(self.recorder)
        rec = self.recorder
        rec.add_metadata("flutter_sim.fin_config", {
            "yaml": yaml.safe_dump(self.fin_mapping, sort_keys=False),
            "path": str(self.fin_path), "digest": self.model.digest})
        rec.add_metadata("flutter_sim.parameters", {k: json.dumps(v) for k, v in self.p.items()})
        rec.add_metadata("flutter_sim.node", {
            "name": self.get_fully_qualified_name(), "sensors": json.dumps(self.sensor_names),
            "topics": json.dumps(self.out.topic_names()),
            "time_source": self._time_mode(),
            "sample_rate_hz": str(self.fs), "publish_rate_hz": str(self._publish_rate()),
            "antialias_passband_hz": f"{self.out.filter.passband_hz:g}",
            "antialias_stopband_hz": f"{self.out.filter.stopband_hz:g}",
            "antialias_taps": json.dumps(self.out.filter.taps.tolist())})
        rec.on_error = self._on_bag_error   # from here on a failing disk stops only the bag
        self.get_logger().info(f"recording to {bag_dir}")

    def _on_bag_error(self, exc) -> None:
        """The bag could not be written (disk full, I/O error): say so in the log, on
        /diagnostics and in run_events; streaming goes on (the recorder drops later writes)."""
        from flutter_sim.ros.recording import recording_failed_status

        self.get_logger().error(str(exc))
        self.bag_status = [recording_failed_status(self.get_fully_qualified_name(), exc)]
        arr = DiagnosticArray(status=list(self.bag_status))
        ns = self._now_ns()
        arr.header.stamp.sec, arr.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        self.out.diag.publish(arr)
        self._emit_event("recording_failed", error=str(exc), errno=exc.errno,
                         bag=str(self.recorder.bag_dir))

    # -- the simulation ------------------------------------------------------------------------
    def _apply_condition(self) -> None:
        """Airspeed and density from the parameters: a step, or with airspeed_rate > 0 a ramp
        from the current airspeed toward the airspeed parameter."""
        from flutter_sim.dynamics.simulator import FlightCondition

        rate = float(self.p["airspeed_rate"])
        rho = float(self.p["air_density"])
        cur = self.sim.condition
        if rate > 0.0:
            if cur.air_density_kg_m3 != rho:
                self.sim.set_condition(FlightCondition(cur.airspeed_m_s, rho))
            self.sim.set_airspeed_target(float(self.p["airspeed"]), rate)
        elif (cur.airspeed_m_s, cur.air_density_kg_m3) != (float(self.p["airspeed"]), rho):
            self.sim.set_condition(self._condition())

    # -- inputs and ground truth -----------------------------------------------------------------
    def _bad_input(self, topic: str, value) -> None:
        if not self._bad_input_warned:
            self.get_logger().warning(f"{topic}: ignored the non-finite value {value!r} "
                                      f"(warned once)")
            self._bad_input_warned = True

    def _on_command(self, msg) -> None:
        if not math.isfinite(msg.data):
            return self._bad_input("pitch_command", msg.data)
        self.sim.set_command(msg.data)
        if self._awaiting_since is not None:
            self._lockstep_wait_s += time.monotonic() - self._awaiting_since
        self._awaiting_since = None

    def _lockstep_hold(self, now: float) -> bool:
        """True while a lockstep reply (command_wait_s) is still awaited: skip this tick."""
        wait = float(self.p["command_wait_s"])
        if self._awaiting_since is None:
            return False
        if now - self._awaiting_since < wait:
            return True
        self._late_replies += 1   # timed out: go on with the held command
        if self._late_replies == 1:
            self.get_logger().warning(f"command_wait_s {wait:g}: no pitch_command reply within "
                                      f"{wait:g} s; went on with the held command (warned once)")
        self._lockstep_wait_s += now - self._awaiting_since
        self._awaiting_since = None
        return False

    def _on_disturbance(self, msg) -> None:
        if not math.isfinite(msg.data):
            return self._bad_input("hinge_moment_disturbance", msg.data)
        self.sim.set_hinge_disturbance(msg.data)

    def _send_truth(self) -> None:
        """The linear ground truth (flutter_sim.analysis.flutter.ground_truth) at the current condition:
        on a change (at most every _TRUTH_MIN_PERIOD_S) and every _TRUTH_PERIOD_S."""
        from flutter_sim.analysis.flutter import ground_truth, state_space_flutter

        c = self.sim.condition
        zeta = float(self.p["modal_damping_ratio"])
        key = (float(c.airspeed_m_s), float(c.air_density_kg_m3), zeta)
        now = time.monotonic()
        changed = key != self._truth_key
        if not changed and now - self._truth_sent < _TRUTH_PERIOD_S:
            return
        if changed and now - self._truth_sent < _TRUTH_MIN_PERIOD_S:
            return
        if changed:
            flutter = self._flutter_cache.get(key[1:])
            if flutter is None:
                # the flutter point depends on density and damping only: once per pair
                flutter = state_space_flutter(self.model, key[1], damping_ratio=zeta,
                                              airspeeds=np.arange(5.0, 400.0 + 1e-9, 5.0))
                self._flutter_cache[key[1:]] = flutter
            self._truth = ground_truth(self.model, key[0], key[1], zeta, flutter=flutter)
            self._truth_key = key
        self._truth_sent = now
        truth = self._truth
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"{self.get_fully_qualified_name()}: ground truth",
            message=(f"linear modes at {truth.airspeed_m_s:g} m/s; U_f - U = "
                     f"{truth.margin_m_s:+.2f} m/s"), hardware_id="flutter_sim_fin",
            values=[KeyValue(key=k, value=f"{v:.9g}") for k, v in truth.key_values()])
        arr = DiagnosticArray(status=[status])
        ns = self._now_ns()
        arr.header.stamp.sec, arr.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        self._send(self.out.truth, arr)

    def _nonlinearity(self):
        from flutter_sim.dynamics.nonlinearity import Freeplay

        return Freeplay(self.model.basis.k_alpha, math.radians(self.p["freeplay_deg"]))

    def _condition(self):
        from flutter_sim.dynamics.simulator import FlightCondition

        u = float(self.p["airspeed"])
        # matched Mach (aero.mach: matched): M = U / a, the Simulator interpolates the fit
        return FlightCondition(airspeed_m_s=u, air_density_kg_m3=float(self.p["air_density"]),
                               mach=self.model.mach_at(u))

    def _time_mode(self) -> str:
        if self.p["publish_clock"]:
            return "publish_clock"
        return "use_sim_time" if self._use_sim_time() else "node_clock"

    def _clock_now_ns(self) -> int | None:
        """The node clock's time [ns] for a new episode's anchor; None: no /clock yet."""
        if self.p["publish_clock"]:
            if self.clock_ns is None:       # the first episode starts at the system time
                self.clock_ns = time.time_ns()
            return self.clock_ns
        now = self.get_clock().now().nanoseconds
        if self.sim_time_active and now == 0:
            return None
        return now

    def _start_episode(self, event: str) -> None:
        """A new run from the initial condition; its stamps start at the node clock's time
        (never before the last stamp published)."""
        from flutter_sim.dynamics.simulator import Simulator
        from flutter_sim.analysis.regimes import RegimeMonitor

        if self.started:
            self._flush_outputs()
        self.fs = int(self.p["sample_rate_hz"])
        self.out.configure(self.fs, self._publish_rate(), float(self.p["noise_std"]))
        self._awaiting_since = self._waited_since = None
        self.sim = Simulator(self.model, self._condition(), self._nonlinearity(),
                             sample_rate_hz=self.fs,
                             initial_pitch_rad=math.radians(self.p["initial_pitch_deg"]),
                             structural_damping=float(self.p["modal_damping_ratio"]),
                             amplitude_bound_rad=AMPLITUDE_BOUND_RAD,
                             actuator=actuator_from(self.p))
        self.sim.set_excitation(excitation_from(self.p, 0.0))
        self._apply_turbulence()
        self.monitor = RegimeMonitor(self.fs, window_s=0.5,
                                     freeplay_rad=math.radians(self.p["freeplay_deg"]))
        self.pending_pitch: list[np.ndarray] = []
        self.halted = False
        self.regime = None
        self.published = 0            # samples of this episode whose stamps are due and sent
        self.stamps: StampBase | None = None
        self.pacer = Pacer(self.fs, float(self.p["real_time_factor"]), time.monotonic(),
                           external=self.sim_time_active)
        self._episode_event = event
        self._last_classify = time.monotonic()
        if self.started:
            self._anchor_episode()

    def _anchor_episode(self) -> bool:
        """Anchor the episode's stamps at the node clock now; False while there is no clock."""
        if self._clock_now_ns() is None:
            return False
        if self.pacer.integrated == 0 and not self.halted:
            # the first call of a new Simulator builds its propagators: before the clock runs
            self._integrate(max(self._lead(), 1))
        now = self._clock_now_ns()
        if self.last_stamp_ns >= 0 and not self.sim_time_active:
            now = max(now, self.last_stamp_ns + 1_000_000_000 // self.fs)
        # mid-episode (a time source change) the samples not yet published take the new base
        self.stamps = StampBase(self.fs, now, self.published)
        self.pacer.external = self.sim_time_active
        self.pacer.start(time.monotonic(), self.published)
        self._emit_event(self._episode_event)
        self._truth_key = None
        self._send_truth()
        return True

    def _tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if now - self._last_graph_check >= 1.0:
            self._last_graph_check = now
            self._check_graph(now)
        if not self.started:
            pubs = self.out.sample_publishers
            if self._seen_subscribers is None and all(p.get_subscription_count() > 0 for p in pubs):
                self._seen_subscribers = now
            # the writer may see a reader before the reader has matched the writer: settle
            ready = self._seen_subscribers is not None and now - self._seen_subscribers >= 0.3
            if now < self._grace_end and not ready:
                return
            self.started = True
            self.stats_wall0 = now
            self.stats_cpu0 = time.process_time()
        if self.stamps is None and not self._anchor_episode():
            self._wait_for_clock(now)
            return
        if not self.halted:
            self._advance(now)
        now = time.monotonic()
        if not self.halted and now - self._last_classify >= _CLASSIFY_PERIOD_S:
            self._classify(diverged=False)
        elif self.halted and now - self._last_classify >= 1.0 and self.monitor.last is not None:
            self._last_classify = now   # keep the ERROR visible to diagnostic aggregators
            self._send_diagnostics(self.monitor.last)
        self._send_truth()
        if self.recorder is not None:
            self.recorder.flush_if_due()

    def _wait_for_clock(self, now: float) -> None:
        """use_sim_time without /clock: say so, again and again, instead of stalling silently."""
        if self._clock_wait_since is None:
            self._clock_wait_since = now
        waited = now - self._clock_wait_since
        if waited >= CLOCK_WAIT_WARN_S and (self._clock_warned_at is None
                                            or now - self._clock_warned_at >= 10.0):
            self._clock_warned_at = now
            n = self.count_publishers("/clock")
            self.get_logger().warning(
                f"use_sim_time is true but no /clock message has arrived for {waited:.1f} s "
                f"({n} publisher(s) of /clock): the simulation waits for the clock")

    def _check_graph(self, now: float) -> None:
        """A node of the same name just after start: refuse; another /clock publisher while
        this node publishes /clock: warn."""
        if now - self._t_start < _DUPLICATE_CHECK_S:
            try:
                self._check_duplicate()
            except DuplicateNodeError as exc:
                self.get_logger().error(str(exc))
                print(f"sim_node: error: {exc}", file=sys.stderr)
                self.exit_code = 2
                self.finished = True
                return
        if self.p["publish_clock"]:
            infos = self.get_publishers_info_by_topic("/clock")
            if len(infos) > self._clock_publishers_warned:
                others = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos
                                 if (i.node_name, i.node_namespace) != (self.get_name(), self.get_namespace())})
                self.get_logger().warning(
                    f"another /clock publisher appeared ({', '.join(others) or 'unnamed'}) while "
                    f"this node publishes /clock: subscribers with use_sim_time will see two "
                    f"clocks, and time may jump back; keep publish_clock true on one node only")
            self._clock_publishers_warned = max(len(infos), 1)

    def _due(self, now: float) -> int:
        """Samples of the episode whose stamps the clock has reached."""
        if self.sim_time_active:
            t = self.get_clock().now().nanoseconds
            return max(self.stamps.index_at(t) + 1, 0)
        return self.pacer.due_wall(now)

    def _advance(self, now: float) -> None:
        controlled = self._lockstep_controlled(now)
        if controlled and self._lockstep_hold(now):
            return
        due = self._due(now)
        if self._waited_since is not None:
            # a lockstep wait ended: the sim paused for the controller, which is not falling
            # behind (wall pacing resumes from the sample awaited; with use_sim_time the
            # external clock owns time and the node catches up)
            self._waited_since = None
            if not self.sim_time_active and due > self.published + 1:
                self.pacer.anchor(now, self.published)
                due = self.pacer.due_wall(now)
        due, event, dropped = self.pacer.account(now, due, self.published)
        if event is not None:
            self._behind_event(event)
        if dropped and not self.p["publish_clock"]:
            # the node clock ran on while the node could not: the samples not yet sent are
            # stamped from the clock's time now (the sim paused for the slip, as an overrun
            # of a real-time loop does), so stamps stay near the node clock
            now_ns = self._clock_now_ns()
            if now_ns is not None:
                self.stamps = StampBase(self.fs, max(now_ns, self.last_stamp_ns + 10**9 // self.fs),
                                        self.published)
        lead = self._lead()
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
            self._integrate(n)
            if self.halted:
                return
        due = min(due, self.pacer.integrated)
        if due > 0 and not (end is not None and due >= end):
            m = self.out.decimation
            due = ((due - 1) // m) * m + 1      # the clock steps by output samples
        sent = self.published
        self._publish_due(due)
        if controlled and self.published > sent:
            self._awaiting_since = self._waited_since = time.monotonic()
        if end is not None and self.published >= end:
            self._flush_outputs()
            self._finish()

    def _lockstep(self) -> bool:
        """command_wait_s > 0: co-simulation with a controller on pitch_command. The streams
        are then full rate and nothing is integrated ahead of the clock, so a command answers
        the sample just published and applies from the next one (one sample of loop delay)."""
        return float(self.p["command_wait_s"]) > 0.0

    def _publish_rate(self) -> int:
        """Rate of root_pitch and tip_accel/* [Hz]: publish_rate_hz, the sample rate in
        lockstep."""
        return self.fs if self._lockstep() else int(self.p["publish_rate_hz"])

    def _lockstep_controlled(self, now: float) -> bool:
        """Lockstep with a pitch_command publisher on the graph (counted once a second)."""
        if not self._lockstep():
            return False
        count, when = self._controllers
        if now - when > 1.0:   # a graph query, once a second
            count = self.count_publishers(self.resolve_topic_name("pitch_command"))
            self._controllers = (count, now)
        return count > 0

    def _lead(self) -> int:
        """Samples integrated ahead of the clock: the filter's half length plus one batch of
        _LEAD_S wall at factor 1, longer at higher factors (up to 4x: an integration call
        costs ~1 ms however short, so fast runs need longer batches); none in lockstep."""
        if self._lockstep():
            return 0
        f = 1.0 if self.sim_time_active else self.pacer.factor
        return self.out.filter_delay_samples + int(
            math.ceil(_LEAD_S * min(max(f, 1.0), 4.0) * f * self.fs))

    def _integrate(self, n: int) -> None:
        block = self.sim.advance(n)
        k = len(block.time_s)
        finite = np.isfinite(block.pitch_rad) & np.isfinite(block.pitch_rate_rad_s)
        if not finite.all():
            k = int(np.argmin(finite))  # keep the finite prefix only: nothing bogus goes out
        if k:
            std = float(self.p["noise_std"])
            cols = [block.pitch_rad, block.pitch_rate_rad_s, block.hinge_moment_nm]
            for s in self.out.sensor_names:
                sb = block.sensors[s]
                cols += [sb.normal_accel_m_s2, sb.rate_x_rad_s, sb.rate_y_rad_s]
            rows = np.column_stack([np.asarray(c[:k], dtype=float) for c in cols])
            if std > 0.0:
                rows = rows + self.rng.normal(0.0, std, rows.shape)
            # the inputs as applied (no sensor noise): the inputs topic and sample_block
            inputs = [block.command_rad, block.actuator_rad, block.disturbance_nm,
                      block.airspeed_m_s, block.gust_m_s]
            if all(len(c) >= k for c in inputs):
                inputs = np.column_stack([np.asarray(c[:k], dtype=float) for c in inputs])
            else:
                inputs = np.zeros((k, len(inputs)))
                inputs[:, 3] = self.sim.condition.airspeed_m_s
            self.out.push(np.hstack([rows, inputs]))
            self.pending_pitch.append(np.asarray(block.pitch_rad[:k], dtype=float))
        self.pacer.advanced(k)
        if block.diverged or k < len(block.time_s):
            self._flush_outputs()    # what was integrated before divergence goes out now
            self._diverged()

    def _publish_due(self, due: int, flush: bool = False) -> None:
        if due <= self.published and not flush:
            return
        # a couple of output samples per topic per tick at most (a backlog after a stall
        # leaves evenly, at up to twice the rate, instead of in a burst that overflows the
        # subscribers' queues)
        # (with use_sim_time the external clock sets the pace: what is due goes out)
        # Above factor 1 bursts are inherent (several outputs per tick); there the cap grows
        # with the wall time since the last publish, so long integration calls, which make
        # ticks late, do not throttle the stream.
        now = time.monotonic()
        span = self._tick_period
        if self.pacer.factor > 1.0:
            span = max(span, now - self._last_publish)
        self._last_publish = now
        cap = None if self.sim_time_active else max(2, int(math.ceil(
            2.0 * self.pacer.factor * span * self._publish_rate())))
        due = self.out.publish_due(due, self.stamps, flush=flush, max_outputs=cap)
        if due > self.published:
            self.run_sim_s += (due - self.published) / self.fs
            self.published = due
        if self.out.now_ns is not None and self.out.now_ns > self.last_stamp_ns:
            self.last_stamp_ns = self.out.now_ns
            if self.p["publish_clock"]:
                self.clock_ns = self.last_stamp_ns
                self.out.publish_clock(self.last_stamp_ns)

    def _flush_outputs(self) -> None:
        """Publish everything integrated (the end of an episode)."""
        if self.stamps is not None:
            self._publish_due(self.pacer.integrated, flush=True)

    def _behind_event(self, event) -> None:
        text = event.message()
        if event.kind == "falling_behind":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._emit_event(event.kind, achieved_factor=event.achieved_factor,
                         requested_factor=event.requested_factor, behind_s=event.debt_s,
                         slipped_s=event.slipped_s)

    def _now_ns(self) -> int:
        base = self.stamps.base_ns if self.stamps is not None else 0
        return max(self.last_stamp_ns, base, 0)

    def _classify(self, diverged: bool) -> None:
        self._last_classify = time.monotonic()
        block = np.concatenate(self.pending_pitch) if self.pending_pitch else np.zeros(0)
        self.pending_pitch = []
        est = self.monitor.update(block, diverged=diverged)
        if est is None:
            return
        if est.regime != self.regime:
            self.regime = est.regime
            self._send(self.out.regime, String(data=est.regime))
            self.get_logger().info(f"regime: {est.regime} at {self.p['airspeed']:g} m/s")
        self._send_diagnostics(est)

    def _send_diagnostics(self, est) -> None:
        fp, a0 = float(self.p["freeplay_deg"]), float(self.p["initial_pitch_deg"])
        values = {
            "amplitude_rad": est.amplitude_rad, "amplitude_deg": math.degrees(est.amplitude_rad),
            "frequency_hz": est.frequency_hz, "growth_rate_1_s": est.growth_rate_1_s,
            "airspeed_m_s": self.sim.condition.airspeed_m_s,
            "airspeed_target_m_s": self.p["airspeed"], "air_density_kg_m3": self.p["air_density"],
            "gap_ratio": fp / a0 if a0 else float("inf"), "confidence": est.confidence,
            "sim_time_s": self.published / self.fs, "stamp_s": self._now_ns() * 1e-9,
            "achieved_real_time_factor": self.pacer.achieved_factor(time.monotonic()),
            "requested_real_time_factor": self.p["real_time_factor"],
            "behind_s": self.pacer.debt_s, "slipped_s": self.pacer.total_slipped_s,
            "time_source": self._time_mode(),
            "growing": est.statistics.get("growing", 0.0),
        }
        words = {"window_regime": REGIMES[int(est.statistics.get("window_regime",
                                                                  REGIMES.index(est.regime)))]}
        status = DiagnosticStatus(level=_LEVELS.get(est.regime, DiagnosticStatus.STALE),
                                  name=f"{self.get_fully_qualified_name()}: regime",
                                  message=est.regime, hardware_id="flutter_sim_fin",
                                  values=[KeyValue(key=k, value=v if isinstance(v, str) else f"{v:.9g}")
                                          for k, v in values.items()]
                                  + [KeyValue(key=k, value=v) for k, v in words.items()])
        # a failed recording stays in every array, so aggregators and late listeners see it
        arr = DiagnosticArray(status=[status, *getattr(self, "bag_status", [])])
        ns = self._now_ns()
        arr.header.stamp.sec, arr.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        self._send(self.out.diag, arr)

    def _send(self, pub, msg) -> None:
        """Publish a low-rate message and record the same bytes."""
        self.out.send(pub, msg, self._now_ns())

    def _emit_event(self, event: str, **extra) -> None:
        body = {"event": event, "time_s": self._now_ns() * 1e-9,
                "sim_time_s": self.published / self.fs,
                "episode_start_s": self.stamps.base_ns * 1e-9 if self.stamps else None,
                "time_source": self._time_mode(), "parameters": self.p}
        body.update(extra)
        self._send(self.out.events, String(data=json.dumps(body, sort_keys=True)))

    def _diverged(self) -> None:
        self.halted = True
        self._classify(diverged=True)
        self.get_logger().error(
            f"divergent flutter at {self.p['airspeed']:g} m/s (|alpha| reached "
            f"{math.degrees(AMPLITUDE_BOUND_RAD):g} deg): integration stopped; reset or change a "
            f"parameter to resume")
        self._emit_event("diverged")

    def _finish(self) -> None:
        self.get_logger().info(f"duration_s {self.p['duration_s']:g} reached: stopping")
        self.finished = True

    def run_stats(self) -> dict:
        """Sim time emitted, wall and process CPU time since stepping began, their ratios."""
        wall = time.monotonic() - self.stats_wall0
        cpu = time.process_time() - self.stats_cpu0
        return {"sim_s": self.run_sim_s, "wall_s": wall, "cpu_s": cpu,
                "achieved_factor": self.run_sim_s / wall if wall > 0 else 0.0,
                "cpu_fraction": cpu / wall if wall > 0 else 0.0,
                "real_time_factor": self.p["real_time_factor"], "sample_rate_hz": self.fs,
                "publish_rate_hz": self._publish_rate(), "record": self.p["record"],
                "behind_episodes": self.pacer.behind_episodes,
                "slipped_s": self.pacer.total_slipped_s, "time_source": self._time_mode(),
                "late_replies": self._late_replies, "lockstep_wait_s": self._lockstep_wait_s}

    # -- parameters and services ---------------------------------------------------------------
    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """rclpy's parameter services call this: refuse an unknown name by name (stock rclpy
        says "Invalid access to undeclared parameter(s): []")."""
        for par in parameter_list:
            if not self.has_parameter(par.name):
                return SetParametersResult(successful=False, reason=validate(par.name, None))
            if par.name in PARAMETERS:   # before rclpy's type check, whose reason names nothing
                reason = validate(par.name, par.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return super().set_parameters_atomically(parameter_list)

    def _pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for par in parameters:
            value = coerce(par.name, par.value)
            if value is not par.value and isinstance(value, float):
                par = Parameter(par.name, Parameter.Type.DOUBLE, value)
            out.append(par)
        return out

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        new = dict(self.p)
        for par in parameters:
            if par.name == "use_sim_time":   # rclpy's own; its TimeSource switches the clock
                if not isinstance(par.value, bool):
                    return SetParametersResult(successful=False, reason=(
                        f"use_sim_time: expected bool, got {type(par.value).__name__} {par.value!r}"))
                if par.value and self.p["publish_clock"]:
                    return SetParametersResult(successful=False, reason=(
                        "use_sim_time: cannot be true while publish_clock is true (the node "
                        "would follow its own /clock)"))
                continue
            if par.name not in PARAMETERS:   # rclpy's other own parameters: rclpy checks them
                continue
            reason = validate(par.name, par.value)
            if not reason and par.name == "airspeed" and hasattr(self, "model"):
                try:  # matched Mach: the Mach number U / a must lie inside the aero tables
                    self.model.at_mach(self.model.mach_at(float(par.value)))
                except ValueError as exc:
                    reason = f"airspeed {par.value!r}: {exc}"
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            new[par.name] = coerce(par.name, par.value)
        reason = validate_together(new)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        if not hasattr(self, "sim"):
            return
        changed = {par.name: par.value for par in parameters if par.name in PARAMETERS}
        was_lockstep = self._lockstep()
        self.p.update(changed)
        self.out.record_parameter_event(self._now_ns(), self.get_fully_qualified_name(),
                                        {par.name: par.value for par in parameters})
        sim_time = [par.value for par in parameters if par.name == "use_sim_time"]
        if sim_time and bool(sim_time[-1]) != self.sim_time_active:
            self._switch_time_source(bool(sim_time[-1]))
        if not changed:
            return
        kinds = {PARAMETERS[n].apply for n in changed}
        if "noise" in kinds:
            if "noise_seed" in changed:
                self.rng = np.random.default_rng(self.p["noise_seed"])
            self.out.make_templates(float(self.p["noise_std"]))
        if "restart" in kinds or self.halted or self._lockstep() != was_lockstep:
            # (command_wait_s from or to 0 changes the rate of root_pitch and tip_accel/*)
            self._start_episode("restart")
            return
        if "live" in kinds:
            self._apply_condition()
            self.sim.set_nonlinearity(self._nonlinearity())
            self.sim.set_damping(float(self.p["modal_damping_ratio"]))
            self.monitor.set_freeplay(math.radians(self.p["freeplay_deg"]))
            self.monitor.mark_change()
        if "excite" in kinds:
            self.sim.set_excitation(excitation_from(self.p, self.sim.time_s))
        if "gust" in kinds:
            self._apply_turbulence()
        if "timing" in kinds and not self.pacer.external:
            now = time.monotonic()
            self.pacer.set_factor(float(self.p["real_time_factor"]), now,
                                  max(self.pacer.due_wall(now) - 1, 0))
        self._emit_event("parameters", changed=changed)

    def _apply_turbulence(self) -> None:
        """turbulence_* parameters -> the Simulator (a new noise stream from turbulence_seed)."""
        kind = self.p["turbulence_model"]
        if kind == "none" and self.sim.turbulence is None:
            return          # no gust states at all: the plain (cheaper) plant
        self.sim.set_turbulence(kind, float(self.p["turbulence_sigma_m_s"]),
                                float(self.p["turbulence_length_m"]),
                                int(self.p["turbulence_seed"]))

    def _on_fire_gust(self, request, response):
        """~/fire_gust (std_srvs/Trigger): a 1-cosine gust of gust_gradient_m and
        gust_amplitude_m_s whose front reaches the gust reference point at the next sample."""
        h, w0 = float(self.p["gust_gradient_m"]), float(self.p["gust_amplitude_m_s"])
        try:
            g = self.sim.fire_gust(h, w0)
        except ValueError as exc:   # one gust at a time: refused with the reason
            response.success, response.message = False, f"fire_gust refused: {exc}"
            return response
        u = float(self.sim.condition.airspeed_m_s)
        self._emit_event("gust", gradient_m=h, amplitude_m_s=w0, start_s=g.start_s,
                         duration_s=g.duration_s(u))
        response.success = True
        response.message = (f"1-cosine gust H = {h:g} m, w0 = {w0:g} m/s from sim time "
                            f"{g.start_s:.6f} s, lasting {g.duration_s(u):.6f} s")
        return response

    def _switch_time_source(self, use_sim_time: bool) -> None:
        """use_sim_time changed at runtime: the run goes on from its state; the samples not yet
        published are stamped from the new clock's time on."""
        self.sim_time_active = use_sim_time
        self.pacer.external = use_sim_time
        self._clock_wait_since = self._clock_warned_at = None
        self.get_logger().info(f"use_sim_time {str(use_sim_time).lower()}: stamps follow "
                               f"{'/clock' if use_sim_time else 'the system clock'} from now on")
        if self.stamps is None:
            return
        self.stamps = None            # re-anchored at the next tick (once there is a clock)
        self._episode_event = "time_source"

    def _on_reset(self, request, response):
        self._start_episode("reset")
        response.success = True
        response.message = f"restarted from initial_pitch_deg {self.p['initial_pitch_deg']:g}"
        return response

    def close(self) -> None:
        """Publish the samples due, let reliable subscribers take them, then close the bag."""
        if getattr(self, "stamps", None) is not None and not self.finished:
            self.out.publish_due(self.published, self.stamps, flush=True)
        self.out.wait_for_acks(2.0)
        if self.recorder is not None and not self.recorder.closed:
            self.recorder.close()
            self.get_logger().info(f"bag closed: {self.recorder.bag_dir}")


def main(argv: list[str] | None = None) -> int:
    """Console script ``sim_node`` (``ros2 run flutter_sim sim_node``). Exit 0 after a run,
    2 on a bad argument, parameter, params file or config (with a message naming it)."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from flutter_sim.ros.arguments import ArgumentError, check_arguments

    args = sys.argv if argv is None else argv
    try:
        checked = check_arguments(list(args[1:]))
    except ArgumentError as exc:
        print(f"sim_node: error: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's own refusal of an argument the checks let through
        print(f"sim_node: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    for text in checked.warnings:
        rclpy.logging.get_logger(checked.node_name).warning(text)
    stop = {"signal": None}

    def on_signal(signum, frame):  # close the bag ourselves on SIGINT / SIGTERM
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    code = 0
    try:
        node = SimNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.finished and stop["signal"] is None:
            executor.spin_once(timeout_sec=0.05)
        code = node.exit_code
        node.get_logger().info("run stats: " + json.dumps(node.run_stats()))
    except (ValueError, OSError, InvalidParameterValueException, InvalidParameterTypeException,
            DuplicateNodeError) as exc:  # bad parameter or config, unwritable dir, name taken
        print(f"sim_node: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
