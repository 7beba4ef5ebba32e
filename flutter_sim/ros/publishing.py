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

from flutter_sim.dynamics.decimation import Decimator, design_antialias
from flutter_sim.ros import messages as m

__all__ = ["Streams", "SENSOR_DEPTH", "BLOCK_DEPTH", "BLOCK_S", "sensor_qos", "block_qos",
           "latched_qos", "events_qos", "PASSBAND_FRACTION", "INPUT_COLUMNS"]

#: writer history of the decimated sample topics (0.5 s at 400 Hz)
SENSOR_DEPTH = 200
#: sim time per sample_block message [s], and the writer history of that topic (10 s)
BLOCK_S = 0.05
BLOCK_DEPTH = 200
EVENTS_DEPTH = 20
#: sample_block columns after the sensor channels: the inputs applied over each sample
#: (held command after the limits [rad], actuator position [rad], hinge disturbance [N m],
#: airspeed [m/s]), as on the ``inputs`` topic
INPUT_COLUMNS = ("inputs.command_rad", "inputs.actuator_rad", "inputs.disturbance_nm",
                 "inputs.airspeed_m_s", "inputs.gust_m_s")
#: anti-aliasing passband edge as a fraction of the publish rate (140 Hz at 400 Hz: the
#: flutter mode, 114 Hz, and the second mode, 132 Hz in vacuo, pass; stopband from 260 Hz)
PASSBAND_FRACTION = 0.35


