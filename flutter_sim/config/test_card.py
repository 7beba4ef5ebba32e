"""Flutter test cards: a schedule of test points, as a flight-test card lists them.

A card (YAML, top-level key ``test_card``) holds the flight condition common to every point
(air density [kg/m^3], the root freeplay half-gap [deg], the seed) and the points, each an
airspeed U [m/s], a dwell time [s] and an excitation: ``none``; ``turbulence`` (vertical
turbulence: model von_karman|dryden, sigma_m_s sigma_w [m/s], length_m L_w [m]); or an
actuator excitation ``chirp`` (amplitude_deg, f0_hz, f1_hz, duration_s), ``multisine``
(amplitude_deg, frequencies_hz: a list or a grid {from_hz, to_hz, step_hz}) or ``doublet`` (amplitude_deg, duration_s), with start_s
measured from the point's start and an optional background turbulence under it.
Points come as a list (``points``) or a ``sweep`` (from_m_s, to_m_s, step_m_s) over the
``defaults``; a key a point leaves out is taken from ``defaults``.

``TestCard.schedule()`` is the plant-side API (ROS-free): the timed setting changes
(:class:`ScheduleStep`: at sim time t, set airspeed, turbulence, excitation) that run the card.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["EXCITATION_KINDS", "TURBULENCE_KINDS", "PointExcitation", "TestPoint", "TestCard",
           "ScheduleStep", "load_test_card", "parse_test_card"]

EXCITATION_KINDS = ("none", "turbulence", "chirp", "multisine", "doublet")
TURBULENCE_KINDS = ("von_karman", "dryden")
_EXC_KEYS = {"kind", "model", "sigma_m_s", "length_m", "amplitude_deg", "f0_hz", "f1_hz",
             "frequencies_hz", "start_s", "duration_s", "turbulence_sigma_m_s"}
_POINT_KEYS = {"airspeed_m_s", "dwell_s", "excitation"}
_CARD_KEYS = {"name", "description", "air_density_kg_m3", "freeplay_deg", "seed", "defaults",
              "points", "sweep", "sample_rate_hz"}


def _num(where: str, value, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{where}: {value!r} must be finite")
    if positive and v <= 0.0:
        raise ValueError(f"{where}: {value!r} must be > 0")
    if nonneg and v < 0.0:
        raise ValueError(f"{where}: {value!r} must be >= 0")
    return v


@dataclass(frozen=True)
class PointExcitation:
    """The excitation of one test point. kind: one of EXCITATION_KINDS. Turbulence: model,
    sigma_m_s [m/s], length_m [m] (``turbulence`` kind, or turbulence_sigma_m_s > 0 under an
    actuator excitation, with the same model and length). Actuator excitations on the
    command delta: amplitude [rad] (from amplitude_deg), f0/f1 [Hz], frequencies [Hz],
    start_s after the point's start [s], duration_s [s]."""

    kind: str = "none"
    model: str = "von_karman"
    sigma_m_s: float = 0.0
    length_m: float = 50.0
    amplitude_rad: float = 0.0
    f0_hz: float | None = None
    f1_hz: float | None = None
    frequencies_hz: tuple = ()
    start_s: float = 0.0
    duration_s: float | None = None

    @property
    def on_actuator(self) -> bool:
        return self.kind in ("chirp", "multisine", "doublet")

    @property
    def turbulence(self) -> tuple | None:
        """(model, sigma_w [m/s], L_w [m]) of the point's turbulence, or None."""
        return (self.model, self.sigma_m_s, self.length_m) if self.sigma_m_s > 0.0 else None

    def to_dict(self) -> dict:
        d = {"kind": self.kind}
        if self.turbulence:
            d.update(model=self.model, sigma_m_s=self.sigma_m_s, length_m=self.length_m)
        if self.on_actuator:
            d.update(amplitude_deg=math.degrees(self.amplitude_rad), f0_hz=self.f0_hz,
                     f1_hz=self.f1_hz, frequencies_hz=list(self.frequencies_hz),
                     start_s=self.start_s, duration_s=self.duration_s)
        return d


@dataclass(frozen=True)
class TestPoint:
    """One test point: airspeed U [m/s], dwell [s], excitation."""

    airspeed_m_s: float
    dwell_s: float
    excitation: PointExcitation = field(default_factory=PointExcitation)

    __test__ = False   # not a pytest class


@dataclass(frozen=True)
class ScheduleStep:
    """A timed setting change of the plant: from sim time ``time_s`` [s] to ``end_s`` run test
    point ``index`` at ``airspeed_m_s`` with ``turbulence`` (model, sigma_w, L_w, seed) or None
    (turbulence off), and ``excitation`` (kind and keyword arguments of
    dynamics.excitation.make_excitation, start_s in sim time) or None."""

    index: int
    time_s: float
    end_s: float
    airspeed_m_s: float
    turbulence: tuple | None
    excitation: dict | None


