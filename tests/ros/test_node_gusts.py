"""sim_node's gusts over real DDS (issue 9, node part): the turbulence_* parameters put seeded
continuous turbulence on the fin, ``~/fire_gust`` (std_srvs/Trigger) fires a 1-cosine gust of
gust_gradient_m and gust_amplitude_m_s, and the gust velocity w_g is published per sample on
``inputs`` (joint ``gust``, velocity; beside each root_pitch message) and in every
sample_block row (``inputs.gust_m_s``), and recorded. The recorded gusts are checked against the
core: the same turbulence seed gives the same w_g as an offline Simulator (the gust filter does
not depend on the fin's motion), and the 1-cosine gust has its peak w0 and its length 2H/U."""

import math

import numpy as np
import pytest

from . import RosSide, log_text, only_bag, sample_block_rows, start_node, stop_node, suite_domain

DOMAIN = suite_domain(23)
AIRSPEED = 120.0
TURB = {"turbulence_model": "dryden", "turbulence_sigma_m_s": 2.0, "turbulence_length_m": 30.0,
        "turbulence_seed": 7}
GUST = (1.5, 0.8)      # H [m], w0 [m/s]


def _inputs(bag):
    """Every integrated sample's (sim time since the run start [s], gust velocity w_g [m/s])
    from sample_block; and the ``inputs`` messages' gust joint beside root_pitch, checked
    against sample_block at the same stamps."""
    from rosbags.highlevel import AnyReader

    topic, blocks = [], []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in ("/sample_block", "/inputs")]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/inputs":
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                topic.append((stamp, msg.velocity[list(msg.name).index("gust")]))
            else:
                blocks.append(msg)
    stamps, col = sample_block_rows(blocks)
    want = np.array([s for s, _ in topic], dtype=np.int64)
    gust = np.array([g for _, g in topic])
    at = np.minimum(np.searchsorted(stamps, want), stamps.size - 1)
    # every inputs message carries its sample_block row's stamp, also after a slip re-stamp
    # (an output waits with its row to be taken: plant/outputs.py; before, an output computed
    # after a re-stamp took the new stamp base, 0.5 ms off its row in a fresh-clone run), and
    # that row's exact inputs
    np.testing.assert_array_equal(stamps[at], want)
    np.testing.assert_array_equal(col["inputs.gust_m_s"][at], gust)
    return col["sim_time_s"], col["inputs.gust_m_s"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One node: turbulence from the start for 1 s of sim time, then turbulence off and one
    1-cosine gust fired through the service, a second one refused while it runs."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_srvs.srv import Trigger

    work = tmp_path_factory.mktemp("gusts")
    ros = RosSide(DOMAIN)
    proc = start_node(work, DOMAIN, {"airspeed": AIRSPEED, "real_time_factor": 0.5,
                                     "freeplay_deg": 0.0, "record_dir": str(work / "runs"),
                                     "gust_gradient_m": GUST[0], "gust_amplitude_m_s": GUST[1],
                                     **TURB})
    out = {}
    try:
        params = AsyncParameterClient(ros.node, "sim_node")
        assert params.wait_for_services(timeout_sec=60.0), log_text(proc)
        fire = ros.node.create_client(Trigger, "/sim_node/fire_gust")
        assert fire.wait_for_service(timeout_sec=30.0), log_text(proc)
        ros.spin_for(4.0)                  # ~1 s of sim time at factor 0.5 after the start
        res = ros.wait_future(params.set_parameters(
            [Parameter("turbulence_model", Parameter.Type.STRING, "none")])).results
        assert res[0].successful, res[0].reason
        ros.spin_for(0.3)
        out["fired"] = ros.wait_future(fire.call_async(Trigger.Request()))
        out["again"] = ros.wait_future(fire.call_async(Trigger.Request()))
        ros.spin_for(1.0)
    finally:
        code = stop_node(proc)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    out["log"] = log_text(proc)
    out["t"], out["gust"] = _inputs(only_bag(work / "runs"))
    return out


def test_turbulence_on_the_node_is_the_seeded_core_turbulence(runs):
    from flutter_sim.config import load_fin_config
    from flutter_sim.dynamics.nonlinearity import Linear
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator
    from flutter_sim.system import build_aeroelastic_model

    g = runs["gust"]
    # the turbulent stretch: from the start until turbulence_model none (w_g is 0 from then on)
    off = np.flatnonzero(np.abs(g[10:]) < 1e-9)
    n = int(off[0]) + 10 if off.size else g.size
    assert n >= 500 and np.std(g[:n]) > 0.05            # >= 0.25 s of turbulence from the start
    model = build_aeroelastic_model(load_fin_config(), "fm")
    sim = Simulator(model, FlightCondition(AIRSPEED), Linear(model.basis.k_alpha),
                    sample_rate_hz=2000.0, initial_pitch_rad=math.radians(0.1))
    sim.set_turbulence(TURB["turbulence_model"], TURB["turbulence_sigma_m_s"],
                       TURB["turbulence_length_m"], TURB["turbulence_seed"])
    want = sim.advance(n).gust_m_s
    # same seed, same filter, same samples: the same gust history to round-off
    np.testing.assert_allclose(g[:n], want, rtol=0.0, atol=1e-12 * max(1.0, np.abs(want).max()))


def test_fire_gust_service_gives_a_one_minus_cosine_gust(runs):
    assert runs["fired"].success, runs["fired"].message
    assert not runs["again"].success and "still pending or running" in runs["again"].message
    t, g = runs["t"], runs["gust"]
    h, w0 = GUST
    # after turbulence_model none (w_g falls to 0) the gust velocity is the 1-cosine gust alone
    off = int(np.flatnonzero(np.abs(g[10:]) < 1e-9 * w0)[0]) + 10
    gust = off + np.flatnonzero(np.abs(g[off:]) > 1e-9 * w0)
    assert gust.size, "no 1-cosine gust recorded"
    i0, i1 = gust[0], gust[-1]
    length = t[i1] - t[i0]
    dt = t[1] - t[0]
    # rises over H, falls over H: the first and last non-zero samples lie within a sample of
    # the gust's start and end (plus the stamps' nanosecond rounding)
    assert length == pytest.approx(2.0 * h / AIRSPEED, abs=2.5 * dt)
    peak = g[i0:i1 + 1].max()
    # sampled at 2 kHz: the sample nearest the crest lies within half a sample of it
    assert w0 * math.cos(math.pi * dt * AIRSPEED / (2.0 * h)) ** 2 <= peak <= w0 * (1 + 1e-12)
