"""``flutter-sim replay`` on broken bags and ``flutter-sim view`` stopped by a signal (issue 17):
no traceback, exit 2 naming the bag (replay), exit 0 (view). On main replay ended in an
AnyReaderError traceback (exit 1) and view in ExternalShutdownException (exit 1, 4 of 4)."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from . import log_text, node_env, start_node, stop_node, suite_domain

DOMAIN = suite_domain(12)
FLUTTER_SIM = Path(sys.executable).parent / "flutter-sim"


def _bag(path: Path) -> Path:
    from flutter_sim.bag.recorder import BagRecorder
    from flutter_sim.ros import messages as m

    rec = BagRecorder(path)
    rec.add_topic("/root_pitch", m.JOINT_STATE, m.message_definition(m.JOINT_STATE))
    stamps = np.arange(10) * 500_000
    rec.write_block("/root_pitch", stamps,
                    m.joint_state_template().encode_block(stamps, position=np.zeros(10)))
    rec.close()
    return path


@pytest.mark.parametrize("case", ["garbage", "wrong_shape", "missing_file"])
def test_replay_of_a_broken_metadata_yaml_is_an_error_not_a_traceback(tmp_path, case):
    bag = _bag(tmp_path / "bag")
    meta = bag / "metadata.yaml"
    if case == "garbage":
        meta.write_text("{{{ not: yaml: [\n")
    elif case == "wrong_shape":
        meta.write_text("- just a list\n")
    else:
        meta.write_text(meta.read_text().replace("bag_0.mcap", "gone.mcap"))
    proc = subprocess.run([str(FLUTTER_SIM), "replay", str(bag), "--start-delay", "0"],
                          env=node_env(DOMAIN), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "flutter-sim replay: error:" in proc.stderr and str(bag) in proc.stderr
    # analyze says the same of the same bag
    ana = subprocess.run([str(FLUTTER_SIM), "analyze", str(bag)], env=node_env(DOMAIN),
                         capture_output=True, text=True, timeout=120)
    assert ana.returncode == 2 and "Traceback" not in ana.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_view_stopped_by_a_signal_while_a_node_streams_exits_0(tmp_path, sig):
    pytest.importorskip("foxglove")
    node = start_node(tmp_path, DOMAIN, {"record": False})
    view = subprocess.Popen([str(FLUTTER_SIM), "view", "--port", "0"], env=node_env(DOMAIN),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = view.stdout.readline()
        assert line.startswith("serving ws://"), line
        # let it discover and forward the node's topics for a while (discovery: up to 2.5 s)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "regime" not in log_text(node):
            time.sleep(0.2)
        time.sleep(3.0)
        view.send_signal(sig)
        out, err = view.communicate(timeout=30)
    finally:
        if view.poll() is None:
            view.kill()
            view.wait()
        stop_node(node)
    assert view.returncode == 0, err[-3000:]
    assert "Traceback" not in err and "ExternalShutdownException" not in err
    assert "/root_pitch:" in err      # the counts it forwarded, as on a clean stop
