"""Recorded bags and offline bag analysis."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader

from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd_ros.bags import (
    TYPESTORE,
    BagError,
    analyze_bag,
    write_demo_bags,
    write_input_bag,
)
from ridepsd_ros.topics import FLOAT64

BAGS = Path(__file__).resolve().parent.parent / "bags"
SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)


def _decoded(path):
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        return [
            (c.topic, stamp, reader.deserialize(raw, c.msgtype))
            for c, stamp, raw in reader.messages()
        ]


def _values(message):
    data = message.data
    return np.asarray(data, dtype=float) if np.ndim(data) else float(data)


@pytest.fixture(scope="module")
def predictor(params, tmp_path_factory):
    return Predictor(params, SMALL, cache_dir=tmp_path_factory.mktemp("cache")).prepare()


@pytest.fixture(scope="module")
def input_bag(tmp_path_factory):
    """100-120 km/h with a class change and bad messages mixed in."""
    path = tmp_path_factory.mktemp("in") / "drive"
    t = np.arange(0.0, 20.0, 0.1)
    speeds = [(float(a), 100 / 3.6 + 0.3 * a) for a in t] + [(5.05, math.nan), (6.05, -1.0)]
    classes = [(0.0, 6), (10.0, 4), (12.0, 9)]
    write_input_bag(path, speeds, classes)
    return path


def test_the_committed_bags_are_what_the_script_writes(tmp_path):
    fresh = write_demo_bags(tmp_path)
    for path in fresh:
        committed = BAGS / path.name
        ours, theirs = _decoded(path), _decoded(committed)
        assert len(ours) == len(theirs) > 0
        for (topic_a, stamp_a, a), (topic_b, stamp_b, b) in zip(ours, theirs, strict=True):
            assert (topic_a, stamp_a) == (topic_b, stamp_b)
            np.testing.assert_equal(_values(a), _values(b))
        assert sum(f.stat().st_size for f in committed.iterdir()) < 1_000_000


def test_analysis_publishes_what_the_predictor_answers(input_bag, predictor, tmp_path):
    out = tmp_path / "out"
    analysis = analyze_bag(input_bag, out, predictor)
    assert analysis.counts["rejected_speed_not_finite"] == 1
    assert analysis.counts["rejected_class_out_of_range"] == 1
    stds = [(stamp, m) for topic, stamp, m in _decoded(out) if topic == "/ride_monitor/std"]
    assert len(stds) == len(analysis.rows) > 5
    for (_, message), row in zip(stds, analysis.rows, strict=True):
        expected = predictor.query(row["speed_mps"], row["track_class"])
        np.testing.assert_allclose(
            message.data,
            [expected.channels[c].period_std.mean for c in SMALL.channels],
            rtol=1e-15,
        )
    assert (tmp_path / "out.csv").exists() and (tmp_path / "out.json").exists()


def test_analysis_writes_the_comfort_topics_and_columns(input_bag, predictor, tmp_path):
    out = tmp_path / "out"
    analysis = analyze_bag(input_bag, out, predictor)
    wz = [m.data for topic, _, m in _decoded(out) if topic == "/ride_monitor/comfort/sperling_wz"]
    peaks = [
        m.data
        for topic, _, m in _decoded(out)
        if topic == "/ride_monitor/comfort/unloading_ratio_peak"
    ]
    assert len(wz) == len(peaks) == len(analysis.rows)
    for value, peak, row in zip(wz, peaks, analysis.rows, strict=True):
        expected = predictor.query(row["speed_mps"], row["track_class"]).indicators
        assert value == expected.sperling_wz == row["sperling_wz"]
        assert list(peak) == list(expected.unloading_peaks().values())
        assert row["unloading_ratio_peak"] == max(peak)
    summary = json.loads((tmp_path / "out.json").read_text())
    assert summary["max_indicators"]["sperling_wz"] == max(wz)


def test_output_bags_decode_the_same_with_mcap(input_bag, predictor, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "out"
    analyze_bag(input_bag, out, predictor)
    ours = [(t, s, _values(m)) for t, s, m in _decoded(out)]
    (mcap_file,) = out.glob("*.mcap")
    with mcap_file.open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        theirs = [
            (channel.topic, message.log_time, _values(decoded))
            for _, channel, message, decoded in reader.iter_decoded_messages()
        ]
    assert len(ours) == len(theirs)
    for (topic_a, stamp_a, a), (topic_b, stamp_b, b) in zip(ours, theirs, strict=True):
        assert (topic_a, stamp_a) == (topic_b, stamp_b)
        np.testing.assert_array_equal(a, b)


def test_a_truncated_bag_is_analysed_up_to_the_break_and_says_so(input_bag, predictor, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(input_bag, broken)
    (mcap_file,) = broken.glob("*.mcap")
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])  # mid-chunk
    full = analyze_bag(input_bag, tmp_path / "full", predictor)
    cut = analyze_bag(broken, tmp_path / "out", predictor)
    assert "truncated" in cut.damage and full.damage is None
    # what was read is exactly the beginning of the complete analysis
    assert 0 < len(cut.rows) < len(full.rows)
    assert cut.rows == full.rows[: len(cut.rows)]
    assert json.loads((tmp_path / "out.json").read_text())["input_damage"] == cut.damage


def test_a_bag_cut_inside_its_header_is_refused(input_bag, predictor, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(input_bag, broken)
    (mcap_file,) = broken.glob("*.mcap")
    mcap_file.write_bytes(mcap_file.read_bytes()[:5])
    with pytest.raises(BagError, match="cannot read"):
        analyze_bag(broken, tmp_path / "out", predictor)
    assert not (tmp_path / "out").exists()


def test_a_folder_that_is_not_a_bag_is_refused_within_seconds(tmp_path):
    # the command must refuse before it starts the (long) default precompute
    import subprocess
    import sys

    folder = tmp_path / "not_a_bag"
    folder.mkdir()
    (folder / "notes.txt").write_text("hello")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "ridepsd_ros.bag_cli",
            "analyze",
            str(folder),
            "--out",
            str(tmp_path / "out"),
            "--cache-dir",
            str(tmp_path / "cache"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "not a rosbag2 bag" in done.stderr
    assert not (tmp_path / "cache").exists()  # no precompute started


def test_a_missing_topic_is_named(input_bag, predictor, tmp_path):
    with pytest.raises(BagError, match="'/train/speed' is missing"):
        analyze_bag(input_bag, tmp_path / "out", predictor, speed_topic="/train/speed")
    assert not (tmp_path / "out").exists()


def test_a_wrong_message_type_is_named(predictor, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = tmp_path / "wrong"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic in ("/speed", "/track_class"):
            connection = writer.add_connection(topic, FLOAT64, typestore=TYPESTORE)
            message = TYPESTORE.types[FLOAT64](data=30.0)
            writer.write(connection, 1, TYPESTORE.serialize_cdr(message, FLOAT64))
    with pytest.raises(BagError, match="'/track_class' is std_msgs/msg/Float64"):
        analyze_bag(path, tmp_path / "out", predictor)


def test_a_sqlite3_bag_recorded_elsewhere_is_analysed_like_mcap(input_bag, predictor, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    sqlite = tmp_path / "sqlite"
    with (
        AnyReader([input_bag], default_typestore=TYPESTORE) as reader,
        Writer(sqlite, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer,
    ):
        out = {
            c.topic: writer.add_connection(c.topic, c.msgtype, typestore=TYPESTORE)
            for c in reader.connections
        }
        for connection, stamp, raw in reader.messages():
            writer.write(out[connection.topic], stamp, raw)
    a = analyze_bag(input_bag, tmp_path / "from_mcap", predictor)
    b = analyze_bag(sqlite, tmp_path / "from_sqlite", predictor)
    assert a.rows == b.rows and a.counts == b.counts


def test_every_psd_label_names_the_psd_unit_of_its_channel():
    from ridepsd.model.channels import CHANNELS
    from ridepsd.online.outputs import psd_label

    # the label once read "[m/s^2^2/Hz]"; a PSD of an acceleration is per m^2/s^4/Hz
    assert psd_label("body_acc") == "body_acc psd [m^2/s^4/Hz] at t=0"
    assert psd_label("wheel1_force") == "wheel1_force psd [N^2/Hz] at t=0"
    assert all("^2^2" not in psd_label(c) for c in CHANNELS)
