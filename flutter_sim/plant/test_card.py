"""A test card flown by the plant (ROS-free): the card's points as the plant's scheduled
setting changes, and the run events a scorer reads.

:class:`CardRun` wraps a validated card (flutter_sim.config.test_card.TestCard) for
:class:`flutter_sim.plant.Plant`:

* :meth:`CardRun.episode_settings`: what the card fixes for a whole run (freeplay, density,
  sample rate, the first point's airspeed as a step, no parameter excitation) and the run's
  length (the plant ends the run at the card's end, as ``duration_s`` does);
* :meth:`CardRun.schedule`: per ScheduleStep of ``card.schedule()`` the changes at its sim
  time (:meth:`Plant.schedule`, applied exactly at the first sample of the point): airspeed
  (a step at matched Mach) and turbulence (model, sigma_w, L_w, the point's seed) as
  settings, the actuator excitation (any kind and tone count of the card, which the
  ``excitation_*`` parameters cannot all express) on the Simulator, as
  flutter_sim.system.test_card.apply_step does offline; then ``point_start``;
* events (``plant.events``; the driver sends them as run_events): ``card_start`` (card name,
  points), ``point_start`` / ``point_end`` (``point``, ``airspeed_m_s``, ``dwell_s``;
  point_end ``diverged``), ``card_end`` (``reason``: ``completed`` or ``diverged``). Each
  carries ``sample_index`` (of the point's first sample; point_end: its last) which the plant
  turns into ``time_s`` (ROS time of that sample) and ``sim_time_s`` once the episode has
  stamps. A point that diverges ends the card: the plant halts (the knock-off), nothing more
  is flown until a reset or a new card.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

__all__ = ["CardRun", "load_card_run", "check_card"]


def load_card_run(path: str) -> "CardRun":
    """The CardRun of the test card YAML at ``path`` (ValueError naming the file and key)."""
    from flutter_sim.config.test_card import load_test_card

    p = Path(path).expanduser()
    if not p.is_file():
        raise ValueError(f"test_card: {str(path)!r} is not a file")
    return CardRun(load_test_card(p), str(p))


def check_card(path: str, settings: dict) -> str | None:
    """None when the card at ``path`` can be flown with ``settings`` (the node's parameters),
    else the reason ('' always passes: no card)."""
    if not path:
        return None
    try:
        run = load_card_run(path)
    except (ValueError, OSError) as exc:
        return f"test_card {path!r}: {exc}"
    fs, rate = int(run.card.sample_rate_hz), int(settings.get("publish_rate_hz", 1))
    if rate > fs or fs % rate:
        return (f"test_card {path!r}: its sample rate {fs} Hz is not a multiple of "
                f"publish_rate_hz {rate} Hz")
    return None


class CardRun:
    """A card being flown: the card, its file, the schedule steps, the point being flown."""

    def __init__(self, card, path: str = "") -> None:
        self.card = card
        self.path = str(path)
        self.steps = tuple(card.schedule())
        self.current = None          # the ScheduleStep being flown
        self.ended = False

    @property
    def length_s(self) -> float:
        return float(self.steps[-1].end_s)

    def episode_settings(self) -> dict:
        """The settings a card fixes for its run (plant settings by parameter name)."""
        first = self.steps[0]
        out = {"freeplay_deg": math.degrees(self.card.freeplay_rad),
               "air_density": float(self.card.air_density_kg_m3),
               "sample_rate_hz": int(round(self.card.sample_rate_hz)),
               "airspeed": float(first.airspeed_m_s), "airspeed_rate": 0.0,
               "excitation_type": "none"}
        out.update(_turbulence_settings(first))
        return out

    def metadata(self) -> dict:
        """Bag metadata ``flutter_sim.test_card``: the card's name, file, card and schedule."""
        from flutter_sim.system.test_card import schedule_summary

        return {"name": self.card.name, "path": self.path,
                "card": json.dumps(self.card.to_dict()),
                "schedule": json.dumps(schedule_summary(self.card))}

    def schedule(self, fs: float) -> list:
        """(sim time [s], settings changes, hook) per point, for Plant.schedule; the last
        entry, at the card's last sample, ends it."""
        self.current, self.ended = None, False
        items = [(s.time_s, _turbulence_settings(s) | {"airspeed": float(s.airspeed_m_s)},
                  self._starter(s)) for s in self.steps]
        last = max(self.length_s - 1.0 / fs, 0.0)
        items.append((last, {}, self._ender))
        return items

    def _starter(self, step):
        def start(plant, index: int) -> None:
            if self.current is not None:
                plant.events.append(("point_end", self._point(self.current, index - 1, False)))
            else:
                plant.events.append(("card_start", {"card": self.card.name, "path": self.path,
                                                    "points": len(self.steps),
                                                    "sample_index": index}))
            plant.sim.set_excitation(excitation_of(step))
            self.current = step
            plant.events.append(("point_start", self._point(step, index, None)))
        return start

    def _ender(self, plant, index: int) -> None:
        """At the card's last sample (the run ends after it)."""
        if self.current is not None and not self.ended:
            plant.events.append(("point_end", self._point(self.current, index, False)))
            plant.events.append(("card_end", {"card": self.card.name, "reason": "completed",
                                              "sample_index": index}))
        self.ended = True

    def diverged(self, plant, index: int) -> None:
        """The plant halted at a divergence (|alpha| above the bound) at sample ``index``:
        the point and the card end there."""
        if self.current is None or self.ended:
            return
        plant.events.append(("point_end", self._point(self.current, index, True)))
        plant.events.append(("card_end", {"card": self.card.name, "reason": "diverged",
                                          "point": self.current.index,
                                          "airspeed_m_s": self.current.airspeed_m_s,
                                          "sample_index": index}))
        self.ended = True

    @staticmethod
    def _point(step, index: int, diverged) -> dict:
        out = {"point": step.index, "airspeed_m_s": float(step.airspeed_m_s),
               "dwell_s": float(step.end_s - step.time_s), "sample_index": int(index)}
        if diverged is not None:
            out["diverged"] = bool(diverged)
        return out


def _turbulence_settings(step) -> dict:
    if step.turbulence is None:
        return {"turbulence_model": "none"}
    model, sigma, length, seed = step.turbulence
    return {"turbulence_model": str(model), "turbulence_sigma_m_s": float(sigma),
            "turbulence_length_m": float(length), "turbulence_seed": int(seed)}


def excitation_of(step):
    """The actuator excitation of a ScheduleStep (dynamics.excitation), or None."""
    from flutter_sim.dynamics.excitation import make_excitation

    e = step.excitation
    if e is None:
        return None
    return make_excitation(e["kind"], e["amplitude_rad"], e["f0_hz"], e["f1_hz"], e["start_s"],
                           e["duration_s"], e["frequencies_hz"])
