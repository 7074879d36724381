"""Every command fed what a user gets wrong — a missing file, a folder, an empty file,
wrong types, values out of range — and interrupted with Ctrl-C: one clear line on stderr
and a non-zero exit, never a traceback, never a half-written output that blocks a rerun.

The cases are run in process (the commands' ``main``), so a traceback would fail the
test. ``CASES`` is the table of the issue's sweep."""

from pathlib import Path

import pytest

from ridepsd.app.cli import main as ridepsd

ROOT = Path(__file__).resolve().parent.parent
HEADER = "time_s,speed_mps,body_acc\n"


def _files(tmp: Path) -> dict:
    """The bad inputs: names -> paths."""
    (tmp / "folder").mkdir(exist_ok=True)
    (tmp / "empty.csv").write_text("")
    (tmp / "header.csv").write_text(HEADER)
    rows = "".join(f"{k / 2048},30,{0.01 * (k % 7)}\n" for k in range(4096))
    (tmp / "record.csv").write_text(HEADER + rows)
    (tmp / "empty.yaml").write_text("")
    (tmp / "empty.toml").write_text("")
    (tmp / "text.yaml").write_text("ride_monitor:\n  ros__parameters:\n    max_rate_hz: fast\n")
    (tmp / "range.yaml").write_text("ride_monitor:\n  ros__parameters:\n    max_rate_hz: -1.0\n")
    bag = tmp / "notabag"
    bag.mkdir(exist_ok=True)
    (bag / "data.mcap").write_bytes(b"")
    return {
        "MISSING": str(tmp / "missing"),
        "FOLDER": str(tmp / "folder"),
        "EMPTY_CSV": str(tmp / "empty.csv"),
        "HEADER_CSV": str(tmp / "header.csv"),
        "RECORD": str(tmp / "record.csv"),
        "EMPTY_YAML": str(tmp / "empty.yaml"),
        "EMPTY_TOML": str(tmp / "empty.toml"),
        "TEXT_YAML": str(tmp / "text.yaml"),
        "RANGE_YAML": str(tmp / "range.yaml"),
        "NOT_A_BAG": str(bag),
        "OUT": str(tmp / "out"),
        "RUN_A": str(ROOT / "bags" / "run_a"),
    }


# (command line with placeholders, what the line must say)
CASES = [
    ("predict --speed-kmh 100 --params MISSING", "missing"),
    ("predict --speed-kmh 100 --params FOLDER", "is a folder, not a file"),
    ("predict --speed-kmh 100 --params EMPTY_TOML", "empty.toml"),
    ("predict --speed-kmh fast", "'fast' is not a number"),
    ("predict --speed-kmh 100000", "beyond 600 km/h"),
    ("predict --speed-kmh 100 --track-class 9", "invalid choice"),
    ("predict --speed-kmh 100 --f-min 50 --f-max 20", "must be below --f-max"),
    ("compare --params MISSING", "missing"),
    ("precompute --speeds 20:10:5 --cache-dir OUT", "speed"),
    ("validate fixed --params FOLDER", "is a folder, not a file"),
    ("synthesize --out OUT --speeds-kmh fast", "--speeds-kmh 'fast': comma-separated numbers"),
    ("synthesize --out OUT --thetas 1,-2", "--thetas '1,-2': every value must be"),
    ("synthesize --out OUT --vehicle-factors body_mass=-1", "finite number > 0"),
    ("synthesize --out OUT --degrade secondary_damping=0.5@999", "the route has sections"),
    ("estimate MISSING --out OUT", "missing"),
    ("estimate FOLDER --out OUT", "folder"),
    ("estimate EMPTY_CSV --out OUT", "empty.csv"),
    ("estimate HEADER_CSV --out OUT", "no samples"),
    ("estimate RECORD --out OUT --noise seat_acc=1e-6", "unknown channel 'seat_acc'"),
    ("estimate RECORD --out OUT --noise body_acc=x", "--noise 'body_acc=x': 'x' is not a number"),
    ("estimate RECORD --out OUT --fault-window 0", "--fault-window: '0' must be 1 or more"),
    ("estimate RECORD --out OUT --calibrate 0:x", "--calibrate: '0:x': A_V 'x' is not a number"),
    (
        "estimate RECORD --out OUT --calibrate 99:0.5",
        "--calibrate: the record has no full section 99",
    ),
    ("estimate RECORD --out OUT --calibration MISSING", "--calibration .*missing: no such file"),
    ("estimate RECORD --out OUT --calibration EMPTY_YAML", "not a calibration.json"),
    ("identify MISSING --out OUT", "missing"),
    ("identify FOLDER --out OUT", "folder"),
    ("bag analyze MISSING --out OUT", "missing"),
    ("bag analyze FOLDER --out OUT", "not a rosbag2 bag"),
    ("bag analyze NOT_A_BAG --out OUT", "not a rosbag2 bag"),
    ("bag analyze RUN_A --out OUT --params-file MISSING", "cannot read"),
    ("bag analyze RUN_A --out OUT --params-file EMPTY_YAML", "not a ROS 2 parameter file"),
    ("bag analyze RUN_A --out OUT --params-file TEXT_YAML", "max_rate_hz = 'fast'"),
    ("bag analyze RUN_A --out OUT --params-file RANGE_YAML", "out of range"),
    ("bag analyze RUN_A --out OUT --speeds fast", "speed"),
    ("bag analyze RUN_A --out OUT --params EMPTY_TOML", "empty.toml"),
    ("bag analyze-many MISSING --out OUT", "no bag matches"),
    ("bag generate OUT --bags run_z", "no demo bag"),
    ("bag record OUT /speed --wait-s 0", "--wait-s: '0' must be a finite number > 0"),
    ("view --bag MISSING", "missing"),
    ("view --host 0.0.0.0", "not the loopback"),
    ("view --token-file MISSING", "missing"),
    ("view --screenshot OUT", "needs --bag"),
    ("view --bag RUN_A --params-file RANGE_YAML", "out of range"),
]


