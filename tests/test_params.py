"""Parameter files: the bundled paper set, the half-model rule, and clear errors."""

import tomllib

import pytest

from ridepsd.model.params import (
    MONITOR_RAIL_LOSS_FACTOR,
    ParameterError,
    default_parameter_file,
    default_parameters,
    load_parameters,
    monitor_parameters,
    parameters_from_dict,
    rail_stiffness_damping_s,
)


def _document():
    with default_parameter_file().open("rb") as handle:
        return tomllib.load(handle)


def test_default_file_holds_tables_1_and_2_as_printed():
    doc = _document()
    assert doc["vehicle"]["body_mass"] == {"value": 34.0e3, "unit": "kg"}
    assert doc["track"]["sleeper_mass"] == {"value": 237.0, "unit": "kg"}
    assert doc["track"]["ballast_mass"] == {"value": 1478.0, "unit": "kg"}
    assert doc["contact"]["hertz_constant"]["value"] == 5.135e-8


def test_half_model_rule_halves_vehicle_inertias_and_sleeper_ballast_masses(params):
    assert params.vehicle.body_mass_kg == 17.0e3
    assert params.vehicle.body_pitch_inertia_kgm2 == 2.277e6 / 2
    assert params.vehicle.wheelset_mass_kg == 700.0
    assert params.track.sleeper_mass_kg == 118.5
    assert params.track.ballast_mass_kg == 739.0
    # springs per side / per rail seat stay as printed
    assert params.vehicle.primary_stiffness_n_per_m == 550.0e3
    assert params.track.railpad_stiffness_n_per_m == 1.2e8


def test_static_load_is_an_eighth_of_the_full_vehicle_weight(params):
    full_weight = (34e3 + 2 * 3000 + 4 * 1400) * 9.81
    assert params.static_wheel_load_n == pytest.approx(full_weight / 8, rel=1e-12)


def test_contact_stiffness_follows_from_p0_and_g(params):
    p0 = 45600 * 9.81 / 8
    assert params.contact_stiffness_n_per_m == pytest.approx(1.5 * p0 ** (1 / 3) / 5.135e-8)
    assert params.contact_stiffness_n_per_m == pytest.approx(1.117e9, rel=1e-3)


def test_user_file_is_loaded_and_units_converted(tmp_path):
    doc = _document()
    text = default_parameter_file().read_text()
    text = text.replace(
        'body_mass = { value = 34.0e3, unit = "kg" }', 'body_mass = { value = 40.0, unit = "t" }'
    )
    text = text.replace(
        'railpad_stiffness = { value = 1.2e8, unit = "N/m" }',
        'railpad_stiffness = { value = 120.0, unit = "MN/m" }',
    )
    path = tmp_path / "mine.toml"
    path.write_text(text)
    loaded = load_parameters(path)
    assert loaded.vehicle.body_mass_kg == 20.0e3  # 40 t, halved
    assert loaded.track.railpad_stiffness_n_per_m == pytest.approx(1.2e8)
    assert doc["half_model"]["halve"] == list(loaded.halved_fields)


def _with(section, key, value):
    doc = _document()
    doc[section][key] = value
    return doc


@pytest.mark.parametrize(
    ("doc_change", "message_parts"),
    [
        (
            ("vehicle", "body_mass", {"value": -1.0, "unit": "kg"}),
            ["vehicle.body_mass", "-1 kg", "(0, 1e+06] kg"],
        ),
        (
            ("track", "sleeper_spacing", {"value": 0.0, "unit": "m"}),
            ["track.sleeper_spacing", "0", "allowed range"],
        ),
        (
            ("track", "railpad_stiffness", {"value": 1.2e8, "unit": "kg"}),
            ["track.railpad_stiffness", "'kg'", "'N/m'"],
        ),
        (("vehicle", "bogey_mass", {"value": 1.0, "unit": "kg"}), ["unknown key", "bogey_mass"]),
        (
            ("vehicle", "primary_damping", {"value": "6e3", "unit": "N s/m"}),
            ["vehicle.primary_damping", "not a number"],
        ),
        (("vehicle", "primary_damping", 6e3), ["vehicle.primary_damping", "unit"]),
        (
            ("track", "rail_stiffness_damping", {"value": -1.0, "unit": "us"}),
            ["track.rail_stiffness_damping", "[0, 0.001] s"],
        ),
    ],
)
def test_bad_values_name_field_value_and_rule(doc_change, message_parts):
    with pytest.raises(ParameterError) as error:
        parameters_from_dict(_with(*doc_change))
    for part in message_parts:
        assert part in str(error.value)


def test_missing_key_is_named_with_its_unit():
    doc = _document()
    del doc["track"]["ballast_stiffness"]
    with pytest.raises(ParameterError, match=r"track.ballast_stiffness: missing \(unit 'N/m'\)"):
        parameters_from_dict(doc)


def test_missing_section_and_unknown_section_are_refused():
    doc = _document()
    del doc["contact"]
    with pytest.raises(ParameterError, match=r"missing section \[contact\]"):
        parameters_from_dict(doc)
    doc = _document()
    doc["bridge"] = {}
    with pytest.raises(ParameterError, match="unknown section"):
        parameters_from_dict(doc)


def test_half_model_rule_must_name_real_parameters():
    doc = _document()
    doc["half_model"]["halve"] = ["vehicle.body_mas"]
    with pytest.raises(ParameterError, match=r"vehicle\.body_mas'"):
        parameters_from_dict(doc)


def test_overlapping_bogies_are_refused():
    doc = _with("vehicle", "wheelset_spacing", {"value": 20.0, "unit": "m"})
    doc["vehicle"]["bogie_spacing"] = {"value": 18.0, "unit": "m"}
    with pytest.raises(ParameterError, match="wheelset_spacing"):
        parameters_from_dict(doc)


def test_unreadable_files_are_reported_with_their_path(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        load_parameters(tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[vehicle\nbody_mass = 1")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_parameters(broken)


def test_the_papers_rail_is_undamped_and_the_monitors_is_not():
    assert default_parameters().track.rail_undamped
    monitor = monitor_parameters()
    assert not monitor.track.rail_undamped
    # beta = eta / (2 pi f) with eta = 0.02 at 2 kHz
    assert monitor.track.rail_stiffness_damping_s == pytest.approx(
        0.02 / (2 * 3.141592653589793 * 2000)
    )
    assert MONITOR_RAIL_LOSS_FACTOR == 0.02
    # nothing else differs from the paper's set
    assert monitor.replace(track__rail_stiffness_damping_s=0.0) == default_parameters()


def test_rail_stiffness_damping_is_read_with_its_unit(tmp_path):
    text = (
        default_parameter_file()
        .read_text()
        .replace(
            'rail_stiffness_damping = { value = 0.0, unit = "s" }',
            'rail_stiffness_damping = { value = 1.5, unit = "us" }',
        )
    )
    path = tmp_path / "damped.toml"
    path.write_text(text)
    assert load_parameters(path).track.rail_stiffness_damping_s == pytest.approx(1.5e-6)


def test_a_negative_rail_loss_factor_is_refused():
    with pytest.raises(ParameterError, match="loss factor"):
        rail_stiffness_damping_s(-0.01, 2000.0)
