"""Vehicle identification, the learned estimator and faults as element changes, on
ground truth whose vehicle is not the model's.

Statistics tier: records synthesised through the *moving* model (harmonic solver) of a
vehicle whose every parameter is off its drawing (within fleet tolerances); the
estimator identifies it against the drawing's moving model with the fixed-model ratios
of :mod:`ridepsd.estimation.parametric` — another computation than the one that made
the data. Physics tier: the committed time-domain simulation of
``tests/data/physics_mismatched`` (``scripts/physics_ground_truth.py``).
"""

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from ridepsd import monitor_parameters
from ridepsd.app.cli import main
from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.diagnosis import (
    _ZERO,
    ELEMENTS,
    GRID,
    VehicleReference,
    _persistent_variance,
    learned_options,
)
from ridepsd.estimation.identify import (
    IDENTIFICATION_SECTIONS,
    IdentificationError,
    IdentifyOptions,
    identify_vehicle,
)
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.records import load_npz, write_csv
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, Truth, synthesize_route
from ridepsd.model.params import load_parameters, read_identification

CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")
NOISE = {c: DEFAULT_NOISE_PSD[c] for c in CHANNELS}
ESTIMATOR = EstimatorOptions(noise_psd=NOISE)
PHYSICS = Path(__file__).parent / "data" / "physics_mismatched"
# a car off its drawing in every parameter (none beyond 15 %): the car of the committed
# physics-tier data (scripts/physics_ground_truth.py), simulated here in the statistics tier
CAR = json.loads((PHYSICS / "reference.json").read_text())["vehicle_factors"]
REFERENCE_THETAS = (1.2, 0.5, 2.0, 0.8, 1.5, 0.6)  # A_v / fra4's, per 400 m
ROUTE_THETAS = (0.5, 1.2, 0.15, 0.8, 0.3, 1.0, 0.09, 0.6)  # between classes 6 and 3


def _reference_record(
    car,
    channels=CHANNELS,
    speeds_kmh=(60.0, 120.0, 200.0),
    seed=3,
    gains=moving_gains,
    phase=True,
):
    """A reference run of ``car``; with ``phase`` its channels carry the fixed model's
    phases (their cross-spectra the car's transmissibilities), as measured ones do."""
    route = [
        RouteSection(v / 3.6, REFERENCE_THETAS[(2 * i + k) % len(REFERENCE_THETAS)])
        for i, v in enumerate(speeds_kmh)
        for k in range(2)
    ]
    return synthesize_route(
        route,
        gains(car),
        channels=channels,
        noise_psd={c: DEFAULT_NOISE_PSD[c] for c in channels},
        section_length_m=IDENTIFICATION_SECTIONS.section_length_m,
        seed=seed,
        phase=(car, None) if phase else None,
    )


def _route(n_per_speed=8, speeds_kmh=(80.0, 160.0, 250.0)):
    return [
        RouteSection(v / 3.6, ROUTE_THETAS[(n_per_speed * i + k) % len(ROUTE_THETAS)])
        for i, v in enumerate(speeds_kmh)
        for k in range(n_per_speed)
    ]


def _identify(record, truth, channels=CHANNELS, gains=moving_gains, **kwargs):
    estimator = EstimatorOptions(noise_psd={c: DEFAULT_NOISE_PSD[c] for c in channels})
    base = monitor_parameters()
    return identify_vehicle(
        section_spectra(record, IDENTIFICATION_SECTIONS),
        gains(base),
        base,
        thetas=truth.theta,
        estimator=estimator,
        **kwargs,
    )


@pytest.fixture(scope="module")
def car():
    return apply_factors(monitor_parameters(), CAR)


@pytest.fixture(scope="module")
def found(car):
    record, truth = _reference_record(car)
    return _identify(record, truth)


@pytest.fixture(scope="module")
def found_without_pair(car):
    """The same reference run identified from its band spectra alone."""
    record, truth = _reference_record(car)
    return _identify(record, truth, options=IdentifyOptions(transmissibility=False))


@pytest.fixture(scope="module")
def learned(found):
    """Gains, parameters and options of the identified vehicle."""
    options = learned_options(found.identification_table(), ESTIMATOR)
    return moving_gains(found.params), found.params, options


def _measure(car_params, sections, seed):
    # with the channels' phases, as a measured record has them: the fault window reads
    # the transmissibility bogie -> car body against the reference run's
    record, truth = synthesize_route(
        sections,
        moving_gains(car_params),
        channels=CHANNELS,
        noise_psd=NOISE,
        seed=seed,
        phase=(car_params, None),
    )
    return section_spectra(record), truth


def _run(car_params, learned, sections, seed):
    gains, params, options = learned
    spectra, truth = _measure(car_params, sections, seed)
    return estimate_sections(spectra, gains, params, options=options), truth


@pytest.fixture(scope="module")
def healthy_spectra(car):
    return _measure(car, _route(), seed=21)


@pytest.fixture(scope="module")
def healthy(learned, healthy_spectra):
    gains, params, options = learned
    spectra, truth = healthy_spectra
    return estimate_sections(spectra, gains, params, options=options), truth


def _inside(route, truth) -> np.ndarray:
    return np.array(
        [
            s.roughness.intervals[0.95][0] <= a <= s.roughness.intervals[0.95][1]
            for s, a in zip(route.sections, truth.a_v, strict=True)
        ]
    )


def _error_db(route, truth) -> np.ndarray:
    return np.array(
        [10 * np.log10(s.roughness.a_v / a) for s, a in zip(route.sections, truth.a_v, strict=True)]
    )


# --- the parametric bands --------------------------------------------------------------


