"""``sim_node``: the fin's plant (flutter_sim.plant) streamed on ROS 2 topics and recorded to a bag.

A thin adapter: parameters <-> plant settings, the plant's blocks -> topics (publishing),
the ROS clock <-> pacing. The real-time loop runs in its own thread (``_loop``: a steady
sleep per tick, no executor wake-up per tick); the executor serves parameters, services and
subscriptions only, under the same lock. See docs/plant.md.

Time (ROS time throughout: header stamps, bag log times, /clock):
  default          an episode is anchored at the node clock's time when it starts; sim time
                   advances at real_time_factor x wall time
  publish_clock    the node is the clock source: /clock carries sim time, stamps follow it
  use_sim_time     the node follows an external /clock in lockstep (co-simulation); it warns
                   while no /clock arrives. Settable at start and at runtime.

Topics (relative names: ``--ros-args -r __ns:=/fin2`` runs a second fin beside the first):
root_pitch (sensor_msgs/JointState), tip_accel/<sensor> (sensor_msgs/Imu), sample_block
(std_msgs/Float64MultiArray, every integrated sample), regime and run_events (std_msgs/String,
transient local), /diagnostics, /clock (publish_clock), inputs (sensor_msgs/JointState),
ground_truth (diagnostic_msgs/DiagnosticArray, transient local). Subscriptions pitch_command,
hinge_moment_disturbance (std_msgs/Float64). Services ~/reset, ~/fire_gust (std_srvs/Trigger).
The sim clock starts once the sample topics' readers have matched (plant.pacing.StartGate).
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from flutter_sim.plant import Plant
from flutter_sim.plant.pacing import StartGate
from flutter_sim.plant.regime_worker import RegimeWorker
from flutter_sim.ros import run_events, status
from flutter_sim.ros.truth import TruthPublisher
from flutter_sim.ros.node_io import DuplicateNodeError, NodeIO
from flutter_sim.ros.parameters import PARAMETERS, coerce, descriptor, validate, validate_together
from flutter_sim.ros.publishing import Streams

__all__ = ["SimNode", "main", "DuplicateNodeError"]

_TICK_HZ_MIN, _TICK_HZ_MAX = 200.0, 1000.0   # one output sample per tick, within these [Hz]

_CLASSIFY_PERIOD_S = 0.1  # wall time between regime updates
DISCOVERY_GRACE_S = 1.5   # wait up to this long for subscribers before the clock starts
TRUTH_WAIT_S = 5.0        # ... and for the first ground truth (TruthPublisher.prepare) past it


class SimNode(NodeIO, Node):
    """The simulation node; see the module docstring and docs/plant.md."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_node", **kwargs)
        overrides = getattr(self, "_parameter_overrides", {})   # --params-file 130 -> 130.0
        for name, par in list(overrides.items()):
            value = coerce(name, par.value)
            if value is not par.value:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, value)
        for spec in PARAMETERS.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        reason = next(filter(None, (validate(n, v) for n, v in p.items())), None) or validate_together(p)
        if reason:
            raise ValueError(reason)
        self.finished, self.exit_code = False, 0
        self.sim_time_active = bool(self.get_parameter("use_sim_time").value)
        if p["publish_clock"] and self.sim_time_active:
            raise ValueError("publish_clock and use_sim_time are both true: a node cannot follow "
                             "the /clock it publishes; set one of them false")
        self._t_start = time.monotonic()
        self.lock = threading.RLock()   # the loop thread and the executor's callbacks
        self.regime_worker = RegimeWorker()   # settled calls, quiet twins: off the loop thread
        self.plant = Plant(p, external=self.sim_time_active, settle_runner=self.regime_worker.runner)
        self.p = self.plant.p
        self.regime_worker.use_process(self.plant.fin_path, self.plant.basis)
        run_events.forward_logs(self.get_logger(), self.plant)
        self.get_logger().info(f"model ready in {self.plant.build_s:.2f} s ({self.plant.model.n_modes} "
                               f"modes, basis {self.plant.basis}, fin config {self.plant.fin_path})")
        self._check_duplicate()     # discovery had the model build's time to find it
        self.out = Streams(self, self.plant.sensor_names, bool(p["publish_clock"]))
        self.out.configure(self.plant.queue, float(p["noise_std"]))
        self.recorder = None
        if p["record"]:
            from flutter_sim.ros.recording import open_bag, report_failure

            self.recorder = open_bag(self, self.plant, self.out, self.p, self._time_mode())
            self.recorder.on_error = lambda exc: report_failure(self, exc)   # only the bag stops
            self.get_logger().info(f"recording to {self.recorder.bag_dir}")
        self.create_service(Trigger, "~/reset", self._locked(self._on_reset))
        self.create_service(Trigger, "~/fire_gust", self._locked(self._on_fire_gust))
        self.create_service(Trigger, "~/run_test_card", self._locked(self._on_run_test_card))
        self._bad_input_warned: set[str] = set()
        self.create_subscription(Float64, "pitch_command", self._locked(self._on_command), 10)
        self.create_subscription(Float64, "hinge_moment_disturbance",
                                 self._locked(self._on_disturbance), 10)
        self._init_lockstep()
        self.truth = TruthPublisher(self.plant, lambda msg: self._send(self.out.truth, msg),
                                    self.get_fully_qualified_name(), self._now_ns)
        self._worker = self.truth.worker   # (shut down by close(), as is regime_worker)
        self.add_pre_set_parameters_callback(self._pre_set)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._locked(self._post_set))
        self.last_stamp_ns, self.clock_ns = -1, None
        self._clock_wait_since = self._clock_warned_at = None
        self._clock_publishers_warned, self._last_graph_check = 1, 0.0
        self.started = False
        self._episode("start")
        self.gate = StartGate(time.monotonic(), DISCOVERY_GRACE_S)
        self._rewarm_pending = False
        self.stats_wall0, self.stats_cpu0 = time.monotonic(), time.process_time()
        tick_hz = min(max(float(self.plant.publish_rate_hz), _TICK_HZ_MIN), _TICK_HZ_MAX)
        self.plant.tick_period = self._tick_period = 1.0 / tick_hz
        self._stop = threading.Event()
        # the loop thread takes the GIL back from a ground-truth computation within 1 ms
        sys.setswitchinterval(0.001)
        self._thread = threading.Thread(target=self._loop, name="sim_node pacing", daemon=True)
        # ends the executor's wait when the run finishes (process.run waits long between wakes)
        self.wake = self.create_guard_condition(lambda: None)

    # -- the real-time loop --------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def _loop(self) -> None:
        """Tick at the output rate on the steady clock (sleeps, no executor per tick)."""
        deadline = time.monotonic()
        try:
            while not self._stop.is_set() and not self.finished:
                with self.lock:
                    try:
                        self._tick()
                    except Exception as exc:   # a bug must not leave the node streaming nothing
                        self.get_logger().error(f"plant step failed: {exc!r}")
                        self.exit_code, self.finished = 1, True
                        raise
                deadline += self._tick_period
                now = time.monotonic()
                if deadline < now - self._tick_period:
                    deadline = now   # late: no burst of catch-up ticks (pacing counts the debt)
                time.sleep(max(deadline - now, 0.0))
        finally:
            self.wake.trigger()   # the executor's wait ends at once (process.run: finished)

    def _tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if now - self._last_graph_check >= 1.0:
            self._last_graph_check = now
            self._check_graph(now)
        if not self.started:   # the discovery wait: the episode's first work, before its clock
            self.plant.warm()
            computed = self.truth.prepare() or now - self.gate.end > TRUTH_WAIT_S
            if not self.gate.ready(now, [p.get_subscription_count() > 0
                                         for p in self.out.sample_publishers]) or not computed:
                return
            self.started = True
            self.stats_wall0, self.stats_cpu0 = now, time.process_time()
        plant = self.plant
        if plant.stamps is None and not self._anchor():
            return self._wait_for_clock(now)
        if self.sim_time_active and self._watch_clock(now):
            return
        if self._rewarm_pending:
            self._rewarm_pending = False
            paused = plant.rewarm(self._clock_now_ns)
            if paused:
                self.get_logger().info(f"new condition warmed in {paused:.3f} s (the sim paused "
                                       f"for it; the stamps go on from the clock)")
            now = time.monotonic()
        if not plant.halted:
            self._advance(now)
        elif not self._halt_reported:   # halted while warming, before the clock started
            self._flush()
            self._diverged()
        now = time.monotonic()
        if not plant.halted and now - self._last_classify >= _CLASSIFY_PERIOD_S:
            self._classify(diverged=False)
        elif plant.halted and now - self._last_classify >= 1.0 and plant.monitor.last is not None:
            self._last_classify = now   # keep the ERROR visible to diagnostic aggregators
            self._send_diagnostics(plant.monitor.last)
        self.truth.poll()
        self.regime_worker.poll(plant)
        self.out.flush_if_due()

    def _advance(self, now: float) -> None:
        plant = self.plant
        controlled = self._lockstep_controlled(now)
        if controlled and self._lockstep_hold(now):
            return
        waited, self._waited_since = self._waited_since is not None, None
        due = plant.due(now, self.get_clock().now().nanoseconds if self.sim_time_active else None,
                        after_wait=waited)
        sent = plant.published
        got = plant.advance(now, due, controlled, self._clock_now_ns)
        run_events.forward_events(self.get_logger(), self.plant, self._emit_event)
        if got is None:                          # diverged while integrating
            self._flush()
            return self._diverged()
        self._publish(got)
        if controlled and plant.published > sent:
            self._lockstep_sent()
        end = plant.end_index
        if end is not None and plant.published >= end:
            self._flush()
            self.get_logger().info(f"duration_s {self.p['duration_s']:g} reached: stopping")
            self.finished = True

    def _publish(self, got) -> None:
        self.out.publish(got)
        if self.out.now_ns is not None and self.out.now_ns > self.last_stamp_ns:
            self.last_stamp_ns = self.out.now_ns
            if self.p["publish_clock"]:
                self.clock_ns = self.last_stamp_ns
                self.out.publish_clock(self.last_stamp_ns)

    def _flush(self) -> None:
        self._publish(self.plant.flush())

    # -- episodes ------------------------------------------------------------------------------
    def _episode(self, event: str, **extra) -> None:
        """A new run from the initial condition; the loop's next tick warms it and anchors its
        stamps at the node clock's time (a parameter call's or ~/reset's reply does not wait
        for the warm-up). extra: added to its run_events event (a restart names the changes)."""
        self._episode_extra, self._halt_reported = extra, False
        if self.started:
            self._flush()
        self.plant.start_episode(event)
        self.out.configure(self.plant.queue, float(self.p["noise_std"]))
        self._lockstep_restart()
        self._last_classify = time.monotonic()

    def _anchor(self) -> bool:
        """Warm the episode (its first chunks), then anchor its stamps at the node clock now;
        False while there is no clock. The ground truth follows from the worker thread."""
        if self._clock_now_ns() is None:
            return False
        self.plant.warm()
        self.plant.anchor(self._clock_now_ns(), self.last_stamp_ns)
        self._emit_event(self.plant.episode_event, **getattr(self, "_episode_extra", {}))
        self._episode_extra = {}
        self.truth.due_now()
        return True

    def _diverged(self) -> None:
        self._halt_reported = True
        event, text, extra = self.plant.halt_report()
        if event == "diverged":
            self._classify(diverged=True)
        self.get_logger().error(text)
        self._emit_event(event, **extra)
        if self.p["duration_s"] > 0.0 and not self.p["test_card"]:   # a bounded run ends here
            self.get_logger().info("duration_s is set and the run halted: stopping")
            self.finished = True

    def _classify(self, diverged: bool) -> None:
        self._last_classify = time.monotonic()
        est, changed = self.plant.classify(diverged)
        if est is None:
            return
        if changed:
            self._send(self.out.regime, String(data=est.regime))
            self.get_logger().info(f"regime: {est.regime} at {self.p['airspeed']:g} m/s")
        self._send_diagnostics(est)

    # -- low-rate messages ---------------------------------------------------------------------
    def _now_ns(self) -> int:
        base = self.plant.stamps.base_ns if self.plant.stamps is not None else 0
        return max(self.last_stamp_ns, base, 0)

    def _send(self, pub, msg) -> None:
        self.out.send(pub, msg, self._now_ns())

    def _send_diagnostics(self, est) -> None:
        values = status.regime_values(self.plant, est, self._now_ns(),
                                      self.plant.pacer.achieved_factor(time.monotonic()),
                                      self._time_mode())
        self._send(self.out.diag, status.regime_array(self.get_fully_qualified_name(), est, values,
                                                      getattr(self, "bag_status", []), self._now_ns()))

    def _emit_event(self, event: str, **extra) -> None:
        self._send(self.out.events, run_events.event_message(self.plant, event, self._now_ns(),
                                                             self._time_mode(), **extra))

    def run_stats(self) -> dict:
        """The plant's whole-run figures since stepping began (Plant.stats) and the node's."""
        return {**self.plant.stats(self.stats_wall0, self.stats_cpu0), "record": self.p["record"],
                "time_source": self._time_mode(), "late_replies": self._late_replies,
                "lockstep_wait_s": self._lockstep_wait_s}


def main(argv: list[str] | None = None) -> int:
    """Console script ``sim_node`` (``ros2 run flutter_sim sim_node``): flutter_sim.ros.process."""
    from flutter_sim.ros.process import run

    return run(SimNode, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
