"""Paths a newcomer hit: each ends in one clear line and a non-zero exit (or works),
never a traceback or a half-written output."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ridepsd.app.cli import main
from ridepsd.estimation.records import read_csv


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("time_s,speed_mps,body_acc\n0,30,0.1\n0.1,fast,0.2\n", "'fast' to float64"),
        ("time_s,speed_mps,body_acc\n0,30,0.1\n0.1,30\n", "number of columns changed"),
        ("time_s,speed_mps,body_acc\n", "no samples below the header"),
    ],
)
def test_a_bad_record_csv_is_refused_naming_the_file(tmp_path, text, message):
    # text in a number column used to be read as a missing sample, silently
    path = tmp_path / "record.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as error:
        read_csv(path)
    assert str(path) in str(error.value)


def test_empty_and_nan_cells_stay_missing_samples(tmp_path):
    path = tmp_path / "record.csv"
    path.write_text("time_s,speed_mps,body_acc\n0,30,\n0.1,30,nan\n0.2,30,0.5\n")
    with pytest.warns(UserWarning):  # the repaired samples are reported
        record = read_csv(path)
    assert np.isnan(record.channels["body_acc"][:2]).all()


@pytest.mark.parametrize("target", ["missing.csv", "."])
def test_estimate_of_a_missing_file_or_a_folder_is_one_line(tmp_path, capsys, target):
    code = main(["estimate", str(tmp_path / target), "--out", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ridepsd: error:")
    assert not (tmp_path / "out").exists()


def _node(*args, **env):
    environment = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF",
        "ROS_LOG_DIR": env.pop("log_dir"),
    }
    return subprocess.run(
        [sys.executable, "-m", "ridepsd_ros", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=environment,
    )


def test_node_help_prints_help_instead_of_starting(tmp_path):
    pytest.importorskip("rclpy")
    done = _node("--help", log_dir=str(tmp_path))
    assert done.returncode == 0
    assert "usage: ridepsd-node" in done.stdout


@pytest.mark.parametrize(
    "parameter",
    ["max_rate_hz:=-1.0", "limit_sperling_wz:=fast", "precompute_jobs:=0", "max_rat_hz:=1.0"],
)
def test_a_bad_node_parameter_is_one_line_and_exit_2(tmp_path, parameter):
    # out of range, a word for a number, a typo: rclpy's exceptions used to end in a
    # traceback with exit 1
    pytest.importorskip("rclpy")
    done = _node("--ros-args", "-p", parameter, log_dir=str(tmp_path))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ridepsd-node: error:")
    assert parameter.split(":=")[0] in lines[0]


def test_an_integer_for_a_float_parameter_is_taken_as_a_yaml_file_writes_it(wide_predictor):
    # `max_rate_hz: 10` in a YAML file used to end in rclpy's InvalidParameterTypeException
    rclpy = pytest.importorskip("rclpy")
    from rclpy.parameter import Parameter

    from ridepsd_ros.node import RideMonitorNode

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = RideMonitorNode(
            predictor=wide_predictor,
            context=context,
            parameter_overrides=[Parameter("max_rate_hz", value=10)],
        )
        assert node.session.monitor.settings.max_rate_hz == 10.0
        assert isinstance(node.session.config["max_rate_hz"], float)
        node.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_a_plot_of_an_analysis_with_nothing_published_is_drawn(tmp_path):
    # a standstill recording publishes nothing: the plot used to fail on a single axes
    pytest.importorskip("rosbags")
    from ridepsd_ros.bags import Analysis, plot_analysis

    plot_analysis(Analysis(), tmp_path / "empty.png")
    assert (tmp_path / "empty.png").stat().st_size > 0


def test_analyze_many_takes_only_bags(tmp_path):
    # 'bags/*' also matches bags/README.md: a file that is not a bag is no bag
    pytest.importorskip("rosbags")
    from ridepsd_ros.fleet_bags import _is_bag

    bags = Path(__file__).resolve().parent.parent / "bags"
    assert not _is_bag(bags / "README.md")
    assert _is_bag(bags / "run_a")


def test_an_output_bag_holds_an_mcap_named_after_it(tmp_path, params):
    pytest.importorskip("rosbags")
    from ridepsd.online.predictor import Predictor, PredictorConfig
    from ridepsd_ros.bags import analyze_bag, write_input_bag

    config = PredictorConfig(speeds_kmh=(100.0, 120.0), n_log=60, f_max_hz=100.0)
    predictor = Predictor(params, config, cache_dir=tmp_path / "cache").prepare()
    source = tmp_path / "drive"
    write_input_bag(source, [(0.1 * k, 30.0) for k in range(30)], [(0.0, 4)])
    analyze_bag(source, tmp_path / "analysis", predictor)
    assert [p.name for p in (tmp_path / "analysis").glob("*.mcap")] == ["analysis.mcap"]
    assert not (tmp_path / "analysis.partial").exists()
    assert "analysis.mcap" in (tmp_path / "analysis" / "metadata.yaml").read_text()


def test_an_absurd_speed_is_refused(capsys):
    with pytest.raises(SystemExit) as done:
        main(["predict", "--speed-kmh", "100000"])
    assert done.value.code == 2
    assert "faster than any railway vehicle" in capsys.readouterr().err


def test_predict_says_which_parameter_file_it_used(tmp_path, capsys):
    from ridepsd.model.params import default_parameter_file

    path = str(default_parameter_file())
    args = ["predict", "--model", "fixed", "--speed-kmh", "100", "--f-max", "20", "--params", path]
    assert main(args) == 0
    assert f"parameters {path}" in capsys.readouterr().out
