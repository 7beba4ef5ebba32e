"""rosbag2 bag writer: a bag directory with ``metadata.yaml`` and one MCAP file (no rosbag2,
no rclpy).

The MCAP file (https://mcap.dev/spec) uses the ``ros2`` profile: ros2msg schemas holding the
full message definitions, CDR message encoding, zstd- or lz4-compressed chunks, message
indexes, and a summary (schemas, channels with ``topic_type_hash``, statistics, chunk and
metadata indexes) behind the data.

Crash safety: every flush writes the new chunk (or metadata record) together with a complete
provisional tail -- DataEnd, the summary of everything flushed so far, the summary offsets and
the footer -- in ONE ``os.pwrite`` at the end of the data; the next flush overwrites that tail.
So the file on disk is at every instant an indexed MCAP, which indexed readers (Foxglove's
``McapIndexedReader``, ``mcap``'s seeking reader) and linear readers (rosbags) open, holding
everything up to the last flush. Chunks are flushed at least every ``flush_period_s``
(default 1 s of wall time); ``metadata.yaml`` is rewritten atomically right after each
flush, so after SIGKILL it matches the file or lags it by that one flush. The tail grows with
the chunk count (about 130 bytes per chunk), is held in memory and rewritten at every flush:
the period sets the memory growth of a long recording (the chunk indexes and the tail, about
2 x 130 B per flush: 0.25 s made 4 MB/h of RSS in a 1-h soak, 1 s makes about 1 MB/h) against
what SIGKILL can lose (the last period; SIGINT and SIGTERM lose nothing).

A failing write (a full disk: ENOSPC, a file size limit, an I/O error) puts the previous tail
back and stops the recorder: the file stays the valid MCAP of the last complete flush, no
repair needed. With ``on_error`` the recorder calls it once with a :class:`BagWriteError` and
drops every later write; without, the error is raised.
"""

from __future__ import annotations

import errno
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import yaml

from flutter_sim.bag.type_hash import type_description_hash

__all__ = ["BagRecorder", "BagWriteError", "qos_profile_dict", "dump_yaml", "summary_tail",
           "statistics_record", "MCAP_MAGIC"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_CHUNK_INDEX, _OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
_OP_METADATA, _OP_METADATA_INDEX, _OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F

_INFINITE = {"sec": 9223372036, "nsec": 854775807}


class BagWriteError(OSError):
    """Writing the bag failed (disk full, I/O error); the message names the file and the
    cause, ``errno`` is the OS error's, ``path`` the MCAP file."""

    path: str = ""


class _NoAliasDumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):
    """Safe YAML without anchors and aliases (rosbag2's writer never emits them)."""

    def ignore_aliases(self, data) -> bool:
        return True


_SENTINEL = 8_765_432_100_000_000_000   # 19 digits: no real count, time or hash digit run


def dump_yaml(data) -> str:
    """YAML text of ``data`` as rosbag2 writes it: block style, key order kept, no anchors."""
    return yaml.dump(data, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=False)


def qos_profile_dict(*, depth: int = 10, reliable: bool = True,
                     transient_local: bool = False) -> dict:
    """One entry of rosbag2's ``offered_qos_profiles`` (Jazzy spelling)."""
    return {
        "history": "keep_last", "depth": depth,
        "reliability": "reliable" if reliable else "best_effort",
        "durability": "transient_local" if transient_local else "volatile",
        "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False,
    }


