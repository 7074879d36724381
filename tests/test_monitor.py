"""The decision logic shared by the node and bag analysis."""

import math

import pytest

from ridepsd.online.monitor import Monitor, MonitorSettings


def _running(speed=30.0, track_class=6):
    monitor = Monitor(MonitorSettings(speed_hysteresis_mps=0.5, max_rate_hz=10.0))
    monitor.on_class(0.0, track_class)
    assert monitor.on_speed(0.0, speed).publish
    return monitor


def test_nothing_is_published_before_both_inputs_arrived():
    monitor = Monitor()
    assert monitor.on_speed(0.0, 30.0).action == "waiting"
    assert monitor.on_class(0.1, 6).publish


@pytest.mark.parametrize(
    ("value", "reason"),
    [
        (math.nan, "speed_not_finite"),
        (math.inf, "speed_not_finite"),
        (-math.inf, "speed_not_finite"),
        (-3.0, "speed_negative"),
        (900.0, "speed_absurd"),
        ("fast", "speed_not_finite"),
    ],
)
def test_bad_speeds_are_rejected_counted_and_change_nothing(value, reason):
    monitor = _running()
    decision = monitor.on_speed(1.0, value)
    assert decision.action == "reject"
    assert monitor.counts[f"rejected_{reason}"] == 1
    assert monitor.speed_mps == 30.0  # the last good state is kept


@pytest.mark.parametrize("value", [0, 7, 255, -1, 2.5, True])
def test_bad_classes_are_rejected(value):
    monitor = _running()
    assert monitor.on_class(1.0, value).action == "reject"
    assert monitor.counts["rejected_class_out_of_range"] == 1
    assert monitor.track_class == 6


def test_small_speed_changes_within_the_hysteresis_are_not_republished():
    monitor = _running(speed=30.0)
    assert monitor.on_speed(1.0, 30.4).action == "unchanged"
    assert monitor.on_speed(2.0, 30.6).publish  # 0.6 m/s from the last publication


def test_a_class_change_republishes_at_once():
    monitor = _running()
    assert monitor.on_class(1.0, 4).publish


def test_publication_rate_is_limited_and_the_pending_change_follows():
    monitor = _running(speed=30.0)
    assert monitor.on_speed(0.05, 35.0).action == "rate_limited"
    assert monitor.counts["rate_limited"] == 1
    assert monitor.poll(0.08).action == "rate_limited"
    decision = monitor.poll(0.11)  # 1 / 10 Hz after the last publication
    assert decision.publish and decision.speed_mps == 35.0


def test_standstill_publishes_no_spectrum_and_moving_off_republishes():
    monitor = _running()
    assert monitor.on_speed(1.0, 0.2).action == "standstill"
    assert monitor.on_speed(2.0, 0.0).action == "standstill"
    assert monitor.on_speed(3.0, 30.0).publish


def test_speeds_beyond_the_grid_are_reported_and_counted():
    monitor = _running()
    decision = monitor.on_speed(1.0, 120.0)  # 432 km/h, below the absurd limit
    assert decision.action == "outside_grid" and "outside the predictor grid" in decision.reason
    assert monitor.counts["rejected_outside_grid"] == 1


def test_inputs_go_stale_after_the_timeout():
    monitor = _running()
    assert not monitor.stale(1.9)
    assert monitor.stale(2.1)
    monitor.on_speed(2.2, 30.0)
    assert not monitor.stale(2.3)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="max_rate_hz"):
        MonitorSettings(max_rate_hz=0.0)
