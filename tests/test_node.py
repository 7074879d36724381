"""The ROS 2 ride-monitor node, in process (no discovery traffic: see conftest.py)."""

import math
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, UInt8  # noqa: E402

from ridepsd.online.predictor import Predictor, PredictorConfig  # noqa: E402

SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)


@pytest.fixture(scope="module")
def predictor(params, tmp_path_factory):
    return Predictor(params, SMALL, cache_dir=tmp_path_factory.mktemp("cache")).prepare()


class Harness:
    """Node under test + a helper node on one executor, spun from the test thread.

    The node runs on simulated time that only :meth:`advance` moves, so its rate limit,
    staleness and diagnostics timer do not depend on how fast this machine is.
    """

    def __init__(self, predictor):
        from rosgraph_msgs.msg import Clock

        from ridepsd_ros.node import RideMonitorNode

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = RideMonitorNode(
            predictor=predictor,
            context=self.context,
            parameter_overrides=[Parameter("use_sim_time", value=True)],
        )
        self.helper = rclpy.create_node("helper", context=self.context)
        self.clock = self.helper.create_publisher(Clock, "/clock", 10)
        self.now_ns = 100 * 10**9
        self.sent_inputs = 0
        self.received = {"std": [], "psd": [], "diag": [], "wz": [], "unloading": []}
        self.helper.create_subscription(
            Float64, "/ride_monitor/comfort/sperling_wz", self.received["wz"].append, 10
        )
        self.helper.create_subscription(
            Float64MultiArray,
            "/ride_monitor/comfort/unloading_ratio_peak",
            self.received["unloading"].append,
            10,
        )
        self.helper.create_subscription(
            Float64MultiArray, "/ride_monitor/std", self.received["std"].append, 10
        )
        self.helper.create_subscription(
            Float64MultiArray, "/ride_monitor/psd/wheel1_force", self.received["psd"].append, 10
        )
        from diagnostic_msgs.msg import DiagnosticArray

        self.helper.create_subscription(
            DiagnosticArray, "/diagnostics", self.received["diag"].append, 10
        )
        self.speed = self.helper.create_publisher(Float64, "speed", 10)
        self.track_class = self.helper.create_publisher(UInt8, "track_class", 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.helper)
        self.spin_until(
            lambda: (
                self.speed.get_subscription_count() > 0
                and self.track_class.get_subscription_count() > 0
                and self.clock.get_subscription_count() > 0
            )
        )
        self.advance(0.0)

    def advance(self, seconds):
        """Move the simulated time on by ``seconds`` and wait until the node sees it."""
        from rosgraph_msgs.msg import Clock

        self.now_ns += round(seconds * 1e9)
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(self.now_ns, 10**9)
        self.clock.publish(message)
        assert self.spin_until(lambda: self.node.get_clock().now().nanoseconds >= self.now_ns)

    def spin_until(self, condition, timeout_s=60.0):
        """Spin until ``condition()``; the timeout is a deadline for something that must
        happen, generous for a busy machine."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def next_diagnostics(self):
        """Advance one period of the diagnostics timer; the status published then."""

        def stamped_now():
            return [
                d
                for d in self.received["diag"]
                if d.header.stamp.sec * 10**9 + d.header.stamp.nanosec >= self.now_ns
            ]

        self.settle()
        self.advance(1.0)
        assert self.spin_until(stamped_now)
        return stamped_now()[-1].status[0]

    def send_speed(self, value):
        self.speed.publish(Float64(data=value))
        self.sent_inputs += 1

    def send_class(self, value):
        self.track_class.publish(UInt8(data=value))
        self.sent_inputs += 1

    def settle(self):
        """Spin until every pending input is taken (nothing else is outstanding then)."""
        counts = self.node.session.monitor.counts
        sent = self.sent_inputs
        assert self.spin_until(lambda: counts["speed_messages"] + counts["class_messages"] >= sent)
        for _ in range(5):  # and let the outputs of the last one arrive
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        self.node.shutdown()
        self.executor.shutdown()
        self.node.destroy_node()
        self.helper.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def harness(predictor):
    h = Harness(predictor)
    yield h
    h.close()


def test_published_spectra_and_stds_equal_the_predictor_query(harness, predictor):
    harness.send_class(5)
    harness.send_speed(110 / 3.6)
    assert harness.spin_until(lambda: harness.received["std"] and harness.received["psd"])
    expected = predictor.query(110 / 3.6, 5)
    channels = harness.node.session.channels
    std = harness.received["std"][-1]
    assert std.layout.dim[0].label.endswith(",".join(channels))
    np.testing.assert_allclose(
        std.data, [expected.channels[c].period_std.mean for c in channels], rtol=1e-15
    )
    np.testing.assert_allclose(
        harness.received["psd"][-1].data, expected.psd("wheel1_force"), rtol=1e-15
    )


def test_comfort_and_unloading_topics_equal_the_predictor_indicators(harness, predictor):
    harness.send_class(4)
    harness.send_speed(105 / 3.6)
    assert harness.spin_until(lambda: harness.received["wz"] and harness.received["unloading"])
    expected = predictor.query(105 / 3.6, 4).indicators
    assert harness.received["wz"][-1].data == expected.sperling_wz
    peaks = harness.received["unloading"][-1]
    assert peaks.layout.dim[0].label.endswith(",".join(expected.unloading_peaks()))
    assert list(peaks.data) == list(expected.unloading_peaks().values())


def test_diagnostics_warn_when_the_sperling_index_passes_its_limit(harness, predictor):
    # the limit set 0.1 below the predicted Wz (the predictor's own answer for class 1 at
    # 110 km/h): above the limit, within its ERROR margin of 0.25
    wz = predictor.query(110 / 3.6, 1).indicators.sperling_wz
    harness.node.set_parameters([Parameter("limit_sperling_wz", value=wz - 0.1)])
    harness.send_class(1)
    harness.send_speed(110 / 3.6)
    assert harness.spin_until(lambda: harness.node.session.last_result is not None)
    assert harness.node.session.last_result.indicators.sperling_wz == wz
    status = harness.next_diagnostics()
    assert status.level == status.WARN
    assert any(kv.key == "comfort sperling_wz" for kv in status.values)


def test_a_late_joiner_receives_the_frequency_axis(harness, predictor):
    got = []
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    harness.helper.create_subscription(
        Float64MultiArray, "/ride_monitor/frequencies", got.append, latched
    )
    assert harness.spin_until(lambda: got)
    np.testing.assert_array_equal(got[0].data, predictor.frequencies_hz)
    assert got[0].layout.dim[0].label == "frequency_hz"


@pytest.mark.parametrize(
    ("speed", "counter"),
    [
        (math.nan, "rejected_speed_not_finite"),
        (math.inf, "rejected_speed_not_finite"),
        (-5.0, "rejected_speed_negative"),
        (1000.0, "rejected_speed_absurd"),
        (60.0, "rejected_outside_grid"),
    ],
)
def test_bad_speeds_publish_nothing_and_are_counted(harness, speed, counter):
    harness.send_class(6)
    harness.send_speed(speed)
    assert harness.spin_until(lambda: harness.node.session.monitor.counts[counter] == 1)
    harness.settle()
    # the monitor's own count decides (its inputs are all taken); what has reached the
    # helper by now is only the part of a publication that a busy machine delivered
    assert harness.node.session.monitor.counts["published"] == 0
    assert harness.received["std"] == []


def test_bad_class_is_counted_and_the_last_good_class_kept(harness):
    harness.send_class(6)
    harness.spin_until(lambda: harness.node.session.monitor.track_class == 6)
    harness.send_class(9)
    assert harness.spin_until(
        lambda: harness.node.session.monitor.counts["rejected_class_out_of_range"] == 1
    )
    assert harness.node.session.monitor.track_class == 6


def test_standstill_publishes_no_spectrum_and_says_so(harness):
    harness.send_class(6)
    harness.send_speed(0.0)

    assert "standstill" in harness.next_diagnostics().message
    assert harness.node.session.monitor.counts["published"] == 0
    assert harness.received["std"] == []


def test_diagnostics_go_stale_without_input(harness):
    from diagnostic_msgs.msg import DiagnosticStatus

    # nothing received yet: STALE
    assert harness.next_diagnostics().level == DiagnosticStatus.STALE
    # a class, then silence for longer than input_timeout_s (2 s): STALE again
    harness.send_class(6)
    assert harness.next_diagnostics().level != DiagnosticStatus.STALE
    harness.advance(1.5)
    assert harness.next_diagnostics().level == DiagnosticStatus.STALE


def test_invalid_parameters_are_refused_with_a_reason(harness):
    results = harness.node.set_parameters([Parameter("max_rate_hz", value=-1.0)])
    assert not results[0].successful
    results = harness.node.set_parameters([Parameter("speeds_kmh", value="10:20:5")])
    assert not results[0].successful  # read-only after start
    results = harness.node.set_parameters([Parameter("max_speed_mps", value=20.0)])
    assert not results[0].successful and "max_speed_mps" in results[0].reason
    assert harness.node.set_parameters([Parameter("speed_hysteresis_mps", value=1.0)])[0].successful
    assert harness.node.session.monitor.settings.speed_hysteresis_mps == 1.0


def test_nothing_is_published_before_a_class_arrives(harness):
    harness.send_speed(110 / 3.6)
    assert harness.spin_until(lambda: harness.node.session.monitor.speed_mps is not None)
    harness.settle()
    assert harness.node.session.monitor.counts["published"] == 0
    assert harness.received["std"] == []
    assert harness.node.session.last_decision.action == "waiting"


def test_updates_faster_than_the_rate_limit_are_held_and_counted(harness):
    harness.node.set_parameters([Parameter("max_rate_hz", value=2.0)])
    harness.send_class(6)
    harness.send_speed(105 / 3.6)
    assert harness.spin_until(lambda: len(harness.received["std"]) == 1)
    harness.send_speed(115 / 3.6)  # at the same (simulated) time as the last publication
    assert harness.spin_until(lambda: harness.node.session.monitor.counts["rate_limited"] >= 1)
    assert len(harness.received["std"]) == 1
    # the pending change goes out with the next input after the interval
    harness.advance(0.6)
    harness.send_class(6)
    assert harness.spin_until(lambda: len(harness.received["std"]) == 2)


def test_diagnostics_report_rejections_with_their_counts(harness):
    from diagnostic_msgs.msg import DiagnosticStatus

    harness.send_class(6)
    harness.send_speed(110 / 3.6)
    harness.send_speed(math.nan)

    status = harness.next_diagnostics()
    values = {kv.key: kv.value for kv in status.values}
    assert values["rejected_speed_not_finite"] == "1"
    assert "wheel1_force std t0/mean/min/max" in values
    # class 6 at 110 km/h: wheel-force std 0.34 of the static load, below the 0.5 default
    assert status.level == DiagnosticStatus.OK


def test_a_node_on_an_unwritable_cache_says_so_and_still_answers(params, tmp_path):
    (tmp_path / "file").write_text("not a folder")
    predictor = Predictor(params, SMALL, cache_dir=tmp_path / "file" / "cache")
    harness = Harness(predictor)  # the node checks its cache at start
    try:
        predictor.prepare()  # what the node's background precompute does
        harness.send_class(6)
        harness.send_speed(110 / 3.6)
        assert harness.spin_until(lambda: harness.received["std"])
        values = {kv.key: kv.value for kv in harness.next_diagnostics().values}
        assert "cannot be written" in values["cache"]
    finally:
        harness.close()


def test_the_node_answers_before_the_whole_grid_is_computed(params, tmp_path, monkeypatch):
    # 21 grid speeds; the four that 172 km/h needs are cached, and the node's background
    # precompute is held after its first of the 17 others (a gate, not a race: it could
    # otherwise finish first on a fast machine) until the answer has come
    from ridepsd.online.session import MonitorSession

    gate = threading.Event()
    progress = MonitorSession._on_progress

    def held(self, done, total):
        progress(self, done, total)
        gate.wait(timeout=600)

    monkeypatch.setattr(MonitorSession, "_on_progress", held)
    speeds = tuple(float(v) for v in range(100, 201, 5))
    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": speeds})

    def stop_after_four(done, total):
        if done == 4:
            raise KeyboardInterrupt

    first = Predictor(params, config, cache_dir=tmp_path)
    first.focus(172 / 3.6)
    with pytest.raises(KeyboardInterrupt):
        first.prepare(jobs=1, progress=stop_after_four)
    predictor = Predictor(params, config, cache_dir=tmp_path)
    harness = Harness(predictor)  # starts the precompute of the other 17
    try:
        ready_at_answer = []
        harness.helper.create_subscription(
            Float64MultiArray,
            "/ride_monitor/std",
            lambda message: ready_at_answer.append(predictor.ready),
            10,
        )
        harness.send_class(6)

        def answered():  # a speed stream: the same speed again until an answer comes
            harness.send_speed(172 / 3.6)
            harness.settle()
            return bool(ready_at_answer)

        assert harness.spin_until(answered)
        assert ready_at_answer[0] is False
        assert harness.node.session.progress[0] <= 1  # held after its first speed
    finally:
        gate.set()
        harness.close()
