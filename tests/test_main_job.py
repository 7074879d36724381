"""The main job: a recorded bag through the live node, outputs recorded and plotted."""

import io
import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("matplotlib")

from rosbags.highlevel import AnyReader

from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd_ros.bags import TYPESTORE, write_input_bag
from ridepsd_ros.main_job import run

SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)


def test_main_job_replays_through_the_node_and_leaves_bag_and_plot(params, tmp_path, capsys):
    bag = tmp_path / "drive"
    t = np.arange(0.0, 10.0, 0.1)
    write_input_bag(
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
        stds[-1].data, [expected.channels[c].period_std.mean for c in SMALL.channels], rtol=1e-15
    )
    assert last["sperling_wz"] == expected.indicators.sperling_wz
    assert last["unloading_ratio_peak"] == max(expected.indicators.unloading_peaks().values())
    assert (tmp_path / "out" / "std.png").read_bytes()[:4] == b"\x89PNG"
    printed = [line for line in capsys.readouterr().out.splitlines() if "km/h  class" in line]
    assert len(printed) == len(analysis.rows)
    # each line ends with the level of its update (class 5-6 at 100-120 km/h: within limits)
    assert all(line.endswith("diag OK") for line in printed)
    # each row carries the bag time of the input that caused it: from 0, rising
    times = [r["time_s"] for r in analysis.rows]
    assert times[0] == 0.0 and all(b > a for a, b in itertools.pairwise(times))


def _synthetic_bag(path):
    """8 s of accelerating drive with every kind of bad input and three class changes."""
    t = np.arange(0.0, 8.0, 0.1)
    speeds = [(float(a), 100 / 3.6 + 0.4 * a) for a in t]
    speeds += [(2.05, math.nan), (2.55, -3.0), (3.05, 500.0), (4.05, 1.0)]
    write_input_bag(path, speeds, [(0.0, 6), (3.0, 4), (3.5, 0), (6.0, 5)])
    return path


def _decoded(path, topics):
    """(topic, stamp, data) of every message on ``topics``, in bag order."""
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        chosen = [c for c in reader.connections if c.topic in topics]
        return [
            (c.topic, stamp, np.asarray(reader.deserialize(raw, c.msgtype).data))
            for c, stamp, raw in reader.messages(connections=chosen)
        ]


def assert_live_equals_offline(bag, predictor, tmp_path, rate):
    """The main job's recorded outputs equal offline analysis of ``bag``: every per-update
    topic, same order, same bag stamps, bit for bit; and every input was taken."""
    from ridepsd_ros.bags import analyze_bag
    from ridepsd_ros.topics import output_topics

    offline = analyze_bag(bag, tmp_path / "offline", predictor)
    live = run(bag, tmp_path / "live", predictor, rate=rate, stream=io.StringIO())
    assert live.counts == offline.counts  # every input counted, the same decisions
    assert [r["time_s"] for r in live.rows] == [r["time_s"] for r in offline.rows]
    topics = [t for t in output_topics(predictor.config.channels) if "frequencies" not in t]
    a = _decoded(tmp_path / "live" / "outputs", topics)
    b = _decoded(tmp_path / "offline", topics)
    assert len(a) == len(b) > 10
    for topic in topics:
        mine = [(stamp, data) for name, stamp, data in a if name == topic]
        theirs = [(stamp, data) for name, stamp, data in b if name == topic]
        assert len(mine) == len(theirs)
        for (stamp_a, x), (stamp_b, y) in zip(mine, theirs, strict=True):
            assert stamp_a == stamp_b  # stamped with the bag time of the causing input
            np.testing.assert_array_equal(x, y)  # same numbers, same order
    return live


BUNDLED = Path(__file__).resolve().parent.parent / "bags"


@pytest.mark.parametrize("rate", [20.0, 100.0])  # run_a at 20x: 17 s of pacing
@pytest.mark.parametrize("which", ["run_a", "awkward_b", "synthetic"])
def test_live_replay_publishes_what_offline_analysis_publishes(
    wide_predictor, tmp_path, which, rate
):
    bag = _synthetic_bag(tmp_path / "drive") if which == "synthetic" else BUNDLED / which
    assert_live_equals_offline(bag, wide_predictor, tmp_path, rate)


def test_live_replay_at_real_time_publishes_what_offline_analysis_publishes(
    wide_predictor, tmp_path
):
    # rate 1 on the 8 s synthetic drive (every kind of bad input, three class changes);
    # awkward_b and run_a at rate 1 (60 s, 340 s) are the slow tests below
    bag = _synthetic_bag(tmp_path / "drive")
    assert_live_equals_offline(bag, wide_predictor, tmp_path, 1.0)


@pytest.mark.slow
def test_awkward_b_at_real_time_publishes_what_offline_analysis_publishes(wide_predictor, tmp_path):
    assert_live_equals_offline(BUNDLED / "awkward_b", wide_predictor, tmp_path, 1.0)


@pytest.mark.slow
def test_run_a_at_real_time_publishes_what_offline_analysis_publishes(wide_predictor, tmp_path):
    assert_live_equals_offline(BUNDLED / "run_a", wide_predictor, tmp_path, 1.0)


@pytest.fixture
def busy_cores():
    """One process per core spinning at full CPU for the duration of a test."""
    spinners = [
        subprocess.Popen([sys.executable, "-S", "-c", "while True: pass"])
        for _ in range(os.cpu_count() or 2)
    ]
    yield len(spinners)
    for spinner in spinners:
        spinner.kill()
        spinner.wait()


def test_a_saturated_cpu_and_an_impossible_rate_change_nothing(
    wide_predictor, tmp_path, busy_cores
):
    # 10^6 x real time cannot be served: the replay must slow down, not drop or merge
    # (awkward_b: every kind of bad input; run_a under load is scripts/load_test.py's)
    live = assert_live_equals_offline(BUNDLED / "awkward_b", wide_predictor, tmp_path, 1e6)
    assert live.replay["rate_effective"] < 1e6


def test_from_an_empty_cache_the_main_job_waits_for_speeds_not_for_the_grid(params, tmp_path):
    # the node computes the grid in the background, the speeds each input needs first;
    # the replay waits for those, so the output is offline analysis's, message for message
    config = PredictorConfig(
        speeds_kmh=(100.0, 105.0, 110.0, 115.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0
    )
    bag = _synthetic_bag(tmp_path / "drive")
    cold = Predictor(params, config, cache_dir=tmp_path / "cold")
    live = run(bag, tmp_path / "live", cold, rate=100.0, stream=io.StringIO())
    assert live.counts.get("not_ready", 0) == 0 and live.replay["first_update_s"] is not None
    from ridepsd_ros.bags import analyze_bag
    from ridepsd_ros.topics import output_topics

    warm = Predictor(params, config, cache_dir=tmp_path / "warm").prepare(jobs=2)
    offline = analyze_bag(bag, tmp_path / "offline", warm)
    assert live.counts == offline.counts
    topics = [t for t in output_topics(config.channels) if "frequencies" not in t]
    a = _decoded(tmp_path / "live" / "outputs", topics)
    b = _decoded(tmp_path / "offline", topics)
    assert len(a) == len(b) > 10
    for (topic_a, stamp_a, x), (topic_b, stamp_b, y) in zip(
        sorted(a, key=lambda m: (m[1], m[0])), sorted(b, key=lambda m: (m[1], m[0])), strict=True
    ):
        assert (topic_a, stamp_a) == (topic_b, stamp_b)
        np.testing.assert_array_equal(x, y)
