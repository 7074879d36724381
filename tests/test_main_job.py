"""The main job: a recorded bag through the live node, outputs recorded and plotted."""

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("matplotlib")

from rosbags.highlevel import AnyReader

from ridepsd.predictor import Predictor, PredictorConfig
from ridepsd_ros.bags import TYPESTORE, _write
from ridepsd_ros.main_job import run

SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)


def test_main_job_replays_through_the_node_and_leaves_bag_and_plot(params, tmp_path, capsys):
    bag = tmp_path / "drive"
    t = np.arange(0.0, 10.0, 0.1)
    _write(
        bag, [(float(a), 100 / 3.6 + 0.5 * a) for a in t] + [(3.05, math.nan)], [(0.0, 6), (5.0, 5)]
    )
    predictor = Predictor(params, SMALL, cache_dir=tmp_path / "cache")
    analysis = run(bag, tmp_path / "out", predictor, rate=20.0)
    assert len(analysis.rows) >= 5
    assert analysis.counts["rejected_speed_not_finite"] == 1
    assert analysis.counts["speed_messages"] == len(t) + 1  # nothing lost
    with AnyReader([tmp_path / "out" / "outputs"], default_typestore=TYPESTORE) as reader:
        stds = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/ride_monitor/std"
        ]
    assert len(stds) == len(analysis.rows)
    last = analysis.rows[-1]
    expected = predictor.query(last["speed_mps"], last["track_class"])
    np.testing.assert_allclose(
        stds[-1].data, [expected.channels[c].period_std["mean"] for c in SMALL.channels], rtol=1e-15
    )
    assert (tmp_path / "out" / "std.png").read_bytes()[:4] == b"\x89PNG"
    assert "km/h  class" in capsys.readouterr().out
