"""Grade a flutter monitor's estimates (monitor/estimates.py convention) against the recorded
ground truth of a test-card run.

Inputs (a RunRecord; flutter_sim/bag/monitor_io.read_run fills it from one or more bags: a
monitor may record its estimates in a bag of its own):
``run_events`` (point_start / point_end: each test point's interval in ROS time),
``ground_truth`` (DiagnosticArray key/values of analysis.flutter.GroundTruth), and the
estimates topic.

Per test point: the graded estimate is the point's last row with final = 1 stamped within the
point (or up to ``late_s`` after its end), else its last row. The truth is the ground_truth
message of the point (the first at or after the point's start), its mode ``flutter_mode``
(the mode that flutters). Errors: frequency (relative), damping ratio (relative and
absolute), pass bands of the acceptance (1 %; 20 % or 0.0005 absolute, the larger); the
predicted flutter speed's error, its ratio to the remaining margin U_f - U, and whether the
interval covers the true U_f.

LCO / onset: the onset is the start of the first point flown above the true flutter speed
(margin < 0: the fin has entered the unstable region, from where the oscillation grows out of
the freeplay gap into the limit cycle); the latency is the first alarm edge (lco_alarm 0 -> 1)
at or after it minus it; every alarm edge before it is a false alarm (an alarm on a damped
point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["score_run", "RunRecord", "format_table", "plot_score", "F_TOL", "ZETA_TOL_REL",
           "ZETA_TOL_ABS"]

F_TOL = 0.01            # acceptance: frequency within 1 %
ZETA_TOL_REL = 0.20     # damping within 20 % ...
ZETA_TOL_ABS = 0.0005   # ... or 0.05 % absolute, whichever is larger
UF_TOL = 0.03           # predicted U_f within 3 %


@dataclass
class RunRecord:
    points: list = field(default_factory=list)       # dicts: index, airspeed_m_s, start_s, end_s, diverged
    truths: list = field(default_factory=list)       # (stamp_s, {key: float})
    estimates: list = field(default_factory=list)    # dict rows, by stamp
    bags: list = field(default_factory=list)


def _truth_at(rec, start_s):
    later = [kv for t, kv in rec.truths if t >= start_s - 1e-6]
    return later[0] if later else (rec.truths[-1][1] if rec.truths else None)


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def score_run(rec: RunRecord, late_s: float = 1.0) -> dict:
    """The score as a JSON-ready dict: per point, the prediction after each point, LCO."""
    rows = []
    est = rec.estimates
    for p in rec.points:
        truth = _truth_at(rec, p["start_s"])
        inside = [r for r in est if p["start_s"] <= r.get("stamp_s", -1) <= p["end_s"] + late_s]
        finals = [r for r in inside if r.get("final", 0.0) == 1.0]
        strict = [r for r in inside if r.get("stamp_s") <= p["end_s"]]
        e = finals[-1] if finals else (strict[-1] if strict else None)
        row = {"point": p["index"], "airspeed_m_s": p["airspeed_m_s"], "diverged": p["diverged"]}
        if truth is not None:
            k = int(truth["flutter_mode"])
            row.update(true_frequency_hz=truth[f"gap_closed/mode_{k}/frequency_hz"],
                       true_damping_ratio=truth[f"gap_closed/mode_{k}/damping_ratio"],
                       true_flutter_speed_m_s=truth["flutter_speed_m_s"],
                       margin_m_s=truth["margin_m_s"])
        if e is not None and truth is not None:
            f, z = e.get("frequency_hz", math.nan), e.get("damping_ratio", math.nan)
            tf, tz = row["true_frequency_hz"], row["true_damping_ratio"]
            uf = e.get("flutter_speed_m_s", math.nan)
            tuf = row["true_flutter_speed_m_s"]
            lo, hi = e.get("flutter_speed_lo_m_s", math.nan), e.get("flutter_speed_hi_m_s", math.nan)
            row.update(
                frequency_hz=_num(f), frequency_sd_hz=_num(e.get("frequency_sd_hz", math.nan)),
                damping_ratio=_num(z), damping_sd=_num(e.get("damping_sd", math.nan)),
                frequency_error=_num((f - tf) / tf), damping_error=_num((z - tz) / tz),
                damping_error_abs=_num(z - tz),
                frequency_ok=bool(abs(f - tf) <= F_TOL * tf),
                damping_ok=bool(abs(z - tz) <= max(ZETA_TOL_REL * abs(tz), ZETA_TOL_ABS)),
                flutter_speed_m_s=_num(uf), flutter_speed_lo_m_s=_num(lo),
                flutter_speed_hi_m_s=(None if math.isnan(hi) else (float(hi) if math.isfinite(hi)
                                                                   else "inf")),
                flutter_speed_error=_num((uf - tuf) / tuf),
                flutter_speed_error_per_margin=_num((uf - tuf) / row["margin_m_s"])
                if row["margin_m_s"] > 0 else None,
                flutter_speed_ok=bool(math.isfinite(uf) and abs(uf - tuf) <= UF_TOL * tuf),
                interval_covers=bool(math.isfinite(lo) and lo <= tuf <= hi))
        else:
            row.update(frequency_ok=False, damping_ok=False, missing=True)
        rows.append(row)
    # LCO / onset
    onset = next((p["start_s"] for p, r in zip(rec.points, rows)
                  if r.get("margin_m_s") is not None and r["margin_m_s"] < 0), None)
    edges, prev = [], 0.0
    for r in est:
        a = r.get("lco_alarm", 0.0)
        if a == 1.0 and prev != 1.0:
            edges.append(r["stamp_s"])
        prev = a if math.isfinite(a) else prev
    false = [t for t in edges if onset is None or t < onset]
    detected = [t for t in edges if onset is not None and t >= onset]
    lco = {"onset_s": onset, "alarms_s": edges, "false_alarms": len(false),
           "false_alarm_times_s": false,
           "latency_s": (detected[0] - onset) if detected else None,
           "detected": bool(detected)}
    return {"bags": rec.bags, "points": rows, "lco": lco,
            "tolerances": {"frequency": F_TOL, "damping_rel": ZETA_TOL_REL,
                           "damping_abs": ZETA_TOL_ABS, "flutter_speed": UF_TOL}}


def format_table(score: dict) -> str:
    head = (f"{'U m/s':>6} {'f est':>8} {'f true':>8} {'df %':>6} {'zeta est':>9} {'zeta true':>9} "
            f"{'dz %':>6} {'ok':>4} {'U_f est':>8} {'interval':>17} {'U_f err %':>9} {'err/margin':>10}")
    lines = [head]
    for r in score["points"]:
        if r.get("missing") or r.get("frequency_hz") is None or r.get("damping_ratio") is None:
            lines.append(f"{r['airspeed_m_s']:6.1f}  (no estimate)")
            continue

        def pct(x):
            return f"{100 * x:6.2f}" if x is not None else "     -"

        hi = r["flutter_speed_hi_m_s"]
        lo = r["flutter_speed_lo_m_s"]
        his = "-" if hi is None else (hi if isinstance(hi, str) else f"{hi:.1f}")
        iv = "-" if lo is None else f"[{lo:.1f}, {his}]"
        ok = ("f" if r["frequency_ok"] else "-") + ("z" if r["damping_ok"] else "-")
        uf = r["flutter_speed_m_s"]
        epm = r["flutter_speed_error_per_margin"]
        lines.append(
            f"{r['airspeed_m_s']:6.1f} {r['frequency_hz']:8.2f} {r['true_frequency_hz']:8.2f} "
            f"{pct(r['frequency_error'])} {r['damping_ratio']:9.5f} {r['true_damping_ratio']:9.5f} "
            f"{pct(r['damping_error'])} {ok:>4} {uf if uf is not None else float('nan'):8.2f} "
            f"{iv:>17} {pct(r['flutter_speed_error']):>9} "
            f"{epm if epm is not None else float('nan'):10.3f}")
    lco = score["lco"]
    lat = "-" if lco["latency_s"] is None else f"{lco['latency_s']:.3f} s"
    onset = "none (no point above U_f)" if lco["onset_s"] is None else f"{lco['onset_s']:.3f} s"
    lines.append(f"LCO/onset: onset {onset}, latency {lat}, false alarms {lco['false_alarms']}")
    return "\n".join(lines)


def plot_score(score: dict, path) -> str:
    """Damping vs airspeed (estimate +- 2 sd and truth) and predicted U_f vs airspeed (with its
    interval and the true U_f)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [r for r in score["points"] if not r.get("missing") and r.get("damping_ratio") is not None]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    if pts:
        u = np.array([r["airspeed_m_s"] for r in pts])
        z = np.array([r["damping_ratio"] if r["damping_ratio"] is not None else np.nan for r in pts])
        zsd = np.array([r["damping_sd"] if r["damping_sd"] is not None else 0.0 for r in pts])
        zt = np.array([r["true_damping_ratio"] for r in pts])
        a1.errorbar(u, 100 * z, yerr=200 * zsd, fmt="o", capsize=3, label="estimate ± 2 sd")
        a1.plot(u, 100 * zt, "k-", label="ground truth (flutter mode)")
        band = np.maximum(ZETA_TOL_REL * np.abs(zt), ZETA_TOL_ABS)
        a1.fill_between(u, 100 * (zt - band), 100 * (zt + band), color="0.85",
                        label="acceptance band")
        uf = np.array([r["flutter_speed_m_s"] if r["flutter_speed_m_s"] is not None else np.nan
                       for r in pts])
        lo = np.array([r["flutter_speed_lo_m_s"] if r["flutter_speed_lo_m_s"] is not None
                       else np.nan for r in pts])
        tuf = pts[0]["true_flutter_speed_m_s"]
        top = tuf * 1.15
        unbounded = np.array([r["flutter_speed_hi_m_s"] == "inf" for r in pts])
        hi = np.array([top if r["flutter_speed_hi_m_s"] == "inf" else
                       (np.nan if r["flutter_speed_hi_m_s"] is None else r["flutter_speed_hi_m_s"])
                       for r in pts])
        ok = np.isfinite(uf)
        shown = np.clip(uf, tuf * 0.85, top)
        a2.errorbar(u[ok], shown[ok], yerr=[np.clip(shown - lo, 0, None)[ok],
                                           np.clip(np.nan_to_num(hi - shown, nan=0.0), 0, None)[ok]],
                    fmt="s", capsize=3, label="predicted U_f (90 % interval)")
        if (ok & unbounded).any():
            a2.plot(u[ok & unbounded], np.full((ok & unbounded).sum(), top * 0.995), "^",
                    color="C0", label="interval unbounded above")
        a2.axhline(tuf, color="k", label=f"true U_f = {tuf:.1f} m/s")
        a2.fill_between([u.min() - 2, u.max() + 2], tuf * (1 - UF_TOL), tuf * (1 + UF_TOL),
                        color="0.85", label="± 3 %")
        a2.set_ylim(tuf * 0.85, tuf * 1.15)
    a1.set_xlabel("airspeed U [m/s]")
    a1.set_ylabel("critical-mode damping ratio ζ [%]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_xlabel("airspeed of the last point flown [m/s]")
    a2.set_ylabel("predicted flutter speed [m/s]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    lco = score["lco"]
    lat = "-" if lco["latency_s"] is None else f"{lco['latency_s']:.2f} s"
    fig.suptitle(f"flutter-sim score: LCO latency {lat}, false alarms {lco['false_alarms']}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)
