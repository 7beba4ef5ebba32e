"""The node's ``run_events`` topic (std_msgs/String, JSON, transient local) and log lines: what
the plant queued (:attr:`flutter_sim.plant.Plant.events` and ``logs``: start, restart,
diverged, falling_behind, caught_up, scheduled parameter changes, ...) sent on by the node.

Each event is one JSON object: ``event``, ``time_s`` (ROS time of the stamp), ``sim_time_s``
(sim time of the episode), ``episode_start_s``, ``time_source`` and the full ``parameters``,
plus the event's own fields."""

from __future__ import annotations

import json

from std_msgs.msg import String

__all__ = ["event_message", "forward_logs", "forward_events"]


def event_message(plant, event: str, now_ns: int, time_mode: str, **extra) -> String:
    body = {"event": event, "time_s": now_ns * 1e-9, "sim_time_s": plant.published / plant.fs,
            "episode_start_s": plant.stamps.base_ns * 1e-9 if plant.stamps else None,
            "time_source": time_mode, "parameters": plant.p}
    body.update(extra)
    return String(data=json.dumps(body, sort_keys=True))


def forward_logs(logger, plant) -> None:
    """The plant's log lines to the node's logger (and the queue emptied)."""
    for level, text in plant.logs:
        if level == "warning":   # (rclpy: one severity per call site)
            logger.warning(text)
        else:
            logger.info(text)
    plant.logs.clear()


def forward_events(logger, plant, emit) -> None:
    """The plant's events to ``emit(kind, **fields)``; falling_behind / caught_up also to the
    log (a warning / an info line) with the pacing figures as fields."""
    for kind, extra in plant.events:
        if kind in ("falling_behind", "caught_up"):
            ev = extra["event"]
            if kind == "falling_behind":   # (rclpy: one severity per call site)
                logger.warning(ev.message())
            else:
                logger.info(ev.message())
            emit(kind, achieved_factor=ev.achieved_factor, requested_factor=ev.requested_factor,
                 behind_s=ev.debt_s, slipped_s=ev.slipped_s)
        else:
            emit(kind, **extra)
    plant.events.clear()
