"""sim_node flies a test card (issue 16, the node side): a real sim_node process on the suite's
DDS domain + 28 / + 29, recording a real MCAP bag read back by rosbags.

- A 3-point card (120, 124, 128 m/s, 3 s each, von Karman turbulence sigma_w 1 m/s; the
  last point adds a multisine on the actuator): the node flies it to its end and exits 0 on
  its own (the run ends with the card); the bag has card_start, point_start / point_end for
  each point at exactly the card's sim times (point k starts at sample 3 k fs), card_end
  'completed', and for each point a ground_truth at the point's airspeed as the first truth
  at or after the point's start (what the scorer takes); the sample_block airspeed column
  steps at those samples and the actuator moves only in the excited point; bag metadata names
  the card. ``flutter-sim monitor BAG --out EST`` then ``flutter-sim score BAG EST`` grades
  the three points: critical-mode frequency within 1 % of the truth (analysis.flutter: the
  linear modes), a finite damping error at each point.
- A card whose second point is above the flutter speed (150 m/s > U_f 140.4 m/s, 0.05 deg
  freeplay): the point diverges, the card is knocked off (point_end diverged, card_end
  'diverged'), nothing of a later point is flown, the plant halts (sample_block stops far
  short of the card's length); ``~/run_test_card`` (std_srvs/Trigger) then flies the card again
  from its first point (a second card_start, the 130 m/s point from sim time 0).

Timing margins (a CPU burner on one core): the node runs at factor 1 (9 s of card); waits
are 120 s for the model build plus the card; nothing here depends on wall-clock pacing (the
events carry the sample's stamp, the truth is matched by stamp)."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from . import RosSide, log_text, only_bag, sample_block_rows, start_node, stop_node, suite_domain

FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"
FS = 2000
DWELL_S = 3.0

CARD = """test_card:
  name: node_short
  air_density_kg_m3: 1.225
  freeplay_deg: 0.0
  seed: 5
  defaults:
    dwell_s: %(dwell)s
    excitation: {kind: turbulence, model: von_karman, sigma_m_s: 1.0, length_m: 50.0}
  points:
    - {airspeed_m_s: 120.0}
    - {airspeed_m_s: 124.0}
    - airspeed_m_s: 128.0
      excitation:
        kind: multisine
        amplitude_deg: 0.3
        frequencies_hz: {from_hz: 60.0, to_hz: 170.0, step_hz: 0.25}
        turbulence_sigma_m_s: 1.0
        model: von_karman
        length_m: 50.0
""" % {"dwell": DWELL_S}

DIVERGING = """test_card:
  name: node_diverging
  air_density_kg_m3: 1.225
  freeplay_deg: 0.05
  seed: 6
  defaults:
    dwell_s: 2.0
    excitation: {kind: turbulence, model: von_karman, sigma_m_s: 1.0, length_m: 50.0}
  points:
    - {airspeed_m_s: 130.0}
    - {airspeed_m_s: 150.0, dwell_s: 20.0}
    - {airspeed_m_s: 120.0}
