"""The ridepsd command line."""

import json
from pathlib import Path

import numpy as np
import pytest

from ridepsd.app.cli import main

DATA = Path(__file__).resolve().parent / "data"


def test_predict_fixed_writes_json_and_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out_json, out_png = tmp_path / "r.json", tmp_path / "r.png"
    code = main(
        [
            "predict",
            "--model",
            "fixed",
            "--speed-kmh",
            "100",
            "--track-class",
            "6",
            "--n-freq",
            "300",
            "--json",
            str(out_json),
            "--plot",
            str(out_png),
        ]
    )
    assert code == 0
    data = json.loads(out_json.read_text())
    assert set(data["channels"]) >= {
        "body_acc",
        "bogie1_acc",
        "wheel1_force",
        "wheel2_force",
        "rail1_acc",
        "sleeper1_acc",
        "ballast1_acc",
    }
    for entry in data["channels"].values():
        assert len(entry["psd"]) == len(data["frequencies_hz"])
        assert entry["std"] > 0 and entry["unit"] in ("m/s^2", "rad/s^2", "N")
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wheel1_force" in capsys.readouterr().out


def test_predict_reports_a_bad_parameter_file_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\n")
    assert main(["predict", "--speed-kmh", "100", "--params", str(bad)]) == 2
    assert "missing" in capsys.readouterr().err


def test_predict_refuses_an_inverted_band(capsys):
    assert main(["predict", "--speed-kmh", "100", "--f-min", "50", "--f-max", "10"]) == 2
    assert "--f-min" in capsys.readouterr().err


@pytest.mark.parametrize("speed", ["0", "-5", "fast", "inf"])
def test_predict_refuses_bad_speeds(speed, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["predict", "--speed-kmh", speed])
    assert exit_info.value.code == 2
    assert "--speed-kmh" in capsys.readouterr().err


def test_validate_fixed_prints_the_comparison_table(capsys):
    assert main(["validate", "fixed"]) == 0
    text = capsys.readouterr().out
    assert "| B wheel1_force PSD peak" in text and "**out**" not in text
    assert text.strip().splitlines()[-1].startswith("PASS: all 7 checked values")


def test_predict_moving_reports_period_statistics_in_json(tmp_path, capsys):
    out_json = tmp_path / "moving.json"
    code = main(
        [
            "predict",
            "--model",
            "moving",
            "--speed-kmh",
            "160",
            "--track-class",
            "5",
            "--f-max",
            "100",
            "--n-freq",
            "200",
            "--m",
            "10",
            "--json",
            str(out_json),
        ]
    )
    assert code == 0
    data = json.loads(out_json.read_text())
    stats = data["channels"]["sleeper1_acc"]["period_std"]
    assert stats["min"] <= stats["mean"] <= stats["max"]
    assert data["model"] == "moving" and data["settings"]["steps"] >= 32
    assert "mean" in capsys.readouterr().out


