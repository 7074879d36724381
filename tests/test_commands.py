"""The commands' paths the other tests do not take: the estimator with the default
(moving) model and a calibration fitted then reused, a short Monte-Carlo validation, the
main job's own entry point, bag play and record on the ROS graph, and the option and
record validators."""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ridepsd.app.cli import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """A seeded 6-section record through the moving model (the default of both commands)."""
    out = tmp_path_factory.mktemp("record")
    argv = ["synthesize", "--out", str(out), "--sections-per-speed", "3"]
    assert main([*argv, "--speeds-kmh", "90,160", "--seed", "5"]) == 0
    return out


def test_estimate_with_the_default_moving_model_holds_the_truth(record, tmp_path):
    out = tmp_path / "estimate"
    argv = ["estimate", str(record / "record.csv"), "--out", str(out)]
    assert main([*argv, "--truth", str(record / "truth.json")]) == 0
    sections = json.loads((out / "sections.json").read_text())["sections"]
    truth = json.loads((record / "truth.json").read_text())["a_v_cm2_rad_per_m"]
    estimated = [s["roughness"]["a_v_cm2_rad_per_m"] for s in sections]
    # synthesized and estimated with the same moving model: each of the six sections
    # within 3 standard errors (about 1.2 dB, 0.3 in ln) of its truth
    np.testing.assert_allclose(np.log(estimated), np.log(truth[: len(estimated)]), atol=0.3)


def test_a_calibration_is_fitted_written_and_reused(record, tmp_path, capsys):
    truth = json.loads((record / "truth.json").read_text())["a_v_cm2_rad_per_m"]
    first = tmp_path / "calibrated"
    argv = ["estimate", str(record / "record.csv"), "--out", str(first)]
    assert main([*argv, "--calibrate", f"0:{truth[0]}"]) == 0
    calibration = json.loads((first / "calibration.json").read_text())
    # the record is the model's own: the fitted gains are 1 within their errors
    for name, gain in calibration["gains"].items():
        assert abs(math.log(gain)) <= 3 * calibration["se_log"][name] + 0.05, name
    again = tmp_path / "reused"
    argv = ["estimate", str(record / "record.csv"), "--out", str(again)]
    assert main([*argv, "--calibration", str(first / "calibration.json")]) == 0
    a = json.loads((first / "sections.json").read_text())["sections"]
    b = json.loads((again / "sections.json").read_text())["sections"]
    assert [s["roughness"] for s in a] == [s["roughness"] for s in b]


def test_a_calibration_for_another_model_is_refused(record, tmp_path, capsys):
    truth = json.loads((record / "truth.json").read_text())["a_v_cm2_rad_per_m"]
    argv = ["estimate", str(record / "record.csv"), "--out", str(tmp_path / "a")]
    assert main([*argv, "--calibrate", f"0:{truth[0]}"]) == 0
    capsys.readouterr()
    argv = ["estimate", str(record / "record.csv"), "--out", str(tmp_path / "b")]
    calibration = str(tmp_path / "a" / "calibration.json")
    assert main([*argv, "--model", "fixed", "--calibration", calibration]) == 2
    assert "fitted for another parameter set or model" in capsys.readouterr().err


def test_a_short_monte_carlo_validation_writes_its_table(tmp_path, capsys):
    out = tmp_path / "mc"
    argv = ["validate", "montecarlo", "--samples", "2", "--f-max", "50", "--jobs", "1"]
    assert main([*argv, "--out-dir", str(out)]) == 0
    table = json.loads((out / "table4.json").read_text())
    assert (out / "table4.md").read_text().startswith("|") or "Table 4" in capsys.readouterr().out
    assert table  # the PEM and Monte-Carlo columns side by side


def test_the_main_job_entry_point_replays_and_reports(tmp_path, capsys):
    pytest.importorskip("rclpy")
    from ridepsd_ros.bags import write_input_bag
    from ridepsd_ros.main_job import main as main_job

    bag = tmp_path / "drive"
    t = np.arange(0.0, 8.0, 0.1)
    write_input_bag(bag, [(float(a), 100 / 3.6 + 0.5 * a) for a in t], [(0.0, 6)])
    argv = ["--bag", str(bag), "--out", str(tmp_path / "out"), "--rate", "1000"]
    assert main_job([*argv, "--speeds", "100,120", "--cache-dir", str(tmp_path / "cache")]) == 0
    printed = capsys.readouterr().out
    assert "updates; counters" in printed and "km/h  class 6" in printed
    assert (tmp_path / "out" / "outputs" / "metadata.yaml").is_file()
    assert (tmp_path / "out" / "std.png").read_bytes()[:4] == b"\x89PNG"


