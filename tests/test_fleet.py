"""Fleet runs on a local 2-worker Dask cluster: many bags, one broken, and a rerun."""

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader

from ridepsd.online.config import MonitorConfig
from ridepsd.online.predictor import PredictorConfig
from ridepsd_ros import bag_cli
from ridepsd_ros.bags import TYPESTORE, write_demo_bags
from ridepsd_ros.fleet_bags import analyze_many

# what `ridepsd bag analyze --speeds 100,120` builds (two grid speeds keep it quick)
SPEEDS = "100,120"


def _config(cache):
    return MonitorConfig.from_values({"speeds_kmh": SPEEDS, "cache_dir": str(cache)})


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """A folder of bags (the two demo bags, a copy, a truncated copy) analysed once."""
    root = tmp_path_factory.mktemp("fleet")
    bags = root / "bags"
    write_demo_bags(bags)
    shutil.copytree(bags / "run_a", bags / "run_c")
    shutil.copytree(bags / "run_a", bags / "broken")
    (mcap_file,) = (bags / "broken").glob("*.mcap")
    mcap_file.write_bytes(b"not an MCAP file")  # unreadable (a truncated one is salvaged)
    cache = root / "cache"
    report = analyze_many(str(bags / "*"), root / "out", _config(cache), workers=2)
    return root, report


def _messages(path):
    """(topic, stamp, values) of every message of a bag."""
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        return [
            (c.topic, stamp, np.atleast_1d(np.asarray(reader.deserialize(raw, c.msgtype).data)))
            for c, stamp, raw in reader.messages()
        ]


def _csv(path):
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    numbers = [k for k in rows[0] if k != "level"]
    return {
        **{k: np.array([float(r[k]) for r in rows]) for k in numbers},
        "level": [r["level"] for r in rows],
    }


def test_every_good_bag_is_analysed_and_the_broken_one_reported(fleet):
    _, report = fleet
    assert sorted(report.analysed) == ["awkward_b", "run_a", "run_c"]
    assert list(report.failed) == ["broken"]
    assert "cannot read the bag" in report.failed["broken"]
    summary = report.summary
    assert sorted(summary["bags"]) == ["awkward_b", "run_a", "run_c"]
    assert "cannot read the bag" in summary["failed"]["broken"]["error"]


def test_per_bag_results_equal_the_single_bag_command(fleet, tmp_path):
    root, _ = fleet
    single = tmp_path / "single"
    argv = ["analyze", str(root / "bags" / "run_a"), "--out", str(single), "--speeds", SPEEDS]
    assert bag_cli.main([*argv, "--cache-dir", str(root / "cache"), "--jobs", "1"]) == 0
    fleet_out = root / "out" / "run_a" / "analysis"
    # Same code, same inputs. Dask workers run BLAS single-threaded, this process
    # multi-threaded: sums may be reordered, so values agree to rounding (1e-12), and
    # everything else (rows, topics, stamps, counters) exactly.
    ours, theirs = _csv(f"{fleet_out}.csv"), _csv(f"{single}.csv")
    assert ours.keys() == theirs.keys()
    assert ours.pop("level") == theirs.pop("level")
    for name in ours:
        np.testing.assert_allclose(ours[name], theirs[name], rtol=1e-12)
    summary_ours = json.loads(Path(f"{fleet_out}.json").read_text())
    summary_theirs = json.loads(Path(f"{single}.json").read_text())
    assert summary_ours["counts"] == summary_theirs["counts"]
    assert summary_ours["publications"] == summary_theirs["publications"]
    messages_ours, messages_theirs = _messages(fleet_out), _messages(single)
    assert [m[:2] for m in messages_ours] == [m[:2] for m in messages_theirs]
    for (_, _, a), (_, _, b) in zip(messages_ours, messages_theirs, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_a_copy_of_a_bag_gives_the_same_summary(fleet):
    _, report = fleet
    bags = report.summary["bags"]
    assert bags["run_a"]["quantities"] == bags["run_c"]["quantities"]
    wz = bags["run_a"]["quantities"]["sperling_wz"]
    assert wz["p50"] <= wz["p95"] <= wz["max"]
    assert 0.0 <= wz["time_above_limit_s"] <= bags["run_a"]["duration_s"]


def test_a_rerun_does_no_repeated_work(fleet):
    root, _ = fleet
    done = {k: (root / "out" / k / "done.json").stat().st_mtime_ns for k in ("run_a", "run_c")}
    again = analyze_many(str(root / "bags" / "*"), root / "out", _config(root / "cache"), workers=2)
    assert sorted(again.skipped) == ["awkward_b", "run_a", "run_c"]
    assert again.analysed == [] and list(again.failed) == ["broken"]  # tried again, still broken
    for key, stamp in done.items():
        assert (root / "out" / key / "done.json").stat().st_mtime_ns == stamp
    summary = json.loads((root / "out" / "fleet_summary.json").read_text())
    assert sorted(summary["bags"]) == ["awkward_b", "run_a", "run_c"]
    assert (root / "out" / "fleet_overview.png").exists()


def test_param_sets_fill_a_shared_cache_and_a_rerun_computes_nothing(tmp_path):
    from ridepsd.app import fleet
    from ridepsd.model.params import load_parameters
    from ridepsd.online.predictor import Predictor

    default = (
        Path(__file__).parent.parent / "core/ridepsd/model/data/default_params.toml"
    ).read_text()
    sets = tmp_path / "sets"
    sets.mkdir()
    (sets / "paper.toml").write_text(default)
    heavier = default.replace("body_mass = { value = 34.0e3", "body_mass = { value = 40.0e3")
    assert heavier != default
    (sets / "heavier.toml").write_text(heavier)
    config = PredictorConfig(n_log=120, f_max_hz=200.0)
    files = sorted(sets.glob("*.toml"))
    grids = ["100,120", "140"]
    with fleet.dask_client(workers=2) as client:
        first = fleet.precompute_param_sets(client, files, grids, config, tmp_path / "cache")
        again = fleet.precompute_param_sets(client, files, grids, config, tmp_path / "cache")
    assert first == {"computed": 2 * 3, "failed": []}
    assert again == {"computed": 0, "failed": []}
    for path in files:
        for grid in ((100.0, 120.0), (140.0,)):
            grid_config = dataclasses.replace(config, speeds_kmh=grid)
            predictor = Predictor(load_parameters(path), grid_config, cache_dir=tmp_path / "cache")
            assert predictor.missing_speeds_kmh() == []


def test_precompute_param_sets_refuses_an_empty_folder(tmp_path, capsys):
    from ridepsd.app.cli import main

    assert main(["precompute", "--param-sets", str(tmp_path)]) == 2
    assert "no *.toml" in capsys.readouterr().err
