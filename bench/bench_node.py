"""Benchmark of sim_node at 2 kHz with recording on; prints one JSON object.

* ``max_factor``: the highest real-time factor the node sustains: it is run flat out
  (real_time_factor 100, which it cannot reach, so it steps as fast as it can in bounded
  batches) and its own run stats give sim time / wall time of stepping. Measured for the
  default case (130 m/s, freeplay 0.005 deg: LCO, the freeplay corners cost integrator work),
  for the linear case (135 m/s, freeplay 0), and with a subscriber taking every sample.
* ``reference_factor``: the Simulator alone (no ROS, no bag) in this process on the same case
  over the same span of sim time (``FLAT_S``): the ratio node / reference is the cost of
  publishing, recording and the live monitor (the median of three alternating pairs).
* ``sustainable_factor``: the highest of 0.8 / 0.6 / 0.4 x the flat-out factor that a run
  holds (achieves 97 % of; ``fell_behind`` says whether the node reported an episode).
* with subscribers in this process: flat out with all three sample topics taken, and factor 5
  on the default case with root_pitch taken (does the subscriber get every sample?).
* ``cpu_fraction_at_1``: process CPU seconds per wall second of the node at factor 1 over a
  10 s run (its one-off start-up work included: the first ground truth, the quiet twin);
  with ``--steady`` also over a 60 s run (``cpu_fraction_at_1_60s``).
* ``startup``: wall time from the process start to the first root_pitch message in this
  process, with warm caches (numba kernels compiled, aero cache filled) and cold ones (an
  empty NUMBA_CACHE_DIR and FLUTTER_SIM_CACHE), as ``ros2 run`` after a fresh colcon build.
* ``calibration``: bench/_calibration.py timed in this run; ``*_per_reference`` figures divide
  a wall time by its ``reference_s`` (or multiply a factor by it), so runs on different or
  differently loaded machines compare.

* ``four_fins`` (``--four-fins [SECONDS]``): four sim_node processes in namespaces fin1..fin4
  at factor 1 with recording, for SECONDS (60) each, and a plain ``rclpy.spin`` sensor-QoS
  subscriber (tests/ros/plain_subscriber.py) in its own process on every fin's root_pitch:
  falling-behind episodes per fin and the fraction of root_pitch messages it took (issue 20:
  0 episodes and >= 99 %).
* ``changes`` (``--changes [SECONDS]``): one fin at factor 1 for SECONDS (60) with a ~/reset
  and 10 parameter changes during it: falling-behind episodes (issue 20: 0).

Run: ``.venv/bin/python bench/bench_node.py [--quick] [--steady] | --flat | --four-fins [S] | --changes [S]]`` (DDS on loopback, ROS_DOMAIN_ID from
the environment, default 65; ``--quick``: start-up and factor 1 only; ``--flat``: the
flat-out pairs only).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "65"))
SIM_NODE = Path(sys.executable).parent / "sim_node"
STATS = re.compile(r"run stats: (\{.*\})")
FLAT_S = 300.0   # sim seconds of each flat-out run, node and Simulator alone alike


def _env() -> dict:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN),
                PYTHONUNBUFFERED="1")


def run_node(params: dict, subscriber: tuple = ()) -> dict:
    """Run sim_node to its duration_s; return its run stats (+ warned: fell behind)."""
    with tempfile.TemporaryDirectory() as tmp:
        args = [str(SIM_NODE), "--ros-args"]
        for k, v in dict(params, record_dir=str(Path(tmp) / "runs")).items():
            v = ("true" if v else "false") if isinstance(v, bool) else v
            args += ["-p", f"{k}:={v}"]
        ros = None
        if subscriber:
            ros = _Subscriber(subscriber)
        proc = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, cwd=tmp)
        if ros is not None:
            ros.spin_while(lambda: proc.poll() is None)
            received = ros.count
            ros.close()
        out, _ = proc.communicate(timeout=600)
        m = STATS.search(out)
        if proc.returncode != 0 or m is None:
            raise RuntimeError(f"sim_node failed ({proc.returncode}):\n{out[-3000:]}")
        stats = json.loads(m.group(1))
        stats["fell_behind"] = "falling behind" in out
        if ros is not None:
            stats["messages_received"] = received
        return stats


class _Subscriber:
    """Takes every message (raw) of the given topics, in this process (an rclpy executor
    handles some 10-20 k callbacks/s: three topics at factor 5 are beyond it)."""

    def __init__(self, topics) -> None:
        os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu, JointState

        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = rclpy.create_node("bench_listener", context=self.context)
        # a shallow reader queue, so a subscriber that falls behind shows as lost samples
        # (volatile: the sample topics are offered reliable + volatile, REP 2003)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.count = 0

        def cb(_raw):
            self.count += 1

        for topic in topics:
            kind = JointState if topic == "root_pitch" else Imu
            self.node.create_subscription(kind, "/" + topic, cb, qos, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_while(self, cond) -> None:
        while cond():
            self.executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def first_message_s(extra_env: dict | None = None) -> float:
    """Wall seconds from starting sim_node to the first root_pitch message taken here."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    node = rclpy.create_node("bench_startup", context=context)
    got = []
    node.create_subscription(JointState, "/root_pitch", lambda m: got.append(time.monotonic()),
                             qos_profile_sensor_data, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(_env(), **(extra_env or {}))
        t0 = time.monotonic()
        proc = subprocess.Popen([str(SIM_NODE), "--ros-args", "-p", "record:=false"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp)
        try:
            while not got and proc.poll() is None and time.monotonic() - t0 < 300:
                executor.spin_once(timeout_sec=0.01)
        finally:
            proc.send_signal(2)
            proc.wait(30)
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    if not got:
        raise RuntimeError("sim_node published nothing")
    return got[0] - t0


def startup() -> dict:
    warm = [first_message_s() for _ in range(2)]
    with tempfile.TemporaryDirectory() as cold:
        cold_s = first_message_s({"NUMBA_CACHE_DIR": str(Path(cold) / "numba"),
                                  "FLUTTER_SIM_CACHE": str(Path(cold) / "aero")})
    return {"warm_s": min(warm), "cold_s": cold_s, "target_warm_s": 3.0, "target_cold_s": 10.0}


def reference_factor(airspeed: float, freeplay_deg: float, sim_s: float = 4.0) -> float:
    """The Simulator alone: sim seconds per wall second at 2 kHz, in blocks of 1000 samples
    (the node's batch when it runs flat out)."""
    from flutter_sim.config import load_fin_config
    from flutter_sim.dynamics.nonlinearity import Freeplay
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator, warm_up
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm")
    sim = Simulator(model, FlightCondition(airspeed, 1.225),
                    Freeplay(model.basis.k_alpha, math.radians(freeplay_deg)), 2000,
                    math.radians(0.1), 0.0, math.radians(10.0))
    warm_up(model)  # the node does this before its clock starts: keep it out of the timing
    n = int(sim_s * 2000)
    t0 = time.perf_counter()
    done = 0
    while done < n:
        b = sim.advance(1000)
        done += 1000
        if b.diverged:
            break
    return (done / 2000) / (time.perf_counter() - t0)


REPO = Path(__file__).resolve().parents[1]
PLAIN = REPO / "tests" / "ros" / "plain_subscriber.py"


def _arg_seconds(flag: str, default: float) -> float:
    i = sys.argv.index(flag)
    try:
        return float(sys.argv[i + 1])
    except (IndexError, ValueError):
        return default


def _node_cmd(params: dict, *ros_args: str) -> list[str]:
    cmd = [str(SIM_NODE), "--ros-args", *ros_args]
    for k, v in params.items():
        v = ("true" if v else "false") if isinstance(v, bool) else v
        cmd += ["-p", f"{k}:={v}"]
    return cmd


def _log_time(line: str) -> float:
    """The ROS log line's time stamp [s] ("[INFO] [1797731666.004689957] [...]")."""
    m = re.search(r"\[(\d+\.\d+)\]", line)
    return float(m.group(1)) if m else float("nan")


def four_fins(seconds: float) -> dict:
    """Four fins at factor 1 with recording, a plain sensor-QoS subscriber per fin."""
    fins = ["fin1", "fin2", "fin3", "fin4"]
    with tempfile.TemporaryDirectory() as tmp:
        subs = {}
        for ns in fins:   # the subscribers first: they see each run from its sample 0
            subs[ns] = subprocess.Popen([sys.executable, str(PLAIN), str(Path(tmp) / f"{ns}.json"),
                                         "sensor", f"/{ns}/root_pitch"], env=_env(), cwd=tmp,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for p in subs.values():
            p.stdout.readline()   # "subscribed"
        speeds = {"fin1": 130.0, "fin2": 135.0, "fin3": 138.0, "fin4": 139.0}
        procs = {ns: subprocess.Popen(_node_cmd({"airspeed": speeds[ns], "duration_s": seconds,
                                                 "record_dir": str(Path(tmp) / "runs")},
                                                "-r", f"__ns:=/{ns}"),
                                      env=_env(), cwd=tmp, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True) for ns in fins}
        out = {ns: p.communicate(timeout=seconds * 10 + 300)[0] for ns, p in procs.items()}
        time.sleep(1.0)
        for p in subs.values():
            p.send_signal(2)
            p.wait(30)
        result = {}
        for ns in fins:
            m = STATS.search(out[ns])
            stats = json.loads(m.group(1)) if m else {}
            got = json.loads((Path(tmp) / f"{ns}.json").read_text())[f"/{ns}/root_pitch"]
            expected = int(round(stats.get("sim_s", 0.0) * 400))
            lines = out[ns].splitlines()
            t0 = _log_time(lines[0]) if lines else None
            result[ns] = {"behind_at_s": [round(_log_time(x) - t0, 1) for x in lines
                                          if "falling behind" in x and t0 is not None],
                          "behind_episodes": stats.get("behind_episodes"),
                          "slipped_s": stats.get("slipped_s"),
                          "cpu_fraction": stats.get("cpu_fraction"),
                          "root_pitch_received": len(got), "root_pitch_sent": expected,
                          "subscriber_fraction": len(got) / expected if expected else None}
            if os.environ.get("BENCH_LOG_DIR"):   # the fins' logs, to see what an episode met
                Path(os.environ["BENCH_LOG_DIR"], f"{ns}.log").write_text(out[ns])
    result["seconds"] = seconds
    return result


def changes(seconds: float) -> dict:
    """One fin at factor 1; a ~/reset and 10 parameter changes (rclpy clients) during it."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_srvs.srv import Trigger

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    node = rclpy.create_node("bench_changes", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def wait(future, timeout=30.0):
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        return future.result()

    def spin(s):
        end = time.monotonic() + s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)

    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen(_node_cmd({"duration_s": seconds, "record_dir": str(Path(tmp) / "runs")}),
                                env=_env(), cwd=tmp, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        params = AsyncParameterClient(node, "sim_node")
        params.wait_for_services(timeout_sec=120.0)
        reset = node.create_client(Trigger, "/sim_node/reset")
        reset.wait_for_service(timeout_sec=60.0)
        spin(min(10.0, seconds / 4))
        reset_ok = bool(wait(reset.call_async(Trigger.Request())).success)
        applied = 0
        for k in range(10):
            spin(2.0)
            res = wait(params.set_parameters([Parameter("airspeed", Parameter.Type.DOUBLE,
                                                        128.0 + 0.5 * k)]))
            applied += all(r.successful for r in res.results)
        out = proc.communicate(timeout=seconds * 10 + 300)[0]
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    m = STATS.search(out)
    stats = json.loads(m.group(1)) if m else {}
    return {"seconds": seconds, "behind_episodes": stats.get("behind_episodes"),
            "slipped_s": stats.get("slipped_s"), "cpu_fraction": stats.get("cpu_fraction"),
            "achieved_factor": stats.get("achieved_factor"),
            "falling_behind_lines": out.count("falling behind"),
            "parameter_sets_applied": applied, "reset": reset_ok}


def main() -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from _calibration import calibration

    cal = calibration()
    ref = cal["reference_s"]
    result: dict = {"calibration": cal, "load_average": os.getloadavg()}
    if "--four-fins" in sys.argv or "--changes" in sys.argv:
        if "--four-fins" in sys.argv:
            result["four_fins"] = four_fins(_arg_seconds("--four-fins", 60.0))
        if "--changes" in sys.argv:
            result["changes"] = changes(_arg_seconds("--changes", 60.0))
        result["calibration_after"] = calibration()
        result["load_average_after"] = os.getloadavg()
        print(json.dumps(result, indent=2))
        return 0
    if "--flat" in sys.argv:
        result.update(_full(ref))
        result["calibration_after"] = calibration()
        print(json.dumps(result, indent=2))
        return 0
    result["startup"] = st = startup()
    st["warm_per_reference"] = st["warm_s"] / ref
    st["cold_per_reference"] = st["cold_s"] / ref
    one = run_node({"real_time_factor": 1.0, "duration_s": 10.0})
    result["cpu_fraction_at_1"] = one["cpu_fraction"]
    if "--steady" in sys.argv:   # 60 s: the one-off start-up work (first ground truth, the
        # quiet twin) spread as a long run spreads it
        long = run_node({"real_time_factor": 1.0, "duration_s": 60.0})
        result["cpu_fraction_at_1_60s"] = long["cpu_fraction"]
        result["behind_episodes_at_1_60s"] = long["behind_episodes"]
    result["achieved_at_1"] = one["achieved_factor"]
    result["behind_episodes_at_1"] = one["behind_episodes"]
    if "--quick" in sys.argv:
        print(json.dumps(result, indent=2))
        return 0
    result.update(_full(ref))
    result["calibration_after"] = calibration()
    print(json.dumps(result, indent=2))
    return 0


def _full(ref: float) -> dict:
    cases = {"lco_130_freeplay_0.005": {"airspeed": 130.0, "freeplay_deg": 0.005},
             "linear_135_freeplay_0": {"airspeed": 135.0, "freeplay_deg": 0.0}}
    result: dict = {"sample_rate_hz": 2000, "publish_rate_hz": 400, "record": True, "cases": {}}
    for name, case in cases.items():
        # the same span of sim time for both (FLAT_S): the Simulator alone runs faster once
        # the start transient is over (4 s of sim: 39-59x, 20 s: 72-85x, one quiet machine),
        # so a short reference against a long node run, or the reverse, says little. Three
        # pairs, run alternately; the median pair's ratio
        pairs = []
        for _ in range(3):
            flat = run_node(dict(case, real_time_factor=100.0, duration_s=FLAT_S))
            ref = reference_factor(case["airspeed"], case["freeplay_deg"], sim_s=FLAT_S)
            pairs.append((flat["achieved_factor"] / ref, ref, flat))
        pairs.sort(key=lambda p: p[0])
        ratio, ref, flat = pairs[1]
        entry = {"sim_s": FLAT_S, "reference_factor": ref, "max_factor": flat["achieved_factor"],
                 "node_over_reference": ratio,
                 "node_over_reference_all": [round(p[0], 3) for p in pairs],
                 "cpu_fraction_flat_out": flat["cpu_fraction"]}
        result["cases"][name] = entry
        if "--flat" in sys.argv:   # the flat-out pairs only
            continue
        # the highest of 0.8, 0.6, 0.4 x flat out that a run holds without falling behind
        # (the machine is shared: another process can take the cores for a moment)
        tries = []
        for frac in (0.8, 0.6, 0.4):
            target = round(frac * flat["achieved_factor"], 2)
            st = run_node(dict(case, real_time_factor=target, duration_s=max(5.0, 3 * target)))
            tries.append({"requested": target, "achieved": st["achieved_factor"],
                          "fell_behind": st["fell_behind"]})
            # held: 97 % of the request over the run (a short episode of falling behind,
            # reported by the node, may happen on a shared machine)
            if st["achieved_factor"] >= 0.97 * target:
                break
        entry["sustained_tries"] = tries
        ok = [t["requested"] for t in tries if t["achieved"] >= 0.97 * t["requested"]]
        entry["sustainable_factor"] = max(ok) if ok else None
        result["cases"][name] = entry
    if "--flat" in sys.argv:
        return result
    everything = ("root_pitch", "tip_accel/leading_edge", "tip_accel/trailing_edge")
    sub = run_node({"airspeed": 135.0, "freeplay_deg": 0.0, "real_time_factor": 100.0,
                    "duration_s": 5.0}, subscriber=everything)
    result["linear_flat_out_with_subscriber_of_all_topics"] = {
        "max_factor": sub["achieved_factor"], "messages_received": sub["messages_received"],
        "messages_expected": 3 * 5 * 400}          # publish_rate_hz 400
    at5 = run_node({"real_time_factor": 5.0, "duration_s": 10.0}, subscriber=("root_pitch",))
    result["default_case_at_5_with_root_pitch_subscriber"] = {
        "achieved": at5["achieved_factor"], "fell_behind": at5["fell_behind"],
        "messages_received": at5["messages_received"], "messages_expected": 10 * 400}
    result["max_factor"] = result["cases"]["lco_130_freeplay_0.005"]["max_factor"]
    result["sustainable_factor"] = result["cases"]["lco_130_freeplay_0.005"]["sustainable_factor"]
    # a factor times the reference time: sim seconds per reference workload, machine-neutral
    result["max_factor_x_reference_s"] = result["max_factor"] * ref
    result["target_sustained_factor"] = 10.0
    return result


if __name__ == "__main__":
    sys.exit(main())
