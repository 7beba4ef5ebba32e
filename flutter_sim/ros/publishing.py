"""The sim node's publishers: topics, their QoS, message templates, and the same bytes for the
wire and the bag.

Two streams of the same samples:

* ``root_pitch`` and ``tip_accel/<sensor>`` at ``publish_rate_hz`` (400 Hz by default): the
  integrated samples through an anti-aliasing FIR and decimated
  (:mod:`flutter_sim.dynamics.decimation`), one message per topic per output sample, published when its
  stamp is due, so they leave evenly paced (a tick per output sample). This is the stream
  that standard tools (``ros2 topic echo``, Foxglove, PlotJuggler, a plain ``rclpy.spin``
  monitor) take whole.
* ``sample_block`` (std_msgs/Float64MultiArray): every integrated sample, unfiltered, in
  blocks of ``BLOCK_S`` of sim time, reliable with a deep history: for the bag and full-rate
  consumers. dim[0] is ``sample`` (rows), dim[1] lists the column names separated by commas:
  ``stamp_sec,stamp_nanosec,sim_time_s,root_pitch.position,...`` (the stamp of each sample in
  ROS time, exact in float64; sim_time_s since the episode start), then the inputs applied
  over each sample (``INPUT_COLUMNS``).
* ``inputs`` (sensor_msgs/JointState): beside each root_pitch message, with its stamp, the
  inputs applied at that sample (exact, not filtered). Every sample on its own topic would
  cost more than the rest of the publishing (4-5x less sustainable factor).

Every message is encoded once (CDR templates of :mod:`flutter_sim.ros.messages`), published as
pre-serialised bytes, and the same bytes are recorded. Low-rate topics (regime, run_events,
/diagnostics) go through :meth:`Streams.send`.
"""

from __future__ import annotations

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String

from flutter_sim.plant.outputs import BLOCK_S, INPUT_COLUMNS, PASSBAND_FRACTION, sensor_channels
from flutter_sim.ros import messages as m

__all__ = ["Streams", "SENSOR_DEPTH", "BLOCK_DEPTH", "BLOCK_S", "sensor_qos", "block_qos",
           "latched_qos", "events_qos", "PASSBAND_FRACTION", "INPUT_COLUMNS"]

#: output samples gathered before one recorder call (Streams.drain): at factor 1 a tick has
#: one, and the recorder's per-call work (some 20 numpy operations a topic) was 13 % of the
#: loop; 32 samples is 80 ms at 400 Hz, inside the 1 s a SIGKILL may lose anyway
RECORD_BATCH = 32
#: writer history of the decimated sample topics (0.5 s at 400 Hz)
SENSOR_DEPTH = 200
#: writer history of sample_block (10 s of BLOCK_S chunks)
BLOCK_DEPTH = 200
EVENTS_DEPTH = 20

