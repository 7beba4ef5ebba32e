"""The reference monitor on recorded test-card bags, graded by ``flutter-sim score`` against
the recorded ground truth (issue 16 acceptance, on shortened cards; the full card is
bench/bench_monitor.py):

- the default card's points 116-128 m/s (20 s each, von Karman 1 m/s + 0.6 deg multisine):
  critical-mode frequency within 1 % and damping within 20 % (or 0.0005 absolute) of the
  ground truth at every point; the flutter speed predicted after 128 m/s (<= 130) within 3 %
  of the true 140.4 m/s, its interval covering it;
- the freeplay card (0.05 deg; 120 and 130 m/s damped, 144 m/s above U_f): the onset called
  within 1 s of the start of the point above U_f, no alarm on the damped points; the card
  ends at the divergence (a 'diverged' run event);
- a deliberately wrong monitor (the same estimates with damping x 2, in a bag of its own):
  score reports +100 % damping error and fails every point.
Bags are real MCAP files written by the recorder, read back by rosbags through the CLI."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"


def _run(*args):
    r = subprocess.run([str(FLUTTER_SIM), *map(str, args)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.fixture(scope="module")
def model():
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    return build_aeroelastic_model(load_fin_config(None), "fm")


@pytest.fixture(scope="module")
def default_bag(tmp_path_factory, model):
    from flutter_sim.cli.test_card import record_card
    from flutter_sim.config.test_card import load_test_card
    from flutter_sim.monitor.flutter_monitor import FlutterMonitor

    card = load_test_card(REPO / "config" / "test_cards" / "default.yaml").shortened(
        [116.0, 120.0, 124.0, 128.0])
    bag = tmp_path_factory.mktemp("card") / "default_short"
    record_card(model, card, bag, FlutterMonitor())
    return bag


def test_default_card_estimates_and_prediction(default_bag, tmp_path):
    out = tmp_path / "score.json"
    _run("score", default_bag, "--json-out", out, "--plot", tmp_path / "score.png")
    score = json.loads(out.read_text())
    pts = score["points"]
    assert [p["airspeed_m_s"] for p in pts] == [116.0, 120.0, 124.0, 128.0]
    for p in pts:
        assert abs(p["frequency_error"]) <= 0.01, p                       # 1 %
        tol = max(0.20 * abs(p["true_damping_ratio"]), 0.0005)            # 20 % or 0.05 %
        assert abs(p["damping_error_abs"]) <= tol, p
    last = pts[-1]
    assert last["true_flutter_speed_m_s"] == pytest.approx(140.4, abs=0.1)
    assert abs(last["flutter_speed_error"]) <= 0.03, last                 # 3 %
    assert last["interval_covers"], last
    assert score["lco"]["false_alarms"] == 0
    assert (tmp_path / "score.png").stat().st_size > 10_000


def test_wrong_monitor_is_reported(default_bag, tmp_path):
    from flutter_sim.bag.recorder import BagRecorder
    from flutter_sim.bag.monitor_io import encode_estimates
    from flutter_sim.bag.monitor_io import read_run
    from flutter_sim.ros import messages as m

    rows = read_run([default_bag]).estimates
    wrong = tmp_path / "wrong"
    with BagRecorder(wrong) as rec:          # a monitor recording its own estimates bag
        rec.add_topic("/bad_monitor/estimates", m.FLOAT64_MULTIARRAY,
                      m.message_definition(m.FLOAT64_MULTIARRAY))
        for r in rows:
            r = dict(r, damping_ratio=2 * r["damping_ratio"])
            rec.write("/bad_monitor/estimates", int(r["stamp_s"] * 1e9), encode_estimates([r]))
    out = tmp_path / "wrong.json"
    text = _run("score", default_bag, wrong, "--estimates", "/bad_monitor/estimates",
                "--json-out", out)
    score = json.loads(out.read_text())
    good = json.loads(_run("score", default_bag, "--json"))
    for p, g in zip(score["points"], good["points"]):
        # (1 + e_wrong) = 2 (1 + e_good): the doubling shows as it is
        assert 1 + p["damping_error"] == pytest.approx(2 * (1 + g["damping_error"]), rel=1e-9)
        assert not p["damping_ok"]
    assert "z" not in "".join(line.split()[7] for line in text.splitlines()[1:5])


@pytest.fixture(scope="module")
def lco_bag(tmp_path_factory, model):
    from flutter_sim.cli.test_card import record_card
    from flutter_sim.config.test_card import load_test_card
    from flutter_sim.monitor.flutter_monitor import FlutterMonitor

    card = load_test_card(REPO / "config" / "test_cards" / "freeplay_lco.yaml")
    bag = tmp_path_factory.mktemp("lco") / "lco"
    summary = record_card(model, card, bag, FlutterMonitor())
    return bag, summary


def test_onset_detected_within_a_second_and_no_false_alarm(lco_bag):
    bag, summary = lco_bag
    assert summary["diverged"] and len(summary["points"]) == 3        # the card was knocked off
    score = json.loads(_run("score", bag, "--json"))
    lco = score["lco"]
    start_144 = next(p for p in score["points"] if p["airspeed_m_s"] == 144.0)
    assert start_144["margin_m_s"] < 0
    assert lco["detected"] and 0.0 <= lco["latency_s"] <= 1.0, lco    # within 1 s (issue 16)
    assert lco["false_alarms"] == 0, lco                              # none at 120, 130 m/s
