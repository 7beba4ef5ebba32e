"""The sim node's inputs: parameters, services, subscriptions, the clock and the graph
checks (a mixin of :class:`flutter_sim.ros.node.SimNode`; the plant does the work)."""

from __future__ import annotations

import math
import sys
import time

from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult

from flutter_sim.ros.parameters import PARAMETERS, coerce, validate, validate_together

__all__ = ["NodeIO", "DuplicateNodeError", "CLOCK_WARN_REPEAT_S"]

#: use_sim_time without /clock: the warning repeats at this period [s]
CLOCK_WARN_REPEAT_S = 10.0
#: use_sim_time mid-run: a /clock that has not moved for this long warns [s]
CLOCK_SILENT_S = 2.0


class DuplicateNodeError(RuntimeError):
    """Another node with this node's fully qualified name runs on the graph."""


class NodeIO:
    def _locked(self, fn):
        """fn under the node's lock (the loop thread and the executor's callbacks)."""
        def call(*args):
            with self.lock:
                return fn(*args)
        return call

    # -- parameters ----------------------------------------------------------------------------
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
        new = dict(self.p) if hasattr(self, "p") else {}
        for par in parameters:
            if par.name == "use_sim_time":   # rclpy's own; its TimeSource switches the clock
                if not isinstance(par.value, bool):
                    return SetParametersResult(successful=False, reason=(
                        f"use_sim_time: expected bool, got {type(par.value).__name__} {par.value!r}"))
                if par.value and new.get("publish_clock"):
                    return SetParametersResult(successful=False, reason=(
                        "use_sim_time: cannot be true while publish_clock is true (the node "
                        "would follow its own /clock)"))
                continue
            if par.name not in PARAMETERS:   # rclpy's other own parameters: rclpy checks them
                continue
            reason = validate(par.name, par.value)
            if not reason and hasattr(self, "plant"):
                reason = self.plant.check(par.name, par.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            new[par.name] = coerce(par.name, par.value)
        reason = validate_together(new)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        """One accepted set of changes: applied at once by the plant (unchanged values are
        no-ops), at most one restart."""
        if not hasattr(self, "plant"):
            return
        changed = {par.name: par.value for par in parameters if par.name in PARAMETERS}
        self.out.record_parameter_event(self._now_ns(), self.get_fully_qualified_name(),
                                        {par.name: par.value for par in parameters})
        sim_time = [par.value for par in parameters if par.name == "use_sim_time"]
        if sim_time and bool(sim_time[-1]) != self.sim_time_active:
            self._switch_time_source(bool(sim_time[-1]))
        if not changed:
            return
        applied = self.plant.apply(changed)   # a halted (diverged) run restarts on a change
        if not applied:
            return
        if any(PARAMETERS[n].apply == "noise" for n in applied):
            self.out.make_templates(float(self.p["noise_std"]))
        if self.plant.restart_pending:
            return self._episode("restart", changed=applied)
        if any(PARAMETERS[n].apply in ("live", "excite", "gust") for n in applied):
            # the next tick warms the new condition before the clock goes on (a pause, not
            # falling behind); not here, so that the parameters of one call (rclpy calls this
            # once per parameter) all apply at the same sample
            self._rewarm_pending = True
        self._emit_event("parameters", changed=applied)

    # -- services and inputs -------------------------------------------------------------------
    def _on_reset(self, request, response):
        self._episode("reset")
        response.success = True
        response.message = f"restarted from initial_pitch_deg {self.p['initial_pitch_deg']:g}"
        return response

    def _on_fire_gust(self, request, response):
        """~/fire_gust (std_srvs/Trigger): a 1-cosine gust of gust_gradient_m and
        gust_amplitude_m_s whose front reaches the gust reference point at the next sample."""
        h, w0 = float(self.p["gust_gradient_m"]), float(self.p["gust_amplitude_m_s"])
        try:
            g = self.plant.fire_gust(h, w0)
        except ValueError as exc:   # one gust at a time: refused with the reason
            response.success, response.message = False, f"fire_gust refused: {exc}"
            return response
        u = float(self.plant.sim.condition.airspeed_m_s)
        self._emit_event("gust", gradient_m=h, amplitude_m_s=w0, start_s=g.start_s,
                         duration_s=g.duration_s(u))
        response.success = True
        response.message = (f"1-cosine gust H = {h:g} m, w0 = {w0:g} m/s from sim time "
                            f"{g.start_s:.6f} s, lasting {g.duration_s(u):.6f} s")
        return response

    def _on_run_test_card(self, request, response):
        """~/run_test_card (std_srvs/Trigger): fly the card of the ``test_card`` parameter
        from its first point (a new episode; run_events card_start, point_start, ...)."""
        path = str(self.p.get("test_card", "") or "")
        if not path:
            response.success = False
            response.message = ("run_test_card refused: the test_card parameter is empty (set "
                                "it to a card YAML: ros2 param set <node> test_card PATH)")
            return response
        reason = self.plant.check("test_card", path)
        if reason:
            response.success, response.message = False, f"run_test_card refused: {reason}"
            return response
        self._episode("test_card", test_card=path)
        card = self.plant.card
        response.success = True
        response.message = (f"flying test card {card.card.name!r} ({path}): "
                            f"{len(card.steps)} points, {card.length_s:g} s of sim time")
        return response

    def _bad_input(self, topic: str, value) -> None:
        if topic not in self._bad_input_warned:   # once per topic
            self.get_logger().warning(f"{topic}: ignored the non-finite value {value!r} "
                                      f"(warned once)")
            self._bad_input_warned.add(topic)

    def _clamped(self, topic: str, value: float, applied: float, unit: str) -> None:
        if applied != value and topic + ":clamped" not in self._bad_input_warned:
            self.get_logger().warning(f"{topic}: {value!r} {unit} is beyond what the fin can take; "
                                      f"clamped to {applied:.6g} {unit} (dynamics.input_bounds; "
                                      f"warned once)")
            self._bad_input_warned.add(topic + ":clamped")

    def _on_command(self, msg) -> None:
        if not math.isfinite(msg.data):
            return self._bad_input("pitch_command", msg.data)
        self._clamped("pitch_command", msg.data, self.plant.set_command(msg.data), "rad")
        if self._owed_replies > 0:   # the reply to an earlier sample: held, the wait goes on
            self._owed_replies -= 1
            return
        if self._awaiting_since is not None:
            self._lockstep_wait_s += time.monotonic() - self._awaiting_since
        self._awaiting_since = None

    def _on_disturbance(self, msg) -> None:
        if not math.isfinite(msg.data):
            return self._bad_input("hinge_moment_disturbance", msg.data)
        self._clamped("hinge_moment_disturbance", msg.data, self.plant.set_disturbance(msg.data),
                      "N m")

    # -- lockstep (command_wait_s) -------------------------------------------------------------
    # One reply per published sample, in order (reliable QoS). The reply to the old episode's
    # last sample, in flight at a restart (~/reset, a parameter change), is held as the command
    # but does not end the new episode's first wait; else it did, and the law ran a sample late
    # until a reply came before the next tick. A Float64 reply names no sample, so after a wait
    # that timed out (late_replies) the pairing can lag a sample until the controller catches
    # up (docs/plant.md). Capped: a lost in-flight reply costs at most OWED_MAX waits.
    OWED_MAX = 3

    def _init_lockstep(self) -> None:
        self._late_replies, self._owed_replies, self._lockstep_wait_s = 0, 0, 0.0
        self._awaiting_since = self._waited_since = None
        self._controllers = (0, -math.inf)   # (publishers of pitch_command, wall time counted)

    def _lockstep_sent(self) -> None:
        """A sample went out in lockstep: its reply is awaited from now."""
        self._awaiting_since = self._waited_since = time.monotonic()

    def _lockstep_restart(self) -> None:
        """A new episode: a reply still in flight belongs to the old one."""
        if self._awaiting_since is not None:
            self._owed_replies = min(self._owed_replies + 1, self.OWED_MAX)
        self._awaiting_since = self._waited_since = None

    def _lockstep_hold(self, now: float) -> bool:
        """True while a lockstep reply (command_wait_s) is still awaited: skip this tick."""
        wait = float(self.p["command_wait_s"])
        if self._awaiting_since is None:
            return False
        if now - self._awaiting_since < wait:
            return True
        # timed out: go on with the held command. Not counted as owed: a reply lost before its
        # publisher matched (a controller that starts beside the node) is indistinguishable from
        # a late one, and owing it would make every later sample wait out command_wait_s
        self._late_replies += 1
        if self._late_replies == 1:
            self.get_logger().warning(f"command_wait_s {wait:g}: no pitch_command reply within "
                                      f"{wait:g} s; went on with the held command (warned once)")
        self._lockstep_wait_s += now - self._awaiting_since
        self._awaiting_since = None
        return False

    def _lockstep_controlled(self, now: float) -> bool:
        """Lockstep with a pitch_command publisher on the graph (counted once a second)."""
        if not self.plant.lockstep:
            return False
        count, when = self._controllers
        if now - when > 1.0:   # a graph query, once a second
            count = self.count_publishers(self.resolve_topic_name("pitch_command"))
            self._controllers = (count, now)
            if count == 0:
                self._owed_replies = 0
        return count > 0

    # -- the clock -----------------------------------------------------------------------------
    def _time_mode(self) -> str:
        if self.p["publish_clock"]:
            return "publish_clock"
        return "use_sim_time" if self.get_parameter("use_sim_time").value else "node_clock"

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

    def _switch_time_source(self, use_sim_time: bool) -> None:
        """use_sim_time changed at runtime: the run goes on from its state; the samples not yet
        published are stamped from the new clock's time on."""
        self.sim_time_active = use_sim_time
        self.plant.external = self.plant.pacer.external = use_sim_time
        self._clock_wait_since = self._clock_warned_at = None
        self._clock_last = None
        self.get_logger().info(f"use_sim_time {str(use_sim_time).lower()}: stamps follow "
                               f"{'/clock' if use_sim_time else 'the system clock'} from now on")
        if self.plant.stamps is None:
            return
        self.plant.stamps = None            # re-anchored at the next tick (once there is a clock)
        self.plant.episode_event = "time_source"

    def _watch_clock(self, now: float) -> bool:
        """use_sim_time mid-run: a /clock silent for CLOCK_SILENT_S warns (log, /diagnostics,
        run_events ``clock_silent``) and again every CLOCK_WARN_REPEAT_S; a backward jump
        restarts the episode at the new time (run_events ``clock_jump``), as ROS handles a
        jump back. True when the episode restarted (this tick is done)."""
        t = self.get_clock().now().nanoseconds
        last = getattr(self, "_clock_last", None)
        if last is not None and 0 < t < last:
            self.get_logger().warning(f"/clock jumped back from {last * 1e-9:.6f} s to "
                                      f"{t * 1e-9:.6f} s: the episode restarts at the new time")
            self._clock_last, self._clock_moved, self._clock_silent_at = t, now, None
            self._flush()
            self.last_stamp_ns, self.out.now_ns = -1, None   # the new episode's log times
            self._episode("clock_jump", from_s=last * 1e-9, to_s=t * 1e-9)
            return True
        if t != last:
            self._clock_last, self._clock_moved, self._clock_silent_at = t, now, None
            return False
        silent = now - self._clock_moved
        if silent >= CLOCK_SILENT_S and (self._clock_silent_at is None
                                         or now - self._clock_silent_at >= CLOCK_WARN_REPEAT_S):
            self._clock_silent_at = now
            text = (f"use_sim_time: /clock has not moved for {silent:.1f} s (at "
                    f"{t * 1e-9:.6f} s, {self.count_publishers('/clock')} publisher(s)): the "
                    f"simulation waits for the clock")
            self.get_logger().warning(text)
            from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

            from flutter_sim.ros.status import stamped

            st = DiagnosticStatus(level=DiagnosticStatus.WARN, message=text,
                                  name=f"{self.get_fully_qualified_name()}: clock",
                                  hardware_id="flutter_sim_fin")
            self._send(self.out.diag, stamped(DiagnosticArray(status=[st]), self._now_ns()))
            self._emit_event("clock_silent", silent_s=silent, clock_s=t * 1e-9)
        return False

    def _wait_for_clock(self, now: float) -> None:
        """use_sim_time without /clock: say so, again and again, instead of stalling silently."""
        if self._clock_wait_since is None:
            self._clock_wait_since = now
        waited = now - self._clock_wait_since
        if waited >= 2.0 and (self._clock_warned_at is None
                              or now - self._clock_warned_at >= CLOCK_WARN_REPEAT_S):
            self._clock_warned_at = now
            n = self.count_publishers("/clock")
            self.get_logger().warning(
                f"use_sim_time is true but no /clock message has arrived for {waited:.1f} s "
                f"({n} publisher(s) of /clock): the simulation waits for the clock")

    # -- the graph -----------------------------------------------------------------------------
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

    def _check_graph(self, now: float) -> None:
        """A node of the same name just after start: refuse; another /clock publisher while
        this node publishes /clock: warn."""
        if now - self._t_start < 8.0:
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

    def close(self) -> None:
        """Stop the loop, publish the samples integrated, let reliable subscribers take them,
        then close the bag."""
        if getattr(self, "_thread", None) is not None and self._thread.is_alive():
            self._stop.set()
            self._thread.join(5.0)
        if getattr(self, "_worker", None) is not None:
            self._worker.shutdown(wait=False, cancel_futures=True)
        if getattr(self, "regime_worker", None) is not None:
            self.regime_worker.close()
        if getattr(self, "plant", None) is not None and self.plant.stamps is not None \
                and not self.finished:
            self._publish(self.plant.take(self.plant.published, flush=True))
        if getattr(self, "out", None) is not None:
            self.out.wait_for_acks(2.0)
        if getattr(self, "recorder", None) is not None and not self.recorder.closed:
            self.out.drain()
            self.recorder.close()
            self.get_logger().info(f"bag closed: {self.recorder.bag_dir}")
