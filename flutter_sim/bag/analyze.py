"""Offline analysis of a sim_node bag: per segment of constant parameters, the settled regime
(flutter_sim.analysis.regimes.classify_record, the classifier of simulate and the sweep),
amplitude and frequency of the root pitch, beside the classification the node published live.

A segment with turbulence, an excitation or an airspeed ramp in its parameters is ``forced``.
Given the model (or ``twin=True``: built from the fin config the bag recorded), each segment is
also run as its quiet twin (flutter_sim.analysis.regimes.classify_case: the same condition
from the rigid pitch alpha0, no inputs, as long as the segment): its lambda_1 and interval
feed the segment's call (the unforced node run from alpha0 is the twin's trajectory) and a
forced segment reports the twin's call as unforced_regime.

A segment starts at each ``run_events`` message (start, restart, reset, parameter change);
a ``diverged`` event marks its segment divergent and does not start a new one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from flutter_sim.bag.reader import BagRun, read_bag
from flutter_sim.analysis.regimes import classify_case, classify_record

__all__ = ["Segment", "segment_run", "analyze_run", "analyze_bag"]

_MIN_SAMPLES = 32
#: run_events that begin a segment of constant parameters
_SEGMENT_EVENTS = {"start", "restart", "reset", "parameters"}


@dataclass(frozen=True)
class Segment:
    """One stretch of constant parameters. start_s / end_s are the stamps (ROS time [s]) of its
    first and last samples; sim_start_s / sim_end_s the sim time since the episode start
    (None for bags without sample_block); index range into ``run.pitch`` is [start, stop)."""

    start_s: float
    end_s: float
    start: int
    stop: int
    event: str
    parameters: dict
    diverged: bool
    live_regime: str | None       # the last /regime published inside the segment
    regime: str | None            # offline classification (None: too short)
    amplitude_rad: float
    frequency_hz: float
    growth_rate_1_s: float
    confidence: float
    sim_start_s: float | None = None
    sim_end_s: float | None = None
    settled: bool = False
    reason: str = ""
    period_s: float = math.nan
    period_loops: int = 0
    decay_rate_1_s: float = math.nan
    lyapunov_1_s: float = math.nan
    lyapunov_ci_1_s: float = math.nan
    forced: bool = False
    unforced_regime: str | None = None

    @property
    def samples(self) -> int:
        return self.stop - self.start

    def to_dict(self) -> dict:
        d = asdict(self)
        d["samples"] = self.samples
        d["amplitude_deg"] = math.degrees(self.amplitude_rad) if math.isfinite(self.amplitude_rad) else None
        p = self.parameters
        a0 = float(p.get("initial_pitch_deg", 0.0) or 0.0)
        d["airspeed_m_s"] = p.get("airspeed")
        d["gap_ratio"] = float(p.get("freeplay_deg", 0.0)) / a0 if a0 else None
        for k, v in list(d.items()):
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


def segment_run(run: BagRun) -> list[tuple[float, float, str, dict, bool]]:
    """(start_s, end_s, event, parameters, diverged) of each segment."""
    events = [(t, e) for t, e in run.events]
    t_end = float(run.pitch.time_s[-1]) if run.pitch.time_s.size else 0.0
    if not events:
        return [(0.0, t_end, "start", run.parameters, False)]
    out = []
    # reports (diverged, falling_behind, caught_up, time_source) do not change the parameters
    starts = [(t, e) for t, e in events if e.get("event") in _SEGMENT_EVENTS]
    for i, (t, e) in enumerate(starts):
        t_next = starts[i + 1][0] if i + 1 < len(starts) else math.inf
        diverged = any(e2.get("event") == "diverged" and t <= t2 < t_next for t2, e2 in events)
        out.append((t, t_next, e.get("event", ""), dict(e.get("parameters", {})), diverged))
    return out


def _sample_order(run: BagRun):
    """A key that increases along the samples, and the key of each event: (episode, sim time)
    when the bag has sim_time_s (stamps may step back where the time source changed), else
    the stamps."""
    sim = run.pitch.sim_time_s
    if sim is None or not all("sim_time_s" in e for _, e in run.events):
        return run.pitch.time_s, {id(e): t for t, e in run.events}
    episode = np.concatenate([[0], np.cumsum(np.diff(sim) < 0)])
    key = episode * 1e7 + sim
    keys, ep = {}, -1
    for _, e in run.events:
        if e.get("event") in ("start", "restart", "reset"):
            ep += 1
        keys[id(e)] = max(ep, 0) * 1e7 + float(e["sim_time_s"])
    return key, keys


def segment_forced(params: dict) -> bool:
    """Inputs drive the segment: turbulence, an excitation or an airspeed ramp."""
    return bool(str(params.get("turbulence_model", "none")) != "none"
                or str(params.get("excitation_type", "none")) != "none"
                or float(params.get("airspeed_rate", 0.0) or 0.0) > 0.0)


def _twin(model, params: dict, duration_s: float):
    """The quiet twin of a segment (classify_case), or None when it cannot run."""
    u = float(params.get("airspeed", 0.0) or 0.0)
    if model is None or u <= 0.0 or duration_s <= 0.01:
        return None
    a0 = math.radians(float(params.get("initial_pitch_deg", 0.1) or 0.1))
    zeta = params.get("modal_damping_ratio")
    return classify_case(model, u, math.radians(float(params.get("freeplay_deg", 0.0))), a0,
                         duration_s, air_density_kg_m3=float(params.get("air_density", 1.225)),
                         structural_damping=None if zeta is None else float(zeta),
                         sample_rate_hz=float(params.get("sample_rate_hz", 2000.0)))


def analyze_run(run: BagRun, model=None) -> list[Segment]:
    """Classify every segment of a bag already read. model: the AeroelasticModel of the run
    (None: no quiet twin, so no lambda_1: aperiodic motion is called by the 0-1 test,
    provisionally)."""
    t = run.pitch.time_s
    x = run.pitch.pitch_rad
    out = []
    sim = run.pitch.sim_time_s
    key, event_key = _sample_order(run)
    starts = {t0: event_key.get(id(e)) for t0, e in run.events}
    for t0, t1, event, params, diverged in segment_run(run):
        # samples of the segment: stamps in [t0, t1); a new episode starts at its event time
        k0 = starts.get(t0, t0) if key is not t else t0
        k1 = starts.get(t1, t1) if key is not t and math.isfinite(t1) else t1
        i0 = int(np.searchsorted(key, k0 - 1e-12, side="left"))
        i1 = int(np.searchsorted(key, k1 - 1e-12, side="left")) if math.isfinite(k1) else t.size
        live = [r for tr, r in run.regimes if t0 - 1e-9 <= tr < t1]
        live_regime = live[-1] if live else None
        fp = math.radians(float(params.get("freeplay_deg", 0.0)))
        a0 = math.radians(float(params.get("initial_pitch_deg", 0.0)))
        forced = segment_forced(params)
        if i1 - i0 >= _MIN_SAMPLES or diverged:
            ts, xs = t[i0:i1], x[i0:i1]
            if sim is not None:
                ts = sim[i0:i1]
            if ts.size >= 16:
                # time from the segment's start: stamps are ROS time (~1.8e9 s)
                twin = None if diverged else _twin(model, params, float(ts[-1] - ts[0]))
                lyap = None
                if twin is not None and not forced and math.isfinite(twin.lyapunov_1_s):
                    lyap = (twin.lyapunov_1_s, twin.lyapunov_ci_1_s)
                call = classify_record(ts - ts[0], xs, freeplay_rad=fp, diverged=diverged,
                                       initial_pitch_rad=a0 if a0 else None,
                                       linear=fp == 0.0, lyapunov=lyap, forced=forced,
                                       unforced=twin)
            else:   # diverged almost at once: nothing to analyse but the flag
                from flutter_sim.analysis.regimes import RegimeCall

                call = RegimeCall("divergent", True, 1.0, "the run left the amplitude bound",
                                  forced=forced)
            seg = Segment(float(t0), float(t[i1 - 1]) if i1 > i0 else float(t0), i0, i1, event,
                          params, diverged, live_regime, call.regime, call.amplitude_rad,
                          call.frequency_hz, call.growth_rate_1_s, call.confidence,
                          *_sim_span(sim, i0, i1), call.settled, call.reason, call.period_s,
                          call.period_loops, call.decay_rate_1_s, call.lyapunov_1_s,
                          call.lyapunov_ci_1_s, call.forced, call.unforced_regime)
        else:
            seg = Segment(float(t0), float(t[i1 - 1]) if i1 > i0 else float(t0), i0, i1, event,
                          params, diverged, live_regime, None, math.nan, math.nan, math.nan, 0.0,
                          *_sim_span(sim, i0, i1), forced=forced)
        out.append(seg)
    return out


def _sim_span(sim, i0: int, i1: int) -> tuple:
    if sim is None or i1 <= i0:
        return None, None
    return float(sim[i0]), float(sim[i1 - 1])


def model_of_bag(run: BagRun):
    """The AeroelasticModel of the run from the fin config the node recorded (MCAP metadata
    flutter_sim.fin_config) and its basis parameter; None when the bag has no config."""
    rec = run.metadata.get("flutter_sim.fin_config", {})
    text = rec.get("yaml")
    if not text:
        return None
    from flutter_sim.config import fin_config_from_mapping
    from flutter_sim.config.yaml_file import load_yaml_text
    from flutter_sim.system import build_aeroelastic_model

    cfg = fin_config_from_mapping(load_yaml_text(text, "bag metadata flutter_sim.fin_config"))
    return build_aeroelastic_model(cfg, str(run.parameters.get("basis", "fm") or "fm"))


def analyze_bag(bag: str | Path, plot_dir: str | Path | None = None, *, model=None,
                twin: bool = False) -> dict:
    """Read and analyse a bag; optionally write the figures. JSON-ready summary. model: the
    run's AeroelasticModel for the quiet twins; twin=True builds it from the bag's recorded
    fin config (model_of_bag) when not given."""
    run = read_bag(bag)
    if model is None and twin:
        model = model_of_bag(run)
    segments = analyze_run(run, model)
    summary = {
        "bag": str(Path(bag)),
        "message_counts": run.message_counts,
        "samples": int(run.pitch.time_s.size),
        "duration_s": float(run.pitch.time_s[-1] - run.pitch.time_s[0]) if run.pitch.time_s.size else 0.0,
        "parameters": run.parameters,
        "segments": [s.to_dict() for s in segments],
    }
    if plot_dir is not None:
        from flutter_sim.plots.runs import plot_run

        summary["figures"] = [str(p) for p in plot_run(run, segments, plot_dir)]
    return summary
