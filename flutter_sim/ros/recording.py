"""What the node says when its bag cannot be written (a full or failing disk under
``record_dir``): a /diagnostics status at ERROR level naming the bag and the cause."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

__all__ = ["recording_failed_status", "report_failure", "open_bag", "CHUNK_BYTES"]

#: the node's MCAP chunk size. A chunk is flushed when it is full or 1 s (wall) old: at
#: factor 1 the age decides (~0.2 MB a second); flat out (~15 MB/s) the size does, and each
#: flush also writes metadata.yaml, so 4 MB (the recorder's default is 1 MB) flushes a
#: quarter as often there
CHUNK_BYTES = 4 << 20


def recording_failed_status(node_name: str, exc: OSError) -> DiagnosticStatus:
    """ERROR status ``<node>: recording`` with the error text, errno and bag file."""
    return DiagnosticStatus(
        level=DiagnosticStatus.ERROR, name=f"{node_name}: recording",
        message=str(exc), hardware_id="flutter_sim_fin",
        values=[KeyValue(key="errno", value=str(exc.errno)),
                KeyValue(key="file", value=str(getattr(exc, "path", "") or ""))])


def report_failure(node, exc: OSError) -> None:
    """The bag of ``node`` (the sim node) could not be written: an error line, the ERROR status
    on /diagnostics (kept in ``node.bag_status``, repeated with every regime status) and a
    ``recording_failed`` event on run_events; streaming goes on."""
    from diagnostic_msgs.msg import DiagnosticArray

    from flutter_sim.ros.status import stamped

    node.get_logger().error(str(exc))
    node.bag_status = [recording_failed_status(node.get_fully_qualified_name(), exc)]
    node.out.diag.publish(stamped(DiagnosticArray(status=list(node.bag_status)), node._now_ns()))
    node._emit_event("recording_failed", error=str(exc), errno=exc.errno,
                     bag=str(node.recorder.bag_dir))


def open_bag(node, plant, out, params: dict, time_mode: str):
    """A BagRecorder under params["record_dir"] named after the node and the UTC time, with
    every topic of ``out`` declared and the fin config, parameters and node metadata."""
    import json
    from datetime import datetime, timezone
    from pathlib import Path

    import yaml

    from flutter_sim.bag.recorder import BagRecorder

    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    base = node.get_fully_qualified_name().strip("/").replace("/", "_")
    root = Path(params["record_dir"]).expanduser()
    bag_dir = root / f"{base}_{stamp}"
    k = 1
    while bag_dir.exists():
        k += 1
        bag_dir = root / f"{base}_{stamp}_{k}"
    rec = BagRecorder(bag_dir, chunk_bytes=CHUNK_BYTES, custom_data={"flutter_sim.parameters": json.dumps(params, sort_keys=True),
                                            "flutter_sim.fin_digest": plant.model.digest,
                                            "flutter_sim.time_source": time_mode})
    out.add_bag_topics(rec)
    rec.add_metadata("flutter_sim.fin_config", {
        "yaml": yaml.safe_dump(plant.fin_mapping, sort_keys=False),
        "path": str(plant.fin_path), "digest": plant.model.digest})
    rec.add_metadata("flutter_sim.parameters", {k: json.dumps(v) for k, v in params.items()})
    if getattr(plant, "card", None) is not None:   # the card flown: name, file, schedule
        rec.add_metadata("flutter_sim.test_card", plant.card.metadata())
    rec.add_metadata("flutter_sim.node", {
        "name": node.get_fully_qualified_name(), "sensors": json.dumps(plant.sensor_names),
        "topics": json.dumps(out.topic_names()), "time_source": time_mode,
        "sample_rate_hz": str(plant.fs), "publish_rate_hz": str(plant.publish_rate_hz),
        "antialias_passband_hz": f"{out.filter.passband_hz:g}",
        "antialias_stopband_hz": f"{out.filter.stopband_hz:g}",
        "antialias_taps": json.dumps(out.filter.taps.tolist())})
    return rec
