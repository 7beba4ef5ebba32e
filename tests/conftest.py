"""Test-wide settings: DDS traffic stays on loopback, on this suite's own domain."""

import os
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "59")
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _environment_restored():
    """Every test leaves os.environ as it found it. A library may not: dask's LocalCluster
    sets OMP_NUM_THREADS, OPENBLAS_NUM_THREADS and MKL_NUM_THREADS = 1 (and PYTHONHASHSEED) in
    its parent's environment, so every node a later test started ran single-threaded BLAS,
    whose round-off differs from the test process's (node vs offline plant: 1e-8 relative
    after 1 s instead of bit-identical; found when pytest-xdist put test_sweep before
    test_node_plant in one worker)."""
    saved = dict(os.environ)
    yield
    if dict(os.environ) != saved:
        os.environ.clear()
        os.environ.update(saved)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def default_config_path() -> Path:
    return REPO / "config" / "fin.yaml"


@pytest.fixture(scope="session")
def foxglove():
    """Foxglove's own readers (Node.js, tests/foxglove): ``foxglove(bag)`` asserts that they
    open the bag's MCAP with the indexed reader, decode every message and agree with rosbags.
    Skipped, with the reason, only where Node.js is absent."""
    import foxglove_readers

    reason = foxglove_readers.node_missing_reason()
    if reason:
        pytest.skip(reason)
    foxglove_readers.install()
    return foxglove_readers.assert_foxglove_matches_rosbags


@pytest.fixture(scope="session")
def fm_model():
    """The default fin, FM basis (the paper's nonlinear runs), built once per session."""
    from flutter_sim.config import load_fin_config
    from flutter_sim.system import build_aeroelastic_model

    return build_aeroelastic_model(load_fin_config(), "fm")


@pytest.fixture(scope="session")
def fm_flutter_speed(fm_model):
    """State-space (time model) flutter speed U_f [m/s] of fm_model at sea level."""
    import numpy as np

    from flutter_sim.analysis.flutter import state_space_flutter

    return state_space_flutter(fm_model, airspeeds=np.arange(100.0, 200.0, 2.0)).speed_m_s
