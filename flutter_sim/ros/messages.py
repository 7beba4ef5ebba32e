"""ROS 2 message encoding for the node: hand-written CDR for the high-rate topics, message
definitions for the bag schemas.

At 2 kHz the node sends three messages per sample (``root_pitch`` and two ``tip_accel/*``);
rclpy's per-message serialisation then bounds the real-time factor (see
shared/reference/ros2_notes.md). Both high-rate types have a fixed layout once the joint name
and frame id are fixed, so each is encoded once into a preallocated template and a whole block
of samples is filled in with numpy: the same bytes are published and recorded.

CDR here is XCDR1 little endian (encapsulation header ``00 01 00 00``), the format rmw_fastrtps
puts on the wire and rosbag2 stores. Alignment is relative to the first byte after the header.

This module does not import rclpy (the tests compare against rclpy.serialization).
"""

from __future__ import annotations

import functools
import os
import re
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "JOINT_STATE",
    "IMU",
    "CdrTemplate",
    "joint_state_template",
    "imu_template",
    "encode_string_msg",
    "encode_clock",
    "encode_float64_multiarray",
    "FLOAT64_MULTIARRAY",
    "encode_parameter_event",
    "message_definition",
    "split_stamp",
]

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTIARRAY = "std_msgs/msg/Float64MultiArray"
IMU = "sensor_msgs/msg/Imu"

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE encapsulation, no options


class _Writer:
    """Sequential XCDR1 little-endian writer that remembers where each field went."""

    def __init__(self) -> None:
        self.buf = bytearray(_HEADER)
        self.padding: list[int] = []

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        self.padding.extend(range(len(self.buf), len(self.buf) + pad))
        self.buf += b"\x00" * pad

    def int32(self, v: int) -> int:
        self._align(4)
        off = len(self.buf)
        self.buf += struct.pack("<i", v)
        return off

    def uint32(self, v: int) -> int:
        self._align(4)
        off = len(self.buf)
        self.buf += struct.pack("<I", v)
        return off

    def float64(self, v: float) -> int:
        self._align(8)
        off = len(self.buf)
        self.buf += struct.pack("<d", v)
        return off

    def string(self, s: str) -> None:
        raw = s.encode("utf-8") + b"\x00"
        self.uint32(len(raw))
        self.buf += raw

    def header(self, frame_id: str) -> tuple[int, int]:
        sec = self.int32(0)
        nsec = self.uint32(0)
        self.string(frame_id)
        return sec, nsec


@dataclass(frozen=True)
class CdrTemplate:
    """A fixed-layout CDR message: template bytes and the byte offset of each variable field.

    ``fields`` maps a field name to its offset; ``stamp_sec``/``stamp_nanosec`` are the
    header stamp (int32, uint32), every other field is a float64. ``padding`` lists the
    alignment bytes (zero here; other encoders may leave anything there).
    """

    type_name: str
    template: bytes
    fields: dict[str, int]
    padding: tuple[int, ...] = ()

    @property
    def size(self) -> int:
        return len(self.template)

    # cached per template: at factor 1 the node encodes one sample per topic a tick, so the
    # per-call work (building the dtype was a fifth of the encoding), not the per-message
    # work, is what costs
    @functools.cached_property
    def _dtype(self) -> np.dtype:
        """The structured dtype of the variable fields over one message's bytes."""
        names = list(self.fields)
        formats = ["<i4" if n == "stamp_sec" else "<u4" if n == "stamp_nanosec" else "<f8"
                   for n in names]
        return np.dtype({"names": names, "formats": formats,
                         "offsets": list(self.fields.values()), "itemsize": self.size})

    @functools.cached_property
    def _template_row(self) -> np.ndarray:
        """The template's bytes as a read-only uint8 row."""
        row = np.frombuffer(self.template, dtype=np.uint8)
        row.flags.writeable = False
        return row

    def encode_block(self, stamp_ns: np.ndarray, **values: np.ndarray) -> np.ndarray:
        """Encode n messages at once.

        stamp_ns: (n,) int64 header stamps [ns]; values: field name -> (n,) float64 (fields
        not given keep the template's value). Returns an (n, size) uint8 array; row i is the
        complete serialised message i (``row.tobytes()``).
        """
        stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
        n = stamp_ns.shape[0]
        if not values.keys() <= self.fields.keys():
            unknown = set(values) - set(self.fields)
            raise ValueError(f"{self.type_name}: no field {sorted(unknown)[0]!r}")
        raw = np.empty((n, self.size), dtype=np.uint8)
        raw[:] = self._template_row
        rec = raw.view(self._dtype).reshape(n)
        rec["stamp_sec"], rec["stamp_nanosec"] = split_stamp(stamp_ns)
        for name, v in values.items():
            if np.shape(v) != (n,):
                raise ValueError(f"{self.type_name}.{name}: shape {np.shape(v)} != ({n},)")
            rec[name] = v
        return raw

    def encode(self, stamp_ns: int, **values: float) -> bytes:
        """One message (convenience; the node uses encode_block)."""
        block = self.encode_block(np.array([stamp_ns]),
                                  **{k: np.array([v], dtype=float) for k, v in values.items()})
        return block[0].tobytes()


