"""Health as small status functions of the session, without rclpy: the level of a
prediction against each limit, and the states around it."""

import dataclasses

import pytest

from ridepsd.indicators.limits import ERROR_FACTOR, WZ_ERROR_MARGIN, Limits
from ridepsd.online.config import MonitorConfig
from ridepsd.online.health import MEASURED, PREDICTION, Level, prediction_level
from ridepsd.online.session import MonitorSession

# limits far above anything a prediction reaches: only the one under test can trip
HIGH = Limits(body_acc_mps2=1e3, wheel_force_ratio=1e3, sperling_wz=1e3, unloading_ratio=1e3)


@pytest.fixture(scope="module")
def result(wide_predictor):
    return wide_predictor.query(100 / 3.6, 4)


def _level(result, load, **limit):
    return prediction_level(result, dataclasses.replace(HIGH, **limit), load)[0]


def test_the_body_std_is_judged_by_its_period_maximum(result, wide_predictor):
    load = wide_predictor.params.static_wheel_load_n
    body = result.channels["body_acc"].period_std.max
    assert _level(result, load, body_acc_mps2=1.01 * body) == Level.OK
    assert _level(result, load, body_acc_mps2=0.99 * body) == Level.WARN
    assert _level(result, load, body_acc_mps2=0.99 * body / ERROR_FACTOR) == Level.ERROR


def test_the_wheel_force_is_judged_over_the_static_load(result, wide_predictor):
    load = wide_predictor.params.static_wheel_load_n
    forces = [c for n, c in result.channels.items() if n.endswith("_force")]
    ratio = max(c.period_std.max for c in forces) / load
    assert _level(result, load, wheel_force_ratio=1.01 * ratio) == Level.OK
    assert _level(result, load, wheel_force_ratio=0.99 * ratio) == Level.WARN
    assert _level(result, load, wheel_force_ratio=0.99 * ratio / ERROR_FACTOR) == Level.ERROR


def test_sperling_errs_a_margin_above_its_limit_not_a_factor(result, wide_predictor):
    load = wide_predictor.params.static_wheel_load_n
    wz = result.indicators.sperling_wz
    assert _level(result, load, sperling_wz=wz + 0.01) == Level.OK
    assert _level(result, load, sperling_wz=wz - WZ_ERROR_MARGIN + 0.01) == Level.WARN
    assert _level(result, load, sperling_wz=wz - WZ_ERROR_MARGIN - 0.01) == Level.ERROR


def test_the_unloading_peak_is_judged_by_its_largest_wheel(result, wide_predictor):
    load = wide_predictor.params.static_wheel_load_n
    peak = max(result.indicators.unloading_peaks().values())
    assert _level(result, load, unloading_ratio=1.01 * peak) == Level.OK
    assert _level(result, load, unloading_ratio=0.99 * peak) == Level.WARN
    assert _level(result, load, unloading_ratio=0.99 * peak / ERROR_FACTOR) == Level.ERROR


def _session(wide_predictor, **values):
    return MonitorSession(MonitorConfig.from_values(values), wide_predictor)


def test_before_any_input_the_prediction_is_stale(wide_predictor):
    (status,) = _session(wide_predictor).statuses(0.0)
    assert (status.name, status.level) == (PREDICTION, Level.STALE)


def test_the_precompute_state_reads_not_started_then_done(wide_predictor):
    # the test predictor's grid is already computed: prepare finds nothing missing, and
    # the diagnostics say so instead of "0/0 speeds"
    session = _session(wide_predictor)
    assert session.statuses(0.0)[0].values["precompute"] == "not started"
    session.prepare(jobs=1)
    assert session.statuses(0.0)[0].values["precompute"] == "done (all cached)"


def test_waiting_for_a_class_is_ok_and_says_so(wide_predictor):
    session = _session(wide_predictor)
    session.on_speed(0.0, 30.0)
    (status,) = session.statuses(0.5)
    assert status.level == Level.OK and "waiting" in status.message


def test_a_standstill_publishes_nothing_and_is_ok(wide_predictor):
    session = _session(wide_predictor)
    session.on_class(0.0, 6)
    assert session.on_speed(0.1, 0.1) == []
    (status,) = session.statuses(0.5)
    assert status.level == Level.OK and "standstill" in status.message


def test_a_published_prediction_carries_its_level_and_figures(wide_predictor):
    session = _session(wide_predictor, limit_body_acc_mps2=0.001)
    session.on_class(0.0, 6)
    assert session.on_speed(0.1, 30.0)
    assert session.last_publication.level == Level.ERROR  # 0.001 m/s² is far exceeded
    (status,) = session.statuses(0.5)
    assert status.level == Level.ERROR
    assert "body_acc std t0/mean/min/max" in status.values


def test_no_input_within_the_timeout_goes_stale(wide_predictor):
    session = _session(wide_predictor, input_timeout_s=2.0)
    session.on_class(0.0, 6)
    session.on_speed(0.1, 30.0)
    assert session.statuses(2.0)[0].level != Level.STALE
    assert session.statuses(2.2)[0].level == Level.STALE


def test_a_runtime_limit_change_moves_the_level(wide_predictor):
    session = _session(wide_predictor)
    session.on_class(0.0, 6)
    session.on_speed(0.1, 30.0)
    assert session.statuses(0.2)[0].level == Level.OK
    assert session.check_changes({"limit_body_acc_mps2": 0.001}) is None
    session.apply_changes({"limit_body_acc_mps2": 0.001})
    assert session.statuses(0.2)[0].level == Level.ERROR


def test_a_change_that_contradicts_the_grid_is_refused_with_its_reason(wide_predictor):
    session = _session(wide_predictor)
    assert "lowest speed" in session.check_changes({"standstill_mps": 9.0})
    assert "highest speed" in session.check_changes({"max_speed_mps": 50.0})


def test_the_measured_side_is_ok_before_its_first_section(wide_predictor):
    session = _session(wide_predictor, measured_channels="body_acc")
    statuses = session.statuses(0.0)
    assert [s.name for s in statuses] == [PREDICTION, MEASURED]
    assert statuses[1].level == Level.OK and "no section" in statuses[1].message


@pytest.mark.parametrize("name", ["config", "session"])
def test_the_session_and_config_docstring_examples_run(name):
    import doctest
    import importlib

    module = importlib.import_module(f"ridepsd.online.{name}")
    failed, attempted = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert attempted > 0 and failed == 0