@dataclass(frozen=True)
class TestCard:
    """A validated card: name, air density rho [kg/m^3], freeplay half-gap [rad], seed, points."""

    name: str
    points: tuple
    air_density_kg_m3: float = 1.225
    freeplay_rad: float = 0.0
    seed: int = 0
    sample_rate_hz: float = 2000.0
    description: str = ""

    __test__ = False

    @property
    def duration_s(self) -> float:
        return float(sum(p.dwell_s for p in self.points))

    def schedule(self) -> tuple:
        """The card as timed setting changes (ScheduleStep per point, back to back from t = 0).
        Each point's turbulence seed is seed + point index (a rerun gives the same card)."""
        steps, t = [], 0.0
        for i, p in enumerate(self.points):
            e = p.excitation
            turb = None if e.turbulence is None else (*e.turbulence, self.seed + i)
            exc = None
            if e.on_actuator:
                exc = {"kind": e.kind, "amplitude_rad": e.amplitude_rad, "f0_hz": e.f0_hz,
                       "f1_hz": e.f1_hz, "start_s": t + e.start_s, "duration_s": e.duration_s,
                       "frequencies_hz": list(e.frequencies_hz) or None}
            steps.append(ScheduleStep(i, t, t + p.dwell_s, p.airspeed_m_s, turb, exc))
            t += p.dwell_s
        return tuple(steps)

    def shortened(self, airspeeds=None, dwell_s: float | None = None) -> "TestCard":
        """The same card on a subset of its points (those at ``airspeeds``) and/or another
        dwell: the tests' short cards."""
        pts = [p for p in self.points if airspeeds is None
               or any(abs(p.airspeed_m_s - u) < 1e-9 for u in airspeeds)]
        if not pts:
            raise ValueError(f"airspeeds {airspeeds!r}: no point of card {self.name!r} there")
        if dwell_s is not None:
            pts = [TestPoint(p.airspeed_m_s, _num("dwell_s", dwell_s, positive=True),
                             p.excitation) for p in pts]
        import dataclasses

        return dataclasses.replace(self, points=tuple(pts))

    def to_dict(self) -> dict:
        return {"name": self.name, "air_density_kg_m3": self.air_density_kg_m3,
                "freeplay_deg": math.degrees(self.freeplay_rad), "seed": self.seed,
                "sample_rate_hz": self.sample_rate_hz,
                "points": [{"airspeed_m_s": p.airspeed_m_s, "dwell_s": p.dwell_s,
                            "excitation": p.excitation.to_dict()} for p in self.points]}


def _excitation(where: str, raw) -> PointExcitation:
    if raw is None:
        return PointExcitation()
    if isinstance(raw, str):
        raw = {"kind": raw}
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: {raw!r} is not a mapping")
    unknown = set(raw) - _EXC_KEYS
    if unknown:
        raise ValueError(f"{where}.{sorted(unknown)[0]}: unknown key (known: {sorted(_EXC_KEYS)})")
    kind = raw.get("kind", "none")
    if kind not in EXCITATION_KINDS:
        raise ValueError(f"{where}.kind: {kind!r}, choose one of {EXCITATION_KINDS}")
    model = raw.get("model", "von_karman")
    if model not in TURBULENCE_KINDS:
        raise ValueError(f"{where}.model: {model!r}, choose one of {TURBULENCE_KINDS}")
    length = _num(f"{where}.length_m", raw.get("length_m", 50.0), positive=True)
    if kind == "turbulence":
        sigma = _num(f"{where}.sigma_m_s", raw.get("sigma_m_s", 1.0), positive=True)
    else:
        sigma = _num(f"{where}.turbulence_sigma_m_s", raw.get("turbulence_sigma_m_s", 0.0),
                     nonneg=True)
    kw = {"kind": kind, "model": model, "sigma_m_s": sigma, "length_m": length}
    if kind in ("chirp", "multisine", "doublet"):
        def need(key):
            if raw.get(key) is None:
                raise ValueError(f"{where}.{key}: needed by a {kind} excitation")
            return raw[key]

        kw["amplitude_rad"] = math.radians(_num(f"{where}.amplitude_deg", need("amplitude_deg"),
                                                positive=True))
        kw["start_s"] = _num(f"{where}.start_s", raw.get("start_s", 0.0), nonneg=True)
        if kind == "chirp":
            kw["f0_hz"] = _num(f"{where}.f0_hz", need("f0_hz"), positive=True)
            kw["f1_hz"] = _num(f"{where}.f1_hz", need("f1_hz"), positive=True)
            kw["duration_s"] = _num(f"{where}.duration_s", need("duration_s"), positive=True)
        elif kind == "doublet":
            kw["duration_s"] = _num(f"{where}.duration_s", need("duration_s"), positive=True)
        else:
            fr = need("frequencies_hz")
            if isinstance(fr, dict):   # a grid: {from_hz, to_hz, step_hz}
                if set(fr) != {"from_hz", "to_hz", "step_hz"}:
                    raise ValueError(f"{where}.frequencies_hz: a grid needs exactly from_hz, "
                                     f"to_hz, step_hz, got {sorted(fr)}")
                f0 = _num(f"{where}.frequencies_hz.from_hz", fr["from_hz"], positive=True)
                f1 = _num(f"{where}.frequencies_hz.to_hz", fr["to_hz"], positive=True)
                st = _num(f"{where}.frequencies_hz.step_hz", fr["step_hz"], positive=True)
                if f1 < f0:
                    raise ValueError(f"{where}.frequencies_hz.to_hz {f1!r} is below from_hz {f0!r}")
                fr = [f0 + k * st for k in range(int(math.floor((f1 - f0) / st + 1e-9)) + 1)]
            if not isinstance(fr, list) or not fr:
                raise ValueError(f"{where}.frequencies_hz: {fr!r} is not a non-empty list")
            kw["frequencies_hz"] = tuple(_num(f"{where}.frequencies_hz[{j}]", f, positive=True)
                                         for j, f in enumerate(fr))
            if raw.get("duration_s") is not None:
                kw["duration_s"] = _num(f"{where}.duration_s", raw["duration_s"], positive=True)
    return PointExcitation(**kw)