def split_stamp(stamp_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """builtin_interfaces/Time (sec, nanosec) from integer nanoseconds (floor division, so a
    negative time keeps 0 <= nanosec < 1e9 as ROS requires)."""
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    return stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000


def joint_state_template(joint_name: str = "root_pitch", frame_id: str = "") -> CdrTemplate:
    """sensor_msgs/JointState with one joint; fields position, velocity, effort."""
    w = _Writer()
    sec, nsec = w.header(frame_id)
    w.uint32(1)
    w.string(joint_name)
    fields = {"stamp_sec": sec, "stamp_nanosec": nsec}
    for name in ("position", "velocity", "effort"):
        w.uint32(1)
        fields[name] = w.float64(0.0)
    return CdrTemplate(JOINT_STATE, bytes(w.buf), fields, tuple(w.padding))


#: joints of the ``inputs`` topic (sensor_msgs/JointState), one message per sample
INPUT_JOINTS = ("pitch_command", "actuator", "hinge_disturbance", "airspeed", "gust")


def inputs_template(frame_id: str = "") -> CdrTemplate:
    """sensor_msgs/JointState of the inputs applied over a sample, joints INPUT_JOINTS:
    pitch_command position = held command delta_c after the limits [rad]; actuator position =
    actuator position delta [rad]; hinge_disturbance effort = disturbance moment [N m];
    airspeed velocity = airspeed U [m/s]; gust velocity = vertical gust velocity w_g at the gust
    reference point [m/s] (turbulence and 1-cosine gusts). Fields command_rad, actuator_rad,
    disturbance_nm, airspeed_m_s, gust_m_s; the other entries are 0."""
    w = _Writer()
    sec, nsec = w.header(frame_id)
    w.uint32(len(INPUT_JOINTS))
    for name in INPUT_JOINTS:
        w.string(name)
    fields = {"stamp_sec": sec, "stamp_nanosec": nsec}
    slots = {("position", 0): "command_rad", ("position", 1): "actuator_rad",
             ("effort", 2): "disturbance_nm", ("velocity", 3): "airspeed_m_s",
             ("velocity", 4): "gust_m_s"}
    for array in ("position", "velocity", "effort"):
        w.uint32(len(INPUT_JOINTS))
        for i in range(len(INPUT_JOINTS)):
            off = w.float64(0.0)
            if (array, i) in slots:
                fields[slots[(array, i)]] = off
    return CdrTemplate(JOINT_STATE, bytes(w.buf), fields, tuple(w.padding))


def imu_template(frame_id: str, linear_acceleration_variance: float = 0.0,
                 angular_velocity_variance: float = 0.0) -> CdrTemplate:
    """sensor_msgs/Imu without orientation (orientation_covariance[0] = -1, REP 145).

    Variable fields: angular_velocity_{x,y,z} [rad/s], linear_acceleration_{x,y,z} [m/s^2].
    The covariance diagonals carry the given variances (0 = unknown, per the message comment).
    """
    w = _Writer()
    sec, nsec = w.header(frame_id)
    fields = {"stamp_sec": sec, "stamp_nanosec": nsec}
    for _ in range(4):  # orientation x, y, z, w: not provided
        w.float64(0.0)
    for i in range(9):
        w.float64(-1.0 if i == 0 else 0.0)
    for group, var in (("angular_velocity", angular_velocity_variance),
                       ("linear_acceleration", linear_acceleration_variance)):
        for axis in "xyz":
            fields[f"{group}_{axis}"] = w.float64(0.0)
        for i in range(9):
            w.float64(var if i in (0, 4, 8) else 0.0)
    return CdrTemplate(IMU, bytes(w.buf), fields, tuple(w.padding))


def encode_string_msg(text: str) -> bytes:
    """std_msgs/String."""
    w = _Writer()
    w.string(text)
    return bytes(w.buf)


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    w = _Writer()
    sec, nsec = split_stamp(np.array([stamp_ns]))
    w.int32(int(sec[0]))
    w.uint32(int(nsec[0]))
    return bytes(w.buf)


def encode_float64_multiarray(values: np.ndarray, labels: tuple[str, str]) -> bytes:
    """std_msgs/Float64MultiArray of a 2-D array (rows, columns), row-major: dim[0] =
    (labels[0], rows, rows * columns), dim[1] = (labels[1], columns, columns), data_offset 0."""
    values = np.ascontiguousarray(values, dtype="<f8")
    rows, cols = values.shape
    w = _Writer()
    w.uint32(2)
    for label, size, stride in ((labels[0], rows, rows * cols), (labels[1], cols, cols)):
        w.string(label)
        w.uint32(size)
        w.uint32(stride)
    w.uint32(0)                 # data_offset
    w.uint32(values.size)
    if values.size:
        w._align(8)
    return bytes(w.buf) + values.tobytes()


def _parameter_value(w: _Writer, value) -> None:
    """rcl_interfaces/ParameterValue of a bool, int, float or str."""
    kinds = ((bool, 1), (int, 2), (float, 3), (str, 4))
    kind = next((k for t, k in kinds if isinstance(value, t)), None)
    if kind is None:
        raise ValueError(f"parameter value {value!r} is not a bool, int, float or str")
    w.buf += struct.pack("<B", kind)                       # type (uint8)
    w.buf += struct.pack("<B", 1 if kind == 1 and value else 0)   # bool_value
    w._align(8)
    w.buf += struct.pack("<q", int(value) if kind == 2 else 0)    # integer_value
    w.buf += struct.pack("<d", float(value) if kind == 3 else 0.0)  # double_value
    w.string(value if kind == 4 else "")                  # string_value
    for _ in range(5):                                     # the five (empty) array values
        w.uint32(0)


def encode_parameter_event(stamp_ns: int, node: str, changed: dict) -> bytes:
    """rcl_interfaces/ParameterEvent with ``changed_parameters`` {name: value} (bool, int,
    float or str). Hand-encoded because rclpy's serialisation of this type carries 8 trailing
    bytes that strict CDR readers (rosbags) refuse."""
    w = _Writer()
    sec, nsec = split_stamp(np.array([stamp_ns]))
    w.int32(int(sec[0]))
    w.uint32(int(nsec[0]))
    w.string(node)
    w.uint32(0)                       # new_parameters
    w.uint32(len(changed))            # changed_parameters
    for name, value in changed.items():
        w.string(name)
        _parameter_value(w, value)
    w.uint32(0)                       # deleted_parameters
    return bytes(w.buf)


# --- message definitions (ros2msg text, as rosbag2 stores it in MCAP schemas) ---------------

_BUILTINS = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}
_SEPARATOR = "=" * 80


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


