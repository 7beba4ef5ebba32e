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
The sim clock starts once root_pitch and tip_accel/* have subscribers (plus 0.3 s for the
match to settle), once some of them have had one for 0.5 s, or after DISCOVERY_GRACE_S.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from flutter_sim.plant import Plant
from flutter_sim.ros import status
from flutter_sim.ros.node_io import DuplicateNodeError, NodeIO
from flutter_sim.ros.parameters import PARAMETERS, coerce, descriptor, validate, validate_together
from flutter_sim.ros.publishing import Streams

__all__ = ["SimNode", "main", "DuplicateNodeError"]

_TICK_HZ_MIN, _TICK_HZ_MAX = 200.0, 1000.0   # one output sample per tick, within these [Hz]
CLOCK_WAIT_WARN_S = 2.0   # use_sim_time: warn when no /clock came for this long, and every 10 s

_CLASSIFY_PERIOD_S = 0.1  # wall time between regime updates
_TRUTH_PERIOD_S, _TRUTH_MIN_PERIOD_S = 1.0, 0.25   # ground truth repeat; at most this often
DISCOVERY_GRACE_S = 1.5   # wait up to this long for subscribers before the clock starts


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
        self.plant = Plant(p, external=self.sim_time_active)
        self.p = self.plant.p
        self._drain_logs()
        self.get_logger().info(f"model ready in {self.plant.build_s:.2f} s ({self.plant.model.n_modes} "
                               f"modes, basis {self.plant.basis}, fin config {self.plant.fin_path})")
        self._check_duplicate()     # discovery had the model build's time to find it
        self.out = Streams(self, self.plant.sensor_names, bool(p["publish_clock"]))
        self.out.configure(self.plant.queue, float(p["noise_std"]))
        self.recorder = None
        if p["record"]:
            from flutter_sim.ros.recording import open_bag

            self.recorder = open_bag(self, self.plant, self.out, self.p, self._time_mode())
            self.recorder.on_error = self._on_bag_error   # a failing disk stops only the bag
            self.get_logger().info(f"recording to {self.recorder.bag_dir}")
        self.create_service(Trigger, "~/reset", self._locked(self._on_reset))
        self.create_service(Trigger, "~/fire_gust", self._locked(self._on_fire_gust))
        self.create_service(Trigger, "~/run_test_card", self._locked(self._on_run_test_card))
        self._bad_input_warned: set[str] = set()
        self.create_subscription(Float64, "pitch_command", self._locked(self._on_command), 10)
        self.create_subscription(Float64, "hinge_moment_disturbance",
                                 self._locked(self._on_disturbance), 10)
        self._late_replies, self._lockstep_wait_s = 0, 0.0
        self._controllers = (0, -math.inf)   # (publishers of pitch_command, wall time counted)
        self._truth_key, self._truth_sent, self._truth_job = None, -math.inf, None
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="ground_truth")
        self.add_pre_set_parameters_callback(self._pre_set)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._locked(self._post_set))
        self.last_stamp_ns, self.clock_ns = -1, None
        self._clock_wait_since = self._clock_warned_at = None
        self._clock_publishers_warned, self._last_graph_check = 1, 0.0
        self.started = False
        self._episode("start")
        self._grace_end = time.monotonic() + DISCOVERY_GRACE_S
        self._seen_subscribers = self._seen_any = None
        self._rewarm_pending = False
        self.stats_wall0, self.stats_cpu0 = time.monotonic(), time.process_time()
        tick_hz = min(max(float(self.plant.publish_rate_hz), _TICK_HZ_MIN), _TICK_HZ_MAX)
        self.plant.tick_period = self._tick_period = 1.0 / tick_hz
        self._stop = threading.Event()
        # the loop thread takes the GIL back from a ground-truth computation within 1 ms
        sys.setswitchinterval(0.001)
        self._thread = threading.Thread(target=self._loop, name="sim_node pacing", daemon=True)

    def _locked(self, fn):
        def call(*args):
            with self.lock:
                return fn(*args)
        return call

    # -- the real-time loop --------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def _loop(self) -> None:
        """Tick at the output rate on the steady clock (sleeps, no executor per tick)."""
        deadline = time.monotonic()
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
                deadline = now      # late: no burst of catch-up ticks (pacing counts the debt)
            time.sleep(max(deadline - now, 0.0))

    def _tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if now - self._last_graph_check >= 1.0:
            self._last_graph_check = now
            self._check_graph(now)
        if not self.started:
            counts = [p.get_subscription_count() > 0 for p in self.out.sample_publishers]
            if self._seen_subscribers is None and all(counts):
                self._seen_subscribers = now
            if self._seen_any is None and any(counts):
                self._seen_any = now
            # the writer may see a reader before the reader has matched the writer: settle
            # 0.3 s; a reader of some sample topics only (root_pitch alone): 0.5 s
            ready = ((self._seen_subscribers is not None and now - self._seen_subscribers >= 0.3)
                     or (self._seen_any is not None and now - self._seen_any >= 0.5))
            if now < self._grace_end and not ready:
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
        now = time.monotonic()
        if not plant.halted and now - self._last_classify >= _CLASSIFY_PERIOD_S:
            self._classify(diverged=False)
        elif plant.halted and now - self._last_classify >= 1.0 and plant.monitor.last is not None:
            self._last_classify = now   # keep the ERROR visible to diagnostic aggregators
            self._send_diagnostics(plant.monitor.last)
        self._send_truth()
        if self.recorder is not None:
            self.recorder.flush_if_due()

    def _advance(self, now: float) -> None:
        plant = self.plant
        controlled = self._lockstep_controlled(now)
        if controlled and self._lockstep_hold(now):
            return
        if self.sim_time_active:
            due = max(plant.stamps.index_at(self.get_clock().now().nanoseconds) + 1, 0)
        else:
            due = plant.pacer.due_wall(now)
        if self._waited_since is not None:
            # a lockstep wait ended: the sim paused for the controller, which is not falling
            # behind (wall pacing resumes from the sample awaited)
            self._waited_since = None
            if not self.sim_time_active and due > plant.published + 1:
                plant.pacer.anchor(now, plant.published)
                due = plant.pacer.due_wall(now)
        sent = plant.published
        got = plant.advance(now, due, controlled, self._clock_now_ns)
        self._drain_events()
        if got is None:                          # diverged while integrating
            self._flush()
            return self._diverged()
        self._publish(got)
        if controlled and plant.published > sent:
            self._awaiting_since = self._waited_since = time.monotonic()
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
        """A new run from the initial condition; its stamps start at the node clock's time.
        extra: added to its run_events event (a restart names the changed parameters)."""
        self._episode_extra = extra
        if self.started:
            self._flush()
        self.plant.start_episode(event)
        self.out.configure(self.plant.queue, float(self.p["noise_std"]))
        self._awaiting_since = self._waited_since = None
        self._last_classify = time.monotonic()
        if self.started:
            self._anchor()

    def _anchor(self) -> bool:
        """Warm the episode (its first chunks), then anchor its stamps at the node clock now;
        False while there is no clock. The ground truth follows from the worker thread."""
        if self._clock_now_ns() is None:
            return False
        self.plant.warm()
        self.plant.anchor(self._clock_now_ns(), self.last_stamp_ns)
        self._emit_event(self.plant.episode_event, **getattr(self, "_episode_extra", {}))
        self._episode_extra = {}
        self._truth_sent = -math.inf
        self._send_truth()
        return True

    def _diverged(self) -> None:
        if self.plant.sim.fault:   # overflow / non-finite state: a numerical fault, not flutter
            self.get_logger().error(f"numerical fault at {self.p['airspeed']:g} m/s: "
                                    f"{self.plant.sim.fault}; integration stopped, nothing "
                                    f"non-finite published; reset or change a parameter")
            return self._emit_event("numerical_fault", reason=self.plant.sim.fault)
        self._classify(diverged=True)
        self.get_logger().error(
            f"divergent flutter at {self.p['airspeed']:g} m/s (|alpha| reached "
            f"{math.degrees(self.plant.sim.amplitude_bound_rad):g} deg): integration stopped; reset or change a "
            f"parameter to resume")
        self._emit_event("diverged")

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

    def _send_truth(self) -> None:
        """The ground truth at the current condition: on a change (computed in a worker
        thread, at most every _TRUTH_MIN_PERIOD_S) and every _TRUTH_PERIOD_S."""
        now = time.monotonic()
        job = self._truth_job
        if job is not None:
            if not job.done():
                return
            self._truth_job = None
            self._truth, self._truth_key = job.result()
            self._truth_sent = -math.inf
        key = self.plant.truth_key()
        if key != self._truth_key:
            if now - self._truth_sent >= _TRUTH_MIN_PERIOD_S:
                self._truth_job = self._worker.submit(lambda: (self.plant.ground_truth(key), key))
            return
        if now - self._truth_sent < _TRUTH_PERIOD_S:
            return
        self._truth_sent = now
        self._send(self.out.truth, status.truth_array(self.get_fully_qualified_name(), self._truth,
                                                      self._now_ns()))

    def _emit_event(self, event: str, **extra) -> None:
        body = {"event": event, "time_s": self._now_ns() * 1e-9,
                "sim_time_s": self.plant.published / self.plant.fs,
                "episode_start_s": self.plant.stamps.base_ns * 1e-9 if self.plant.stamps else None,
                "time_source": self._time_mode(), "parameters": self.p}
        body.update(extra)
        self._send(self.out.events, String(data=json.dumps(body, sort_keys=True)))

    def _drain_logs(self) -> None:
        for level, text in self.plant.logs:
            if level == "warning":   # (rclpy: one severity per call site)
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
        self.plant.logs.clear()

    def _drain_events(self) -> None:
        for kind, extra in self.plant.events:
            if kind in ("falling_behind", "caught_up"):
                ev = extra["event"]
                if kind == "falling_behind":   # (rclpy: one severity per call site)
                    self.get_logger().warning(ev.message())
                else:
                    self.get_logger().info(ev.message())
                self._emit_event(kind, achieved_factor=ev.achieved_factor,
                                 requested_factor=ev.requested_factor, behind_s=ev.debt_s,
                                 slipped_s=ev.slipped_s)
            else:
                self._emit_event(kind, **extra)
        self.plant.events.clear()

    def _on_bag_error(self, exc) -> None:
        """The bag could not be written: log, /diagnostics and run_events; streaming goes on."""
        from flutter_sim.ros.recording import recording_failed_status

        self.get_logger().error(str(exc))
        self.bag_status = [recording_failed_status(self.get_fully_qualified_name(), exc)]
        from diagnostic_msgs.msg import DiagnosticArray

        self.out.diag.publish(status.stamped(DiagnosticArray(status=list(self.bag_status)), self._now_ns()))
        self._emit_event("recording_failed", error=str(exc), errno=exc.errno,
                         bag=str(self.recorder.bag_dir))

    def run_stats(self) -> dict:
        """Sim time emitted, wall and process CPU time since stepping began, their ratios
        (whole run: a reset does not zero them)."""
        wall = time.monotonic() - self.stats_wall0
        cpu = time.process_time() - self.stats_cpu0
        run = self.plant.stats()
        return {"sim_s": run["sim_s"], "wall_s": wall, "cpu_s": cpu,
                "achieved_factor": run["sim_s"] / wall if wall > 0 else 0.0,
                "cpu_fraction": cpu / wall if wall > 0 else 0.0,
                "real_time_factor": self.p["real_time_factor"], "sample_rate_hz": self.plant.fs,
                "publish_rate_hz": self.plant.publish_rate_hz, "record": self.p["record"],
                "behind_episodes": run["behind_episodes"], "slipped_s": run["slipped_s"],
                "time_source": self._time_mode(), "late_replies": self._late_replies,
                "lockstep_wait_s": self._lockstep_wait_s}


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
        node.start()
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
