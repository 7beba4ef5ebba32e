"""sim_node on a fin of imported modes (structure.source mode_table, docs/nastran.md): the
default fin's own modes written as a CSV mode table, with its pitch row, so the freeplay model
runs; the node takes the table's modes as its (direct) basis and streams the hinged fin."""

import numpy as np
import yaml

from . import log_text, start_node, stop_node, suite_domain

DOMAIN = suite_domain(24)
FS = 2000
DURATION = 0.5


def test_node_streams_a_mode_table_fin(tmp_path):
    from flutter_sim.bag.reader import read_bag
    from flutter_sim.cli import main
    from flutter_sim.config import config_to_mapping, load_fin_config
    from . import only_bag

    assert main(["bdf", "modes-table", "--out", str(tmp_path / "modes.csv")]) == 0
    d = config_to_mapping(load_fin_config())
    for k in ("thickness", "material", "mesh"):
        d.pop(k)
    d["structure"] = {"source": "mode_table", "path": "modes.csv"}
    cfg = tmp_path / "table_fin.yaml"
    cfg.write_text(yaml.safe_dump(d))
    proc = start_node(tmp_path, DOMAIN, {
        "fin_config": str(cfg), "duration_s": DURATION, "real_time_factor": 1.0,
        "airspeed": 100.0, "freeplay_deg": 0.5, "record_dir": str(tmp_path / "runs")})
    try:
        proc.wait(timeout=180)
    finally:
        code = stop_node(proc)
    log = log_text(proc)
    assert code == 0, log[-3000:]
    assert "basis direct" in log and str(cfg) in log, log[-3000:]
    bag = read_bag(only_bag(tmp_path / "runs"))
    assert bag.pitch.time_s.size == int(DURATION * FS)
    # the hinged table fin moves in pitch through its freeplay and hinge spring
    assert np.max(np.abs(bag.pitch.pitch_rad)) > 0.0
    acc = bag.sensors["leading_edge"].normal_accel_m_s2
    assert np.all(np.isfinite(acc)) and np.max(np.abs(acc)) > 0.0
