"""Test-wide settings: DDS traffic stays on loopback, on this suite's own domain."""

import os
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "59")
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[1]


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