def _point(where: str, raw: dict, defaults: dict) -> TestPoint:
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: {raw!r} is not a mapping")
    merged = {**defaults, **raw}
    unknown = set(merged) - _POINT_KEYS
    if unknown:
        raise ValueError(f"{where}.{sorted(unknown)[0]}: unknown key (known: {sorted(_POINT_KEYS)})")
    if "airspeed_m_s" not in merged:
        raise ValueError(f"{where}.airspeed_m_s: missing")
    if "dwell_s" not in merged:
        raise ValueError(f"{where}.dwell_s: missing (in the point or in defaults)")
    u = _num(f"{where}.airspeed_m_s", merged["airspeed_m_s"], nonneg=True)
    dwell = _num(f"{where}.dwell_s", merged["dwell_s"], positive=True)
    return TestPoint(u, dwell, _excitation(f"{where}.excitation", merged.get("excitation")))


def parse_test_card(data, source: str = "test card") -> TestCard:
    """A TestCard from the YAML mapping (top-level key ``test_card``); errors name the key."""
    if not isinstance(data, dict) or "test_card" not in data:
        raise ValueError(f"{source}: expected a top-level key 'test_card'")
    c = data["test_card"]
    if not isinstance(c, dict):
        raise ValueError(f"{source}: test_card is not a mapping")
    unknown = set(c) - _CARD_KEYS
    if unknown:
        raise ValueError(f"{source}: test_card.{sorted(unknown)[0]}: unknown key "
                         f"(known: {sorted(_CARD_KEYS)})")
    defaults = c.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise ValueError(f"{source}: test_card.defaults is not a mapping")
    if ("points" in c) == ("sweep" in c):
        raise ValueError(f"{source}: test_card needs exactly one of 'points' and 'sweep'")
    if "sweep" in c:
        s = c["sweep"]
        if not isinstance(s, dict) or set(s) - {"from_m_s", "to_m_s", "step_m_s"}:
            raise ValueError(f"{source}: test_card.sweep: expected from_m_s, to_m_s, step_m_s")
        u0 = _num("test_card.sweep.from_m_s", s.get("from_m_s"), nonneg=True)
        u1 = _num("test_card.sweep.to_m_s", s.get("to_m_s"), nonneg=True)
        du = _num("test_card.sweep.step_m_s", s.get("step_m_s"), positive=True)
        if u1 < u0:
            raise ValueError(f"{source}: test_card.sweep.to_m_s {u1!r} is below from_m_s {u0!r}")
        n = int(math.floor((u1 - u0) / du + 1e-9)) + 1
        raws = [{"airspeed_m_s": u0 + i * du} for i in range(n)]
    else:
        raws = c["points"]
        if not isinstance(raws, list) or not raws:
            raise ValueError(f"{source}: test_card.points: expected a non-empty list")
    points = tuple(_point(f"{source}: test_card.points[{i}]", r, defaults)
                   for i, r in enumerate(raws))
    seed = c.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{source}: test_card.seed: {seed!r} must be an integer >= 0")
    name = c.get("name", Path(source).stem)
    return TestCard(
        name=str(name), points=points,
        air_density_kg_m3=_num("test_card.air_density_kg_m3", c.get("air_density_kg_m3", 1.225),
                               nonneg=True),
        freeplay_rad=math.radians(_num("test_card.freeplay_deg", c.get("freeplay_deg", 0.0),
                                       nonneg=True)),
        seed=seed,
        sample_rate_hz=_num("test_card.sample_rate_hz", c.get("sample_rate_hz", 2000.0),
                            positive=True),
        description=str(c.get("description", "")))


def load_test_card(path) -> TestCard:
    """Load and validate a test card YAML file (strict: duplicate keys are errors)."""
    from flutter_sim.config.yaml_file import load_yaml_file

    p = Path(path)
    return parse_test_card(load_yaml_file(p), str(p))