def test_parametric_bands_equal_the_fixed_model_solved_at_the_changed_parameters():
    # another computation: the estimator's own bands (fixed_transfer_functions on its
    # gain grid, interpolated, Welch tables) with the changed car, against the
    # speed-independent Q grid scaled from the drawing's; the changes reach 5 dB, the
    # grid's linear interpolation in log f leaves 1e-3 dB (0.02 % of a band)
    from ridepsd.estimation.models import fixed_gains
    from ridepsd.estimation.parametric import SectionModel, TransferGrid

    base = monitor_parameters()
    change = {"secondary_damping": 0.5, "primary_stiffness": 0.8, "bogie_mass": 1.1}
    changed = apply_factors(base, change)
    record, _ = synthesize_route(
        [RouteSection(25.0, 1.0)] * 2, fixed_gains(base), channels=CHANNELS, noise_psd=NOISE
    )
    section = section_spectra(record)[0]
    model = SectionModel(section, fixed_gains(base), TransferGrid(base, CHANNELS), ESTIMATOR)
    direct = SectionModel(
        section, fixed_gains(changed), TransferGrid(changed, CHANNELS), ESTIMATOR, changed
    )
    for name, (mu, _) in model.expected(1.0, change).items():
        c = direct.channels[name]
        exact = c.base_long + c.base_short + c.noise
        assert np.max(np.abs(10 * np.log10(mu / exact))) < 1e-3, name
    body = direct.channels["body_acc"]
    drawing = model.channels["body_acc"]
    moved = (body.base_long + body.base_short) / (drawing.base_long + drawing.base_short)
    assert np.max(np.abs(10 * np.log10(moved))) > 3.0  # the change is not small


# --- identification ---------------------------------------------------------------


def test_identified_intervals_hold_the_true_factors_of_random_cars():
    # three cars, every vehicle parameter uniform within +-20 % of the drawing (seeded):
    # of the intervals reported identifiable (about 30), the 95 % ones hold the truth in
    # at least 0.8 (the binomial 1 % lower bound near 30 intervals; over 12 such cars
    # scripts/identification_validation.py measures 0.914). One car alone can miss along
    # the nearly unseen common scale of the masses and springs.
    keys = [k for k in CAR]
    held = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        truth = {k: float(rng.uniform(0.8, 1.2)) for k in keys}
        truth |= {"railpad_stiffness": 1.0, "ballast_stiffness": 1.0}
        record, sections = _reference_record(apply_factors(monitor_parameters(), truth), seed=seed)
        found = _identify(record, sections)
        held += [
            e.low / e.base <= truth[k] <= e.high / e.base
            for k, e in found.parameters.items()
            if e.identifiable
        ]
    assert len(held) >= 20
    assert np.mean(held) >= 0.8


def test_the_model_discrepancy_is_shared_by_sections_at_one_speed():
    # the score variance the discrepancy causes, against the sums written out: per band,
    # the two sections at 30 m/s share one error (their score rows add before squaring),
    # the one at 60 m/s (ln 2 apart in speed, beyond the 0.1 scale) has its own
    from types import SimpleNamespace

    from ridepsd.estimation.identify import _discrepancy_score_variance

    def model(speed_mps):
        return SimpleNamespace(
            section=SimpleNamespace(speed_mps=speed_mps),
            band_keys=(("body_acc", 1.0), ("body_acc", 2.0)),
        )

    problem = SimpleNamespace(
        models=[model(30.0), model(30.0), model(60.0)],
        section_of=np.repeat([0, 1, 2], 2),
        channel_of=np.array(["body_acc"] * 6),
    )
    rng = np.random.default_rng(0)
    scores = [rng.normal(size=(2, 3)) for _ in range(3)]  # (bands, parameters) per section
    mu = rng.uniform(1.0, 2.0, size=6)
    tau = 0.2
    j = _discrepancy_score_variance(problem, scores, mu, {"body_acc": tau})
    expected = np.zeros((3, 3))
    for b in range(2):
        shared = scores[0][b] * tau * mu[b] + scores[1][b] * tau * mu[2 + b]
        own = scores[2][b] * tau * mu[4 + b]
        expected += np.outer(shared, shared) + np.outer(own, own)
    np.testing.assert_allclose(j, expected, rtol=1e-12)


def test_a_centre_car_body_sensor_cannot_tell_the_body_pitch_inertia(found_without_pair):
    # from the band spectra alone: the car body's accelerometer above its centre sees no
    # pitch; the bogies see the body's pitch only through the secondary suspension, too
    # weakly: the inertia is reported as not identifiable, in words, never as a narrow
    # interval
    pitch = found_without_pair.parameters["body_pitch_inertia"]
    assert not pitch.identifiable
    (said,) = [
        m for m in found_without_pair.messages if m.startswith("car-body pitch inertia not identif")
    ]
    assert "body_front_acc" in said  # and names the sensor that would see it


@pytest.mark.parametrize("key", ["secondary_stiffness", "body_pitch_inertia"])
def test_the_transmissibility_identifies_the_secondary_spring_and_the_body_pitch(
    car, found, found_without_pair, key
):
    # the cross-spectrum bogie -> car body is the secondary suspension's transmissibility
    # with the roughness cancelled, and the leading bogie sits under the body's end, so
    # the car body's response to it holds the pitch too: both become identifiable, their
    # 95 % intervals holding this car's, at least 1.3 times narrower than from the band
    # spectra alone (12 random cars, scripts/identification_validation.py: secondary
    # stiffness error 0.095 against 0.133, both identifiable in 12 of 12 against 3 and 0)
    with_pair, alone = found.parameters[key], found_without_pair.parameters[key]
    assert with_pair.identifiable
    assert with_pair.low / with_pair.base <= CAR[key] <= with_pair.high / with_pair.base
    assert with_pair.se_log * 1.3 <= alone.se_log


def test_a_record_without_the_channels_phases_leaves_the_transmissibility_out(car):
    # a statistics-tier record without phases has a real, positive transmissibility the
    # model's (a resonance's phase turning through 90 degrees) cannot fit: chi² per
    # degree of freedom in the hundreds against about 1; the identification says so and
    # is then the band spectra's alone
    record, truth = _reference_record(car, phase=False)
    keys = IdentifyOptions(parameters=("secondary_stiffness", "secondary_damping"))
    with pytest.warns(IdentificationWarning, match="cross-spectrum of car body against bogie"):
        found = _identify(record, truth, options=keys)
    alone = _identify(record, truth, options=dataclasses.replace(keys, transmissibility=False))
    for key, e in found.parameters.items():
        assert e.value == alone.parameters[key].value and e.se_log == alone.parameters[key].se_log


def test_the_true_cars_transmissibility_scatters_as_its_stated_error(car):
    # the pooled H1 estimate's error is complex Gaussian with the variance the measured
    # coherence gives (Bendat and Piersol): with the true car's model the residuals'
    # chi² per degree of freedom is near 1 at each speed (0.7-1.1 on 17-85 bins; the
    # half-overlapping segments' correlation is allowed for only on average)
    from ridepsd.estimation.parametric import TransferGrid
    from ridepsd.estimation.transmissibility import pair_groups

    record, _ = _reference_record(car)
    sections = section_spectra(record, IDENTIFICATION_SECTIONS)
    transfer = TransferGrid(car, CHANNELS)
    groups = pair_groups(sections, transfer, ESTIMATOR.track, NOISE)
    assert len(groups) == 3  # one bin grid per speed
    for g in groups:
        r = g.residual(transfer.transfers({}))
        assert 0.5 <= r @ r / r.size <= 1.5