def _str(s: str) -> bytes:
    raw = s.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def _map(m: Mapping[str, str]) -> bytes:
    body = b"".join(_str(str(k)) + _str(str(v)) for k, v in m.items())
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def summary_tail(data_end_pos: int, schemas: list[bytes], channels: list[bytes],
                 statistics: bytes, chunk_indexes: list[bytes],
                 metadata_indexes: list[bytes]) -> bytes:
    """DataEnd + summary (schema, channel, statistics, chunk index and metadata index records,
    each group located by a SummaryOffset) + footer (with the summary CRC) + magic, for a
    data section that ends at byte ``data_end_pos``."""
    data_end = _record(_OP_DATA_END, struct.pack("<I", 0))
    summary_start = data_end_pos + len(data_end)
    groups = [(_OP_SCHEMA, b"".join(schemas)), (_OP_CHANNEL, b"".join(channels)),
              (_OP_STATISTICS, statistics), (_OP_CHUNK_INDEX, b"".join(chunk_indexes)),
              (_OP_METADATA_INDEX, b"".join(metadata_indexes))]
    parts, offsets, pos = [], [], summary_start
    for op, blob in groups:
        if not blob:
            continue
        offsets.append(_record(_OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, pos, len(blob))))
        parts.append(blob)
        pos += len(blob)
    footer = struct.pack("<BQQQ", _OP_FOOTER, 20, summary_start, pos)
    # the summary CRC covers summary + offsets + the footer up to the CRC field (one join:
    # the tail grows with the chunk count, and is rebuilt at every flush)
    body = b"".join(parts + offsets + [footer])
    return b"".join([data_end, body, struct.pack("<I", zlib.crc32(body)), MCAP_MAGIC])


_LIBC = None
#: wall seconds between two malloc_trim calls of a recorder (see _fixed_mmap_threshold)
TRIM_PERIOD_S = 30.0


def _libc():
    """glibc through ctypes, or None (another C library, or none found)."""
    global _LIBC
    if _LIBC is None:
        import ctypes
        import ctypes.util

        name = ctypes.util.find_library("c")
        try:
            lib = ctypes.CDLL(name) if name else None
            if lib is not None:
                lib.mallopt.argtypes, lib.mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
                lib.malloc_trim.argtypes, lib.malloc_trim.restype = [ctypes.c_size_t], ctypes.c_int
        except (OSError, AttributeError):
            lib = None
        _LIBC = lib if lib is not None else False
    return _LIBC or None


def _trim() -> None:
    """Give the heap's free pages back to the system (glibc malloc_trim)."""
    lib = _libc()
    if lib is not None:
        lib.malloc_trim(0)


def _fixed_mmap_threshold(threshold: int = 1 << 17) -> None:
    """Fix glibc's mmap threshold (M_MMAP_THRESHOLD, 128 KiB; fixing it turns off the
    dynamic adjustment). Why: the recorder allocates and frees large buffers of growing size
    at every flush (chunks, and the summary tail, which grows with the chunk count). With the
    dynamic threshold glibc raises the threshold after the first such free, serves the later
    ones from the heap, and the heap fragments: the node's RSS grew ~20 MB/h on a recording
    run and stayed flat without recording or with this threshold fixed (bench/bench_soak.py,
    docs/hardening.md). Process-wide and harmless elsewhere (large blocks come from mmap and go
    back to the system on free); a no-op off glibc. The free pages the heap already holds
    (fragmented before the recorder started) go back with ``_trim`` every TRIM_PERIOD_S."""
    lib = _libc()
    if lib is not None:
        M_MMAP_THRESHOLD = -3
        lib.mallopt(M_MMAP_THRESHOLD, int(threshold))


def statistics_record(channel_counts: Mapping[int, int], n_schemas: int, n_chunks: int,
                      n_metadata: int, start_ns: int | None, end_ns: int) -> bytes:
    """An MCAP Statistics record (no attachments)."""
    per_channel = b"".join(struct.pack("<HQ", cid, n) for cid, n in channel_counts.items())
    total = sum(channel_counts.values())
    return _record(_OP_STATISTICS, struct.pack(
        "<QHIIIIQQ", total, n_schemas, len(channel_counts), 0, n_metadata, n_chunks,
        (start_ns or 0) if total else 0, end_ns if total else 0)
        + struct.pack("<I", len(per_channel)) + per_channel)


# one message record header: opcode, length, channel id, sequence, log time, publish time
_MSG_HEAD = np.dtype({"names": ["op", "len", "channel", "seq", "log", "pub"],
                      "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"],
                      "offsets": [0, 1, 9, 11, 15, 23], "itemsize": 31})


@dataclass
class _Topic:
    channel_id: int
    name: str
    type_name: str
    qos: list
    type_hash: str = ""
    count: int = 0       # written or buffered
    flushed: int = 0     # in the file
    sequence: int = 0


