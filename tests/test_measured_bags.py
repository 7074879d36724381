"""Measured accelerations through the node: the bundled measured bags offline and live,
the same estimates bit for bit, and bad measured input counted, never published."""

import io
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from ridepsd.estimation.synthesis import Truth
from ridepsd.online.outputs import ROUGHNESS, section_outputs
from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd_ros.bags import TYPESTORE, analyze_bag, read_messages
from ridepsd_ros.main_job import run
from ridepsd_ros.measured_bags import read_measured_inputs, with_bag_inputs
from ridepsd_ros.topics import measured_output_topics, output_topics, roughness_topic

BAGS = Path(__file__).resolve().parent.parent / "bags"
HEALTHY, DAMPER = BAGS / "measured_healthy", BAGS / "measured_damper"
# the bundled bags run at 160 and 120 km/h; the neighbours serve the section across the
# speed change; the wheel band reaches 800 Hz
CONFIG = PredictorConfig(
    speeds_kmh=(115.0, 120.0, 125.0, 155.0, 160.0, 165.0),
    solver="harmonic",
    n_log=300,
    f_max_hz=1000.0,
    channels=("body_acc", "bogie1_acc", "wheel1_acc"),
)


@pytest.fixture(scope="module")
def predictor(params, tmp_path_factory):
    return Predictor(params, CONFIG, cache_dir=tmp_path_factory.mktemp("cache")).prepare(jobs=2)


def _config(bag):
    """The node's defaults with the bag's sensors (what `ridepsd bag analyze` takes)."""
    return with_bag_inputs({}, bag)


def _inside(estimates, truth):
    return [
        e.roughness.intervals[0.95][0]
        <= truth.a_v[e.section.index]
        <= e.roughness.intervals[0.95][1]
        for e in estimates
    ]


def test_bundled_bags_name_their_sensors_and_truth():
    inputs = read_measured_inputs(HEALTHY)
    assert {c: (i.kind, i.sample_rate_hz) for c, i in inputs.items()} == {
        "body_acc": ("imu", 256.0),
        "bogie1_acc": ("batch", 2048.0),
        "wheel1_acc": ("batch", 2048.0),
    }
    assert not Truth.read(HEALTHY / "truth.json").fault
    assert Truth.read(DAMPER / "truth.json").fault


def _offline(predictor, bag, out):
    return analyze_bag(bag, out, predictor, config=_config(bag)).estimates


def test_healthy_bag_estimates_hold_the_truth_and_raise_no_fault(predictor, tmp_path):
    estimates = _offline(predictor, HEALTHY, tmp_path / "out")
    truth = Truth.read(HEALTHY / "truth.json")
    assert len(estimates) == truth.a_v.size == 12
    # 95 % intervals: 12 sections hold the truth with 11.4 expected; >= 10 allows chance
    assert sum(_inside(estimates, truth)) >= 10
    assert not any(e.fault for e in estimates)  # 1 % false-alarm rate: 0.12 expected


def test_damper_bag_is_flagged_and_its_roughness_not_dragged(predictor, tmp_path):
    estimates = _offline(predictor, DAMPER, tmp_path / "out")
    truth = Truth.read(DAMPER / "truth.json")
    # the secondary damper halved: the car body no longer follows the bogie as modelled
    assert sum(e.fault for e in estimates) >= 0.9 * len(estimates)
    # the channels set aside are above the secondary suspension's ends; the axle box,
    # below the primary suspension, keeps following the track as modelled
    assert all(e.excluded_channels for e in estimates if e.fault)
    assert not any("wheel1_acc" in e.excluded_channels for e in estimates)
    assert sum(_inside(estimates, truth)) >= 10  # from the channels that still agree


def _decoded(path, topics):
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        chosen = [c for c in reader.connections if c.topic in topics]
        return [
            (c.topic, stamp, np.asarray(reader.deserialize(raw, c.msgtype).data))
            for c, stamp, raw in reader.messages(connections=chosen)
        ]


def _assert_live_equals_offline(bag, predictor, tmp_path):
    inputs = read_measured_inputs(bag)
    offline = analyze_bag(bag, tmp_path / "offline", predictor, config=_config(bag))
    live = run(bag, tmp_path / "live", predictor, rate=1000.0, stream=io.StringIO())
    assert live.measured_counts == offline.measured_counts  # every sample, every reason
    assert live.counts == offline.counts
    topics = [
        *measured_output_topics(inputs),
        *[t for t in output_topics(predictor.config.channels) if "frequencies" not in t],
    ]
    a = _decoded(tmp_path / "live" / "outputs", topics)
    b = _decoded(tmp_path / "offline", topics)
    assert len(a) == len(b) > 12
    for topic in topics:  # per topic (the executor interleaves topics as it likes)
        mine = [(stamp, data) for name, stamp, data in a if name == topic]
        theirs = [(stamp, data) for name, stamp, data in b if name == topic]
        assert [m[0] for m in mine] == [t[0] for t in theirs], topic  # bag time of the cause
        for (_, x), (_, y) in zip(mine, theirs, strict=True):
            np.testing.assert_array_equal(x, y)  # bit for bit
    return live, offline, inputs