def _argv(case: str, files: dict) -> list[str]:
    return [files.get(word, word) for word in case.split()]


@pytest.mark.parametrize(("case", "says"), CASES, ids=[c for c, _ in CASES])
def test_a_bad_input_ends_in_one_line_and_a_non_zero_exit(case, says, tmp_path, capsys):
    import re

    files = _files(tmp_path)
    if case.startswith(("bag", "view")):
        pytest.importorskip("rosbags")
    if case.startswith("view"):
        pytest.importorskip("aiohttp")
    try:
        code = ridepsd(_argv(case, files))
    except SystemExit as stop:  # argparse: usage and one error line
        code = stop.code
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line]
    assert code == 2, (case, err)
    problem = [line for line in err if "error:" in line]
    assert len(problem) == 1 and re.search(says, problem[0]), (case, err)
    assert "Traceback" not in "\n".join(err)
    assert not Path(files["OUT"]).exists() or not any(Path(files["OUT"]).iterdir())


def test_the_main_job_refuses_a_missing_bag_in_one_line(tmp_path, capsys):
    pytest.importorskip("rclpy")
    from ridepsd_ros.main_job import main

    code = main(["--bag", str(tmp_path / "missing"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("main job: error:")


def test_the_main_job_refuses_a_bad_rate_in_one_line(tmp_path, capsys):
    pytest.importorskip("rclpy")
    from ridepsd_ros.main_job import main

    code = main(["--rate", "-1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == ["main job: error: --rate -1: must be > 0"]


@pytest.mark.parametrize(
    "command",
    [
        ["validate", "fixed"],
        ["bag", "analyze", "RUN_A", "--out", "OUT", "--speeds", "100,120", "--cache-dir", "CACHE"],
    ],
)
def test_ctrl_c_ends_in_one_line_and_exit_130(command, tmp_path, capsys, monkeypatch):
    if command[0] == "bag":
        pytest.importorskip("rosbags")
    files = {**_files(tmp_path), "CACHE": str(tmp_path / "cache")}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    # Ctrl-C arrives in the middle of the work: the solver's or the precompute's
    import ridepsd.online.predictor as predictor
    import ridepsd.studies.paper as paper

    monkeypatch.setattr(paper, "compare_fixed_model", interrupted)
    monkeypatch.setattr(predictor.Predictor, "prepare", interrupted)
    code = ridepsd(_argv(" ".join(command), files))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and len(err) == 1 and "interrupted" in err[0]
    assert not Path(files["OUT"]).exists()