def test_compare_writes_the_figure(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out_png = tmp_path / "compare.png"
    assert main(["compare", "--speed-kmh", "100", "--m", "10", "--plot", str(out_png)]) == 0
    assert out_png.read_bytes()[:4] == b"\x89PNG"
    assert "| wheel2_force |" in capsys.readouterr().out


def test_validate_moving_prints_table_4_and_the_peaks(capsys):
    assert main(["validate", "moving"]) == 0
    text = capsys.readouterr().out
    assert "ballast1_acc std" in text and "reported only" in text and "**out**" not in text


def test_precompute_fills_the_cache_and_a_second_run_computes_nothing(tmp_path, capsys):
    args = [
        "precompute",
        "--speeds",
        "100,120",
        "--solver",
        "harmonic",
        "--jobs",
        "2",
        "--cache-dir",
        str(tmp_path),
    ]
    assert main(args) == 0
    assert "2 to compute" in capsys.readouterr().out
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert main(args) == 0
    assert "2 cached, 0 to compute" in capsys.readouterr().out


def test_sweep_writes_figures_7_to_9_std_and_comfort_against_speed(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "sweep"
    assert (
        main(
            [
                "sweep",
                "--speeds",
                "80,160,200,250",
                "--solver",
                "harmonic",
                "--cache-dir",
                str(tmp_path / "cache"),
                "--out-dir",
                str(out),
            ]
        )
        == 0
    )
    names = {p.name for p in out.glob("*.png")}
    assert {"fig7.png", "fig8.png", "fig9.png", "std_body_acc.png", "comfort.png"} <= names
    assert len(names) == 3 + 12 + 1
    comfort = json.loads((out / "comfort.json").read_text())
    assert comfort["speeds_kmh"] == [80.0, 160.0, 200.0, 250.0]
    # a rougher track (lower FRA class) rides worse at every speed
    for worse, better in zip("12345", "23456", strict=True):
        assert all(
            a > b
            for a, b in zip(
                comfort[worse]["sperling_wz"], comfort[better]["sperling_wz"], strict=True
            )
        )


def test_precompute_refuses_a_bad_speed_grid(capsys):
    assert main(["precompute", "--speeds", "40:20:5"]) == 2
    assert "start:stop:step" in capsys.readouterr().err


def test_ridepsd_bag_reaches_the_ros_package_bag_tools(tmp_path, capsys):
    pytest.importorskip("rosbags")
    assert main(["bag", "generate", str(tmp_path), "--bags", "run_a,awkward_b"]) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"run_a", "awkward_b"}
    assert "wrote" in capsys.readouterr().out
    assert main(["bag", "generate", str(tmp_path), "--bags", "run_b"]) == 2


def _samples(messages):
    from ridepsd_ros.bags import TYPESTORE

    out = []
    for topic, msgtype, stamp, raw in messages:
        message = TYPESTORE.deserialize_cdr(raw, msgtype)
        if msgtype.endswith("Imu"):
            values = [message.linear_acceleration.z]
        elif msgtype.endswith("LaserScan"):
            values = list(message.ranges)
        else:
            values = [message.data]
        out.append((topic, msgtype, stamp, np.asarray(values, dtype=float)))
    return out


def test_the_committed_measured_bag_agrees_with_what_the_generator_writes(tmp_path):
    pytest.importorskip("rosbags")
    from ridepsd_ros.bags import read_messages
    from ridepsd_ros.measured_bags import write_measured_demo_bags

    # The committed bag is an input: it stays as recorded when the solver changes. What
    # the generator must still agree on: the same topics, types, stamps and truth, and
    # samples within 2 % rms of the channel's (seeded: the same random phases through the
    # moving model's gains; a model change of the gains beyond 2 % would make the bag's
    # truth stale and is a reason to regenerate it on purpose, not a bit to chase). The
    # damper bag is the same code with another seed and damping.
    (path,) = write_measured_demo_bags(tmp_path, names=("measured_healthy",))
    committed = Path(__file__).resolve().parent.parent / "bags" / "measured_healthy"
    fresh, stored = (
        _samples(read_messages(path).messages),
        _samples(read_messages(committed).messages),
    )
    assert [m[:3] for m in fresh] == [m[:3] for m in stored]
    for topic in {m[0] for m in stored}:
        a = np.concatenate([m[3] for m in fresh if m[0] == topic])
        b = np.concatenate([m[3] for m in stored if m[0] == topic])
        assert np.sqrt(np.mean((a - b) ** 2)) <= 0.02 * np.sqrt(np.mean(b**2)), topic
    assert (path / "truth.json").read_text() == (committed / "truth.json").read_text()


def test_help_lists_the_bag_command_of_the_ros_package(capsys):
    pytest.importorskip("rosbags")
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    assert "bag" in capsys.readouterr().out.split("positional arguments:")[1]


def test_json_written_before_the_layered_package_reads_the_same_today(tmp_path):
    # tests/data/predict_moving_0.1.0.json was written by the flat-package code (same
    # command); files written then must read the same way now: same keys, same numbers
    # (to rounding)
    old = json.loads((DATA / "predict_moving_0.1.0.json").read_text())
    path = tmp_path / "now.json"
    args = "predict --model moving --solver harmonic --speed-kmh 100 --n-freq 40 --f-max 20"
    assert main([*args.split(), "--json", str(path)]) == 0
    now = json.loads(path.read_text())
    _assert_same_document(now, old)


def _assert_same_document(now, old, where="document"):
    """Same keys and strings everywhere; numbers equal to 1e-12 relative (the harmonic
    solver's factored kernel sums the same terms in another order: rounding only)."""
    assert type(now) is type(old) or {type(now), type(old)} <= {int, float}, where
    if isinstance(old, dict):
        assert now.keys() == old.keys(), where
        for key in old:
            _assert_same_document(now[key], old[key], f"{where}.{key}")
    elif isinstance(old, list):
        assert len(now) == len(old), where
        for i, (a, b) in enumerate(zip(now, old, strict=True)):
            _assert_same_document(a, b, f"{where}[{i}]")
    elif isinstance(old, float):
        assert now == pytest.approx(old, rel=1e-12, abs=0.0), where
    else:
        assert now == old, where
