"""Live equals offline for any settings: a node parameter file that changes every setting
from its default, run by the live node (lock-stepped replay) and by `ridepsd bag analyze
--params-file`, gives the same messages bit for bit, for a prediction bag and a measured
bag, the frequency axis included, the live node filling the empty cache as it replays
and the analysis reading it."""

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from rosbags.highlevel import AnyReader

from ridepsd.model.params import format_parameters, monitor_parameters
from ridepsd.online.config import SETTINGS, MonitorConfig, measured_settings
from ridepsd_ros.bag_cli import main as bag_main
from ridepsd_ros.bags import TYPESTORE, write_input_bag
from ridepsd_ros.main_job import run

BAGS = Path(__file__).resolve().parent.parent / "bags"
MEASURED = ("body_acc", "bogie1_acc", "wheel1_acc")


def _write_yaml(path: Path, values: dict) -> Path:
    path.write_text(yaml.safe_dump({"ride_monitor": {"ros__parameters": values}}))
    return path


def _vehicle_file(path: Path) -> str:
    """A vehicle file that is not the default: the car body 5 % heavier."""
    params = monitor_parameters()
    heavier = params.replace(vehicle__body_mass_kg=1.05 * params.vehicle.body_mass_kg)
    path.write_text(format_parameters(heavier))
    return str(path)


def _every_setting(tmp_path: Path) -> dict:
    """A value other than the default for every top-level setting (the measured ones are
    set per bag)."""
    return {
        "params_file": _vehicle_file(tmp_path / "vehicle.toml"),
        "speeds_kmh": "100:130:10",
        "solver": "period",
        "spectrum": "fra_only",
        "cache_dir": str(tmp_path / "cache"),
        "channels": "body_acc,bogie1_acc,wheel1_force,sleeper1_acc",
        "precompute_jobs": 1,
        "f_min_hz": 1.0,
        "f_max_hz": 300.0,
        "n_frequencies": 150,
        "indicator_window_s": 30.0,
        "diagnostics_rate_hz": 2.0,
        "measured_channels": "",
        "section_length_m": 150.0,
        "reference_spectrum": "fra5",
        "fault_window_sections": 3,
        "speed_hysteresis_mps": 0.2,
        "max_rate_hz": 4,  # an integer, as YAML files have it
        "input_timeout_s": 3.0,
        "standstill_mps": 0.8,
        "max_speed_mps": 140.0,
        # below the defaults: at 100-130 km/h class 6 is OK, class 5 WARN, class 4 ERROR
        "limit_body_acc_mps2": 0.2,
        "limit_wheel_force_ratio": 0.15,
        "limit_sperling_wz": 2.4,
        "limit_unloading_ratio": 0.15,
    }


def _messages(path: Path) -> dict:
    """topic -> [(stamp, data)] of a bag's topics (diagnostics run on a timer: left out)."""
    out: dict = {}
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for c, stamp, raw in reader.messages():
            if c.topic == "/diagnostics":
                continue
            data = np.atleast_1d(np.asarray(reader.deserialize(raw, c.msgtype).data))
            out.setdefault(c.topic, []).append((stamp, data))
    return out


def _live_and_offline(bag: Path, params_file: Path, tmp_path: Path):
    """The live node first, filling the empty cache as it replays (as `make demo` on a
    new machine), then `ridepsd bag analyze --params-file` reading that cache."""
    config = MonitorConfig.from_yaml(params_file)
    live = run(bag, tmp_path / "live", None, rate=1000.0, config=config, stream=io.StringIO())
    out = tmp_path / "offline"
    args = ["analyze", str(bag), "--out", str(out), "--params-file", str(params_file)]
    assert bag_main(args) == 0
    return live, _messages(tmp_path / "live" / "outputs"), _messages(out), out