def sensor_qos() -> QoSProfile:
    # REP 2003 for sensor streams: the system-default profile, reliable + volatile, so that
    # reliable readers (ros2 topic echo) get a lost packet re-sent and best-effort readers
    # (sensor-data QoS) match too; volatile, so a late reader (``ros2 topic echo --once``,
    # depth 10) is not handed a burst of old samples. The depth is the writer's resend
    # history: 0.5 s at 400 Hz.
    return QoSProfile(depth=SENSOR_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def block_qos() -> QoSProfile:
    # every integrated sample: reliable, and 10 s of history, so a full-rate consumer that
    # stalls for a moment gets the blocks re-sent rather than lost
    return QoSProfile(depth=BLOCK_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


def latched_qos(depth: int = 1) -> QoSProfile:
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


def events_qos() -> QoSProfile:
    return QoSProfile(depth=EVENTS_DEPTH, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Streams:
    """The node's publishers and encoders.

    node: the rclpy node; sensor_names: the tip sensors (one ``tip_accel/<name>`` each);
    publish_clock: also ``/clock``; :meth:`configure` takes each episode's rates and filter.
    ``recorder`` (a BagRecorder or None) receives every published message, with the same
    bytes.
    """

    def __init__(self, node, sensor_names: list[str], publish_clock: bool) -> None:
        self.node = node
        self.sensor_names = list(sensor_names)
        self.pitch = node.create_publisher(JointState, "root_pitch", sensor_qos())
        self.imu = {s: node.create_publisher(Imu, f"tip_accel/{s}", sensor_qos())
                    for s in self.sensor_names}
        self.block = node.create_publisher(Float64MultiArray, "sample_block", block_qos())
        self.regime = node.create_publisher(String, "regime", latched_qos())
        self.events = node.create_publisher(String, "run_events", events_qos())
        self.diag = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.clock = node.create_publisher(Clock, "/clock", 10) if publish_clock else None
        # inputs applied per sample (command, actuator, disturbance, airspeed) and the linear
        # ground truth at the current condition (latched)
        self.inputs = node.create_publisher(JointState, "inputs", sensor_qos())
        self.truth = node.create_publisher(DiagnosticArray, "ground_truth", latched_qos())
        self.recorder = None
        self._pending: list = []   # output samples not yet handed to the recorder (drain)
        #: the node clock's time of the last publish_due: the stamp of the last sample due;
        #: log time of sample_block and of the low-rate messages, so the bag stays in
        #: log-time order (readers of a crash-cut MCAP need it)
        self.now_ns: int | None = None
        self.channels = sensor_channels(self.sensor_names)
        self.block_labels = ("sample", ",".join(["stamp_sec", "stamp_nanosec", "sim_time_s",
                                                 *self.channels, *INPUT_COLUMNS]))

    def configure(self, queue, noise_std: float) -> None:
        """The next episode's output queue (rates and filter, flutter_sim.plant.outputs) and
        sensor noise."""
        self.fs = queue.fs
        self.decimation = queue.decimation
        self.filter = queue.filter
        self.make_templates(noise_std)
        self.last_stamp_ns: int | None = None   # the newest root_pitch stamp published

    def make_templates(self, noise_std: float) -> None:
        """CDR templates of the sample topics; the covariance diagonals carry the variance of
        the noise after the anti-aliasing filter."""
        var = (float(noise_std) * self.filter.noise_gain) ** 2
        self.tpl_pitch = m.joint_state_template("root_pitch")
        self.tpl_imu = {s: m.imu_template(s, var, var) for s in self.sensor_names}
        self.tpl_inputs = m.inputs_template()

    @property
    def sample_publishers(self) -> list:
        return [self.pitch, *self.imu.values()]

    def add_bag_topics(self, recorder) -> None:
        """Declare every topic on ``recorder`` with the QoS its publisher offers; from then on
        everything published is recorded."""
        from flutter_sim.bag.recorder import qos_profile_dict

        sensor = [qos_profile_dict(depth=SENSOR_DEPTH, transient_local=False)]
        recorder.add_topic(self.pitch.topic_name, m.JOINT_STATE,
                           m.message_definition(m.JOINT_STATE), sensor)
        for pub in self.imu.values():
            recorder.add_topic(pub.topic_name, m.IMU, m.message_definition(m.IMU), sensor)
        recorder.add_topic(self.block.topic_name, m.FLOAT64_MULTIARRAY,
                           m.message_definition(m.FLOAT64_MULTIARRAY),
                           [qos_profile_dict(depth=BLOCK_DEPTH, transient_local=True)])
        string = "std_msgs/msg/String"
        recorder.add_topic(self.regime.topic_name, string, m.message_definition(string),
                           [qos_profile_dict(depth=1, transient_local=True)])
        recorder.add_topic(self.events.topic_name, string, m.message_definition(string),
                           [qos_profile_dict(depth=EVENTS_DEPTH, transient_local=True)])
        diag = "diagnostic_msgs/msg/DiagnosticArray"
        recorder.add_topic("/diagnostics", diag, m.message_definition(diag))
        recorder.add_topic(self.inputs.topic_name, m.JOINT_STATE,
                           m.message_definition(m.JOINT_STATE), sensor)
        recorder.add_topic(self.truth.topic_name, diag, m.message_definition(diag),
                           [qos_profile_dict(depth=1, transient_local=True)])
        events = "rcl_interfaces/msg/ParameterEvent"
        recorder.add_topic("/parameter_events", events, m.message_definition(events),
                           [qos_profile_dict(depth=1000)])
        if self.clock is not None:
            clock = "rosgraph_msgs/msg/Clock"
            recorder.add_topic("/clock", clock, m.message_definition(clock))
        self.recorder = recorder
        # the sample topics in the order _publish_outputs encodes them
        self._output_topics = [p.topic_name for p in (self.pitch, *self.imu.values(), self.inputs)]

    def topic_names(self) -> dict:
        """Resolved names, for the bag's ``flutter_sim.node`` metadata."""
        return {"root_pitch": self.pitch.topic_name, "sample_block": self.block.topic_name,
                "sample_block_columns": self.block_labels[1], "regime": self.regime.topic_name,
                "run_events": self.events.topic_name, "inputs": self.inputs.topic_name,
                "ground_truth": self.truth.topic_name,
                "tip_accel": {s: p.topic_name for s, p in self.imu.items()}}

    def publish(self, due) -> None:
        """What the plant made due (flutter_sim.plant.outputs.Due): the output samples, one
        message per topic per sample, then the full-rate chunks; ``now_ns`` follows it."""
        if due.now_ns is not None:
            self.now_ns = due.now_ns if self.now_ns is None else max(self.now_ns, due.now_ns)
        if due.outputs.shape[0]:
            self._publish_outputs(due.outputs, due.output_stamps_ns)
        for rows, first, st in due.blocks:
            self._publish_raw(rows, first, st)

    def _publish_outputs(self, rows: np.ndarray, stamp_ns: np.ndarray) -> None:
        """Output samples: the decimated channels and the inputs at the same samples, one
        message per topic per sample, with the same stamps."""
        k = rows.shape[0]
        enc = {self.pitch: self.tpl_pitch.encode_block(
            stamp_ns, position=rows[:, 0], velocity=rows[:, 1], effort=rows[:, 2])}
        for j, (s, pub) in enumerate(self.imu.items()):
            c = 3 + 3 * j
            enc[pub] = self.tpl_imu[s].encode_block(
                stamp_ns, linear_acceleration_z=rows[:, c], angular_velocity_x=rows[:, c + 1],
                angular_velocity_y=rows[:, c + 2])
        c = len(self.channels)
        enc[self.inputs] = self.tpl_inputs.encode_block(    # as applied: no noise, no filter
            stamp_ns, command_rad=rows[:, c], actuator_rad=rows[:, c + 1],
            disturbance_nm=rows[:, c + 2], airspeed_m_s=rows[:, c + 3], gust_m_s=rows[:, c + 4])
        pubs = list(enc)
        data = [enc[p].tobytes() for p in pubs]
        sizes = [enc[p].shape[1] for p in pubs]
        # rclpy's Publisher.publish enters the handle (its guard against destruction) and
        # checks the type per message: done once per call here, the C publisher's publish_raw
        # per message (half the cost per message; 12 % of the loop flat out)
        handles = [p.handle for p in pubs]
        for h in handles:
            h.__enter__()
        try:
            sends = [h.publish_raw for h in handles]
            for i in range(k):  # sample by sample, so subscribers see time order across topics
                for send, d, size in zip(sends, data, sizes):
                    send(d[i * size:(i + 1) * size])
        finally:
            for h in reversed(handles):
                h.__exit__(None, None, None)
        if self.recorder is not None:
            if self._pending and stamp_ns[0] < self._pending[-1][0][-1]:
                # the stamp base jumped back (use_sim_time switched on at runtime): one
                # recorder call takes non-decreasing log times only
                self.drain()
            self._pending.append((stamp_ns, [enc[p] for p in pubs]))
            if self._pending_n >= RECORD_BATCH:
                self.drain()
        self.last_stamp_ns = int(stamp_ns[-1])

    @property
    def _pending_n(self) -> int:
        """Output samples gathered, not yet handed to the recorder."""
        return sum(st.size for st, _ in self._pending)

    def flush_if_due(self) -> None:
        """The recorder's periodic flush (flush_period_s of wall), with the gathered samples."""
        if self.recorder is not None and self.recorder.flush_due():
            self.drain()
            self.recorder.flush()

    def drain(self) -> None:
        """Hand the output samples gathered since the last call to the recorder, in one call.
        Called before any other message is recorded (the file stays in log-time order), at
        RECORD_BATCH samples, and before the recorder flushes or closes."""
        parts, self._pending = self._pending, []
        if not parts or self.recorder is None:
            return
        stamps = np.concatenate([st for st, _ in parts])
        rows = [np.concatenate([r[j] for _, r in parts]) for j in range(len(parts[0][1]))]
        self.recorder.write_interleaved(self._output_topics, stamps, rows)

    def _publish_raw(self, rows: np.ndarray, first: int, st: np.ndarray) -> None:
        """One sample_block message (rows from index ``first``, stamps ``st``), logged at the
        node clock's time (now_ns)."""
        idx = first + np.arange(rows.shape[0], dtype=np.int64)
        sec, nsec = m.split_stamp(st)
        table = np.column_stack([sec.astype(float), nsec.astype(float), idx / self.fs, rows])
        data = m.encode_float64_multiarray(table, self.block_labels)
        self.block.publish(data)
        if self.recorder is not None:
            self.drain()
            self.recorder.write(self.block.topic_name, max(int(st[-1]), self.now_ns), data)

    def publish_clock(self, stamp_ns: int) -> None:
        if self.clock is None:
            return
        clk = m.encode_clock(stamp_ns)
        self.clock.publish(clk)
        if self.recorder is not None:
            self.drain()
            self.recorder.write("/clock", stamp_ns, clk)

    def send(self, pub, msg, stamp_ns: int) -> None:
        """Publish a low-rate message and record the same bytes at ``stamp_ns``."""
        data = serialize_message(msg)
        pub.publish(data)
        if self.recorder is not None:
            self.drain()
            self.recorder.write(pub.topic_name, stamp_ns, data)

    def record_parameter_event(self, stamp_ns: int, node_name: str, changed: dict) -> None:
        if self.recorder is not None:
            self.drain()
            self.recorder.write("/parameter_events", stamp_ns,
                                m.encode_parameter_event(stamp_ns, node_name, changed))

    def wait_for_acks(self, timeout_s: float) -> None:
        """Let reliable subscribers take the last samples (at close)."""
        from rclpy.duration import Duration

        for pub in [*self.sample_publishers, self.block, self.regime, self.diag]:
            if pub.get_subscription_count() > 0:
                pub.wait_for_all_acked(Duration(seconds=timeout_s))