def test_a_run_at_speeds_where_the_bogie_spacing_cancels_the_body_bounce_says_so(car):
    # the bogies are 18 m apart: this car's body bounce near 0.91 Hz gets the mean of two
    # inputs 1.62 s apart at 40 km/h and 0.59 s apart at 110 km/h, nearly in antiphase
    # (cos² 0.01 and 0.01); the run is told at which speed it would be excited fully
    # (f x 18 m = v: about 59 km/h)
    # (the fixed-vehicle model on both sides: the wheelbase filtering is the same in it,
    # and the speeds' solves are 0.2 s instead of a few s)
    import re

    from ridepsd.estimation.models import fixed_gains

    # (from the band spectra alone: the transmissibility, a ratio, holds the bounce
    # however little the run excites it, and with it this run identifies the damping
    # ratio too)
    record, truth = _reference_record(car, speeds_kmh=(40.0, 110.0), gains=fixed_gains)
    alone = IdentifyOptions(transmissibility=False)
    found = _identify(record, truth, gains=fixed_gains, options=alone)
    assert not found.modes["body_bounce"][1].identifiable
    (said,) = [m for m in found.messages if m.startswith("car-body bounce")]
    assert "hardly excited" in said
    advised = float(re.search(r"a stretch at (\d+)", said).group(1))
    assert 50 <= advised <= 70  # the bounce's frequency known to +-15 %


def test_a_run_that_excites_every_mode_gives_no_speed_advice(found):
    # at 60, 120 and 200 km/h this car's body bounce gets 1.00, 0.00 and 0.36 of the
    # input (0.62 time-weighted), its pitch and the bogie's modes 0.39-0.62: above 0.25
    assert not [m for m in found.messages if "hardly excited" in m]


def test_sensors_above_a_pivot_and_a_wheelset_make_both_pitch_inertias_identifiable(car):
    # the car body above the leading pivot and the bogie frame above wheelset 1 see the
    # pitches the centre sensors cannot: both inertias reported identifiable, their 95 %
    # intervals holding this car's, and the bogie's pitch frequency pinned to +-5 %
    from ridepsd.model.vehicle import sprung_modes

    channels = (*CHANNELS, "body_front_acc", "bogie1_front_acc")
    found = _identify(*_reference_record(car, channels), channels)
    for key in ("body_pitch_inertia", "bogie_pitch_inertia"):
        e = found.parameters[key]
        assert e.identifiable and e.low / e.base <= CAR[key] <= e.high / e.base, key
    frequency, _ = found.modes["bogie_pitch"]
    assert frequency.identifiable
    assert frequency.low <= sprung_modes(car.vehicle)["bogie_pitch"][0] <= frequency.high
    assert not any(m.startswith(("car-body pitch", "bogie pitch")) for m in found.messages)


def test_the_modes_the_spectra_show_are_found_within_their_intervals(car, found):
    from ridepsd.model.vehicle import sprung_modes

    true = sprung_modes(car.vehicle)
    for name in ("body_bounce", "bogie_bounce"):
        frequency, damping = found.modes[name]
        assert frequency.low <= true[name][0] <= frequency.high, name
        assert damping.low <= true[name][1] <= damping.high, name


def test_a_mode_not_pinned_to_its_tolerance_is_reported_as_not_identified(found):
    # the car body's pitch frequency rests on its pitch inertia, which a centre sensor
    # does not see: its interval is wider than +-5 %, and the summary says so in words
    frequency, _ = found.modes["body_pitch"]
    assert not frequency.identifiable
    assert frequency.high / frequency.value > 1.05
    line = next(t for t in found.lines() if t.strip().startswith("body pitch"))
    assert "(not identified to +-5 %)" in line


def test_the_parameter_file_reads_back_as_the_identified_vehicle(found, tmp_path):
    paths = found.write(tmp_path)
    assert [p.name for p in paths] == ["params.toml", "identification.json", "identification.png"]
    assert load_parameters(tmp_path / "params.toml") == found.params
    table = read_identification(tmp_path / "params.toml")
    assert set(table["parameters"]) == set(found.parameters)
    assert table["discrepancy"] == pytest.approx(found.discrepancy)
    assert json.loads((tmp_path / "identification.json").read_text())["not_identifiable"]
    # the transmissibility's reading, which the fault window compares with
    reference = VehicleReference.from_table(table)
    assert set(reference.transmissibility) == {"secondary_stiffness", "secondary_damping"}
    for key, reading in reference.transmissibility.items():
        assert reading == found.transmissibility[key]


def test_unknown_roughness_is_estimated_with_the_vehicle(car):
    # the roughness is a scale per section, the parameters change the spectra's shape
    # and the channels' ratios: with three channels both come out; the sections' true
    # scales within 3 standard errors (about 1 dB on 400 m)
    record, truth = _reference_record(car, seed=4)
    base = monitor_parameters()
    elements = ("secondary_stiffness", "secondary_damping", "primary_stiffness", "primary_damping")
    found = identify_vehicle(
        section_spectra(record, IDENTIFICATION_SECTIONS),
        moving_gains(base),
        base,
        thetas=None,
        estimator=ESTIMATOR,
        options=IdentifyOptions(parameters=("body_mass", "bogie_mass", *elements)),
    )
    error_db = 10 * np.log10(found.thetas / truth.theta)
    assert np.max(np.abs(error_db)) < 1.5


# the warnings come before the fit: one parameter keeps these tests short
ONE_ELEMENT = IdentifyOptions(parameters=("secondary_damping",))


# --- bad reference runs --------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("bands_per_decade", 2),
        ("bands_per_decade", 20.0),
        ("mode_tolerance", (0.05,)),
        ("mode_tolerance", (0.05, 1.5)),
    ],
)
def test_bad_identification_options_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        IdentifyOptions(**{field: value})


def test_a_reference_run_too_short_is_refused(car):
    record, truth = _reference_record(car, speeds_kmh=(60.0,))
    with pytest.raises(IdentificationError, match="too short: 2 usable"):
        _identify(record, truth)