def _first_seconds(bag: Path, seconds: float, path: Path) -> Path:
    """The first ``seconds`` of a bag, as a bag (the test's own: the bundled one is 65 s)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from ridepsd_ros.bags import read_messages

    recorded = read_messages(bag)
    start = recorded.messages[0][2]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {
            t: writer.add_connection(t, m, typestore=TYPESTORE) for t, m in recorded.types.items()
        }
        for topic, _, stamp, raw in recorded.messages:
            if stamp - start <= seconds * 1e9:
                writer.write(connections[topic], stamp, raw)
    return path


def _assert_bit_for_bit(live_messages: dict, offline_messages: dict) -> None:
    assert live_messages.keys() == offline_messages.keys()
    for topic, theirs in offline_messages.items():
        mine = live_messages[topic]
        assert [s for s, _ in mine] == [s for s, _ in theirs], topic  # bag time of the cause
        for (_, x), (_, y) in zip(mine, theirs, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=topic)


def test_the_every_setting_file_changes_every_top_level_setting(tmp_path):
    values = _every_setting(tmp_path)
    changed = {s.name for s in SETTINGS if values[s.name] != s.default}
    # measured_channels stays empty for the prediction bag; the measured bag sets it
    assert changed == {s.name for s in SETTINGS} - {"measured_channels"}


def test_the_fault_window_setting_is_the_estimators(tmp_path):
    # the node and offline analysis build their estimator from the same settings
    from ridepsd.online.session import estimator_options

    values = {"fault_window_sections": 25, "params_file": _vehicle_file(tmp_path / "car.toml")}
    assert estimator_options(MonitorConfig.from_values(values)).fault_window == 25


def test_live_equals_offline_for_a_prediction_bag_with_every_setting_changed(tmp_path):
    bag = tmp_path / "drive"
    t = np.arange(0.0, 40.0, 0.1)
    speeds = [(float(a), 26.0 + 9.0 * np.sin(a / 6.0)) for a in t] + [(3.05, float("nan"))]
    classes = [(0.0, 6), (10.0, 4), (20.0, 2), (25.5, 9), (30.0, 5)]
    write_input_bag(bag, speeds, classes)
    params_file = _write_yaml(tmp_path / "node.yaml", _every_setting(tmp_path))
    live, live_messages, offline_messages, out = _live_and_offline(bag, params_file, tmp_path)
    _assert_bit_for_bit(live_messages, offline_messages)
    assert len(offline_messages["/ride_monitor/std"]) > 20
    # the levels the live node printed are the analysis's level column
    offline_rows = list(csv.DictReader(Path(f"{out}.csv").open()))
    assert [r["level"] for r in live.rows] == [r["level"] for r in offline_rows]
    assert {r["level"] for r in offline_rows} == {"OK", "WARN", "ERROR"}  # the limits are used
    assert live.counts["rejected_class_out_of_range"] == 1


def test_live_equals_offline_for_a_measured_bag_with_every_measured_setting_changed(tmp_path):
    values = _every_setting(tmp_path)
    values.update(
        {
            # the bundled bags run at 160 and 120 km/h; their sensors reach 800 Hz
            "speeds_kmh": "115:165:5",
            "solver": "harmonic",  # the period solver to 1 kHz takes minutes
            "f_max_hz": 1000.0,
            "n_frequencies": 300,
            "channels": "body_acc,body_front_acc,body_rear_acc,bogie1_acc,wheel1_acc",
            "measured_channels": ",".join(MEASURED),
            "section_length_m": 200.0,  # the bag's truth is per 200 m; any length works
        }
    )
    # kind, frame and rate are the recording's (another would refuse every message);
    # gravity and position belong to the car body's IMU only
    sensors = zip(MEASURED, (60.0, 250.0, 1500.0), (2e-7, 2e-6, 2e-4), strict=True)
    for channel, full_scale, noise in sensors:
        values[f"measured.{channel}.topic"] = f"/measured/{channel}"  # the default is relative
        values[f"measured.{channel}.full_scale_mps2"] = full_scale
        values[f"measured.{channel}.noise_psd"] = noise
    values["measured.body_acc.gravity_mps2"] = 9.81
    values["measured.body_acc.position_m"] = 0.6
    changed = {k.rsplit(".", 1)[1] for k in values if k.startswith("measured.")}
    names = {s.name.rsplit(".", 1)[1] for s in measured_settings("body_acc")}
    assert names - changed == {"kind", "frame_id", "sample_rate_hz"}
    params_file = _write_yaml(tmp_path / "node.yaml", values)
    bag = _first_seconds(BAGS / "measured_healthy", 20.0, tmp_path / "measured")
    live, live_messages, offline_messages, out = _live_and_offline(bag, params_file, tmp_path)
    _assert_bit_for_bit(live_messages, offline_messages)
    # 20 s at 160 km/h: 4 sections of 200 m, every one estimated, live and offline
    assert len(offline_messages["/ride_monitor/track_roughness"]) == 4
    assert live.measured_counts["sections_closed"] == 4
    assert live.counts == json.loads(Path(f"{out}.json").read_text())["counts"]
