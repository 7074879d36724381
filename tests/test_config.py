"""The monitor's configuration schema: one declaration of every setting, that the YAML
example, the documentation and every bad value agree with."""

import re
from pathlib import Path

import pytest
import yaml

from ridepsd.online.config import (
    SETTINGS,
    ConfigError,
    MonitorConfig,
    Setting,
    measured_settings,
)

ROOT = Path(__file__).resolve().parent.parent


def _doc_rows() -> dict:
    """name -> [type, default, unit, range, set at, description] of docs/ros_node.md's
    parameter tables."""
    rows = {}
    for line in (ROOT / "docs" / "ros_node.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and re.fullmatch(r"`[a-z0-9_.]+`", cells[0]):
            rows[cells[0].strip("`")] = cells[1:]
    return rows


def _expected_row(s: Setting) -> list:
    """The row as a reader should see it (the schema's fields, written out)."""
    default = f'"{s.default}"' if isinstance(s.default, str) else f"{s.default:g}"
    span = f"{s.low:g} .. {s.high:g}" if s.low is not None else ""
    span = ", ".join(s.choices) if s.choices else span
    return [s.type_name, default, s.unit, span, "runtime" if s.runtime else "start", s.description]


def test_every_default_passes_its_own_check():
    for s in (*SETTINGS, *measured_settings("body_acc"), *measured_settings("wheel1_acc")):
        assert s.check(s.default) == s.default, s.name


def test_the_documentation_tables_state_the_schema_row_by_row():
    rows = _doc_rows()
    settings = (*SETTINGS, *measured_settings("body_acc"), *measured_settings("wheel1_acc"))
    assert set(rows) == {s.name for s in settings}
    for s in settings:
        assert rows[s.name] == _expected_row(s), s.name


def test_the_yaml_example_sets_every_setting_to_its_default():
    example = ROOT / "ros_pkg" / "ride_monitor.params.yaml"
    config = MonitorConfig.from_yaml(example)
    assert config.changed() == {}
    # and it names every top-level setting (a reader finds each one there)
    text = example.read_text()
    missing = [s.name for s in SETTINGS if not re.search(rf"^\s+#?\s*{s.name}:", text, re.M)]
    assert missing == []


def test_the_measured_settings_of_the_example_comments_are_valid():
    # the commented block shows a measured configuration: uncommented, it must be taken
    example = (ROOT / "ros_pkg" / "ride_monitor.params.yaml").read_text()
    lines = [
        re.sub(r"^(\s+)# ", r"\1", line)
        if re.match(
            r"^\s+# (measured[a-z0-9_.]*|section_length_m|reference_spectrum"
            r"|fault_window_sections):",
            line,
        )
        else line
        for line in example.splitlines()
    ]
    document = yaml.safe_load("\n".join(lines))
    values = document["ride_monitor"]["ros__parameters"]
    config = MonitorConfig.from_values(values)
    assert config.measured_channels == ("body_acc", "bogie1_acc", "wheel1_acc")


def test_an_integer_is_taken_for_a_float():
    assert MonitorConfig.from_values({"max_rate_hz": 10})["max_rate_hz"] == 10.0


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"max_rate_hz": -1.0}, "max_rate_hz = -1.0 is out of range: 0.01 .. 1000 Hz"),
        ({"max_rate_hz": "fast"}, "max_rate_hz = 'fast' is a str; expected a float"),
        ({"precompute_jobs": 2.5}, "precompute_jobs = 2.5 is a float; expected a int"),
        ({"limit_sperling_wz": True}, "limit_sperling_wz = True is a bool; expected a float"),
        ({"solver": "euler"}, "solver = 'euler'; allowed: period, harmonic"),
        ({"speed_grid_kmh": "20:400:5"}, "unknown setting 'speed_grid_kmh' (did you mean"),
        ({"measured_channels": "seat_acc"}, "'seat_acc' cannot be measured"),
        ({"f_min_hz": 50.0, "f_max_hz": 20.0}, "f_min_hz = 50.0 must be below f_max_hz"),
        ({"f_max_hz": float("nan")}, "f_max_hz = nan is not finite"),
        (
            {"measured_channels": "wheel1_acc", "measured.wheel1_acc.position_m": 1.0},
            "only the car body's sensor",
        ),
        (
            {"measured_channels": "body_acc", "measured.body_acc.kind": "can"},
            "measured.body_acc.kind = 'can'; allowed: imu, batch",
        ),
    ],
)
def test_a_bad_value_is_one_line_naming_the_setting(values, message):
    with pytest.raises(ConfigError) as raised:
        MonitorConfig.from_values(values)
    assert message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_a_measured_setting_without_its_channel_is_unknown():
    # measured.<channel>.* exist only for the channels of measured_channels
    with pytest.raises(
        ConfigError, match=re.escape("unknown setting 'measured.body_acc.noise_psd'")
    ):
        MonitorConfig.from_values({"measured.body_acc.noise_psd": 1e-6})


def test_a_start_only_setting_cannot_change_while_running():
    config = MonitorConfig.from_values({})
    with pytest.raises(ConfigError, match="solver: read at start only"):
        config.replace({"solver": "period"})
    assert config.replace({"max_rate_hz": 2.0})["max_rate_hz"] == 2.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "cannot read"),
        ("max_rate_hz: [1, 2", "not YAML"),
        ("- 1\n- 2\n", "not a ROS 2 parameter file"),
        ("other_node:\n  ros__parameters:\n    max_rate_hz: 1.0\n", "no 'ride_monitor: ros"),
        ("ride_monitor:\n  ros__parameters:\n    max_rate_hz: 0.0\n", "out of range"),
    ],
)
def test_a_bad_parameter_file_is_one_line_naming_the_file(tmp_path, text, message):
    path = tmp_path / "node.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError) as raised:
        MonitorConfig.from_yaml(path)
    assert str(raised.value).startswith(str(path)) and message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_nested_names_and_the_wildcard_node_are_read_as_ros_reads_them(tmp_path):
    path = tmp_path / "node.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    measured_channels: body_acc\n"
        "    measured:\n      body_acc:\n        noise_psd: 2.0e-7\n"
    )
    assert MonitorConfig.from_yaml(path)["measured.body_acc.noise_psd"] == 2.0e-7


def test_a_configuration_and_its_changes_describe_each_other():
    values = {"max_rate_hz": 3.0, "measured_channels": "bogie1_acc"}
    values["measured.bogie1_acc.noise_psd"] = 5e-6
    config = MonitorConfig.from_values(values)
    assert config.changed() == values
    assert MonitorConfig.from_values(config.changed()) == config
    (spec,) = config.measured_inputs().values()
    assert MonitorConfig.from_values({**values, **spec.settings()}) == config
