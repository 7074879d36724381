"""Measured accelerations back to the track: estimator statistics on ground truth it did
not generate (stationary Gaussian records synthesised through the model, statistics
tier), bad input, vehicle faults, calibration and the command line."""

import dataclasses
import doctest
import importlib
import json
import warnings

import numpy as np
import pytest

from ridepsd import monitor_parameters
from ridepsd.app.cli import main
from ridepsd.errors import MeasurementWarning
from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.records import (
    MeasuredRecord,
    RecordChecks,
    read_csv,
    record_from_samples,
    write_csv,
)
from ridepsd.estimation.roughness import (
    EstimatorOptions,
    calibrate,
    channel_bands,
    estimate_section,
)
from ridepsd.estimation.route import estimate_record, estimate_sections
from ridepsd.estimation.spectra import SectionOptions, WelchCovariance, section_spectra
from ridepsd.estimation.synthesis import (
    DEFAULT_NOISE_PSD,
    RouteSection,
    random_route,
    synthesize_route,
)
from ridepsd.model.spectra import roughness_class_bounds

SPEEDS_KMH = (40, 70, 100, 140, 180, 220, 260, 300)
# the synthetic sensors' noise floors, (m/s^2)^2/Hz
NOISE = {c: DEFAULT_NOISE_PSD[c] for c in ("body_acc", "bogie1_acc", "wheel1_acc")}


@pytest.fixture(scope="module")
def params():
    return monitor_parameters()


@pytest.fixture(scope="module")
def gains(params):
    return fixed_gains(params)


def _route(per_speed: int, seed: int, low=0.2, high=5.0):
    """Sections at 40-300 km/h (runs of ``per_speed`` at each), roughness log-uniform."""
    return random_route(SPEEDS_KMH, per_speed, seed, low, high)


def _run(gains, params, route, channels, length_m, fs, seed, vehicle_gains=None):
    record, truth = synthesize_route(
        route,
        vehicle_gains or gains,
        channels=channels,
        section_length_m=length_m,
        sample_rate_hz=fs,
        noise_psd={c: NOISE[c] for c in channels},
        seed=seed,
    )
    estimate = estimate_record(
        record,
        gains,
        params,
        sections=SectionOptions(section_length_m=length_m),
        options=EstimatorOptions(noise_psd=NOISE),
    )
    return estimate, truth


def _errors(estimate, truth):
    """(ln A_v error, its standard error, covered at 90 %, at 95 %) per section."""
    rows = []
    for s in estimate.sections:
        r, true = s.roughness, truth.a_v[s.section.index]
        rows.append(
            (
                np.log(r.a_v / true),
                r.se_log,
                r.intervals[0.9][0] <= true <= r.intervals[0.9][1],
                r.intervals[0.95][0] <= true <= r.intervals[0.95][1],
            )
        )
    return np.array(rows)


@pytest.fixture(scope="module")
def bogie_and_axle_box(gains, params):
    """400 sections of 200 m, bogie and axle box at 2048 Hz."""
    return _run(gains, params, _route(50, 1), ("bogie1_acc", "wheel1_acc"), 200.0, 2048.0, 1)


@pytest.fixture(scope="module")
def car_body(gains, params):
    """400 sections of 1 km, car body alone at 256 Hz (its bands end at 20 Hz)."""
    return _run(gains, params, _route(50, 2), ("body_acc",), 1000.0, 256.0, 2)


THREE = ("body_acc", "bogie1_acc", "wheel1_acc")


@pytest.fixture(scope="module")
def healthy_three(gains, params):
    """120 sections of 1 km with car body, bogie and axle box: the healthy vehicle."""
    return _run(gains, params, _route(15, 3, 0.3, 3.0), THREE, 1000.0, 2048.0, 3)


@pytest.fixture(scope="module")
def damper_fault(gains, params):
    """The same route with the secondary damping halved in the simulated vehicle only."""
    faulty = params.replace(
        vehicle__secondary_damping_ns_per_m=0.5 * params.vehicle.secondary_damping_ns_per_m
    )
    route = _route(15, 3, 0.3, 3.0)
    return _run(gains, params, route, THREE, 1000.0, 2048.0, 3, vehicle_gains=fixed_gains(faulty))