def test_a_reference_run_at_one_speed_warns(car):
    record, truth = _reference_record(car, speeds_kmh=(120.0, 120.0))
    with pytest.warns(IdentificationWarning, match="one speed only"):  # before the fit
        _identify(record, truth, options=ONE_ELEMENT)


def test_a_channel_saturated_in_most_sections_is_named(car):
    record, truth = _reference_record(car)
    wheel = record.channels["wheel1_acc"].copy()
    wheel[: int(0.9 * wheel.size)] = np.nan  # saturated: the checks make them NaN
    damaged = dataclasses.replace(record, channels={**record.channels, "wheel1_acc": wheel})
    with pytest.warns(IdentificationWarning, match="wheel1_acc usable in [0-2] of 6"):
        _identify(damaged, truth, options=ONE_ELEMENT)


def test_a_record_without_vehicle_channels_is_refused(car):
    record, truth = _reference_record(car)
    other = dataclasses.replace(record, channels={"wheel2_acc": record.channels["wheel1_acc"]})
    with pytest.raises(IdentificationError, match="no vehicle channel"):
        _identify(other, truth)


def test_the_command_line_refuses_a_missing_record(tmp_path, capsys):
    assert main(["identify", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]
    assert not (tmp_path / "o").exists()


def test_the_command_line_refuses_a_reference_beyond_the_run(car, tmp_path, capsys):
    record, _ = _reference_record(car)
    write_csv(record, tmp_path / "ref.csv")
    code = main(
        [
            "identify",
            str(tmp_path / "ref.csv"),
            "--out",
            str(tmp_path / "o"),
            "--reference",
            "9:0.5",
        ]
    )
    assert code == 2
    assert "sections 0-5" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_command_line_writes_a_file_estimate_takes(car, tmp_path, capsys):
    record, truth = _reference_record(car)
    write_csv(record, tmp_path / "ref.csv")
    args = ["identify", str(tmp_path / "ref.csv"), "--out", str(tmp_path / "car")]
    for k, a_v in enumerate(truth.a_v):
        args += ["--reference", f"{k}:{a_v:.6g}"]
    assert main(args) == 0
    assert "identified from car body" in capsys.readouterr().out
    route, truth = synthesize_route(
        _route(n_per_speed=2), moving_gains(car), channels=CHANNELS, noise_psd=NOISE, seed=5
    )
    write_csv(route, tmp_path / "route.csv")
    params = str(tmp_path / "car" / "params.toml")
    code = main(
        ["estimate", str(tmp_path / "route.csv"), "--out", str(tmp_path / "e"), "--params", params]
    )
    assert code == 0
    assert "an identified vehicle" in capsys.readouterr().out
    assert "fault_element" in (tmp_path / "e" / "sections.csv").read_text().splitlines()[0]


# --- the learned vehicle in service ---------------------------------------------------


def test_the_reference_runs_error_of_each_channels_level_is_carried_as_persistent(found, learned):
    # the reference run fixes each channel's level only to its own sampling error; with
    # the parameters fitted that error is the same in every later section, like a
    # calibration's: it reaches the estimator as a persistent per-channel error
    _, _, options = learned
    se = found.parameter_se_log
    assert options.calibration_se_log == pytest.approx(se)
    # the car body's bands carry the fewest degrees of freedom, the axle box's the most
    assert se["body_acc"] > se["bogie1_acc"] > se["wheel1_acc"] > 0
    # 2.4 km knows the car body's level better than one 200 m calibration section
    # (about 0.5 dB) and the axle box's to a few hundredths of a dB
    assert 10 * np.log10(np.exp(se["body_acc"])) < 0.5


def test_the_persistent_error_widens_a_later_sections_interval(learned, healthy_spectra):
    gains, params, options = learned
    spectra, _ = healthy_spectra
    without = dataclasses.replace(options, calibration_se_log={})
    wide = estimate_sections(spectra[:3], gains, params, options=options).sections
    narrow = estimate_sections(spectra[:3], gains, params, options=without).sections
    for a, b in zip(wide, narrow, strict=True):
        assert a.roughness.se_log > b.roughness.se_log


def test_the_drawing_misreads_this_car(healthy_spectra):
    # the reason for all of this: the same healthy route estimated with the drawing's
    # vehicle flags most sections as faults (the car is not the model)
    spectra, _ = healthy_spectra
    base = monitor_parameters()
    nominal = estimate_sections(spectra, moving_gains(base), base, options=ESTIMATOR)
    assert np.mean([s.fault for s in nominal.sections]) > 0.5


def test_learned_intervals_hold_the_truth_on_healthy_sections(healthy):
    route, truth = healthy
    inside = _inside(route, truth)
    # 24 sections at 80, 160 and 250 km/h: 95 % intervals; 20 of 24 is the binomial
    # 99 % lower bound of 0.95
    assert inside.sum() >= 20


def test_learned_roughness_is_unbiased_on_healthy_sections(healthy):
    route, truth = healthy
    error = _error_db(route, truth)
    # mean of 24 sections whose standard errors are ~0.4 dB: 0.25 dB is 3 standard errors
    assert abs(error.mean()) < 0.25


def test_no_healthy_section_of_the_learned_car_is_flagged(healthy):
    route, _ = healthy
    assert sum(s.fault for s in route.sections) <= 1


def test_a_harmless_stiffness_change_is_not_flagged(car, learned):
    # secondary stiffness x 1.05: at the 5 % change a fault must exceed, so flagged at
    # most at the false-alarm rate (and the window's error there is about 0.2)
    route, _ = _run(apply_factors(car, {"secondary_stiffness": 1.05}), learned, _route(4), 31)
    assert not any(s.fault for s in route.sections)


@pytest.mark.parametrize(
    ("element", "factor"), [("secondary_damping", 0.5), ("primary_damping", 0.5)]
)
def test_a_degraded_damper_is_flagged_named_and_sized(car, learned, element, factor):
    route, truth = _run(apply_factors(car, {element: factor}), learned, _route(4), 41)
    windows = [s for s in route.sections if s.fault_sections >= 5]
    flagged = [s for s in windows if s.fault]
    assert len(flagged) >= 0.9 * len(windows)
    named = [s for s in flagged if s.diagnosis.element == element]
    assert len(named) >= 0.9 * len(flagged)
    holds = [s for s in named if s.diagnosis.low <= factor <= s.diagnosis.high]
    assert len(holds) >= 0.8 * len(named)
    # the roughness estimated with the changed element: not dragged by the fault
    assert abs(np.mean(_error_db(route, truth))) < 0.3


def _pair_windows(factor: float, speeds_kmh=(160,) * 10):
    """1 km windows of the drawing's car with the secondary stiffness x ``factor`` over
    200 m sections at ``speeds_kmh``, the channels with their phases, against the
    drawing's exact model and a reference whose transmissibility reads the secondary
    elements to 0.04 and 0.01 (what a 2.4 km reference run at 40, 110 and 200 km/h gives:
    0.038-0.054 and 0.008-0.017)."""
    params = monitor_parameters()
    car = apply_factors(params, {"secondary_stiffness": factor})
    record, _ = synthesize_route(
        [
            RouteSection(v / 3.6, ROUTE_THETAS[k % len(ROUTE_THETAS)])
            for k, v in enumerate(speeds_kmh)
        ],
        moving_gains(car),
        channels=CHANNELS,
        noise_psd=NOISE,
        seed=61,
        phase=(car, None),
    )
    reference = VehicleReference(
        se_log=dict.fromkeys(ELEMENTS, 0.02),
        transmissibility={
            "secondary_stiffness": (0.0, 0.04),
            "secondary_damping": (0.0, 0.01),
        },
    )
    options = EstimatorOptions(noise_psd=NOISE, reference=reference)
    route = estimate_sections(
        section_spectra(record), moving_gains(params), params, options=options
    )
    return [s for s in route.sections if s.fault_sections >= 5]


def test_a_stiffer_secondary_spring_is_flagged_at_speed_from_the_transmissibility():
    # secondary stiffness x 1.5 at 160 km/h: it moves the car body's auto-spectrum by at
    # most 2.5 dB in three one-third-octave bands near 1 Hz, which a 1 km window of
    # auto-spectra does not resolve at speed (alone they read these windows' spring with
    # errors of 0.34-0.47: not diagnosable, none flagged); the transmissibility
    # bogie -> car body on one 190 m segment per section (bins 0.23 Hz apart) reads it to
    # about 0.07 with the reference's 0.04: ln 1.5 - ln 1.05 = 0.36 beyond the tolerance
    # is 5 of them
    windows = _pair_windows(1.5)
    flagged = [s for s in windows if s.fault]
    assert len(windows) >= 5 and len(flagged) >= 0.8 * len(windows)
    assert all(s.diagnosis.element == "secondary_stiffness" for s in flagged)
    holds = [s for s in flagged if s.diagnosis.low <= 1.5 <= s.diagnosis.high]
    assert len(holds) >= 0.8 * len(flagged)


def test_the_reference_readings_scatter_widens_their_combined_error():
    # three speeds' readings of one element, each known to 0.05: within their errors the
    # mean's error is 0.05 / sqrt(3) = 0.0289; one reading 0.2 out (q = 10.67 against
    # its expectation k - 1 = 2) widens it by sqrt(10.67 / 2) = 2.31 to 0.0667
    from ridepsd.estimation.identify import _combined_reading

    variances = np.full(3, 0.05**2)
    mean, se = _combined_reading(np.array([0.01, -0.01, 0.0]), variances)
    assert mean == pytest.approx(0.0, abs=1e-12) and se == pytest.approx(0.0289, abs=1e-4)
    mean, se = _combined_reading(np.array([0.0, 0.0, 0.2]), variances)
    assert mean == pytest.approx(0.0667, abs=1e-4) and se == pytest.approx(0.0667, abs=1e-4)


def test_a_window_across_a_change_of_speed_reads_the_spring_from_both_speeds():
    # 140 and 160 km/h alternating every three sections: every window holds two bin
    # grids of two or three one-segment sections each. Read from both grids' few segments
    # (the F law weighs them) the stiffer spring is flagged as at one speed; requiring
    # four segments per grid left every such window to the auto-spectra, which do not
    # see the spring at these speeds (none flagged)
    windows = _pair_windows(1.5, speeds_kmh=(140,) * 3 + (160,) * 3 + (140,) * 3 + (160,) * 3)
    flagged = [s for s in windows if s.fault]
    assert len(windows) == 8 and len(flagged) >= 0.8 * len(windows)
    assert all(s.diagnosis.element == "secondary_stiffness" for s in flagged)


def test_an_onset_at_a_change_of_speed_is_named_in_the_windows_across_it():
    # the secondary damper halved where 80 km/h turns to 160 km/h: the two windows that
    # hold healthy sections at one speed and faulty ones at the other read the damper
    # from the two grids apart (-0.7 against 0.0, errors about 0.02), and summed, the
    # healthy grid's heavier, they would read no change; from the auto-spectra, which
    # weigh the sections as they come, the damper is named there as in the windows after
    params = monitor_parameters()
    car = apply_factors(params, {"secondary_damping": 0.5})
    route = [
        RouteSection(v / 3.6, ROUTE_THETAS[k % len(ROUTE_THETAS)])
        for k, v in enumerate((80,) * 5 + (160,) * 5)
    ]
    record, _ = synthesize_route(
        route,
        moving_gains(params),
        channels=CHANNELS,
        noise_psd=NOISE,
        seed=62,
        onset=(5, moving_gains(car)),
        phase=(params, car),
    )
    reference = VehicleReference(
        se_log=dict.fromkeys(ELEMENTS, 0.02),
        transmissibility={"secondary_stiffness": (0.0, 0.04), "secondary_damping": (0.0, 0.01)},
    )
    options = EstimatorOptions(noise_psd=NOISE, reference=reference)
    sections = estimate_sections(
        section_spectra(record), moving_gains(params), params, options=options
    ).sections
    across = [sections[6], sections[7]]  # 3 + 2 and 2 + 3 sections of the two speeds
    assert all(s.fault and s.diagnosis.flagged for s in across)
    assert all(s.diagnosis.element == "secondary_damping" for s in across)
    assert all(0.5 < s.diagnosis.factor < 1.0 for s in across)


def test_the_healthy_cars_transmissibility_flags_no_window():
    # the same windows of the healthy car: its spring read within three of its errors
    # of 1 (each window's error about 0.09 with the reference's)
    windows = _pair_windows(1.0)
    assert len(windows) >= 5 and not any(s.fault for s in windows)
    for s in windows:
        x = np.log(s.diagnosis.factors["secondary_stiffness"])
        assert abs(x) < 3 * s.diagnosis.se_log["secondary_stiffness"]


def test_the_car_body_and_bogie_alone_see_a_softer_primary_spring():
    # primary stiffness x 0.7 at 190 km/h with the car body and bogie only, against the
    # drawing's car known to 0.02: the spring moves the bogie's response in its lowest
    # bins (2-6 Hz), below where one-third-octave bands hold a 25 m segment's bin, so the
    # fault window's bands resolve single bins there (a window's error 0.07; with the
    # octave bands alone 0.10, half the windows flagged). 20 windows of 1 km: 16 flagged
    # at least, named right, the factor's 95 % interval holding 0.7 in 80 % of them.
    from ridepsd.estimation.models import fixed_gains

    params = monitor_parameters()
    channels = ("body_acc", "bogie1_acc")
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    record, _ = synthesize_route(
        [RouteSection(190 / 3.6, 0.3)] * 24,
        fixed_gains(apply_factors(params, {"primary_stiffness": 0.7})),
        channels=channels,
        noise_psd=noise,
        seed=3,
    )
    reference = VehicleReference(se_log=dict.fromkeys(ELEMENTS, 0.02))
    options = EstimatorOptions(noise_psd=noise, reference=reference)
    route = estimate_sections(section_spectra(record), fixed_gains(params), params, options=options)
    windows = [s for s in route.sections if s.fault_sections >= 5]
    flagged = [s for s in windows if s.fault]
    assert len(windows) == 20 and len(flagged) >= 16
    assert all(s.diagnosis.element == "primary_stiffness" for s in flagged)
    holds = [s for s in flagged if s.diagnosis.low <= 0.7 <= s.diagnosis.high]
    assert len(holds) >= 0.8 * len(flagged)


def test_online_observation_names_the_element_and_the_node_publishes_it(car, learned):
    # the node's path: samples in batches through the Observation (the same estimator),
    # then the labelled array of ~/vehicle_fault
    from ridepsd.online.observer import Observation, ObserverSettings, StreamSpec
    from ridepsd.online.outputs import FAULT_ELEMENTS, FAULT_KEYS, VEHICLE_FAULT, section_outputs

    gains, params, options = learned
    faulty = apply_factors(car, {"secondary_damping": 0.5})
    record, _ = synthesize_route(
        [RouteSection(30.0, 0.8)] * 6, moving_gains(faulty), channels=CHANNELS, noise_psd=NOISE
    )
    settings = ObserverSettings(
        streams={c: StreamSpec(2048.0) for c in CHANNELS}, estimator=options
    )
    observation = Observation(settings, gains, params)
    found = []
    for i in range(0, record.n_samples, 2048):
        t0 = float(record.time_s[i])
        for k in range(10):
            found += observation.on_speed(t0 + 0.1 * k, 30.0)
        for name, x in record.channels.items():
            found += observation.on_samples(name, t0, 2048.0, x[i : i + 2048])
    last = found[-1]
    assert last.fault and last.diagnosis.element == "secondary_damping"
    (values,) = [o.values for o in section_outputs(last) if o.name == VEHICLE_FAULT]
    row = dict(zip(FAULT_KEYS, values, strict=True))
    assert FAULT_ELEMENTS[int(row["element"]) - 1] == "secondary_damping"
    assert row["factor_low"] <= row["factor"] <= row["factor_high"]
    assert row["factor"] == pytest.approx(last.diagnosis.factor)


def test_the_window_error_is_the_score_variance_at_the_factor_it_is_taken(car, learned):
    # J at a grid factor far from the reference (primary damping x 0.55) against J
    # computed there from scratch: the bands' covariance rebuilt at that factor's band
    # means and roughness (identify.section_covariance, with the discrepancy the bands
    # carry), the score differenced along the grid at that roughness. The evidence
    # carries the reference's relative covariance instead; a band's relative spread
    # depends on the roughness only through the mix of its long- and short-wave parts
    # (here the profiled roughness moves by 20 %, the two J by 0.03 %): 1 %. One section
    # alone: its discrepancy adds as the bands' own variance.
    from ridepsd.estimation.identify import section_covariance

    gains, params, options = learned
    spectra, _ = _measure(apply_factors(car, {"primary_damping": 0.5}), _route(1, (90.0,)), 51)
    evidence = options.reference.evidence(spectra[0], gains, params, options)
    i = options.reference.elements.index("primary_damping")
    k = int(np.argmin(np.abs(GRID - np.log(0.55))))
    theta = evidence.thetas[i, k]
    a, c = evidence.model.parts_many(
        [{"primary_damping": float(np.exp(GRID[j]))} for j in (k - 1, k, k + 1)]
    )
    mu = theta * a + c
    d = (np.log(mu[2]) - np.log(mu[0])) / (GRID[k + 1] - GRID[k - 1])
    d_theta = theta * a[1] / mu[1]
    dof = np.concatenate([ch.dof for ch in evidence.model.channels.values()])
    w = 0.5 * dof
    d = d - d_theta * np.sum(w * d_theta * d) / np.sum(w * d_theta**2)
    sizes = np.cumsum([ch.measured.size for ch in evidence.model.channels.values()])[:-1]
    means = dict(zip(evidence.model.channels, np.split(mu[1], sizes), strict=True))
    g = w / mu[1] * d
    direct = g @ section_covariance(evidence.model, theta, means, options.discrepancy) @ g
    one_section = evidence.score_variance + _persistent_variance([evidence])
    assert one_section[i, k] == pytest.approx(direct, rel=0.01)
    # and it is not the reference's (18 % apart here): the error is taken where the
    # window's estimate is
    assert one_section[i, k] != pytest.approx(one_section[i, _ZERO], rel=0.05)


def test_the_bands_covariance_across_two_bin_grids_is_positive_semidefinite(car, learned):
    # the car body's 50 m segments and the bogie's and axle box's 25 m ones: their bands
    # correlated by shared frequency, each grid's own by its Welch table. A covariance
    # has no negative variance in any direction; the round-off of a 60 x 60
    # eigendecomposition is about 1e-15 of the largest eigenvalue
    from ridepsd.estimation.identify import section_covariance

    gains, params, options = learned
    spectra, _ = _measure(car, _route(1, (40.0,)), 52)
    evidence = options.reference.evidence(spectra[0], gains, params, options)
    grids = {ch.bands[0].covariance.spectrum.nperseg for ch in evidence.model.channels.values()}
    assert len(grids) == 2
    theta = float(evidence.thetas[0, _ZERO])
    a, c = evidence.model.parts_many([{}])
    sizes = np.cumsum([ch.measured.size for ch in evidence.model.channels.values()])[:-1]
    means = dict(zip(evidence.model.channels, np.split(theta * a[0] + c[0], sizes), strict=True))
    values = np.linalg.eigvalsh(section_covariance(evidence.model, theta, means))
    assert values[0] >= -1e-12 * values[-1]


def test_the_model_discrepancy_is_shared_by_a_windows_sections_at_one_speed():
    # per band, the two sections at 30 m/s share one discrepancy (their scores add
    # before squaring), the one at 60 m/s (ln 2 apart, beyond the 0.1 scale) has its own;
    # a band only one section has adds its square
    from ridepsd.estimation.diagnosis import SectionEvidence

    rng = np.random.default_rng(1)
    ones = np.ones((1, GRID.size))

    def section(speed_mps, keys):
        return SectionEvidence(
            ones,
            ones,
            ones,
            np.zeros((1, GRID.size)),
            model=None,
            discrepancy_scores=rng.normal(size=(1, GRID.size, len(keys))),
            band_keys=keys,
            speed_mps=speed_mps,
        )

    both = (("body_acc", 1.0), ("bogie1_acc", 2.0))
    window = [section(30.0, both), section(30.0, both), section(60.0, (*both, ("body_acc", 3.0)))]
    r = [e.discrepancy_scores[0] for e in window]  # (grid, bands)
    expected = np.zeros(GRID.size)
    for b in range(2):
        expected += (r[0][:, b] + r[1][:, b]) ** 2 + r[2][:, b] ** 2
    expected += r[2][:, 2] ** 2
    np.testing.assert_allclose(_persistent_variance(window)[0], expected, rtol=1e-12)


def test_a_large_change_carries_the_other_parameters_errors(found):
    # the other parameters' errors cancel in a small change but bend a halving: every
    # element gets a positive kappa, read back from the parameter file's table
    reference = VehicleReference.from_table(found.identification_table())
    elements = ("secondary_stiffness", "secondary_damping", "primary_stiffness", "primary_damping")
    for key in elements:
        assert 0 < found.change_bend_se[key] < 1, key
        assert reference.bend_se[key] == pytest.approx(found.change_bend_se[key])


def test_a_halving_is_known_less_well_than_a_small_change_against_one_reference():
    from ridepsd.estimation.diagnosis import SectionEvidence

    reference = VehicleReference(
        se_log={"primary_damping": 0.01},
        bend_se={"primary_damping": 0.05},
        elements=("primary_damping",),
    )

    def window_at(x0):
        # a parabolic profile with its minimum at x0 and curvature 1e4 (error 0.01), its
        # expected information and score variance the same
        profile = 0.5e4 * (GRID - x0) ** 2
        information = np.full((1, GRID.size), 1e4)
        evidence = SectionEvidence(
            profile[None], np.ones((1, GRID.size)), information, information, model=None
        )
        return reference.diagnose([evidence], false_alarm=0.01)

    small, halved = window_at(np.log(0.9)), window_at(np.log(0.5))
    # sqrt(0.01² + 0.01² + (0.05 ln f)²): 0.0151 at 0.9, 0.0374 at 0.5
    assert small.se_log["primary_damping"] == pytest.approx(0.0151, abs=1e-4)
    assert halved.se_log["primary_damping"] == pytest.approx(0.0374, abs=1e-4)


@pytest.mark.parametrize(("factor", "flagged"), [(1.045, False), (0.96, False), (1.08, True)])
def test_a_change_within_five_percent_is_not_a_fault_however_well_it_is_seen(factor, flagged):
    # a window that knows the primary damping to 0.5 % (ln-factor error 0.005, exact
    # reference): 4.5 % and 4 % are inside the harmless 5 %, 8 % is 5.7 errors beyond it
    from ridepsd.estimation.diagnosis import SectionEvidence

    elements = ("primary_damping",)
    reference = VehicleReference(se_log={"primary_damping": 0.0}, elements=elements)
    curvature = 1.0 / 0.005**2
    profile = (0.5 * curvature * (GRID - np.log(factor)) ** 2)[None]
    information = np.full_like(profile, curvature)
    evidence = SectionEvidence(profile, np.ones_like(profile), information, information, model=None)
    diagnosis = reference.diagnose([evidence], false_alarm=0.01)
    assert diagnosis.flagged is flagged
    assert diagnosis.factor == pytest.approx(factor, rel=1e-3)


def test_a_flag_names_an_element_whose_change_is_significant():
    # the primary damping explains the window better (likelihood gain 450: a factor of
    # 1.03 known to 0.1 %) but lies within the 5 % tolerance; the secondary stiffness
    # reads 2.0 with an error of 0.1, six errors beyond it: the flag names the stiffness
    from ridepsd.estimation.diagnosis import SectionEvidence

    elements = ("primary_damping", "secondary_stiffness")
    reference = VehicleReference(se_log=dict.fromkeys(elements, 0.0), elements=elements)
    profile = np.stack([0.5e6 * (GRID - np.log(1.03)) ** 2, 0.5e2 * (GRID - np.log(2.0)) ** 2])
    information = np.array([[1e6], [1e2]]) * np.ones_like(profile)  # the curvatures
    evidence = SectionEvidence(profile, np.ones_like(profile), information, information, model=None)
    diagnosis = reference.diagnose([evidence], false_alarm=0.01)
    assert diagnosis.flagged
    assert diagnosis.element == "secondary_stiffness"
    assert diagnosis.factor == pytest.approx(2.0, rel=1e-3)


def test_a_window_does_not_read_an_element_it_sees_better_stiffer_as_stiffened():
    # 20 bands of Gamma shape 5 (10 degrees of freedom) whose ln mean moves as
    # (e^(3x) - 1) / 3 with the ln factor x: the window sees a stiffer element better (the
    # information grows as e^(6x), as the car body's bounce does with the secondary
    # spring), its error 0.1 at the reference. A Wald test with the error taken at the
    # window's estimate reads a healthy window's upward noise as a change in 8.3 % of
    # these windows at a 5 % rate; the test must keep its rate on that side: 4000
    # windows, a binomial standard error of 0.34 %, bounds 3.5-6.5 %
    from ridepsd.estimation.diagnosis import SectionEvidence

    reference = VehicleReference(
        se_log={"secondary_stiffness": 0.0}, elements=("secondary_stiffness",), min_change=0.0
    )
    rng = np.random.default_rng(7)
    w = np.full(20, 5.0)
    ln_mu = (np.exp(3 * GRID) - 1.0) / 3  # (grid,)
    information = (np.sum(w) * np.exp(6 * GRID))[None]  # sum w (d ln mu / dx)^2
    upward = 0
    for _ in range(4000):
        measured = rng.gamma(w, 1.0 / w)  # the healthy window: mean 1 in every band
        profile = np.sum(w * (ln_mu[:, None] + measured * np.exp(-ln_mu)[:, None]), axis=1)
        evidence = SectionEvidence(
            profile[None], np.ones((1, GRID.size)), information, information, model=None
        )
        diagnosis = reference.diagnose([evidence], false_alarm=0.05)
        upward += diagnosis.flagged and diagnosis.factor > 1
    assert 0.035 <= upward / 4000 <= 0.065


def test_a_window_whose_minimum_lies_at_the_grids_edge_does_not_flag_that_element():
    # the profile falls all the way to the softest factor (the element has left the bands
    # that see it): however well the window knew it at the reference, it is not sized
    from ridepsd.estimation.diagnosis import SectionEvidence

    reference = VehicleReference(
        se_log={"secondary_stiffness": 0.0}, elements=("secondary_stiffness",)
    )
    profile = 100.0 * GRID  # lowest at ln 0.3, 60 likelihood units below the reference
    information = np.full((1, GRID.size), 1e4)  # an error of 0.01 at the reference
    evidence = SectionEvidence(
        profile[None], np.ones((1, GRID.size)), information, information, model=None
    )
    diagnosis = reference.diagnose([evidence], false_alarm=0.01)
    assert diagnosis.diagnosable == ()
    assert not diagnosis.flagged


def test_the_window_minimum_follows_a_profile_that_is_not_quadratic_over_a_grid_step():
    # a Gamma likelihood in a log factor is 1e4 (e^u - 1 - u), u = x - x0: over one grid
    # step (0.1) its cubic term moves a parabola's vertex by up to 0.0017, a sixth of
    # the 0.01 standard error its curvature 1e4 gives, the same in every window however
    # long; the minimum must sit within 2 % of that error, the curvature within 1 %
    from ridepsd.estimation.diagnosis import _minimum

    for x0 in (0.01, 0.03, -0.05, np.log(0.5) + 0.02):
        u = GRID - x0
        x, curvature = _minimum(1e4 * (np.exp(u) - 1.0 - u))
        assert x == pytest.approx(x0, abs=2e-4), x0
        assert curvature == pytest.approx(1e4, rel=0.01), x0


def test_the_reference_of_an_unidentified_vehicle_is_the_prior():
    reference = VehicleReference.from_table(None)
    assert set(reference.se_log.values()) == {0.25}


# --- physics tier ---------------------------------------------------------------------


def _physics(name):
    record, meta = load_npz(PHYSICS / name, CHANNELS)  # names hold dots: no suffixes
    return record, Truth.from_dict(meta["truth"]), meta


@pytest.fixture(scope="module")
def physics_car():
    """The physics-tier car identified on its 2.4 km reference run: (gains, params,
    options) of the learned vehicle."""
    reference, truth, _ = _physics("reference")
    base = monitor_parameters()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        found = identify_vehicle(
            section_spectra(reference, IDENTIFICATION_SECTIONS),
            moving_gains(base),
            base,
            thetas=truth.theta,
            estimator=ESTIMATOR,
        )
    options = learned_options(found.identification_table(), ESTIMATOR)
    return moving_gains(found.params), found.params, options


def test_physics_tier_learned_intervals_hold_on_a_car_that_is_not_the_model(physics_car):
    # the time-domain simulator (another code: the vehicle rolling on an FE track over a
    # random profile) of a car off its drawing; 24 sections of 200 m at 80, 160, 250 km/h
    gains, params, options = physics_car
    route, truth, _ = _physics("route")
    result = estimate_sections(section_spectra(route), gains, params, options=options)
    inside = _inside(result, truth)
    assert len(inside) >= 20
    assert inside.mean() >= 0.8  # 95 % intervals; the binomial 99 % lower bound on 24
    assert sum(s.fault for s in result.sections) <= 1


def test_physics_tier_halved_primary_damper_is_named_and_sized(physics_car):
    # the fault a per-channel view missed (13 % of sections flagged, the track read
    # 1.7 dB smooth): every full 1 km window flagged, the element named, its factor's
    # interval holding 0.5 in most; the roughness not dragged
    gains, params, options = physics_car
    route, truth, _ = _physics("route_primary_damping_0.5")
    result = estimate_sections(section_spectra(route), gains, params, options=options)
    windows = [s for s in result.sections if s.fault_sections >= 5]
    named = [s for s in windows if s.fault and s.diagnosis.element == "primary_damping"]
    assert len(named) >= 0.9 * len(windows)
    assert sum(s.diagnosis.low <= 0.5 <= s.diagnosis.high for s in named) >= 0.8 * len(named)
    assert abs(np.mean(_error_db(result, truth))) < 0.3


def test_a_measured_bag_is_identified_and_its_file_drives_bag_analysis(tmp_path, capsys):
    # the bag path end to end: the bag's messages through the node's observer into
    # identification sections, the parameter file into 'ridepsd bag analyze --params'
    # (its predictor, and the fault reference in every section). The bag's car is the
    # model's: identified near it, and no section flagged.
    pytest.importorskip("rosbags")
    bag = Path(__file__).resolve().parent.parent / "bags" / "measured_healthy"
    assert main(["identify", str(bag), "--out", str(tmp_path / "car")]) == 0
    assert "identification sections of 400 m" in capsys.readouterr().out
    params = str(tmp_path / "car" / "params.toml")
    args = ["bag", "analyze", str(bag), "--out", str(tmp_path / "a"), "--params", params]
    args += ["--speeds", "110:170:10", "--cache-dir", str(tmp_path / "cache"), "--jobs", "1"]
    assert main(args) == 0
    sections = json.loads((tmp_path / "a.estimate" / "sections.json").read_text())["sections"]
    assert len(sections) >= 10
    assert all(s["diagnosis"] is not None for s in sections)
    assert not any(s["fault"] for s in sections)