@dataclass
class _ChunkState:
    parts: list = field(default_factory=list)
    size: int = 0
    start: int = 2**64 - 1
    end: int = 0
    index: dict = field(default_factory=dict)  # channel -> list of (times, offsets) arrays
    counts: dict = field(default_factory=dict)  # topic name -> messages in this chunk


class BagRecorder:
    """Write one rosbag2 bag directory ``bag_dir`` (created; must not exist or be empty).

    Usage: ``add_topic`` for each topic, ``write``/``write_block`` messages (log times in ns,
    non-decreasing per topic), ``add_metadata`` for MCAP metadata records, ``close()``.
    Times are the node's sim time [ns]. ``on_error(BagWriteError)``: called once when a write
    fails (the recorder then stops; see the module docstring); None: the error is raised.
    """

    def __init__(self, bag_dir: str | Path, *, compression: str = "zstd",
                 flush_period_s: float = 1.0, chunk_bytes: int = 1 << 20,
                 custom_data: Mapping[str, str] | None = None, ros_distro: str = "jazzy",
                 library: str = "flutter_sim",
                 on_error: Callable[[BagWriteError], None] | None = None) -> None:
        if compression not in ("zstd", "lz4", ""):
            raise ValueError(f"compression {compression!r} is not zstd, lz4 or ''")
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s {flush_period_s!r} must be > 0")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise ValueError(f"bag directory {str(self.bag_dir)!r} exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.mcap_name = self.bag_dir.name + "_0.mcap"
        self.path = self.bag_dir / self.mcap_name
        self.compression = compression
        self.flush_period_s = float(flush_period_s)
        _fixed_mmap_threshold()   # no heap growth from the growing tail (see the function)
        self._last_trim = time.monotonic()
        self.chunk_bytes = int(chunk_bytes)
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.ros_distro = ros_distro
        self.on_error = on_error
        #: the BagWriteError that stopped the recorder, or None
        self.failed: BagWriteError | None = None
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor(level=1).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lambda b: lz4.frame.compress(b)
        else:
            self._compress = lambda b: b
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0                 # end of the data section: the tail starts here
        self._tail = b""              # the tail now on disk at _pos
        self._schemas: dict[str, tuple[int, bytes]] = {}   # type -> (id, record)
        self._topics: dict[str, _Topic] = {}
        self._channel_records: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._yaml_template: tuple | None = None   # (layout key, text with sentinels)
        self._chunk = _ChunkState()
        self._start_ns: int | None = None     # over messages written (buffered included)
        self._end_ns = 0
        self._flushed_start_ns: int | None = None   # over messages in the file
        self._flushed_end_ns = 0
        self._last_flush = time.monotonic()
        self._closed = False
        #: True once a message was older than one already written (the file then needs its
        #: summary, i.e. a clean close, for readers that want log-time order)
        self.out_of_order = False
        self._append(MCAP_MAGIC + _record(_OP_HEADER, _str("ros2") + _str(library)))
        self._write_metadata_yaml()

    # -- low level ---------------------------------------------------------------------------
    def _append(self, data: bytes, *, chunk_index: bytes | None = None,
                metadata_index: bytes | None = None, chunk_counts: Mapping[str, int] | None = None,
                chunk_span: tuple[int, int] | None = None) -> bool:
        """Write ``data`` at the end of the data section followed by the tail that indexes it
        (plus ``chunk_index`` / ``metadata_index``), in one syscall, so the file stays an
        indexed MCAP. On failure restore the previous tail, stop, and report; return whether
        the data is in the file."""
        if self.failed is not None:
            return False
        chunks = self._chunk_indexes + ([chunk_index] if chunk_index else [])
        metas = self._metadata_indexes + ([metadata_index] if metadata_index else [])
        counts = {t.name: t.flushed + (chunk_counts or {}).get(t.name, 0)
                  for t in self._topics.values()}
        start, end = self._flushed_start_ns, self._flushed_end_ns
        if chunk_span is not None:
            start = chunk_span[0] if start is None else min(start, chunk_span[0])
            end = max(end, chunk_span[1])
        new_pos = self._pos + len(data)
        tail = self._build_tail(new_pos, chunks, metas, counts, start, end)
        try:
            self._pwrite_all(data + tail, self._pos)
        except OSError as exc:
            self._fail(exc, f"writing {len(data) + len(tail)} bytes at offset {self._pos}")
            return False
        self._pos, self._tail = new_pos, tail
        self._chunk_indexes, self._metadata_indexes = chunks, metas
        for t in self._topics.values():
            t.flushed = counts[t.name]
        self._flushed_start_ns, self._flushed_end_ns = start, end
        return True

    def _pwrite_all(self, data: bytes, offset: int) -> None:
        view = memoryview(data)
        while view:
            n = os.pwrite(self._fd, view, offset)
            if n <= 0:
                raise OSError(errno.EIO, "pwrite wrote nothing")
            view, offset = view[n:], offset + n

    def _fail(self, exc: OSError, what: str) -> None:
        """Put the last good tail back (its bytes are already allocated on disk), cut the file
        there, close it, and report."""
        note = ""
        try:
            if self._tail:
                self._pwrite_all(self._tail, self._pos)
            os.ftruncate(self._fd, self._pos + len(self._tail))
        except OSError as again:
            note = f"; restoring the last tail failed too ({again.strerror or again})"
        try:
            os.close(self._fd)
        except OSError:
            pass
        self._closed = True
        cause = exc.strerror or str(exc)
        err = BagWriteError(f"recording stopped: {cause} ({what} of {self.path}); the bag "
                            f"keeps {sum(t.flushed for t in self._topics.values())} messages "
                            f"up to the last complete chunk{note}")
        err.errno = exc.errno or errno.EIO
        err.path = str(self.path)
        self.failed = err
        if self.on_error is None:
            raise err from exc
        self.on_error(err)

    def _build_tail(self, data_end_pos: int, chunk_indexes: list[bytes],
                    metadata_indexes: list[bytes], counts: Mapping[str, int],
                    start_ns: int | None, end_ns: int) -> bytes:
        return summary_tail(data_end_pos, [r for _, r in self._schemas.values()],
                            self._channel_records,
                            self._statistics(counts, len(chunk_indexes), len(metadata_indexes),
                                             start_ns, end_ns),
                            chunk_indexes, metadata_indexes)

    def _statistics(self, counts: Mapping[str, int], n_chunks: int, n_metadata: int,
                    start_ns: int | None, end_ns: int) -> bytes:
        return statistics_record({t.channel_id: counts.get(t.name, 0) for t in self._topics.values()},
                                 len(self._schemas), n_chunks, n_metadata, start_ns, end_ns)

    # -- topics and metadata -----------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, definition: str,
                  qos: list | None = None) -> int:
        """Register a topic (``type_name`` like ``sensor_msgs/msg/Imu``, ``definition`` its
        full ros2msg text); return its channel id. The channel carries the type's RIHS01
        ``topic_type_hash``, as rosbag2's channels do."""
        self._check_open()
        if name in self._topics:
            raise ValueError(f"topic {name!r} already added")
        new_schema = type_name not in self._schemas
        if new_schema:
            sid = len(self._schemas) + 1
            rec = _record(_OP_SCHEMA, struct.pack("<H", sid) + _str(type_name) + _str("ros2msg")
                          + struct.pack("<I", len(definition.encode())) + definition.encode())
            self._schemas[type_name] = (sid, rec)
        sid, schema_rec = self._schemas[type_name]
        qos = qos if qos is not None else [qos_profile_dict()]
        type_hash = type_description_hash(type_name)
        cid = len(self._topics) + 1
        rec = _record(_OP_CHANNEL, struct.pack("<HH", cid, sid) + _str(name) + _str("cdr")
                      + _map({"offered_qos_profiles": dump_yaml(qos),
                              "topic_type_hash": type_hash}))
        self._channel_records.append(rec)
        self._topics[name] = _Topic(cid, name, type_name, qos, type_hash)
        if self._append((schema_rec if new_schema else b"") + rec):
            self._write_metadata_yaml()
        return cid

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """An MCAP Metadata record (string -> string), e.g. the run's configuration."""
        self._check_open()
        self.flush()  # keep metadata between chunks
        body = _str(name) + _map({str(k): str(v) for k, v in values.items()})
        rec = _record(_OP_METADATA, body)
        index = _record(_OP_METADATA_INDEX, struct.pack("<QQ", self._pos, len(rec)) + _str(name))
        self._append(rec, metadata_index=index)

    # -- messages ----------------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One message."""
        row = np.frombuffer(data, dtype=np.uint8)[None, :]
        self.write_block(topic, np.array([log_time_ns], dtype=np.int64), row)

    def write_block(self, topic: str, log_times_ns: np.ndarray, rows: np.ndarray) -> None:
        """n messages of one topic with equal size: ``rows`` (n, L) uint8 (CdrTemplate
        .encode_block), ``log_times_ns`` (n,) int64, non-decreasing."""
        self.write_interleaved([topic], log_times_ns, [rows])

    def write_interleaved(self, topics: list[str], log_times_ns: np.ndarray,
                          rows: list[np.ndarray]) -> None:
        """Messages of several topics sharing the stamps ``log_times_ns`` (n,): rows[j] is
        (n, L_j) uint8 for topics[j]. They are stored sample by sample (all topics of sample
        0, then of sample 1, ...) so the file is in log-time order, which readers of a
        summary-less (crash-cut) MCAP need. Dropped once the recorder has failed."""
        self._check_open()
        if self.failed is not None:
            return
        times = np.asarray(log_times_ns, dtype=np.int64).reshape(-1)
        n = times.shape[0]
        if n == 0:
            return
        if times.min() < 0:
            raise ValueError(f"negative log time {int(times.min())} on {topics[0]!r}")
        if n > 1 and np.any(np.diff(times) < 0):
            raise ValueError("log times must be non-decreasing")
        if len(topics) != len(rows):
            raise ValueError(f"{len(topics)} topics but {len(rows)} row blocks")
        infos = []
        for topic, r in zip(topics, rows):
            t = self._topics.get(topic)
            if t is None:
                raise ValueError(f"topic {topic!r} was not added")
            r = np.asarray(r, dtype=np.uint8)
            if r.ndim != 2 or r.shape[0] != n:
                raise ValueError(f"rows shape {r.shape} of {topic!r} does not match {n} log times")
            infos.append((t, r))
        stride = sum(31 + r.shape[1] for _, r in infos)
        rec = np.empty((n, stride), dtype=np.uint8)
        ch = self._chunk
        col = 0
        for t, r in infos:
            size = r.shape[1]
            head = np.zeros(n, dtype=_MSG_HEAD)
            head["op"] = _OP_MESSAGE
            head["len"] = 22 + size
            head["channel"] = t.channel_id
            head["seq"] = (t.sequence + np.arange(n)) & 0xFFFFFFFF
            head["log"] = times
            head["pub"] = times
            rec[:, col:col + 31] = head.view(np.uint8).reshape(n, 31)
            rec[:, col + 31:col + 31 + size] = r
            offsets = (np.uint64(ch.size + col)
                       + np.arange(n, dtype=np.uint64) * np.uint64(stride))
            ch.index.setdefault(t.channel_id, []).append((times.astype(np.uint64), offsets))
            t.sequence += n
            t.count += n
            ch.counts[t.name] = ch.counts.get(t.name, 0) + n
            col += 31 + size
        ch.parts.append(rec.tobytes())
        ch.size += rec.size
        ch.start = min(ch.start, int(times[0]))
        ch.end = max(ch.end, int(times[-1]))
        if self._end_ns > int(times[0]):
            self.out_of_order = True
        self._start_ns = ch.start if self._start_ns is None else min(self._start_ns, ch.start)
        self._end_ns = max(self._end_ns, ch.end)
        if ch.size >= self.chunk_bytes or time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush_due(self) -> bool:
        """The last flush is ``flush_period_s`` (wall) ago: flush() now (a writer that holds
        messages back, as the node's Streams do, hands them over first)."""
        return not self._closed and time.monotonic() - self._last_flush >= self.flush_period_s

    def flush(self) -> None:
        """Write the open chunk (if any), its message indexes and the tail indexing them; then
        refresh metadata.yaml."""
        self._last_flush = time.monotonic()
        if self._last_flush - self._last_trim >= TRIM_PERIOD_S:
            self._last_trim = self._last_flush
            _trim()
        ch = self._chunk
        if ch.size == 0 or self.failed is not None:
            return
        raw = b"".join(ch.parts)
        data = self._compress(raw)
        body = (struct.pack("<QQQI", ch.start, ch.end, len(raw), zlib.crc32(raw))
                + _str(self.compression) + struct.pack("<Q", len(data)) + data)
        chunk_rec = _record(_OP_CHUNK, body)
        index_recs, index_offsets = [], {}
        rel = len(chunk_rec)
        for cid in sorted(ch.index):
            times = np.concatenate([a for a, _ in ch.index[cid]])
            offs = np.concatenate([b for _, b in ch.index[cid]])
            pairs = np.empty((times.size, 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = times, offs
            entries = pairs.tobytes()
            r = _record(_OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(entries)) + entries)
            index_offsets[cid] = rel
            rel += len(r)
            index_recs.append(r)
        index_bytes = b"".join(index_recs)
        start = self._pos
        offs_map = b"".join(struct.pack("<HQ", cid, start + o) for cid, o in index_offsets.items())
        chunk_index = _record(
            _OP_CHUNK_INDEX,
            struct.pack("<QQQQ", ch.start, ch.end, start, len(chunk_rec))
            + struct.pack("<I", len(offs_map)) + offs_map
            + struct.pack("<Q", len(index_bytes)) + _str(self.compression)
            + struct.pack("<QQ", len(data), len(raw)))
        self._chunk = _ChunkState()
        before = self._snapshot()
        if self._append(chunk_rec + index_bytes, chunk_index=chunk_index, chunk_counts=ch.counts,
                        chunk_span=(ch.start, ch.end)):
            # right after the file: it lags by one flush at most. When the yaml cannot be
            # written (the disk filled between the two), the chunk is taken back out of the
            # MCAP, so that metadata.yaml and the file agree (issue 17: the yaml said 3491
            # messages, the file held 3898, and readers that trust the yaml decoded one chunk
            # less than the summary statistics counted)
            self._write_metadata_yaml(rollback=before)

    def _snapshot(self) -> tuple:
        """What ``_rollback`` needs to put the file back to its last flush."""
        return (self._pos, self._tail, list(self._chunk_indexes), list(self._metadata_indexes),
                {t.name: t.flushed for t in self._topics.values()}, self._flushed_start_ns,
                self._flushed_end_ns)

    def _rollback(self, snap: tuple) -> None:
        """Cut the file back to the flush of ``snap`` (its tail back at its end)."""
        pos, tail, chunks, metas, flushed, start, end = snap
        self._pwrite_all(tail, pos)
        os.ftruncate(self._fd, pos + len(tail))
        self._pos, self._tail = pos, tail
        self._chunk_indexes, self._metadata_indexes = chunks, metas
        for t in self._topics.values():
            t.flushed = flushed.get(t.name, 0)
        self._flushed_start_ns, self._flushed_end_ns = start, end

    # -- closing -----------------------------------------------------------------------------
    def close(self) -> None:
        """Flush, add rosbag2's bag-info metadata record, sync, close, and write the final
        metadata.yaml. After a write failure: nothing more is written (the file already ends
        in the tail of its last complete flush)."""
        if self._closed:
            return
        self.flush()
        # what rosbag2's own MCAP storage leaves in the file besides metadata.yaml
        if self.failed is None:
            self.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(self._bag_info()),
                                          "ROS_DISTRO": self.ros_distro})
        if self.failed is not None:
            # the file ends in the tail of its last complete flush: say so in the yaml too
            # (it already does unless that flush's yaml write was the one that failed)
            self._write_metadata_yaml(after_failure=True)
            return
        try:
            os.ftruncate(self._fd, self._pos + len(self._tail))
            os.fsync(self._fd)
        except OSError as exc:
            self._fail(exc, "syncing")
            return
        os.close(self._fd)
        self._closed = True
        self._write_metadata_yaml()

    def _write_yaml_in_place(self, text: str) -> None:
        """Overwrite metadata.yaml in its own blocks (no new inode: works on a full disk when
        the text is not much longer; not atomic, so only the fallback)."""
        target = self.bag_dir / "metadata.yaml"
        with open(target, "r+b") as f:
            f.write(text.encode())
            f.truncate()
            f.flush()
            os.fsync(f.fileno())

    def _write_metadata_yaml(self, rollback: tuple | None = None,
                             after_failure: bool = False) -> None:
        """metadata.yaml of what the file holds, atomically (a temp file renamed over it).
        On a full disk: rewritten in place; if that fails too, ``rollback`` (a ``_snapshot``)
        takes the last flush back out of the MCAP so the old yaml matches it, and the
        recorder stops. ``after_failure``: the recorder has stopped; make the yaml match the
        file if it can, silently (the failure was reported already)."""
        if self.failed is not None and not after_failure:
            return
        text = self._metadata_text()
        tmp = self.bag_dir / ".metadata.yaml.tmp"
        try:
            tmp.write_text(text)
            os.replace(tmp, self.bag_dir / "metadata.yaml")  # atomic: never half a file
        except OSError as exc:
            try:
                tmp.unlink()
            except OSError:
                pass
            try:
                self._write_yaml_in_place(text)
                return          # it matches the file; the next chunk's write will tell
            except OSError:
                pass
            if after_failure:
                return
            if rollback is not None and not self._closed:
                try:            # the old yaml describes the file again
                    self._rollback(rollback)
                except OSError:
                    pass
            if self._closed:   # after close: the file is complete, only the yaml is stale
                err = BagWriteError(f"writing {self.bag_dir / 'metadata.yaml'}: "
                                    f"{exc.strerror or exc}")
                err.errno = exc.errno
                raise err from exc
            self._fail(exc, f"writing {self.bag_dir / 'metadata.yaml'}")

    def _metadata_text(self) -> str:
        """metadata.yaml's text, the same as ``dump_yaml`` of the bag info. Its layout (topics,
        QoS, custom data) changes rarely, its numbers at every flush: the layout is dumped once
        with a sentinel in each number's place, and a flush puts the numbers in (a full dump
        took 8 ms, a tenth of the loop's time when the node runs flat out)."""
        numbers = self._numbers()
        key = (tuple((t.name, t.type_name, t.qos, t.type_hash) for t in self._topics.values()),
               tuple(self.custom_data.items()), self.ros_distro, self.mcap_name)
        if self._yaml_template is None or self._yaml_template[0] != key:
            sentinels = [_SENTINEL + k for k in range(len(numbers))]
            text = dump_yaml({"rosbag2_bagfile_information": self._bag_info(sentinels)})
            # each sentinel where its number goes and nowhere else, or no template
            counts = [2, 2, 2] + [1] * (len(numbers) - 3)   # total, start, duration: twice
            ok = all(text.count(str(v)) == c for v, c in zip(sentinels, counts))
            self._yaml_template = (key, text if ok else None)
        text = self._yaml_template[1]
        if text is None:
            return dump_yaml({"rosbag2_bagfile_information": self._bag_info(numbers)})
        for k, v in enumerate(numbers):
            text = text.replace(str(_SENTINEL + k), str(int(v)))
        return text

    def _numbers(self) -> list[int]:
        """[total, start, duration, count per topic] of what is in the file."""
        total = sum(t.flushed for t in self._topics.values())
        start = self._flushed_start_ns or 0
        duration = max(self._flushed_end_ns - start, 0) if total else 0
        return [total, start, duration] + [t.flushed for t in self._topics.values()]

    def _bag_info(self, numbers: list[int] | None = None) -> dict:
        """rosbag2's bag info of what is in the file (flushed messages); ``numbers``: those of
        :meth:`_numbers` to put in (the yaml template's sentinels)."""
        total, start, duration, *counts = self._numbers() if numbers is None else numbers
        info = {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type_name,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.type_hash},
                 "message_count": n}
                for t, n in zip(self._topics.values(), counts)],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_name],
            "files": [{"path": self.mcap_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": dict(self.custom_data),
            "ros_distro": self.ros_distro,
        }
        return info

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written (or buffered) per topic."""
        return {name: t.count for name, t in self._topics.items()}

    @property
    def flushed_counts(self) -> dict[str, int]:
        """Messages in the file per topic (what metadata.yaml states)."""
        return {name: t.flushed for name, t in self._topics.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed and self.failed is None:
            raise ValueError(f"bag {str(self.bag_dir)!r} is closed")

    def __enter__(self) -> "BagRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
