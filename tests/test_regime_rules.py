"""Regimes from the dynamics, not from windows (flutter_sim.analysis.sweep.run_case).

Facts used (see outer_region_growth_rate): the freeplay moment is k_alpha alpha minus a bounded
term, so below the linear flutter speed U_f (outer region stable) every response is bounded and
is never divergent; divergence needs U > U_f and an escape from the amplitude bound. Above U_f a
bounded chaotic transient may escape late (transient chaos), so such a case runs its whole
record and the escape time is reported. A settled call must not depend on the record length.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from flutter_sim.analysis.conditions import outer_region_growth_rate
from flutter_sim.analysis.regimes import SETTLED_REGIMES
from flutter_sim.analysis.sweep import SweepSettings, regime_map, run_case




def test_outer_region_changes_stability_at_the_state_space_flutter_speed(fm_model,
                                                                        fm_flutter_speed):
    assert outer_region_growth_rate(fm_model, fm_flutter_speed - 0.3) < 0.0
    assert outer_region_growth_rate(fm_model, fm_flutter_speed + 0.3) > 0.0


def test_gap_0p05_at_140_is_a_bounded_limit_cycle_growing_toward_the_flutter_speed(fm_model,
                                                                                   fm_flutter_speed):
    # the audit: a 3 s window called this case divergent; over 20 s it is a limit cycle (0.5 deg
    # with the Roger fit over k <= 1.5, U_f = 140.4 m/s)
    assert 140.0 < fm_flutter_speed
    long = run_case(fm_model, 140.0, 0.05, SweepSettings(max_duration_s=20.0))
    assert long.regime == "lco" and not long.diverged and math.isnan(long.escape_time_s)
    short = run_case(fm_model, 140.0, 0.05, SweepSettings(duration_s=1.0, max_duration_s=3.0))
    assert short.regime != "divergent"
    # the settled amplitude grows as U -> U_f (at U_f the outer system is neutral)
    amps = [run_case(fm_model, u, 0.05, SweepSettings(max_duration_s=20.0))
            for u in (130.0, 135.0, 138.0)] + [long]
    assert all(a.regime == "lco" for a in amps)
    a = [c.amplitude_rad for c in amps]
    assert a[0] < a[1] < a[2] < a[3]
    assert 0.1 < math.degrees(a[3]) < 1.0


# 22 cases over the Fig. 9 map: gap ratios 0.05 .. 1 across the damped, lco, chaotic and
# divergent regions; records (max_duration_s) T = 8 s, 2T, 4T.
GAPS = (0.05, 0.2, 0.6, 1.0)
SPEEDS = (130.0, 140.0, 145.0, 150.0, 155.0)
EXTRA = ((0.6, 160.0), (0.8, 160.0))
#: (transient chaos above U_f escapes at a time that round-off moves -- chaos amplifies it: the
#: (0.8, 160) case escaped at 10.80 s on one BLAS build and at 3.44 s on another -- so an
#: escape is not pinned to a time: a record that escapes is divergent, every longer record
#: sees the same escape at the same time, and every shorter one that ends before it is not
#: divergent)


def test_settled_calls_do_not_depend_on_the_record_length(fm_model, fm_flutter_speed):
    cases = [(g, u) for g in GAPS for u in SPEEDS] + list(EXTRA)
    maps = {}
    for t in (8.0, 16.0, 32.0):
        maps[t] = {}
        # one map per record length (the cartesian grid), plus the extras
        grid = regime_map(fm_model, SPEEDS, GAPS, SweepSettings(max_duration_s=t),
                          workers=2, progress=False)
        for c in grid.cases:
            maps[t][(c.gap_ratio, c.airspeed_m_s)] = c
        with threadpool_limits(1):      # as the map's workers: the same round-off
            for g, u in EXTRA:
                maps[t][(g, u)] = run_case(fm_model, u, g, SweepSettings(max_duration_s=t))
    assert len(cases) >= 20
    regimes = set()
    for key in cases:
        calls = [maps[t][key] for t in (8.0, 16.0, 32.0)]
        regimes |= {c.regime for c in calls}
        for c in calls:
            # never divergent below the flutter speed; divergent above only by an escape or a
            # steady growth
            if c.airspeed_m_s < fm_flutter_speed:
                assert c.regime != "divergent" and not c.diverged, (key, c)
            if c.diverged:
                assert c.regime == "divergent" and c.escape_time_s <= c.simulated_s + 1e-9
        escaped = [c for c in calls if c.diverged]
        if escaped and not calls[0].diverged:
            # a visible escape after the shortest record: named, and the same in every record
            # long enough to see it
            t_esc = escaped[0].escape_time_s
            for c in calls:
                if c.simulated_s >= t_esc - 1e-9:
                    assert c.diverged and c.escape_time_s == pytest.approx(t_esc), (key, c)
                else:
                    assert c.regime != "divergent", (key, c)
            continue
        assert len({c.regime for c in calls}) == 1, (key, [(c.regime, c.stop) for c in calls])
    assert {"damped", "lco", "chaotic", "divergent"} <= regimes <= set(SETTLED_REGIMES)


def test_cases_just_below_the_flutter_speed_are_never_divergent(fm_model, fm_flutter_speed):
    # 0.1-0.5 m/s below U_f the envelope still grows at 8 s and its extrapolated large-amplitude
    # rate came out positive (+0.04 /s against a linear -0.14..-0.18 /s): the window rules
    # called these divergent. Bounded by the outer region's stability, they are limit cycles.
    for u in (139.9, 140.0):
        assert u < fm_flutter_speed
        r = run_case(fm_model, u, 0.1, SweepSettings())
        assert r.regime in ("lco", "chaotic") and not r.diverged, r


def test_simulate_command_calls_a_growing_record_below_the_flutter_speed_bounded(capsys):
    # the audit's 3 s run of gap ratio 0.05 at 140 m/s (s = 0.005 deg): growing, not divergent
    import json

    from flutter_sim.cli import main

    assert main(["simulate", "--airspeed", "140", "--freeplay-deg", "0.005", "--duration", "3",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outer_growth_1_s"] < 0.0 and not out["diverged"]
    assert out["regime"] != "divergent"
