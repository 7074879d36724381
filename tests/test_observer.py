"""The online observer (core): sample streams and the speed in, sections of Welch spectra
out, the same as offline section cutting; every kind of bad input counted, never an
estimate from bad data."""

from collections import Counter

import numpy as np
import pytest

from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.route import estimate_record
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import RouteSection, synthesize_route
from ridepsd.online.monitor import Monitor
from ridepsd.online.observer import Observer, ObserverSettings, StreamSpec, estimate_observed

FS = 2048.0
SPEED = 30.0


@pytest.fixture(scope="module")
def gains(params):
    return fixed_gains(params)


@pytest.fixture(scope="module")
def record(gains):
    record, _ = synthesize_route([RouteSection(SPEED, 1.27)] * 4, gains, seed=3)
    return record


def _settings(channels, **options):
    return ObserverSettings(streams={c: StreamSpec(FS) for c in channels}, **options)


def _feed(observer, record, *, batch=lambda rng: int(rng.integers(1, 600)), seed=0, edit=None):
    """Feed ``record`` as batches of random sizes with 10 Hz speed messages; ``edit(name,
    start_index, values)`` may change a batch (None: drop it). Returns the closed sections."""
    rng = np.random.default_rng(seed)
    t, n, closed = record.time_s, record.n_samples, []
    speed_times = np.arange(record.start_s, t[-1] + 3.0, 0.1)
    i = s = 0
    while i < n:
        m = batch(rng)
        while s < speed_times.size and speed_times[s] <= t[min(i + m, n - 1)]:
            closed += observer.on_speed(speed_times[s], SPEED)
            s += 1
        for name, x in record.channels.items():
            values = x[i : i + m] if edit is None else edit(name, i, x[i : i + m].copy())
            if values is not None:
                closed += observer.on_samples(name, t[i], FS, values)
        i += m
    for time_s in speed_times[s:]:
        closed += observer.on_speed(time_s, SPEED)
    return closed


def test_streamed_sections_equal_offline_sections_at_constant_speed(record, gains, params):
    offline = estimate_record(record, gains, params)
    observer = Observer(_settings(record.channels))
    closed = _feed(observer, record)
    # batches of random sizes, speed at 10 Hz: the same samples in every section, so the
    # same spectra and estimates to rounding (1e-12)
    assert [s.index for s in closed] == [s.section.index for s in offline.sections]
    for section, reference in zip(closed, offline.sections, strict=True):
        estimate = estimate_observed(section, gains, params, observer.settings)
        assert estimate.roughness.theta == pytest.approx(reference.roughness.theta, rel=1e-12)
        for name, spectrum in section.spectra.items():
            np.testing.assert_allclose(
                spectrum.psd, reference.section.spectra[name].psd, rtol=1e-12
            )


def test_streamed_sections_keep_the_pairs_cross_spectrum_as_offline_sections(gains):
    # the fault window reads the transmissibility bogie -> car body from each section's
    # cross-spectrum: online as offline, the same samples, so equal to rounding (1e-12)
    channels = ("body_acc", "bogie1_acc", "wheel1_acc")
    record, _ = synthesize_route([RouteSection(SPEED, 1.27)] * 3, gains, channels=channels)
    offline = section_spectra(record)
    closed = _feed(Observer(_settings(record.channels)), record)
    assert [s.index for s in closed] == [s.index for s in offline]
    for section, reference in zip(closed, offline, strict=True):
        assert list(section.cross) == list(reference.cross) == [("bogie1_acc", "body_acc")]
        for pair, cross in section.cross.items():
            assert cross.nperseg == reference.cross[pair].nperseg
            np.testing.assert_allclose(cross.gxy, reference.cross[pair].gxy, rtol=1e-12)
            np.testing.assert_allclose(cross.gxx, reference.cross[pair].gxx, rtol=1e-12)


def test_gaps_and_late_samples_are_counted_and_discard_their_segments(record):
    def edit(name, start, values):
        if start < 30_400 and start + values.size > 30_000:
            return None  # lost batches: a gap
        return values

    observer = Observer(_settings(record.channels))
    closed = _feed(observer, record, edit=edit, seed=1)
    # the same batch sent twice: its samples are behind what was taken
    observer.on_samples("wheel1_acc", record.time_s[100], FS, record.channels["wheel1_acc"][:50])
    counts = observer.counts
    assert counts["wheel1_acc:gap_samples"] > 0
    assert counts["wheel1_acc:out_of_order"] == 50
    section = next(s for s in closed if s.start_s <= record.time_s[30_000] < s.end_s)
    assert section.discarded["wheel1_acc:bad_samples"] >= 1  # the gap's segments


def test_a_batch_at_another_rate_is_refused():
    observer = Observer(_settings(["wheel1_acc"]))
    observer.on_samples("wheel1_acc", 0.0, 1000.0, np.zeros(100))
    assert observer.counts["wheel1_acc:wrong_rate"] == 1