@pytest.fixture(scope="module")
def damper_fault_200m(gains, params):
    """48 sections of 200 m with the three channels, the secondary damping halved in the
    simulated vehicle only."""
    faulty = params.replace(
        vehicle__secondary_damping_ns_per_m=0.5 * params.vehicle.secondary_damping_ns_per_m
    )
    route = _route(6, 4, 0.3, 3.0)
    return _run(gains, params, route, THREE, 200.0, 2048.0, 4, vehicle_gains=fixed_gains(faulty))


# --- the estimator's modules document themselves -----------------------------------------


@pytest.mark.parametrize(
    "module",
    [
        "records",
        "spectra",
        "models",
        "synthesis",
        "route",
        "parametric",
        "transmissibility",
        "identify",
        "diagnosis",
    ],
)
def test_estimation_docstring_examples_run(module):
    mod = importlib.import_module(f"ridepsd.estimation.{module}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeasurementWarning)
        failed, attempted = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert attempted > 0 and failed == 0


# --- Welch statistics --------------------------------------------------------------------


def test_band_variance_of_white_noise_matches_its_degrees_of_freedom():
    rng = np.random.default_rng(0)
    fs, speed, sections = 2048.0, 30.0, 300
    n = int(fs * 200.0 / speed) * sections + 1
    record = MeasuredRecord(fs, 0.0, np.full(n, speed), {"wheel1_acc": rng.normal(size=n)})
    spectra = [s.spectra["wheel1_acc"] for s in section_spectra(record)]
    first = spectra[0]
    bins = np.arange(40, 46)
    fine = first.fine_frequencies_hz(bins[-1] + 1)
    flat = np.where(fine > 0, 2.0 / fs, 0.0)  # unit-variance white noise: 2 / fs per Hz
    table = WelchCovariance(first, flat, np.zeros_like(flat), bins[-1] + 1).pair_sums(1.0)
    reach = (table.shape[1] - 1) // 2
    d = bins[None, :] - bins[:, None]
    variance = table[np.broadcast_to(bins[:, None], d.shape), d + reach].sum() / bins.size**2
    means = np.array([s.psd[bins].mean() for s in spectra])
    # 300 sections: the sample variance is within 3 x sqrt(2 / 299) = 25 % of the truth
    assert means.var() == pytest.approx(variance, rel=0.25)
    assert means.mean() == pytest.approx(2.0 / fs, rel=0.02)  # 2 % = 3 standard errors


def test_two_channels_on_one_grid_decorrelate_where_their_gains_ratio_changes():
    # one irregularity through a flat gain and through f^4 (an acceleration's slope
    # against a displacement's): across the Hann kernel of the third bin (1-5 bins) the
    # ratio changes 600-fold, so the two periodograms weigh the input's lines differently.
    # The model's correlation of their one-bin bands (statistics of the zero-phase
    # cross-spectrum sqrt(S_a S_b)) against that of 300 sections drawn: each empirical
    # correlation known to (1 - rho^2) / sqrt(300), 0.02 here; fully coherent (the
    # geometric mean of the two covariances) would say 1.
    from ridepsd.estimation.models import UnitGains
    from ridepsd.estimation.roughness import band_covariance

    f = np.geomspace(0.1, 400.0, 2000)
    unit = UnitGains(30.0, f, {"bogie1_acc": np.ones_like(f), "wheel1_acc": (f / 10.0) ** 4})
    route = [RouteSection(30.0, 1.0)] * 300
    record, _ = synthesize_route(
        route, lambda speed: unit, channels=("bogie1_acc", "wheel1_acc"), sample_rate_hz=512.0
    )
    options = EstimatorOptions(
        resolved_bands=True,
        band_limits_hz={"bogie1_acc": (0.1, 20.0), "wheel1_acc": (0.1, 20.0)},
    )
    measured, model = [], None
    for section in section_spectra(record):
        bands = [
            channel_bands(section.spectra[name], unit, options, 0.6)[:3]
            for name in ("bogie1_acc", "wheel1_acc")
        ]
        measured.append([b.measured for b in bands[0] + bands[1]])
        if model is None:
            cov = band_covariance(bands[0] + bands[1], 1.0)
            model = cov / np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    empirical = np.corrcoef(np.array(measured).T)
    for k in range(3):  # bins 3, 4, 5 of both channels
        assert model[k, 3 + k] == pytest.approx(empirical[k, 3 + k], abs=0.06)
    assert model[0, 3] < 0.9 and empirical[0, 3] < 0.9


# --- roughness: statistics tier ----------------------------------------------------------


def test_bogie_and_axle_box_roughness_is_unbiased_within_a_tenth_of_a_db(bogie_and_axle_box):
    errors = _errors(*bogie_and_axle_box)
    assert len(errors) >= 400
    assert abs(10 * np.log10(np.e) * errors[:, 0].mean()) <= 0.1


def test_bogie_and_axle_box_scatter_matches_the_predicted_standard_error(bogie_and_axle_box):
    errors = _errors(*bogie_and_axle_box)
    # the tolerance: the scatter of (error / SE) within +-20 % of 1
    assert 0.8 <= np.std(errors[:, 0] / errors[:, 1]) <= 1.2


def test_bogie_and_axle_box_intervals_cover_the_truth_as_often_as_they_say(bogie_and_axle_box):
    errors = _errors(*bogie_and_axle_box)
    # 400 sections: coverage is known to +-1.5 % (90 %) and +-1.1 % (95 %) at one sigma
    assert 0.87 <= errors[:, 2].mean() <= 0.93
    assert 0.93 <= errors[:, 3].mean() <= 0.97


def test_car_body_alone_on_1_km_sections_meets_the_same_statistics(car_body):
    errors = _errors(*car_body)
    assert len(errors) >= 400
    assert abs(10 * np.log10(np.e) * errors[:, 0].mean()) <= 0.1
    assert 0.8 <= np.std(errors[:, 0] / errors[:, 1]) <= 1.2
    assert 0.87 <= errors[:, 2].mean() <= 0.93
    assert 0.93 <= errors[:, 3].mean() <= 0.97


def test_most_probable_class_is_right_away_from_class_boundaries(bogie_and_axle_box):
    estimate, truth = bogie_and_axle_box
    bounds = roughness_class_bounds()
    right = []
    for s in estimate.sections:
        a_v, true = truth.a_v[s.section.index], int(truth.true_class[s.section.index])
        lower, upper = bounds[true]
        margin = min(
            np.log(a_v / lower) if lower > 0 else np.inf,
            np.log(upper / a_v) if np.isfinite(upper) else np.inf,
        )
        if margin > s.roughness.se_log:
            right.append(s.roughness.most_probable_class == true)
    assert len(right) >= 200
    assert np.mean(right) >= 0.95


def test_the_most_probable_class_is_right_as_often_as_its_probability_says(bogie_and_axle_box):
    # calibration against the truth: over 400 sections, the mean probability given to the
    # most probable class is the fraction of sections where it is the true class (the
    # binomial spread of 400 sections is 0.025 at worst: 3 of them allowed)
    estimate, truth = bogie_and_axle_box
    sections = estimate.sections
    said = np.mean([max(s.roughness.class_probabilities.values()) for s in sections])
    right = np.mean(
        [
            s.roughness.most_probable_class == int(truth.true_class[s.section.index])
            for s in sections
        ]
    )
    assert len(sections) == 400
    assert abs(said - right) <= 3 * 0.025


# --- the vehicle -------------------------------------------------------------------------


def test_healthy_vehicle_raises_a_fault_flag_in_at_most_one_percent_of_sections(
    healthy_three, bogie_and_axle_box, car_body
):
    flags = [
        s.fault for run in (healthy_three, bogie_and_axle_box, car_body) for s in run[0].sections
    ]
    assert len(flags) >= 900
    assert np.mean(flags) <= 0.01


def test_halved_secondary_damping_is_flagged_in_nine_sections_of_ten(damper_fault):
    estimate, _ = damper_fault
    assert np.mean([s.fault for s in estimate.sections]) >= 0.9


def test_halved_secondary_damping_is_flagged_in_nine_of_ten_200_m_sections(damper_fault_200m):
    estimate, _ = damper_fault_200m
    assert np.mean([s.fault for s in estimate.sections]) >= 0.9


def test_the_fault_flag_accumulates_the_evidence_of_consecutive_sections(
    damper_fault_200m, gains, params
):
    # a 200 m section alone holds too few car-body bins to see the halved damper every
    # time; the same sections judged one by one are flagged less often than with the
    # evidence of the four before each (the default window: 1 km)
    estimate, _ = damper_fault_200m
    spectra = [s.section for s in estimate.sections]
    alone = estimate_sections(
        spectra, gains, params, options=EstimatorOptions(noise_psd=NOISE, fault_window=1)
    )
    windowed = np.mean([s.fault for s in estimate.sections])
    single = np.mean([s.fault for s in alone.sections])
    assert single < windowed - 0.05, (single, windowed)
    assert [s.fault_sections for s in estimate.sections[:6]] == [1, 2, 3, 4, 5, 5]
    assert all(s.fault_sections == 1 for s in alone.sections)


def test_a_stated_calibration_error_is_not_read_as_a_vehicle_fault(healthy_three, gains, params):
    # a car-body gain 1 dB off (a calibration on one short reference section can be):
    # the body's bands are long-wave, so its own roughness scale absorbs it and only the
    # body's agreement with the other channels shows it, the same in every section;
    # accumulated over the 5 km window it reads as a fault, unless the estimator knows
    # the gain is only known to 1 dB
    estimate, _ = healthy_three
    spectra = [s.section for s in estimate.sections[:30]]
    gain = {"body_acc": 10**0.1}
    unstated = EstimatorOptions(noise_psd=NOISE, calibration=gain)
    stated = dataclasses.replace(unstated, calibration_se_log={"body_acc": 0.1 * np.log(10)})
    flags = {
        name: np.mean(
            [s.fault for s in estimate_sections(spectra, gains, params, options=o).sections]
        )
        for name, o in (("unstated", unstated), ("stated", stated))
    }
    assert flags["unstated"] > 0.5, flags
    assert flags["stated"] <= 1 / 30, flags  # the healthy rate, 1 %, with 30 sections


def test_damper_fault_does_not_drag_the_roughness_beyond_its_interval(damper_fault):
    errors = _errors(*damper_fault)
    # the fault moves the estimate's mean by less than a quarter of the 95 % half-width
    assert abs(np.mean(errors[:, 0] / errors[:, 1])) < 0.25 * 1.96
    assert errors[:, 3].mean() >= 0.85


def test_calibration_removes_a_channel_gain_error(gains, params):
    # the vehicle's bogie responds 1 dB more than the model says
    class Louder:
        def __call__(self, speed):
            unit = gains(speed)
            scaled = dict(unit.gains, bogie1_acc=unit.gains["bogie1_acc"] * 10**0.1)
            return dataclasses.replace(unit, gains=scaled)

    route = [RouteSection(100 / 3.6, 1.0)] * 10 + _route(5, 9)
    record, truth = synthesize_route(route, Louder(), channels=("bogie1_acc",), seed=9)
    spectra = section_spectra(record)
    calibration = calibrate(spectra[:10], 1.0, gains, params)
    gain = calibration.gains["bogie1_acc"]
    # 10 reference sections of ~0.4 dB each: the gain is known to ~0.15 dB
    assert 10 * np.log10(gain) == pytest.approx(1.0, abs=0.5)
    assert 10 / np.log(10) * calibration.se_log["bogie1_acc"] == pytest.approx(0.15, abs=0.08)
    options = EstimatorOptions(calibration={"bogie1_acc": gain})
    raw = [estimate_section(s, gains, params).roughness for s in spectra[10:]]
    fixed = [estimate_section(s, gains, params, options).roughness for s in spectra[10:]]
    true = truth.a_v[10:]
    raw_bias = np.mean([10 * np.log10(r.a_v / t) for r, t in zip(raw, true, strict=True)])
    fixed_bias = np.mean([10 * np.log10(r.a_v / t) for r, t in zip(fixed, true, strict=True)])
    assert raw_bias == pytest.approx(1.0, abs=0.4)  # uncalibrated: the 1 dB shows
    assert abs(fixed_bias) < 0.4


# --- bad input ---------------------------------------------------------------------------


def _clean_and_damaged(gains):
    route = [RouteSection(30.0, 1.0)] * 8
    record, truth = synthesize_route(route, gains, channels=("bogie1_acc", "wheel1_acc"), seed=4)
    fs = record.sample_rate_hz
    t = record.time_s.copy()
    x = {k: v.copy() for k, v in record.channels.items()}
    per_section = int(fs * 200.0 / 30.0)
    s1, s2, s3 = per_section + 1000, 2 * per_section + 1000, 3 * per_section + 1000
    x["bogie1_acc"][s1 : s1 + 5] = np.nan  # non-finite samples
    x["bogie1_acc"][s1 + 100] = np.inf
    x["wheel1_acc"][s2 : s2 + 40] = x["wheel1_acc"][s2]  # a stalled sensor
    full_scale = 1.2 * np.abs(x["wheel1_acc"]).max()
    x["wheel1_acc"][s3 : s3 + 10] = full_scale  # saturated at the full scale
    t[s3 + 500], t[s3 + 501] = t[s3 + 501], t[s3 + 500]  # stamps out of order
    keep = np.ones(t.size, bool)
    keep[4 * per_section + 200 : 4 * per_section + 260] = False  # a gap of 60 samples
    x["wheel1_acc"][6 * per_section + 300 :] = np.nan  # the axle-box channel stops
    damaged = {k: v[keep] for k, v in x.items()}
    return record, truth, t[keep], damaged, full_scale


def test_bad_samples_are_counted_and_never_used(gains, params):
    record, truth, t, channels, full_scale = _clean_and_damaged(gains)
    with pytest.warns(MeasurementWarning, match="measured record repaired"):
        damaged = record_from_samples(
            t,
            record.speed_mps[: t.size],
            channels,
            checks=RecordChecks(full_scale={"wheel1_acc": full_scale}),
        )
    q = damaged.quality
    assert q["bogie1_acc:nonfinite"] == 6
    assert q["wheel1_acc:stalled"] == 40
    assert q["wheel1_acc:saturated"] == 10
    assert q["out_of_order"] == 1 and q["gap_samples"] >= 60
    clean = estimate_record(record, gains, params)
    broken = estimate_record(damaged, gains, params)
    assert [s.section.index for s in broken.sections] == [s.section.index for s in clean.sections]
    for c, b in zip(clean.sections, broken.sections, strict=True):
        lost = sum(v for k, v in b.section.discarded.items() if not k.endswith("speed_change"))
        if lost == 0:  # untouched sections: the same estimate
            assert b.roughness.a_v == pytest.approx(c.roughness.a_v, rel=1e-9)
        else:  # damaged ones: fewer segments, and still consistent with the truth
            z = np.log(b.roughness.a_v / truth.a_v[b.section.index]) / b.roughness.se_log
            assert abs(z) < 3.5
    last = broken.sections[-1]
    assert "wheel1_acc" not in last.channels  # the channel that stopped is dropped
    assert last.section.discarded["wheel1_acc:dropped"] == 1
    assert last.roughness is not None  # the bogie still estimates


def test_out_of_order_stamps_do_not_reorder_samples():
    t = np.array([0.0, 0.001, 0.003, 0.002, 0.004])
    with pytest.warns(MeasurementWarning):
        record = record_from_samples(t, np.full(5, 10.0), {"body_acc": np.arange(5.0)})
    # the late sample (stamp 0.002 after 0.003) is dropped; its slot is a gap
    np.testing.assert_array_equal(record.channels["body_acc"], [0.0, 1.0, np.nan, 2.0, 4.0])


def test_a_record_with_an_unknown_channel_is_refused():
    with pytest.raises(ValueError, match="cannot be measured"):
        MeasuredRecord(100.0, 0.0, np.ones(4), {"rail1_acc": np.ones(4)})


# --- files and the command line ----------------------------------------------------------


def test_csv_round_trip_keeps_every_sample(tmp_path, gains):
    record, _ = synthesize_route([RouteSection(40.0, 1.0)], gains, seed=5)
    path = write_csv(record, tmp_path / "record.csv")
    again = read_csv(path)
    assert again.n_samples == record.n_samples
    assert again.sample_rate_hz == pytest.approx(record.sample_rate_hz, rel=1e-9)
    np.testing.assert_allclose(
        again.channels["wheel1_acc"], record.channels["wheel1_acc"], rtol=1e-8
    )


def test_synthesize_and_estimate_from_the_command_line(tmp_path, capsys):
    synth = tmp_path / "synth"
    assert (
        main(
            [
                "synthesize",
                "--out",
                str(synth),
                "--model",
                "fixed",
                "--sections-per-speed",
                "3",
                "--speeds-kmh",
                "90,160",
                "--seed",
                "3",
            ]
        )
        == 0
    )
    out = tmp_path / "estimate"
    assert (
        main(
            [
                "estimate",
                str(synth / "record.csv"),
                "--out",
                str(out),
                "--model",
                "fixed",
                "--truth",
                str(synth / "truth.json"),
            ]
        )
        == 0
    )
    document = json.loads((out / "sections.json").read_text())
    assert len(document["sections"]) == 6
    first = document["sections"][0]
    assert set(first["roughness"]["class_probabilities"]) == {"1", "2", "3", "4", "5", "6"}
    assert (out / "sections.csv").read_text().count("\n") == 7  # header + 6 sections
    assert (out / "roughness.png").stat().st_size > 10_000
    assert (out / "bands.png").stat().st_size > 10_000
    truth = json.loads((synth / "truth.json").read_text())
    estimated = [s["roughness"]["a_v_cm2_rad_per_m"] for s in document["sections"]]
    # six sections, each within 3 standard errors (about 1.2 dB) of the truth
    np.testing.assert_allclose(np.log(estimated), np.log(truth["a_v_cm2_rad_per_m"]), atol=0.3)


def test_estimate_names_a_bad_csv_header(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,v,x\n0,1,2\n")
    assert main(["estimate", str(path), "--out", str(tmp_path / "o"), "--model", "fixed"]) == 2
    assert "time_s,speed_mps" in capsys.readouterr().err


def _band_means(gains, channel, f_lo, f_hi):
    from ridepsd.estimation.spectra import fractional_octave_bands

    return np.array(
        [
            gains.at(channel, np.linspace(lo, hi, 400)).mean()
            for lo, _, hi in fractional_octave_bands(f_lo, f_hi)
        ]
    )


def test_gains_blended_at_fixed_wavenumber_match_the_model_between_lattice_speeds(params):
    from ridepsd.estimation.models import blend_gains
    from ridepsd.grids import lagrange_weights

    exact_at = fixed_gains(params)
    speed = 60 / 3.6  # between the 0.25 m/s lattice speeds 16.5 and 16.75
    lattice = np.arange(16.25, 17.25, 0.25)
    nodes = [exact_at(float(v)) for v in lattice]
    blended = blend_gains([(nodes[i], w) for i, w in lagrange_weights(lattice, speed)], speed)
    nearest = nodes[2]  # 16.75 m/s taken as it is
    exact = exact_at(speed)
    for channel, band in (("body_acc", (0.5, 20.0)), ("bogie1_acc", (1.0, 200.0))):
        reference = _band_means(exact, channel, *band)
        # the wheelbase and bogie-centre fringes sit at fixed f / v: mapped exactly, only
        # the resonances (fixed in f) are interpolated over 0.25 m/s: within 0.5 %
        error = np.abs(_band_means(blended, channel, *band) / reference - 1)
        assert error.max() < 5e-3, channel
        # taking the nearest lattice speed as it is puts the fringes 0.5 % off in f
        assert np.abs(_band_means(nearest, channel, *band) / reference - 1).max() > 2e-2


def test_car_body_gains_at_any_position_equal_the_transfer_function_there(params):
    from ridepsd.estimation.models import positioned_gains
    from ridepsd.solvers.fixed import fixed_transfer_functions

    l_c = 0.5 * params.vehicle.bogie_spacing_m
    x = -3.7  # a sensor 3.7 m behind the car body's centre
    gains = positioned_gains(fixed_gains(params), x, l_c)(30.0)
    # independently: the complex transfer functions of bounce and pitch, combined
    h = fixed_transfer_functions(params, 30.0, gains.frequencies_hz)
    direct = np.abs(h["body_acc"] + x * h["body_pitch_acc"]) ** 2
    # PSD-only identity, exact: rounding only (the cancellation near pitch nulls aside)
    np.testing.assert_allclose(
        gains.gains["body_acc"], direct, rtol=1e-8, atol=1e-12 * direct.max()
    )