"""


def _events(bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/run_events"]
        return [json.loads(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=conns)]


def _samples(bag):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/sample_block"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    return sample_block_rows(msgs)


def _cli(*args):
    r = subprocess.run([str(FLUTTER_SIM), *map(str, args)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_node_flies_a_card_and_score_grades_it(tmp_path):
    from flutter_sim.bag.monitor_io import read_run

    card = tmp_path / "card.yaml"
    card.write_text(CARD)
    proc = start_node(tmp_path, suite_domain(28), {
        "test_card": str(card), "record_dir": str(tmp_path / "runs")})
    try:
        assert proc.wait(120) == 0, log_text(proc)[-3000:]   # the run ends with the card
    finally:
        stop_node(proc)
    bag = only_bag(tmp_path / "runs")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert json.loads(info["custom_data"]["flutter_sim.parameters"])["test_card"] == str(card)

    ev = [e for e in _events(bag) if e["event"] in ("card_start", "point_start", "point_end",
                                                    "card_end")]
    assert [e["event"] for e in ev] == ["card_start"] + ["point_start", "point_end"] * 3 + [
        "card_end"], [e["event"] for e in ev]
    assert ev[0]["card"] == "node_short" and ev[-1]["reason"] == "completed"
    starts = [e for e in ev if e["event"] == "point_start"]
    ends = [e for e in ev if e["event"] == "point_end"]
    assert [e["airspeed_m_s"] for e in starts] == [120.0, 124.0, 128.0]
    assert [e["point"] for e in starts] == [0, 1, 2]
    # each point starts at the card's sim time (sample 3 k fs) and ends one sample before
    # the next: the events are the samples' own times
    for k, (s, e) in enumerate(zip(starts, ends)):
        assert s["sim_time_s"] == pytest.approx(k * DWELL_S, abs=0.5 / FS)
        assert e["sim_time_s"] == pytest.approx((k + 1) * DWELL_S - 1 / FS, abs=0.5 / FS)
        assert not e["diverged"]

    stamps, col = _samples(bag)
    n = col["sim_time_s"].size
    assert n == int(3 * DWELL_S * FS)                       # the whole card, nothing after
    u = col["inputs.airspeed_m_s"]
    for k, (s, e) in enumerate(zip(starts, ends)):
        i0 = int(round(s["sim_time_s"] * FS))
        assert np.all(u[i0:i0 + int(DWELL_S * FS)] == s["airspeed_m_s"])
        # the event's time is the ROS time of the point's first sample
        assert abs(stamps[i0] * 1e-9 - s["time_s"]) < 1e-6
    act = col["inputs.actuator_rad"]
    i2 = int(2 * DWELL_S * FS)
    assert np.all(act[:i2] == 0.0) and np.std(act[i2:]) > 1e-4   # the excited point only

    run = read_run([bag])
    for s in starts:
        first = next(kv for t, kv in run.truths if t >= s["time_s"] - 1e-9)
        assert first["airspeed_m_s"] == s["airspeed_m_s"]

    est = tmp_path / "estimates"
    _cli("monitor", bag, "--out", est)
    score = json.loads(_cli("score", bag, est, "--json"))
    pts = score["points"]
    assert [p["airspeed_m_s"] for p in pts] == [120.0, 124.0, 128.0]
    for p in pts:
        # true modes: 120.09 / 119.12 / 118.10 Hz (analysis.flutter at these speeds)
        assert abs(p["frequency_error"]) <= 0.01, p
        assert np.isfinite(p["damping_error"]), p


def test_a_diverging_point_ends_the_card(tmp_path):
    card = tmp_path / "diverging.yaml"
    card.write_text(DIVERGING)
    proc = start_node(tmp_path, suite_domain(29), {
        "test_card": str(card), "record_dir": str(tmp_path / "runs")})
    try:
        t_end = time.monotonic() + 120.0
        while "divergent flutter" not in log_text(proc) and time.monotonic() < t_end:
            assert proc.poll() is None, log_text(proc)[-3000:]
            time.sleep(0.5)
        assert "divergent flutter" in log_text(proc), log_text(proc)[-3000:]
        time.sleep(1.0)     # halted: nothing more is integrated
        # ~/run_test_card flies the card again from its first point (a new episode)
        from std_srvs.srv import Trigger

        ros = RosSide(suite_domain(29))
        try:
            cli = ros.node.create_client(Trigger, "/sim_node/run_test_card")
            assert ros.spin_until(cli.service_is_ready, 30.0)
            reply = ros.wait_future(cli.call_async(Trigger.Request()), 30.0)
            assert reply.success and "node_diverging" in reply.message, reply.message
            ros.spin_for(1.0)
        finally:
            ros.close()
    finally:
        assert stop_node(proc) == 0, log_text(proc)[-3000:]
    bag = only_bag(tmp_path / "runs")
    ev_all = [e for e in _events(bag) if e["event"] in ("card_start", "point_start", "point_end",
                                                        "card_end")]
    # the second flight (the service's): card_start, then the 130 m/s point from sample 0
    k = [i for i, e in enumerate(ev_all) if e["event"] == "card_start"]
    assert len(k) == 2, ev_all
    again = ev_all[k[1]:]
    assert [e["event"] for e in again[:2]] == ["card_start", "point_start"], again
    assert again[1]["airspeed_m_s"] == 130.0 and again[1]["sim_time_s"] == 0.0
    ev = ev_all[:k[1]]
    assert [e["event"] for e in ev] == ["card_start", "point_start", "point_end",
                                        "point_start", "point_end", "card_end"], ev
    assert ev[-2]["diverged"] and ev[-2]["airspeed_m_s"] == 150.0
    assert ev[-1]["reason"] == "diverged" and ev[-1]["point"] == 1
    stamps, col = _samples(bag)
    first = stamps * 1e-9 <= ev[-1]["time_s"] + 1e-9        # the first flight's samples
    t = col["sim_time_s"][first]
    # halted inside the 150 m/s point (2 s to 22 s), never reaching the 120 m/s point
    assert 2.0 < t[-1] < 22.0 and t[-1] == pytest.approx(ev[-1]["sim_time_s"], abs=1e-9)
    assert np.all(col["inputs.airspeed_m_s"][first][t >= 2.0] == 150.0)
    assert np.all(col["inputs.airspeed_m_s"][~first] == 130.0)   # the second flight's 1 s