def _measured_statuses(outputs):
    with AnyReader([outputs], default_typestore=TYPESTORE) as reader:
        return [
            status
            for c, _, raw in reader.messages()
            if c.topic == "/diagnostics"
            for status in reader.deserialize(raw, c.msgtype).status
            if status.name == "ridepsd: measured ride"
        ]


def test_live_node_on_the_damper_bag_publishes_the_core_estimates_and_an_error(predictor, tmp_path):
    live, offline, _inputs = _assert_live_equals_offline(DAMPER, predictor, tmp_path)
    assert [e.fault for e in live.estimates] == [e.fault for e in offline.estimates]
    # diagnostics: ERROR (level 2) once a section's vehicle test fails
    assert any(s.level == 2 for s in _measured_statuses(tmp_path / "live" / "outputs"))


def test_live_node_publishes_per_section_what_the_core_estimates(predictor, tmp_path):
    live, offline, _inputs = _assert_live_equals_offline(HEALTHY, predictor, tmp_path)
    assert len(live.estimates) == 12
    # and those arrays are the core's estimate of each section, to the last bit
    published = _decoded(tmp_path / "live" / "outputs", [roughness_topic("ride_monitor")])
    for (_, _, data), estimate in zip(published, offline.estimates, strict=True):
        (values,) = [o.values for o in section_outputs(estimate) if o.name == ROUGHNESS]
        np.testing.assert_array_equal(data, values)
    # no class input in the bag: the predictions follow the estimated class
    assert live.counts["class_estimates"] == 12
    assert {r["track_class"] for r in live.rows} == {
        e.roughness.most_probable_class for e in live.estimates
    }
    assert (tmp_path / "live" / "estimate" / "roughness.png").read_bytes()[:4] == b"\x89PNG"
    # diagnostics: the measured side's status with the last section's figures, never
    # ERROR on the healthy vehicle
    statuses = _measured_statuses(tmp_path / "live" / "outputs")
    with_figures = [s for s in statuses if any(v.key == "most probable class" for v in s.values)]
    assert with_figures and all(s.level != 2 for s in statuses)


def _bad_bag(path):
    """The healthy bag's first 1.2 km with every kind of bad measured input."""
    bag = read_messages(HEALTHY)
    start = bag.messages[0][2]
    Scan = "sensor_msgs/msg/LaserScan"
    kept, k_scan = [], 0
    for topic, msgtype, stamp, raw in bag.messages:
        t = (stamp - start) * 1e-9
        if t > 27.5:  # 1.2 km at 160 km/h, and a little more
            break
        if msgtype == Scan and topic == "/measured/bogie1_acc":
            k_scan += 1
            message = TYPESTORE.deserialize_cdr(raw, msgtype)
            message.ranges = message.ranges.copy()  # decoded arrays are read only
            if k_scan in (10, 11, 12):
                continue  # three lost batches: a gap
            if k_scan == 20:
                message.header.frame_id = "bogie2_acc"  # another sensor's frame
            if k_scan == 30:
                message.ranges[:40] = np.nan
                message.ranges[40:50] = np.inf
            if k_scan == 40:
                message.ranges[:] = 200.0  # at full scale: saturated
            if k_scan == 50:
                message.time_increment = 1.0 / 1000.0  # another rate
            raw = TYPESTORE.serialize_cdr(message, msgtype)
            if k_scan == 60:
                kept.append((topic, msgtype, stamp, raw))  # sent twice: out of order
        if topic == "/measured/wheel1_acc" and t > 15.0:
            continue  # the axle-box sensor stops
        if topic == "/measured/body_acc" and 5.0 < t < 10.0:
            message = TYPESTORE.deserialize_cdr(raw, msgtype)
            message.linear_acceleration.z /= 9.80665  # in g: a unit error
            raw = TYPESTORE.serialize_cdr(message, msgtype)
        kept.append((topic, msgtype, stamp, raw))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {
            t: writer.add_connection(t, m, typestore=TYPESTORE) for t, m in bag.types.items()
        }
        for topic, _, stamp, raw in kept:
            writer.write(connections[topic], stamp, raw)
    return path


