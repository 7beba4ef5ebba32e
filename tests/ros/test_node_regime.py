"""The live regime of a real sim_node run, heard from another process over DDS: it does not
flap, ``divergent`` and ERROR come only with the halt, a bounded large-amplitude response is
lco with WARN (issue 8, item 7). Default gap ratio 0.05 (freeplay 0.005 deg, alpha0 0.1 deg):
Fig. 6 puts a limit cycle at 130 m/s that grows toward a larger one at 135-140; above the
linear flutter speed (140.4 m/s) it grows to the amplitude bound (10 deg)."""

import json

import pytest

from . import RosSide, latched_qos, log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(20)


def _run(tmp_path, airspeed, duration, **extra):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from std_msgs.msg import String

    ros = RosSide(DOMAIN)
    got = {"regime": [], "diag": [], "events": []}
    n = ros.node
    n.create_subscription(String, "/regime", lambda m: got["regime"].append(m.data), latched_qos(10))
    n.create_subscription(String, "/run_events", lambda m: got["events"].append(json.loads(m.data)),
                          latched_qos(50))

    def on_diag(msg):
        for st in msg.status:
            if st.name == "/sim_node: regime":
                vals = {kv.key: kv.value for kv in st.values}
                got["diag"].append((float(vals["sim_time_s"]), st.level, st.message, vals))
    n.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    proc = start_node(tmp_path, DOMAIN, {"airspeed": airspeed, "duration_s": duration,
                                         "record": False, **extra})
    try:
        ros.spin_until(lambda: proc.poll() is not None, 120.0)
        ros.spin_for(0.5)
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    got["levels"] = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
                     "ERROR": DiagnosticStatus.ERROR}
    got["log"] = log_text(proc)
    return got


@pytest.mark.parametrize("airspeed", [140.0])   # 130 m/s and others: tests/test_regimes.py
def test_bounded_response_is_lco_with_warn_and_does_not_flap(tmp_path, airspeed):
    got = _run(tmp_path, airspeed, 4.0)
    assert got["regime"] == ["lco"], got["regime"]
    diags = got["diag"]
    assert diags, got["log"][-2000:]
    assert {(lvl, msg) for _, lvl, msg, _ in diags} == {(got["levels"]["WARN"], "lco")}
    # nothing before a settled window: 0.5 s settle + 0.5 s window
    assert diags[0][0] >= 1.0
    assert not [e for e in got["events"] if e["event"] == "diverged"]


def test_divergent_and_error_only_with_the_halt(tmp_path):
    got = _run(tmp_path, 145.0, 6.0)
    assert got["regime"] == ["lco", "divergent"], got["regime"]
    halts = [e for e in got["events"] if e["event"] == "diverged"]
    assert len(halts) == 1, got["events"]
    t_halt = halts[0]["sim_time_s"]   # sim time since the episode start, as the diagnostics
    errors = [t for t, lvl, _, _ in got["diag"] if lvl == got["levels"]["ERROR"]]
    assert errors and min(errors) >= t_halt - 1e-9
    before = [(lvl, msg, v["growing"]) for t, lvl, msg, v in got["diag"] if t < t_halt]
    assert before and all(lvl == got["levels"]["WARN"] and msg == "lco" for lvl, msg, _ in before)
    assert float(before[-1][2]) == 1.0     # flagged as growing before the halt
    assert "divergent flutter at 145 m/s" in got["log"]


def test_a_run_that_diverges_while_warming_is_reported_and_ends(tmp_path):
    """Linear fin at 160 m/s, factor 5: the growth (about 12 /s) reaches the amplitude bound
    (50 x alpha0 = 5 deg) within the first lead the node integrates before its clock starts.
    On main that halt was never reported: no ERROR, no diverged event, no sample, and a node
    with duration_s ran on, idle, until stopped. A bounded run (duration_s > 0) that halts
    ends: the node exits by itself."""
    import time

    t0 = time.monotonic()
    got = _run(tmp_path, 160.0, 2.0, freeplay_deg=0.0, real_time_factor=5.0)
    assert time.monotonic() - t0 < 60.0, "the halted run did not end"
    assert got["regime"] == ["divergent"], (got["regime"], got["log"][-2000:])
    assert [e["event"] for e in got["events"]].count("diverged") == 1, got["events"]
    assert any(lvl == got["levels"]["ERROR"] for _, lvl, _, _ in got["diag"])
    assert "divergent flutter at 160 m/s" in got["log"]
    assert "the run halted: stopping" in got["log"]


@pytest.mark.parametrize("airspeed", [100.0, 120.0, 135.0])
def test_linear_fin_in_turbulence_is_forced_never_chaotic(tmp_path, airspeed):
    """Issue 15: a linear, stable fin driven by von Karman turbulence is a forced random
    response, not chaos; the regime topic says ``forced`` (OK), and the diagnostics name what
    the unforced system does (unforced_regime: the quiet twin's call, once it is in)."""
    got = _run(tmp_path, airspeed, 3.0, freeplay_deg=0.0, turbulence_model="von_karman",
               turbulence_sigma_m_s=1.0, turbulence_length_m=10.0)
    assert got["regime"], got["log"][-2000:]
    assert "chaotic" not in got["regime"] and got["regime"][-1] == "forced", got["regime"]
    diags = [(lvl, msg, v) for _, lvl, msg, v in got["diag"]]
    assert diags and all(msg == "forced" and lvl == got["levels"]["OK"] for lvl, msg, _ in diags)
    assert all(v["forced"] == "true" for _, _, v in diags)