def _msg_text(pkg: str, name: str) -> str:
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise ValueError(f"message definition {pkg}/msg/{name} not found under AMENT_PREFIX_PATH "
                     f"or {sys.prefix}/share")


def _dependencies(pkg: str, text: str) -> list[tuple[str, str]]:
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        if "=" in line[len(token):]:
            continue  # a constant: its type is a builtin
        base = re.sub(r"\[.*\]$", "", token)
        base = re.sub(r"<=\d+$", "", base)
        if base in _BUILTINS:
            continue
        if "/" in base:
            parts = base.split("/")
            deps.append((parts[0], parts[-1]))
        elif base == "Header":
            deps.append(("std_msgs", "Header"))
        else:
            deps.append((pkg, base))
    return deps


def message_definition(type_name: str) -> str:
    """The full ros2msg definition of ``pkg/msg/Name``: its .msg text followed by every type it
    uses, each after a line of 80 '=' and ``MSG: pkg/Name`` (rosbag2's MCAP schema format)."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"type name {type_name!r} is not of the form pkg/msg/Name")
    pkg, name = parts[0], parts[2]
    top = _msg_text(pkg, name)
    out = [top.rstrip("\n") + "\n"]
    seen = {(pkg, name)}
    stack = list(reversed(_dependencies(pkg, top)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_text(*dep)
        out.append(f"{_SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{text.rstrip(chr(10))}\n")
        stack.extend(reversed(_dependencies(dep[0], text)))
    return "".join(out)


DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
STRING = "std_msgs/msg/String"


def encode_diagnostic_array(stamp_ns: int, statuses: list) -> bytes:
    """diagnostic_msgs/DiagnosticArray (header frame_id ''), statuses: (level 0-3, name,
    message, hardware_id, [(key, value str), ...]) each; for writers without rclpy (the
    offline test-card bag)."""
    w = _Writer()
    sec, nsec = split_stamp(np.array([stamp_ns]))
    w.int32(int(sec[0]))
    w.uint32(int(nsec[0]))
    w.string("")
    w.uint32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        w.buf += struct.pack("<B", int(level))
        w.string(name)
        w.string(message)
        w.string(hardware_id)
        w.uint32(len(values))
        for k, v in values:
            w.string(str(k))
            w.string(str(v))
    return bytes(w.buf)