def test_bad_measured_input_is_counted_and_never_published(predictor, tmp_path):
    bag = _bad_bag(tmp_path / "bad")
    live, _offline, _inputs = _assert_live_equals_offline(bag, predictor, tmp_path)
    counts = live.measured_counts
    # three lost batches, the refused frame and rate: five batches of 256 samples missing
    assert counts["bogie1_acc:gap_samples"] == 5 * 256
    assert counts["bogie1_acc:wrong_frame"] == 1
    assert counts["bogie1_acc:wrong_rate"] == 1
    assert counts["bogie1_acc:out_of_order"] == 256
    assert counts["bogie1_acc:nonfinite"] == 10  # the 40 NaN are missing samples
    assert counts["bogie1_acc:saturated"] >= 256
    assert counts["body_acc:offset"] >= 1
    assert counts["wheel1_acc:late_at_section_end"] >= 1
    # published sections use only what was good: the stopped sensor is absent after it
    # stopped, the IMU in g is absent where it was wrong
    for e in live.estimates:
        if e.section.start_s - live.estimates[0].section.start_s > 15.0:
            assert "wheel1_acc" not in e.channels
        for name, spectrum in e.section.spectra.items():
            assert np.all(np.isfinite(spectrum.psd)), name
    assert any("body_acc:offset" in e.section.discarded for e in live.estimates)


def test_a_car_body_sensor_off_the_centre_needs_the_pivot_channels(predictor):
    import rclpy
    from rclpy.parameter import Parameter

    from ridepsd_ros.node import RideMonitorNode

    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [
        Parameter("measured_channels", value="body_acc"),
        Parameter("measured.body_acc.position_m", value=4.0),
    ]
    try:
        # the predictor here computes the centre only: refused at start, naming what to add
        with pytest.raises(ValueError, match="body_front_acc"):
            RideMonitorNode(predictor=predictor, context=context, parameter_overrides=overrides)
    finally:
        rclpy.shutdown(context=context)


def test_only_the_car_body_sensor_may_be_placed():
    from ridepsd.online.config import MeasuredInput

    with pytest.raises(ValueError, match="only the car body"):
        MeasuredInput("wheel1_acc", "/w", "batch", "w", 2048.0, position_m=1.0)


def _exact_period_mean(predictor, speed, frequencies):
    from ridepsd.estimation.models import UnitGains
    from ridepsd.solvers.moving import moving_unit_response

    channels = predictor.config.channels
    response, _ = moving_unit_response(
        predictor.params, speed, frequencies, options=CONFIG.moving_options, channels=channels
    )
    weights = np.ones(response.gain.shape[0])
    weights[[0, -1]] = 0.5  # the period mean over the K + 1 instants, trapezoid
    mean = np.tensordot(weights / weights.sum(), response.gain, axes=1)
    return UnitGains(speed, frequencies, dict(zip(channels, mean, strict=True)))


def _band_ratios(gains, reference, name):
    from ridepsd.estimation.roughness import DEFAULT_BAND_LIMITS_HZ
    from ridepsd.estimation.spectra import fractional_octave_bands

    out = []
    for lo, centre, hi in fractional_octave_bands(*DEFAULT_BAND_LIMITS_HZ[name]):
        x = np.linspace(lo, hi, 400)
        out.append((centre, gains.at(name, x).mean() / reference.at(name, x).mean()))
    return out


def test_the_predictors_gains_at_a_grid_speed_are_the_exact_period_mean(predictor):
    speed = 120.0 / 3.6
    gains = predictor.unit_gains(speed)
    exact = _exact_period_mean(predictor, speed, gains.frequencies_hz)
    for name in predictor.config.channels:
        # the cache stores single precision (6e-8 relative)
        np.testing.assert_allclose(gains.gains[name], exact.gains[name], rtol=1e-6)


def test_the_predictors_gains_between_grid_speeds_match_an_exact_solve(predictor):
    speed = 122.0 / 3.6  # between the grid speeds 120 and 125 km/h
    gains = predictor.unit_gains(speed)
    exact = _exact_period_mean(predictor, speed, gains.frequencies_hz)
    for name in predictor.config.channels:
        for centre, ratio in _band_ratios(gains, exact, name):
            # fringes and sleeper passing are exact at fixed wavenumber; the resonances,
            # fixed in f, are interpolated across a 4 % speed step on this light grid:
            # within 1.5 % except the P2 wheel-track resonance (40-70 Hz), whose peak
            # moves by 4 % in f v_n / v: 10 % there (measured mid-grid on the default grid,
            # steps of 1-5 km/h: at most 0.4 %, and 1.0 % in the bogie's 63 Hz band at
            # 177.5 km/h)
            tolerance = 0.10 if 40.0 <= centre <= 70.0 else 0.015
            assert ratio == pytest.approx(1.0, abs=tolerance), (name, centre)
