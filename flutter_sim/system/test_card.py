"""Run a test card (config/test_card.py) on a Simulator, ROS-free: the plant side of a card.

``apply_step(sim, step, air_density)`` makes one ScheduleStep's setting changes on a
Simulator (airspeed step at matched Mach, turbulence on/off with the point's seed, actuator
excitation); ``run_test_card`` yields the card as events, in sim-time order:

    ("point_start", step)              before the point's first sample
    ("block", step, SampleBlock)       every ``block_s`` of sim time
    ("point_end", step, diverged)      after its last sample, or at divergence

A point that diverges (|alpha| above the bound) ends the card there: the last event is its
``point_end`` with diverged True (the test is knocked off, nothing more is flown).
"""

from __future__ import annotations


__all__ = ["apply_step", "make_simulator", "run_test_card", "card_needs_actuator"]


def card_needs_actuator(card) -> bool:
    return any(p.excitation.on_actuator for p in card.points)


def make_simulator(model, card, *, integrator: str = "exact",
                   amplitude_bound_rad: float = 0.5, damping: float | None = None):
    """A Simulator for ``card``: its freeplay, density and sample rate, at the first point's
    airspeed, from rest; a 100 Hz second-order actuator when a point excites the actuator."""
    from flutter_sim.dynamics.actuator import Actuator
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator

    u0 = card.points[0].airspeed_m_s
    actuator = Actuator(bandwidth_hz=100.0) if card_needs_actuator(card) else None
    return Simulator(model, FlightCondition(u0, card.air_density_kg_m3, mach=model.mach_at(u0)),
                     Freeplay(model.basis.k_alpha, card.freeplay_rad),
                     sample_rate_hz=card.sample_rate_hz, structural_damping=damping,
                     amplitude_bound_rad=amplitude_bound_rad, integrator=integrator,
                     actuator=actuator)


def apply_step(sim, step, air_density_kg_m3: float) -> None:
    """The setting changes of one test point, now: airspeed (a step at matched Mach: the
    aero lag states carry over), turbulence (restarted from the point's seed, or off), and
    the actuator excitation (or none)."""
    from flutter_sim.dynamics.excitation import make_excitation
    from flutter_sim.dynamics.simulator import FlightCondition

    u = step.airspeed_m_s
    sim.set_condition(FlightCondition(u, air_density_kg_m3, mach=sim.model.mach_at(u)))
    if step.turbulence is None:
        if sim.turbulence is not None:
            sim.set_turbulence("none")
    else:
        model, sigma, length, seed = step.turbulence
        sim.set_turbulence(model, sigma, length, seed)
    if sim.actuator is not None:
        e = step.excitation
        sim.set_excitation(None if e is None else make_excitation(
            e["kind"], e["amplitude_rad"], e["f0_hz"], e["f1_hz"], e["start_s"],
            e["duration_s"], e["frequencies_hz"]))


def run_test_card(sim, card, block_s: float = 0.05):
    """Fly ``card`` on ``sim`` (from its current state): the generator of events above."""
    fs = sim.sample_rate_hz
    n_block = max(1, int(round(block_s * fs)))
    for step in card.schedule():
        apply_step(sim, step, card.air_density_kg_m3)
        yield ("point_start", step)
        n_left = int(round((step.end_s - step.time_s) * fs))
        diverged = False
        while n_left > 0:
            block = sim.advance(min(n_block, n_left))
            n_left -= n_block
            if len(block):
                yield ("block", step, block)
            if block.diverged:
                diverged = True
                break
        yield ("point_end", step, diverged)
        if diverged:
            return


def schedule_summary(card) -> list[dict]:
    """The card's schedule as plain dicts (for run_events and bag metadata)."""
    return [{"index": s.index, "start_s": s.time_s, "end_s": s.end_s,
             "airspeed_m_s": s.airspeed_m_s,
             "turbulence": None if s.turbulence is None else list(s.turbulence),
             "excitation": s.excitation} for s in card.schedule()]


