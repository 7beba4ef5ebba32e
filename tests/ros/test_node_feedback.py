"""A pitch-rate feedback law delta_c = -g alpha_dot in a separate process (examples/
rate_feedback.py), closed through sim_node's topics over real DDS, moves the onset of flutter
growth by the amount the closed-loop eigenvalues predict (flutter_sim.dynamics.control), within
1 m/s (issue 8).

Loop latency: the node holds each command from its next sample on (zero-order hold) and runs
in lockstep with the controller (command_wait_s 0.5: before each sample it waits, up to 0.5 s
of wall time, for the reply to the previous one), at real_time_factor 0.05 at most. So the law
acts with exactly one sample of delay whatever the load, and the prediction includes it
(delay_samples=1); in lockstep root_pitch is the full-rate stream and the node integrates
nothing ahead of the clock, and its waits are not reported as falling behind. The test checks
it from the bag: the command held over sample k+1 equals
-g alpha_dot[k]. (Without the lockstep, at factor 0.03 on a machine at load 11, 2-19 % of the
commands came a sample late, when a stalled tick advanced two samples at once.)

Measurement: linear fin (no freeplay), two runs from the paper's initial pitch (0.1 deg) at
U_pred -+ 2.5 m/s; the growth rate of the flutter mode is the slope of the log envelope of the
band-passed pitch (90-140 Hz, zero phase, Hilbert) over 0.2-0.55 s; the measured onset is where
the line through the two rates crosses zero. Offline, the same estimator reproduces the
eigenvalues' growth rate to 1e-3 /s (tests/test_ground_truth.py uses the same model).
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from . import REPO, RosSide, log_text, node_env, only_bag, start_node, stop_node, suite_domain

DOMAIN = suite_domain(22)
FS = 2000.0
GAIN_S = -5e-5                      # delta_c = +5e-5 s * alpha_dot: raises the onset
FACTOR = 0.05
WAIT_S = 0.5                        # command_wait_s: lockstep with the controller
RUN_SAMPLES = 1200                  # 0.6 s of sim time per speed


def growth_rate(alpha, fs=FS, t0=0.2, t1=0.55):
    import scipy.signal as sg

    b, a = sg.butter(4, [90.0 / (fs / 2), 140.0 / (fs / 2)], "bandpass")
    env = np.abs(sg.hilbert(sg.filtfilt(b, a, alpha)))
    t = np.arange(alpha.size) / fs
    sel = (t >= t0) & (t <= t1)
    return float(np.polyfit(t[sel], np.log(env[sel]), 1)[0])


@pytest.fixture(scope="module")
def prediction():
    from flutter_sim.config import load_fin_config
    from flutter_sim.dynamics.actuator import Actuator
    from flutter_sim.dynamics.control import closed_loop_eigenvalues, closed_loop_onset_speed
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm")
    act = Actuator()   # the node's default actuator: 100 Hz, order 2, damping 0.7
    grid = np.arange(120.0, 180.0, 1.0)
    open_loop = closed_loop_onset_speed(model, act, 0.0, grid, FS)
    closed = closed_loop_onset_speed(model, act, GAIN_S, grid, FS, delay_samples=1)
    rates = {u: float(closed_loop_eigenvalues(model, u, act, GAIN_S, FS)[0].real)
             for u in (closed - 2.5, closed + 2.5)}
    return {"open": open_loop, "closed": closed, "rates": rates}


def _episodes(bag: Path):
    """[(airspeed, alpha (n,), alpha_dot (n,), command (n,))] per episode, from the bag."""
    import json

    from rosbags.highlevel import AnyReader

    rows, inputs, starts, kinds = [], {}, [], []
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            if conn.topic not in ("/root_pitch", "/inputs", "/run_events"):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/run_events":
                ev = json.loads(msg.data)
                kinds.append(ev["event"])
                if ev["event"] in ("start", "reset"):
                    starts.append(t)
                continue
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if conn.topic == "/root_pitch":
                rows.append((stamp, msg.position[0], msg.velocity[0]))
            else:
                inputs[stamp] = (msg.position[0], msg.velocity[3])
    rows.sort()
    starts = sorted(starts)[1:] + [math.inf]     # the first start is at 0
    out, i = [], 0
    for end in starts:
        ep = [r for r in rows[i:] if r[0] < end]
        i += len(ep)
        if ep:
            st = np.array([r[0] for r in ep])
            cmd = np.array([inputs[s][0] for s in st])
            out.append((inputs[st[0]][1], np.array([r[1] for r in ep]),
                        np.array([r[2] for r in ep]), cmd))
    return out, kinds


def test_rate_feedback_moves_the_onset_as_predicted(tmp_path, prediction):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from . import sensor_qos

    u_lo, u_hi = sorted(prediction["rates"])
    ctl_log = open(tmp_path / "controller.log", "w")
    ctl = subprocess.Popen([sys.executable, str(REPO / "examples" / "rate_feedback.py"),
                            f"--gain={GAIN_S!r}"], env=node_env(DOMAIN), stdout=ctl_log,
                           stderr=subprocess.STDOUT)
    ctl_text = lambda: (tmp_path / "controller.log").read_text()   # noqa: E731
    ros = RosSide(DOMAIN)
    # the law is up before the node's clock starts
    assert ros.spin_until(lambda: "ready" in ctl_text() or ctl.poll() is not None, 60.0)
    assert ctl.poll() is None, ctl_text()
    count = [0]
    ros.node.create_subscription(JointState, "/root_pitch", lambda m: count.__setitem__(0, count[0] + 1),
                                 sensor_qos(depth=100))
    proc = start_node(tmp_path, DOMAIN, {"airspeed": u_lo, "freeplay_deg": 0.0,
                                         "real_time_factor": FACTOR, "command_wait_s": WAIT_S, "record_dir": str(tmp_path / "runs")})
    try:
        params = AsyncParameterClient(ros.node, "sim_node")
        assert params.wait_for_services(timeout_sec=60.0), log_text(proc)
        wall = RUN_SAMPLES / FS / FACTOR
        assert ros.spin_until(lambda: count[0] >= RUN_SAMPLES + 20, 3 * wall + 60), log_text(proc)
        res = ros.wait_future(params.set_parameters([Parameter("airspeed", Parameter.Type.DOUBLE, u_hi)]))
        assert res.results[0].successful
        reset = ros.node.create_client(Trigger, "/sim_node/reset")
        assert reset.wait_for_service(timeout_sec=10.0)
        n0 = count[0]
        assert ros.wait_future(reset.call_async(Trigger.Request())).success
        assert ros.spin_until(lambda: count[0] >= n0 + RUN_SAMPLES + 40, 3 * wall + 30), log_text(proc)
    finally:
        code = stop_node(proc)
        ctl.terminate()
        ctl.wait(10)
        ros.close()
    assert code == 0, log_text(proc)[-3000:]
    eps, kinds = _episodes(only_bag(tmp_path / "runs"))
    # the node waits for each reply: a pause for the controller, not falling behind. Whether
    # a loaded machine keeps up is bench/'s figure (bench_node.py); a slip re-stamps samples
    # only, the lockstep samples and commands below are the same, so it is printed here
    print("run_events:", kinds)
    assert kinds[0] == "start" and "reset" in kinds, kinds
    assert [round(e[0], 6) for e in eps] == [round(u_lo, 6), round(u_hi, 6)]
    measured = {}
    for u, alpha, rate, cmd in eps:
        alpha, rate, cmd = alpha[:RUN_SAMPLES], rate[:RUN_SAMPLES], cmd[:RUN_SAMPLES]
        assert alpha.size == RUN_SAMPLES
        # one sample of loop delay: the command held over sample k+1 is -g alpha_dot[k]
        on_time = np.isclose(cmd[1:], -GAIN_S * rate[:-1], rtol=1e-12, atol=0.0)
        # the lockstep holds it whatever the load: a command comes late only when its reply
        # takes over command_wait_s (0.5 s of wall, 50 sample periods at this factor), and the
        # node then realigns (it counts the replies owed). Before that count, the reply in
        # flight at the ~/reset ended the new episode's first wait and 2.1 % of one episode's
        # commands ran a sample late beside a CPU burner (a fresh-clone run)
        assert on_time.mean() >= 0.97, f"{on_time.mean():.3f} of the commands on time at {u} m/s"
        measured[u] = growth_rate(alpha)
        print(f"U {u:.3f} m/s: growth rate {measured[u]:+.3f} /s measured, "
              f"{prediction['rates'][u]:+.3f} /s predicted; {on_time.mean():.4f} on time")
    s_lo, s_hi = measured[u_lo], measured[u_hi]
    assert s_lo < 0.0 < s_hi
    for u in (u_lo, u_hi):   # each growth rate is the eigenvalue's (offline: within 1e-3 /s)
        assert measured[u] == pytest.approx(prediction["rates"][u], abs=0.3)
    onset = u_lo + (u_hi - u_lo) * (-s_lo) / (s_hi - s_lo)
    shift_pred = prediction["closed"] - prediction["open"]
    shift_meas = onset - prediction["open"]
    print(f"onset: open loop {prediction['open']:.2f} m/s; closed loop predicted "
          f"{prediction['closed']:.2f}, measured {onset:.2f}; shift {shift_pred:+.2f} predicted, "
          f"{shift_meas:+.2f} measured")
    assert abs(shift_pred) > 3.0          # the law moves the onset visibly
    assert abs(shift_meas - shift_pred) < 1.0