def test_a_channel_that_stops_is_dropped_after_the_timeout(record):
    stop = record.n_samples // 3

    def edit(name, start, values):
        return None if name == "bogie1_acc" and start >= stop else values

    observer = Observer(_settings(record.channels))
    closed = _feed(observer, record, edit=edit, seed=2)
    # every section closes (the stopped channel is waited for 2 s of stamps, no longer);
    # after the stop the channel has no segment and is dropped, the other one stays
    late = [s for s in closed if s.start_s > record.time_s[stop]]
    assert late and all("bogie1_acc" not in s.spectra for s in late)
    assert all("wheel1_acc" in s.spectra for s in late)
    assert observer.counts["bogie1_acc:late_at_section_end"] >= len(late)


def test_nonfinite_saturated_and_stalled_samples_are_counted(record):
    def edit(name, start, values):
        if name == "wheel1_acc" and start == 20_480:
            values[:5] = np.nan
            values[5:8] = np.inf
            values[10:40] = 1.25  # a stalled sensor: 30 equal samples
        return values

    observer = Observer(_settings(record.channels))
    _feed(observer, record, edit=edit, batch=lambda rng: 512)
    counts = observer.counts
    assert counts["wheel1_acc:stalled"] >= 30
    assert counts["wheel1_acc:bad_or_missing_samples"] >= 38


def test_a_unit_error_leaves_an_offset_and_the_channel_is_dropped(record):
    # an IMU in g with 9.81 m/s² subtracted: a mean offset of about -8.8 m/s²
    def edit(name, start, values):
        return values / 9.81 + 1.0 - 9.81 if name == "bogie1_acc" else values

    observer = Observer(_settings(record.channels))
    closed = _feed(observer, record, edit=edit)
    assert all("bogie1_acc" not in s.spectra for s in closed)
    assert observer.counts["bogie1_acc:offset"] == len(closed)


def test_a_channel_a_thousand_times_too_strong_is_not_used(record, gains, params):
    # mm/s² for m/s²: 60 dB above any track; the channel is dropped, the other estimates
    # (the offset check, which would catch it first here, is switched off)
    def edit(name, start, values):
        return 1000.0 * values if name == "bogie1_acc" else values

    observer = Observer(_settings(record.channels, max_offset_mps2=1e9))
    closed = _feed(observer, record, edit=edit)
    counts = Counter()
    estimates = [estimate_observed(s, gains, params, observer.settings, counts) for s in closed]
    assert counts["bogie1_acc:implausible_level"] == len(closed)
    assert all(list(e.channels) == ["wheel1_acc"] for e in estimates)


def test_standstill_abandons_the_section_being_filled():
    observer = Observer(_settings(["wheel1_acc"]))
    for k in range(30):
        observer.on_speed(0.1 * k, 20.0)
    observer.on_speed(3.0, 0.0)
    assert observer.counts["sections_abandoned:standstill"] == 1


def test_samples_without_speed_do_not_accumulate():
    observer = Observer(_settings(["wheel1_acc"]))
    for k in range(100):  # 100 s of samples, no speed message
        observer.on_samples("wheel1_acc", float(k), FS, np.zeros(int(FS)))
    stream = observer._streams["wheel1_acc"]
    # kept: only the last speed timeout + channel timeout (3 s) a section could start in
    assert stream.values.size <= 4 * FS
    assert observer.counts["wheel1_acc:outside_sections"] >= 96 * FS


def test_the_observer_docstring_examples_run():
    import doctest

    import ridepsd.online.observer as module

    failed, attempted = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert attempted > 0 and failed == 0


def test_an_estimated_class_is_used_until_a_class_input_arrives():
    monitor = Monitor()
    monitor.on_speed(0.0, 30.0)
    assert monitor.on_estimated_class(1.0, 3).publish
    assert monitor.track_class == 3
    monitor.on_class(2.0, 5)
    assert monitor.on_estimated_class(3.0, 2).action == "ignored"
    assert monitor.track_class == 5


def test_sections_waiting_for_gains_that_never_come_stay_bounded(record, params):
    from ridepsd.errors import NotPreparedError
    from ridepsd.online.observer import MAX_WAITING, Observation

    def never_ready(speed_mps):
        raise NotPreparedError("the precompute failed")

    closed = _feed(Observer(_settings(record.channels)), record)
    observation = Observation(_settings(record.channels), never_ready, params)
    for _ in range(MAX_WAITING + 5):
        observation._wait(closed[:1])
    assert observation.estimate_pending() == []  # nothing estimated, nothing lost yet...
    assert len(observation.pending) == MAX_WAITING  # ...but only the newest kept
    assert observation.counts["sections_dropped_waiting"] == 5


def test_section_ends_under_constant_acceleration_are_where_the_distance_says():
    # v = v0 + a t between speed messages: the section ends at 200 k m are at
    # t = (sqrt(v0² + 2 a d) - v0) / a, independently of the message spacing
    v0, a = 20.0, 0.5
    observer = Observer(_settings(["wheel1_acc"]))
    closed = []
    for k in range(400):  # 40 s
        t = 0.1 * k
        closed += observer.on_speed(t, v0 + a * t)
        closed += observer.on_samples("wheel1_acc", t, FS, np.zeros(round(0.1 * FS)))
    assert len(closed) >= 5
    for section in closed:
        d = section.end_m
        assert section.end_s == pytest.approx((np.sqrt(v0**2 + 2 * a * d) - v0) / a, abs=1e-9)