def test_bag_play_and_record_on_the_ros_graph(tmp_path, monkeypatch):
    pytest.importorskip("rclpy")
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",  # two processes, this run's own domain
        ROS_DOMAIN_ID=str(os.getpid() % 90 + 7),
        ROS_LOG_DIR=str(tmp_path / "log"),
        PYTHONUNBUFFERED="1",
    )
    bag = ROOT / "bags" / "awkward_b"
    verb = [sys.executable, "-m", "ridepsd_ros.bag_cli"]
    play = subprocess.Popen(
        [*verb, "play", str(bag), "--rate", "5", "--loop"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    out = tmp_path / "capture"
    # a probe on the same graph sees what the player publishes: the recorder is stopped
    # once /speed messages have gone by after it opened its bag, however slowly they come
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # read by rmw at init
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    probe = rclpy.create_node("speed_probe", context=context)
    seen = []
    probe.create_subscription(Float64, "/speed", seen.append, 100)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    try:
        record = subprocess.Popen(
            [*verb, "record", str(out), "/speed", "--wait-s", "120"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(record.stdout), daemon=True)
        reader.start()
        # deadlines for what must happen, generous for a busy machine: the recorder
        # finds the topic's publisher, its subscription is matched and it says so when
        # the first message arrives (opening the bag is not enough: on a busy machine
        # the match came later than the 50 messages that followed), then 50 messages go
        # by at the probe (awkward_b at 5x: about 1 s)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and "first message on /speed\n" not in lines:
            executor.spin_once(timeout_sec=0.2)
            if record.poll() is not None:
                break
        opened = len(seen)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(seen) < opened + 50:
            executor.spin_once(timeout_sec=0.2)
        record.send_signal(signal.SIGINT)
        record.wait(timeout=60)
        reader.join(timeout=60)
        errors = record.stderr.read()
        printed = "".join(lines)
    finally:
        play.send_signal(signal.SIGINT)
        played, _ = play.communicate(timeout=60)
        executor.shutdown()
        probe.destroy_node()
        rclpy.shutdown(context=context)
    assert "first message on /speed" in printed, errors
    assert len(seen) >= opened + 50, "the player's /speed never reached the probe"
    assert record.returncode == 0, errors
    assert play.returncode == 0 and "published" in played
    count = int(printed.split("recorded ")[1].split()[0])
    assert count > 5
    from ridepsd_ros.bags import read_messages

    recorded = read_messages(out).messages
    assert len(recorded) == count and {m[0] for m in recorded} == {"/speed"}


def test_a_shutdown_just_before_a_live_verbs_spin_ends_it_quietly(monkeypatch):
    # Ctrl-C: rclpy's signal handler shuts the context down, and a spin that began just
    # before then fails to build its wait set (an RCLError, not ExternalShutdown); the
    # verb's own finally (closing the bag) still runs and the block ends without error
    pytest.importorskip("rclpy")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")  # this process only
    import rclpy

    from ridepsd_ros.bag_verbs.live import ros_graph

    closed = []
    with ros_graph([]) as executor:
        try:
            rclpy.shutdown()  # what the SIGINT handler does
            executor.spin_once(timeout_sec=0.01)
        finally:
            closed.append(True)
    assert closed == [True] and not rclpy.ok()


def test_an_rcl_error_while_the_graph_is_up_is_not_swallowed(monkeypatch):
    pytest.importorskip("rclpy")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from ridepsd_ros.bag_verbs.live import ros_graph

    with pytest.raises(rclpy_implementation.RCLError), ros_graph([]):
        raise rclpy_implementation.RCLError("a real failure")
    assert not rclpy.ok()  # and the graph is shut down all the same


# ---- validators ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("build", "says"),
    [
        (lambda: _estimator(band_false_alarm=0.0), "band_false_alarm"),
        (lambda: _estimator(fault_false_alarm=1.5), "fault_false_alarm"),
        (lambda: _estimator(spectrum="fra9"), "fra9"),
        (lambda: _sections(section_length_m=0.0), "section_length_m"),
        (lambda: _sections(section_length_m=-5.0), "section_length_m"),
        (lambda: _stream(sample_rate_hz=0.0), "sample_rate"),
        (lambda: _monitor(max_rate_hz=0.0), "max_rate_hz"),
        (lambda: _monitor(grid_mps=(10.0, 5.0)), "grid_mps"),
    ],
)
def test_an_option_out_of_its_range_is_refused_naming_it(build, says):
    with pytest.raises(ValueError, match=says):
        build()


def _estimator(**changes):
    from ridepsd.estimation.roughness import EstimatorOptions

    return EstimatorOptions(**changes)


def _sections(**changes):
    from ridepsd.estimation.spectra import SectionOptions

    return SectionOptions(**changes)


def _stream(**changes):
    from ridepsd.online.observer import StreamSpec

    return StreamSpec(**changes)


def _monitor(**changes):
    from ridepsd.online.monitor import MonitorSettings

    return MonitorSettings(**changes)


@pytest.mark.parametrize(
    ("columns", "says"),
    [
        ({"speed_mps": [30.0, -1.0]}, "speed"),
        ({"time_s": [0.0, 0.0]}, "time"),
        ({"channels": {"seat_acc": [0.0, 0.0]}}, "seat_acc"),
    ],
)
def test_a_record_that_cannot_be_is_refused_naming_what(columns, says):
    from ridepsd.estimation.records import record_from_samples

    values = {
        "time_s": [0.0, 1 / 2048],
        "speed_mps": [30.0, 30.0],
        "channels": {"body_acc": [0.0, 0.1]},
        **columns,
    }
    with pytest.raises(ValueError, match=says):
        record_from_samples(values["time_s"], values["speed_mps"], values["channels"])
