"""A test card flown by the plant offline (flutter_sim/plant/test_card.py, ROS-free): the
points' settings apply exactly at the card's sample times whatever the driver's batches, the
run events carry those samples, and the card's settings (freeplay, run length) are taken."""

import numpy as np
import pytest

CARD = """test_card:
  name: plant_short
  freeplay_deg: 0.02
  seed: 4
  defaults:
    dwell_s: 0.5
    excitation: {kind: turbulence, model: von_karman, sigma_m_s: 1.0, length_m: 50.0}
  points:
    - {airspeed_m_s: 110.0}
    - {airspeed_m_s: 115.0, excitation: {kind: chirp, amplitude_deg: 0.1, f0_hz: 60.0, f1_hz: 160.0, duration_s: 0.4}}
"""


@pytest.mark.parametrize("batch", [1000, 137])
def test_card_points_apply_at_their_samples(tmp_path, batch):
    from flutter_sim.plant import Plant
    from flutter_sim.ros.parameters import defaults

    path = tmp_path / "card.yaml"
    path.write_text(CARD)
    p = defaults() | {"test_card": str(path)}
    plant = Plant(p, warm=False)
    assert plant.p["freeplay_deg"] == pytest.approx(0.02) and plant.p["duration_s"] == 1.0
    fs = plant.fs
    while plant.pacer.integrated < int(1.0 * fs):
        plant.integrate(batch)
    plant.anchor(0)
    due = plant.take(int(1.0 * fs), flush=True)
    plant._release_card_events()
    rows = np.concatenate([b[0] for b in due.blocks])
    names = plant.channels + ["inputs.command_rad", "inputs.actuator_rad",
                              "inputs.disturbance_nm", "inputs.airspeed_m_s", "inputs.gust_m_s"]
    u = rows[:, names.index("inputs.airspeed_m_s")]
    act = rows[:, names.index("inputs.actuator_rad")]
    half = int(0.5 * fs)
    assert np.all(u[:half] == 110.0) and np.all(u[half:2 * half] == 115.0)
    assert np.all(act[:half] == 0.0) and np.abs(act[half:2 * half]).max() > 1e-4
    ev = [(k, e) for k, e in plant.events if k in ("card_start", "point_start", "point_end",
                                                   "card_end")]
    assert [k for k, _ in ev] == ["card_start", "point_start", "point_end", "point_start",
                                  "point_end", "card_end"]
    assert [e["sample_index"] for _, e in ev] == [0, 0, half - 1, half, 2 * half - 1, 2 * half - 1]
    assert ev[3][1]["time_s"] == pytest.approx(0.5, abs=1e-12)   # stamps from 0 at sample 0
    assert ev[-1][1]["reason"] == "completed"


def test_bad_card_is_refused_with_its_reason(tmp_path):
    from flutter_sim.plant.test_card import check_card

    assert "is not a file" in check_card(str(tmp_path / "none.yaml"), {"publish_rate_hz": 400})
    bad = tmp_path / "bad.yaml"
    bad.write_text(CARD.replace("dwell_s: 0.5", "dwell_s: 0"))
    assert "dwell_s" in check_card(str(bad), {"publish_rate_hz": 400})
    assert check_card("", {}) is None
