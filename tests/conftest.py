"""Shared test setup.

ROS isolation is set before anything can import rclpy: in-process tests never send
discovery traffic (OFF, whatever the caller set); a test that starts other processes
gives them LOCALHOST and this run's own ROS_DOMAIN_ID.
"""

import os
import tempfile

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 90 + 1))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ridepsd-roslog-"))
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def params():
    """The paper's parameter set (Tables 1-2, half model)."""
    from ridepsd.model.params import default_parameters

    return default_parameters()


@pytest.fixture(scope="session")
def monitor():
    """The monitor's parameter set: the paper's with a damped rail."""
    from ridepsd.model.params import monitor_parameters

    return monitor_parameters()


@pytest.fixture(scope="session")
def wide_predictor(params, tmp_path_factory):
    """The default grid's 20-400 km/h range in 20 km/h steps, on a light frequency grid
    (fast to compute; the node logic only needs the range covered)."""
    from ridepsd.online.predictor import Predictor, PredictorConfig

    speeds = tuple(float(v) for v in range(20, 401, 20))
    config = PredictorConfig(speeds_kmh=speeds, solver="harmonic", n_log=120, f_max_hz=200.0)
    return Predictor(params, config, cache_dir=tmp_path_factory.mktemp("wide")).prepare(jobs=2)