def sensor_qos() -> QoSProfile:
    # reliable, so reliable readers (ros2 topic echo) get a sample re-sent after a lost
    # packet, and best-effort readers (sensor-data QoS) are compatible too; transient local
    # with a short history, so volatile and transient-local readers both match
    return QoSProfile(depth=SENSOR_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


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
    publish_clock: also ``/clock``; fs: integration sample rate [Hz]; publish_rate_hz: rate
    of root_pitch and tip_accel/* (divides fs). ``recorder`` (a BagRecorder or None) receives
    every published message, with the same bytes.
    """

    def __init__(self, node, sensor_names: list[str], publish_clock: bool,
                 noise_std: float = 0.0, fs: int = 2000, publish_rate_hz: int = 500) -> None:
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
        #: the node clock's time of the last publish_due: the stamp of the last sample due;
        #: log time of sample_block and of the low-rate messages, so the bag stays in
        #: log-time order (readers of a crash-cut MCAP need it)
        self.now_ns: int | None = None
        self.channels = ["root_pitch.position", "root_pitch.velocity", "root_pitch.effort"]
        for s in self.sensor_names:
            self.channels += [f"tip_accel/{s}.linear_acceleration.z",
                              f"tip_accel/{s}.angular_velocity.x",
                              f"tip_accel/{s}.angular_velocity.y"]
        self.block_labels = ("sample", ",".join(["stamp_sec", "stamp_nanosec", "sim_time_s",
                                                 *self.channels, *INPUT_COLUMNS]))
        self.configure(fs, publish_rate_hz, noise_std)

    def configure(self, fs: int, publish_rate_hz: int, noise_std: float) -> None:
        """Rates and noise of the next episode (call new_episode after)."""
        self.fs = int(fs)
        self.decimation = self.fs // int(publish_rate_hz)
        self.filter = design_antialias(self.fs, self.decimation,
                                       PASSBAND_FRACTION * self.fs / self.decimation)
        self.block_len = max(1, int(round(BLOCK_S * self.fs)))
        self.make_templates(noise_std)
        self.new_episode()

    def new_episode(self) -> None:
        """Forget the samples of the previous episode (a new run starts at index 0)."""
        self.decimator = Decimator(self.filter, len(self.channels))
        self.raw = np.zeros((0, len(self.channels) + len(INPUT_COLUMNS)))
        self.raw_first = 0        # episode index of raw[0]
        # stamps of raw rows fixed when they became due (a re-stamp later applies only to
        # samples not yet sent: a sample keeps one stamp on every topic)
        self.raw_stamps = np.zeros(0, dtype=np.int64)
        self.out_rows = np.zeros((0, len(self.channels) + len(INPUT_COLUMNS)))
        self.in_hist = np.zeros((0, len(INPUT_COLUMNS)))   # inputs of rows from in_first on
        self.in_first = 0
        self.out_index = np.zeros(0, dtype=np.int64)
        self.last_stamp_ns: int | None = None   # the newest root_pitch stamp published

    @property
    def filter_delay_samples(self) -> int:
        """Integrated samples needed beyond an output's index before it can be computed."""
        return self.filter.delay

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

        sensor = [qos_profile_dict(depth=SENSOR_DEPTH, transient_local=True)]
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

    def topic_names(self) -> dict:
        """Resolved names, for the bag's ``flutter_sim.node`` metadata."""
        return {"root_pitch": self.pitch.topic_name, "sample_block": self.block.topic_name,
                "sample_block_columns": self.block_labels[1], "regime": self.regime.topic_name,
                "run_events": self.events.topic_name, "inputs": self.inputs.topic_name,
                "ground_truth": self.truth.topic_name,
                "tip_accel": {s: p.topic_name for s, p in self.imu.items()}}

    def push(self, rows: np.ndarray) -> None:
        """The next integrated samples of the episode, (n, columns): the sensor ``channels``
        (with sensor noise), then ``INPUT_COLUMNS`` (as applied). All are queued for
        sample_block; the channels run through the decimator, and each output sample takes
        the inputs applied at its own sample (exact values, not filtered) for ``inputs``."""
        rows = np.asarray(rows, dtype=float)
        nc = len(self.channels)
        self.raw = np.concatenate([self.raw, rows])
        self.in_hist = np.concatenate([self.in_hist, rows[:, nc:]])
        out, idx = self.decimator.push(rows[:, :nc])
        if idx.size:
            out = np.hstack([out, self.in_hist[idx - self.in_first]])
            self.out_rows = np.concatenate([self.out_rows, out])
            self.out_index = np.concatenate([self.out_index, idx])
        keep = max(self.decimator.next_out - self.in_first, 0)   # rows of later outputs
        self.in_hist = self.in_hist[keep:]
        self.in_first += keep

    def publish_due(self, due: int, stamps, flush: bool = False,
                    max_outputs: int | None = None) -> int:
        """Publish the queued output samples with index < due (a tick's worth: evenly
        paced), at most ``max_outputs`` of them (after a stall the backlog leaves at a
        bounded pace, never in a burst), and the full-rate blocks complete below the samples
        sent (all of them when ``flush``). stamps: the episode's StampBase. Returns the index
        below which every sample is now sent (<= due)."""
        n = int(np.searchsorted(self.out_index, due, side="left"))
        if max_outputs is not None and not flush and n > max_outputs:
            n = max_outputs
            due = int(self.out_index[n - 1]) + 1
        if n:
            self._publish_outputs(self.out_rows[:n], stamps.stamp(self.out_index[:n]))
            self.out_rows, self.out_index = self.out_rows[n:], self.out_index[n:]
        if due > 0:
            t = stamps.stamp(due - 1)
            self.now_ns = t if self.now_ns is None else max(self.now_ns, t)
        fixed = self.raw_first + self.raw_stamps.size
        upto = min(due, self.raw_first + self.raw.shape[0])
        if upto > fixed:
            self.raw_stamps = np.concatenate(
                [self.raw_stamps, stamps.stamp(np.arange(fixed, upto, dtype=np.int64))])
        while True:
            avail = min(due, self.raw_first + self.raw.shape[0]) - self.raw_first
            if avail <= 0 or (avail < self.block_len and not flush):
                break
            k = min(avail, self.block_len)
            self._publish_raw(self.raw[:k], self.raw_first, self.raw_stamps[:k])
            self.raw = self.raw[k:]
            self.raw_stamps = self.raw_stamps[k:]
            self.raw_first += k
        return due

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
        for i in range(k):  # sample by sample, so subscribers see time order across topics
            for pub, d, size in zip(pubs, data, sizes):
                pub.publish(d[i * size:(i + 1) * size])
        if self.recorder is not None:
            self.recorder.write_interleaved([p.topic_name for p in pubs], stamp_ns,
                                            [enc[p] for p in pubs])
        self.last_stamp_ns = int(stamp_ns[-1])

    def _publish_raw(self, rows: np.ndarray, first: int, st: np.ndarray) -> None:
        """One sample_block message (rows from index ``first``, stamps ``st``), logged at the
        node clock's time (now_ns)."""
        idx = first + np.arange(rows.shape[0], dtype=np.int64)
        sec, nsec = m.split_stamp(st)
        table = np.column_stack([sec.astype(float), nsec.astype(float), idx / self.fs, rows])
        data = m.encode_float64_multiarray(table, self.block_labels)
        self.block.publish(data)
        if self.recorder is not None:
            self.recorder.write(self.block.topic_name, max(int(st[-1]), self.now_ns), data)

    def publish_clock(self, stamp_ns: int) -> None:
        if self.clock is None:
            return
        clk = m.encode_clock(stamp_ns)
        self.clock.publish(clk)
        if self.recorder is not None:
            self.recorder.write("/clock", stamp_ns, clk)

    def send(self, pub, msg, stamp_ns: int) -> None:
        """Publish a low-rate message and record the same bytes at ``stamp_ns``."""
        data = serialize_message(msg)
        pub.publish(data)
        if self.recorder is not None:
            self.recorder.write(pub.topic_name, stamp_ns, data)

    def record_parameter_event(self, stamp_ns: int, node_name: str, changed: dict) -> None:
        if self.recorder is not None:
            self.recorder.write("/parameter_events", stamp_ns,
                                m.encode_parameter_event(stamp_ns, node_name, changed))

    def wait_for_acks(self, timeout_s: float) -> None:
        """Let reliable subscribers take the last samples (at close)."""
        from rclpy.duration import Duration

        for pub in [*self.sample_publishers, self.block, self.regime, self.diag]:
            if pub.get_subscription_count() > 0:
                pub.wait_for_all_acked(Duration(seconds=timeout_s))
