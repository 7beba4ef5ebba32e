"""The node's low-rate status messages: /diagnostics (regime) and ground_truth arrays."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from flutter_sim.analysis.regimes import REGIMES

__all__ = ["regime_array", "truth_array", "stamped"]

_LEVELS = {"damped": DiagnosticStatus.OK, "forced": DiagnosticStatus.OK,
           "lco": DiagnosticStatus.WARN, "quasi_periodic": DiagnosticStatus.WARN,
           "chaotic": DiagnosticStatus.WARN, "divergent": DiagnosticStatus.ERROR}


def stamped(arr: DiagnosticArray, ns: int) -> DiagnosticArray:
    arr.header.stamp.sec, arr.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return arr


def regime_array(name: str, est, values: dict, extra_status: list, ns: int) -> DiagnosticArray:
    """``<node>: regime`` at OK damped/forced, WARN lco/quasi_periodic/chaotic, ERROR divergent, with ``values``
    (numbers as %.9g) and the failed-recording statuses (``extra_status``) after it."""
    words = {"window_regime": REGIMES[int(est.statistics.get("window_regime",
                                                              REGIMES.index(est.regime)))],
             # the live call converges to the settled one (analysis.regimes.classify_record)
             "settled": "true" if est.settled else "false",
             "settled_regime": est.settled_regime or "",
             "forced": "true" if est.forced else "false",
             "unforced_regime": est.unforced_regime or ""}
    status = DiagnosticStatus(level=_LEVELS.get(est.regime, DiagnosticStatus.STALE),
                              name=f"{name}: regime", message=est.regime,
                              hardware_id="flutter_sim_fin",
                              values=[KeyValue(key=k, value=v if isinstance(v, str) else f"{v:.9g}")
                                      for k, v in values.items()]
                              + [KeyValue(key=k, value=v) for k, v in words.items()])
    return stamped(DiagnosticArray(status=[status, *extra_status]), ns)


def regime_values(plant, est, now_ns: int, achieved: float, time_mode: str) -> dict:
    p = plant.p
    fp, a0 = float(p["freeplay_deg"]), float(p["initial_pitch_deg"])
    return {
        "amplitude_rad": est.amplitude_rad, "amplitude_deg": math.degrees(est.amplitude_rad),
        "frequency_hz": est.frequency_hz, "growth_rate_1_s": est.growth_rate_1_s,
        "airspeed_m_s": plant.sim.condition.airspeed_m_s,
        "airspeed_target_m_s": p["airspeed"], "air_density_kg_m3": p["air_density"],
        "gap_ratio": fp / a0 if a0 else float("inf"), "confidence": est.confidence,
        "sim_time_s": plant.published / plant.fs, "stamp_s": now_ns * 1e-9,
        "achieved_real_time_factor": achieved,
        "requested_real_time_factor": p["real_time_factor"],
        "behind_s": plant.pacer.debt_s, "slipped_s": plant.pacer.total_slipped_s,
        "time_source": time_mode, "growing": est.statistics.get("growing", 0.0)}


def truth_array(name: str, truth, ns: int) -> DiagnosticArray:
    status = DiagnosticStatus(
        level=DiagnosticStatus.OK, name=f"{name}: ground truth",
        message=(f"linear modes at {truth.airspeed_m_s:g} m/s; U_f - U = "
                 f"{truth.margin_m_s:+.2f} m/s"), hardware_id="flutter_sim_fin",
        values=[KeyValue(key=k, value=f"{v:.9g}") for k, v in truth.key_values()])
    return stamped(DiagnosticArray(status=[status]), ns)
