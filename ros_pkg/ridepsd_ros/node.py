"""The ride-monitor node: speed and track class in, predicted PSDs and stds out.

Thin: parse message -> :class:`ridepsd.online.monitor.Monitor` decides -> the core
:class:`ridepsd.online.predictor.Predictor` answers -> build messages. Topics (relative names,
remappable):

- in: ``speed`` (std_msgs/Float64, m/s), ``track_class`` (std_msgs/UInt8, FRA 1..6;
  optional with measured channels), and per measured channel (``measured_channels``)
  ``measured/<channel>`` (sensor_msgs/Imu per sample or sensor_msgs/LaserScan batches,
  :mod:`ridepsd_ros.measured`)
- out: ``~/frequencies`` (Float64MultiArray, Hz, reliable + transient local),
  ``~/psd/<channel>`` (Float64MultiArray, one-sided per Hz at t = 0),
  ``~/std`` (Float64MultiArray, period-mean std per channel, labelled),
  ``~/std/<channel>`` (Float64), ``~/comfort/wb_rms`` (EN 12299 Wb-weighted rms of the
  body acceleration, m/s²), ``~/comfort/n_mv_vertical`` (vertical term of EN 12299's
  N_MV), ``~/comfort/sperling_wz`` (Float64 each), ``~/comfort/unloading_ratio_peak``
  (Float64MultiArray: expected peak dP/P0 per wheel over ``indicator_window_s``),
  ``/diagnostics`` (diagnostic_msgs/DiagnosticArray; WARN above a limit, ERROR above
  1.5 times it for the stds and the unloading ratio, above the limit + 0.25 for Wz).
- out per measured section (:func:`ridepsd_ros.measured.section_arrays`):
  ``~/measured/psd/<channel>``, ``~/measured/deviation/<channel>``, ``~/track_roughness``,
  ``~/vehicle_fault`` (Float64MultiArray, labelled), and a second diagnostics status
  "ridepsd: measured ride" (ERROR on a vehicle fault, WARN on a deviating band).

The predictor's missing grid speeds are computed in a background thread (which starts
worker processes); the node answers as soon as the speeds it needs are ready. Decisions
are made only when a message arrives (a rate-limited change goes out with the next
input), exactly as in offline bag analysis, which therefore reproduces the node's output.
"""

from __future__ import annotations

import difflib
import signal
import sys
import threading
from collections import Counter, deque
from dataclasses import dataclass

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, LaserScan
from std_msgs.msg import Float64, Float64MultiArray, UInt8

from ridepsd.errors import NotPreparedError, route_warnings
from ridepsd.estimation.diagnosis import learned_options
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD
from ridepsd.indicators.ride import COMFORT_TOPICS, IndicatorSettings
from ridepsd.model.channels import CHANNELS, PREDICTED_CHANNELS
from ridepsd.model.params import load_parameters, monitor_parameters, read_identification
from ridepsd.model.spectra import check_spectrum_family, spectrum_for_class
from ridepsd.online.monitor import Monitor, MonitorSettings
from ridepsd.online.observer import Observation
from ridepsd.online.predictor import DEFAULT_SPEEDS, Predictor, PredictorConfig, speed_grid_kmh
from ridepsd.online.workers import single_blas_thread

from . import messages
from .measured import (
    GRAVITY_MPS2,
    MeasuredInput,
    gain_source,
    observe,
    observer_settings,
    section_arrays,
)
from .topics import measured_input_topic, measured_output_topics

__all__ = ["Publication", "RideMonitorNode", "main"]

# deep enough for bursts: inputs queued while a query runs must not be lost
INPUT_DEPTH = 1000


@dataclass(frozen=True)
class Publication:
    """One update the node published: the node-clock time of the input that caused it
    (s; bag time under simulated time), what it was computed for, and its health level
    (the DiagnosticStatus level as a number: 0 OK, 1 WARN, 2 ERROR)."""

    time_s: float
    speed_mps: float
    track_class: int
    level: int


_READ_ONLY = {
    "params_file": (
        "",
        "vehicle/track parameter file (TOML; one from 'ridepsd identify' brings its "
        "discrepancy and fault reference); empty: the paper's with a damped rail",
    ),
    "speeds_kmh": (DEFAULT_SPEEDS, "speed grid in km/h: 'start:stop:step' pieces or speeds"),
    "solver": ("harmonic", "moving-vehicle solver: 'harmonic' or 'period' (the paper's)"),
    "spectrum": ("fra", "'fra' (class + short wave), 'fra_only', or a spectrum name"),
    "cache_dir": ("", "predictor cache folder; empty: the user's cache dir"),
    "channels": ("", "comma-separated channels to publish; empty: all"),
    "measured_channels": (
        "",
        "comma-separated measured accelerometer channels (body_acc, bogie1_acc, wheel1_acc, "
        "...); each has measured.<channel>.* parameters; empty: prediction only",
    ),
    "reference_spectrum": ("fra4", "the spectrum measured roughness is relative to"),
}
_READ_ONLY_NUMBERS = {
    # name: (default, description, low, high)
    "f_min_hz": (0.5, "bottom of the frequency band, Hz", 0.01, 100.0),
    "f_max_hz": (2000.0, "top of the frequency band, Hz", 10.0, 10000.0),
    "indicator_window_s": (60.0, "window of the expected wheel-unloading peak, s", 1.0, 86400.0),
    "section_length_m": (200.0, "track length of a measured section, m", 10.0, 100000.0),
}

# per measured channel c: measured.<c>.<name> (read only)
_KINDS = {"imu": Imu, "batch": LaserScan}


def _measured_defaults(channel: str) -> dict:
    """name: (default, description) of one measured channel's parameters."""
    imu = channel.startswith("body")
    return {
        "topic": (measured_input_topic(channel), "input topic"),
        "kind": (
            "imu" if imu else "batch",
            "'imu' (sensor_msgs/Imu per sample, gravity included) or 'batch' "
            "(sensor_msgs/LaserScan as a batch of samples, README)",
        ),
        "frame_id": (channel, "the sensor's frame: messages from another are refused"),
        "sample_rate_hz": (256.0 if imu else 2048.0, "sample rate, Hz"),
        "full_scale_mps2": (0.0, "sensor range, m/s^2; 0: saturation found from runs"),
        "noise_psd": (DEFAULT_NOISE_PSD.get(channel, 0.0), "sensor noise floor, (m/s^2)^2/Hz"),
        "gravity_mps2": (GRAVITY_MPS2, "subtracted from imu samples, m/s^2"),
        "position_m": (
            0.0,
            "car body only: the sensor's position ahead of the body centre, m (off the "
            "centre: body_front_acc and body_rear_acc must be among 'channels')",
        ),
    }


_DYNAMIC = {
    # name: (default, description, low, high)
    "speed_hysteresis_mps": (0.5, "republish when the speed moved more than this, m/s", 0.0, 20.0),
    "max_rate_hz": (10.0, "at most this many publications per second", 0.01, 1000.0),
    "input_timeout_s": (2.0, "diagnostics go STALE after this long without input, s", 0.01, 600.0),
    "standstill_mps": (0.5, "below this speed the train stands still, m/s", 0.0, 10.0),
    "max_speed_mps": (150.0, "faster than this is a sensor fault, m/s", 1.0, 300.0),
    "limit_body_acc_mps2": (0.5, "WARN above this body-acceleration std, m/s^2", 0.001, 100.0),
    "limit_wheel_force_ratio": (0.5, "WARN above this wheel-force std / static load", 0.001, 10.0),
    "limit_sperling_wz": (2.75, "WARN above this Sperling index (GB 5599: good)", 0.5, 6.0),
    "limit_unloading_ratio": (0.6, "WARN above this expected peak dP/P0 (GB/T 5599)", 0.01, 2.0),
    "diagnostics_rate_hz": (1.0, "diagnostics publication rate, Hz", 0.1, 100.0),
}


class RideMonitorNode(Node):
    """See the module docstring. ``predictor`` may be passed in (tests); else built from
    the parameters."""

    def __init__(self, predictor: Predictor | None = None, **kwargs):
        super().__init__("ride_monitor", **kwargs)
        for name, (default, text) in _READ_ONLY.items():
            self.declare_parameter(
                name, default, ParameterDescriptor(description=text, read_only=True)
            )
        self.declare_parameter(
            "precompute_jobs",
            2,
            ParameterDescriptor(
                description="processes for precomputing missing speeds",
                read_only=True,
                integer_range=[IntegerRange(from_value=1, to_value=64, step=1)],
            ),
        )
        for name, (default, text, low, high) in _READ_ONLY_NUMBERS.items():
            self.declare_parameter(
                name,
                default,
                ParameterDescriptor(
                    description=text,
                    read_only=True,
                    floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
                ),
            )
        self.declare_parameter(
            "n_frequencies",
            1200,
            ParameterDescriptor(
                description="log-spaced frequencies of the output grid",
                read_only=True,
                integer_range=[IntegerRange(from_value=10, to_value=20000, step=1)],
            ),
        )
        for name, (default, text, low, high) in _DYNAMIC.items():
            self.declare_parameter(
                name,
                default,
                ParameterDescriptor(
                    description=text,
                    floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
                ),
            )
        self.measured_inputs = self._declare_measured()
        self._refuse_unknown_parameters()
        self._lock = threading.Lock()
        self.predictor = predictor or self._build_predictor()
        self.predictor.check_cache()  # a read-only or full cache is reported, not fatal
        self.channels = tuple(self.predictor.config.channels)
        self.params = self.predictor.params
        self.monitor = Monitor(self._settings({}))
        self._spectrum = self.get_parameter("spectrum").value
        check_spectrum_family(self._spectrum)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.frequency_pub = self._output(Float64MultiArray, "~/frequencies", latched)
        self.psd_pubs = {
            c: self._output(Float64MultiArray, f"~/psd/{c}", 10) for c in self.channels
        }
        self.std_pub = self._output(Float64MultiArray, "~/std", 10)
        self.std_pubs = {c: self._output(Float64, f"~/std/{c}", 10) for c in self.channels}
        self.comfort_pubs = {
            name: self._output(Float64, f"~/comfort/{name}", 10) for name in COMFORT_TOPICS
        }
        self.unloading_pub = self._output(Float64MultiArray, "~/comfort/unloading_ratio_peak", 10)
        self.diagnostics_pub = self._output(DiagnosticArray, "/diagnostics", 10)
        self.observation = self._build_observation()
        self.measured_pubs = {
            topic: self._output(Float64MultiArray, topic, 10)
            for topic in measured_output_topics(self.measured_inputs, self.get_name())
        }
        self.measured_taken: Counter = Counter()  # measured messages handled, per channel
        self.last_estimate = None
        # the latest published section estimates (bounded), for in-process listeners
        self.recent_estimates: deque = deque(maxlen=64)
        for spec in self.measured_inputs.values():
            reliable = QoSProfile(
                depth=max(INPUT_DEPTH, int(2 * spec.sample_rate_hz)),  # >= 2 s of samples
                reliability=ReliabilityPolicy.RELIABLE,
            )
            self.create_subscription(
                _KINDS[spec.kind],
                spec.topic,
                lambda message, spec=spec: self._on_measured(spec, message),
                reliable,
            )
        self.create_subscription(Float64, "speed", self._on_speed, INPUT_DEPTH)
        self.create_subscription(UInt8, "track_class", self._on_class, INPUT_DEPTH)
        self.sent: Counter = Counter()  # messages published per topic (diagnostics excluded)
        self._publish(
            self.frequency_pub, messages.frequencies_message(self.predictor.frequencies_hz)
        )

        self.last_result = None
        self.last_decision = None
        self.last_publication: Publication | None = None  # one, so memory stays flat
        self.progress = (0, 0)
        self._stop = threading.Event()
        self._worker = threading.Thread(
            target=self._prepare, name="ridepsd-precompute", daemon=True
        )
        self._worker.start()
        self._diagnostics_timer = self.create_timer(
            1.0 / self.get_parameter("diagnostics_rate_hz").value, self._publish_diagnostics
        )

    # ---- set-up -------------------------------------------------------------------
    def _output(self, msg_type, topic: str, qos):
        """An output publisher without rclpy's default QoS-event handlers: each adds a
        waitable that every spin rebuilds, and with the node's ~40 outputs they doubled
        its CPU per input message (scripts/bench_observer.py). A subscriber with an
        incompatible QoS is still told so by its own side's handler."""
        return self.create_publisher(
            msg_type,
            topic,
            qos,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False),
        )

    def _refuse_unknown_parameters(self) -> None:
        """A parameter given on the command line or in a params file that this node does
        not declare is a typo (``speed_grid_kmh`` for ``speeds_kmh``): rclpy would ignore
        it silently, so refuse it, naming the closest declared one."""
        declared = set(self._parameters)
        # rclpy keeps the overrides it was started with here (there is no public accessor)
        unknown = sorted(set(self._parameter_overrides) - declared)
        if not unknown:
            return
        named = []
        for name in unknown:
            close = difflib.get_close_matches(name, declared, n=1)
            named.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ValueError(
            f"unknown parameter {', '.join(named)}; this node declares: "
            f"{', '.join(sorted(declared))}"
        )

    def _declare_measured(self) -> dict[str, MeasuredInput]:
        """Declare every measured channel's parameters; channel -> MeasuredInput."""
        text = self.get_parameter("measured_channels").value
        names = [c.strip() for c in text.split(",") if c.strip()]
        inputs = {}
        for name in names:
            values = {}
            for key, (default, description) in _measured_defaults(name).items():
                parameter = self.declare_parameter(
                    f"measured.{name}.{key}",
                    default,
                    ParameterDescriptor(description=description, read_only=True),
                )
                values[key] = parameter.value
            inputs[name] = MeasuredInput(
                channel=name,
                topic=values["topic"],
                kind=values["kind"],
                frame_id=values["frame_id"],
                sample_rate_hz=float(values["sample_rate_hz"]),
                full_scale_mps2=float(values["full_scale_mps2"]) or None,
                noise_psd=float(values["noise_psd"]),
                gravity_mps2=float(values["gravity_mps2"]),
                position_m=float(values["position_m"]),
            )
        return inputs

    def _build_observation(self) -> Observation | None:
        """The measured side (None without measured channels): the predictor's gains."""
        if not self.measured_inputs:
            return None
        gains = gain_source(self.predictor, self.measured_inputs)  # ValueError: refused
        path = self.get_parameter("params_file").value
        estimator = learned_options(
            read_identification(path) if path else None,
            EstimatorOptions(spectrum=self.get_parameter("reference_spectrum").value),
        )
        settings = observer_settings(
            self.measured_inputs,
            sections=SectionOptions(section_length_m=self.get_parameter("section_length_m").value),
            estimator=estimator,
        )
        return Observation(settings, gains, self.params)

    def _build_predictor(self) -> Predictor:
        path = self.get_parameter("params_file").value
        params = load_parameters(path) if path else monitor_parameters()
        channels = self.get_parameter("channels").value
        config = PredictorConfig(
            speeds_kmh=speed_grid_kmh(self.get_parameter("speeds_kmh").value),
            solver=self.get_parameter("solver").value,
            f_min_hz=self.get_parameter("f_min_hz").value,
            f_max_hz=self.get_parameter("f_max_hz").value,
            n_log=self.get_parameter("n_frequencies").value,
            channels=(
                tuple(c.strip() for c in channels.split(",")) if channels else PREDICTED_CHANNELS
            ),
        )
        cache = self.get_parameter("cache_dir").value or None
        return Predictor(
            params,
            config,
            cache_dir=cache,
            indicator_settings=IndicatorSettings(
                window_s=self.get_parameter("indicator_window_s").value
            ),
        )

    def _prepare(self) -> None:
        jobs = self.get_parameter("precompute_jobs").value
        try:
            missing = len(self.predictor.missing_speeds_kmh())
            self.progress = (0, missing)
            if missing:
                self.get_logger().info(f"precomputing {missing} grid speeds on {jobs} processes")
            self.predictor.prepare(jobs=jobs, progress=self._on_progress)
            self.get_logger().info(
                f"ready: {len(self.predictor.speeds_mps)} grid speeds in "
                f"{self.predictor.cache.directory}"
            )
        except KeyboardInterrupt:
            pass  # shutting down
        except Exception as error:  # reported in diagnostics; the node keeps running
            self.get_logger().error(f"precompute failed: {error}")
            self.progress = (-1, self.progress[1])

    def _on_progress(self, done: int, total: int) -> None:
        self.progress = (done, total)
        if self._stop.is_set():
            raise KeyboardInterrupt  # leave the precompute loop at shutdown

    def _settings(self, changes: dict) -> MonitorSettings:
        value = lambda name: changes.get(name, self.get_parameter(name).value)  # noqa: E731
        return MonitorSettings(
            speed_hysteresis_mps=value("speed_hysteresis_mps"),
            max_rate_hz=value("max_rate_hz"),
            input_timeout_s=value("input_timeout_s"),
            standstill_mps=value("standstill_mps"),
            max_speed_mps=value("max_speed_mps"),
            grid_mps=(float(self.predictor.speeds_mps[0]), float(self.predictor.speeds_mps[-1])),
        )

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate a change (nothing is applied here: :meth:`_after_set_parameters`)."""
        changes = {p.name: p.value for p in parameters if p.name in _DYNAMIC}
        try:
            settings = self._settings(changes)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if changes.get("standstill_mps", 0.0) > settings.grid_mps[0]:
            return SetParametersResult(
                successful=False,
                reason=f"standstill_mps must stay below the grid's lowest speed "
                f"{settings.grid_mps[0]:.4g} m/s",
            )
        if settings.max_speed_mps < settings.grid_mps[1]:
            return SetParametersResult(
                successful=False,
                reason=f"max_speed_mps must not be below the grid's highest speed "
                f"{settings.grid_mps[1]:.4g} m/s",
            )
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters) -> None:
        """Apply an accepted change to the decision logic."""
        if any(p.name in _DYNAMIC for p in parameters):
            settings = self._settings({})
            with self._lock:
                self.monitor.settings = settings

    # ---- inputs ---------------------------------------------------------------------
    @property
    def inputs_handled(self) -> int:
        """Speed and class messages taken so far (rejected ones included)."""
        counts = self.monitor.counts
        return counts["speed_messages"] + counts["class_messages"]

    def _publish(self, publisher, message) -> None:
        publisher.publish(message)
        self.sent[publisher.topic_name] += 1

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_speed(self, message: Float64) -> None:
        self.predictor.focus(message.data)  # a running precompute serves this speed next
        with self._lock:
            now = self._now_s()
            self._act(now, self.monitor.on_speed(now, message.data))
            if self.observation is not None:
                self._observed(now, self.observation.on_speed(now, message.data))

    def _on_measured(self, spec: MeasuredInput, message) -> None:
        with self._lock:
            self.measured_taken[spec.channel] += 1
            estimates = observe(self.observation, spec, message, self._log_rejected)
            self._observed(self._now_s(), estimates)

    def _log_rejected(self, error) -> None:
        self.get_logger().warning(str(error), throttle_duration_sec=5.0)

    def _observed(self, now: float, estimates) -> None:
        """Publish each section estimated now; its class is the predictions' class while
        no class input is present."""
        for estimate in estimates:
            self.last_estimate = estimate
            self.recent_estimates.append(estimate)
            for topic, (dims, values) in section_arrays(estimate, self.get_name()).items():
                self._publish(self.measured_pubs[topic], messages.table_message(dims, values))
            self._act(
                now, self.monitor.on_estimated_class(now, estimate.roughness.most_probable_class)
            )

    def _on_class(self, message: UInt8) -> None:
        with self._lock:
            now = self._now_s()
            self._act(now, self.monitor.on_class(now, int(message.data)))

    def _act(self, now: float, decision) -> None:
        self.last_decision = decision
        if decision.action == "reject":
            self.get_logger().warning(decision.reason, throttle_duration_sec=5.0)
            return
        if not decision.publish:
            return
        spectrum = spectrum_for_class(self._spectrum, decision.track_class)
        try:
            result = self.predictor.query(decision.speed_mps, spectrum)
        except NotPreparedError as error:  # needed speeds still being computed
            self.monitor.published = None  # publish as soon as they are ready
            self.monitor.counts["not_ready"] += 1
            self.get_logger().info(str(error), throttle_duration_sec=5.0)
            return
        self.last_result = result
        self.last_publication = Publication(
            now,
            decision.speed_mps,
            decision.track_class,
            ord(self._level(result)[0]),  # DiagnosticStatus levels are one byte
        )
        for channel in self.channels:
            self._publish(self.psd_pubs[channel], messages.psd_message(result, channel))
        self._publish(self.std_pub, messages.std_message(result, self.channels))
        for channel, message in messages.std_messages(result, self.channels).items():
            self._publish(self.std_pubs[channel], message)
        for name, message in messages.comfort_messages(result).items():
            self._publish(self.comfort_pubs[name], message)
        if result.indicators.wheels:
            self._publish(self.unloading_pub, messages.unloading_message(result))

    # ---- health -----------------------------------------------------------------------
    def _level(self, result) -> tuple[int, str]:
        body_limit = self.get_parameter("limit_body_acc_mps2").value
        ratio_limit = self.get_parameter("limit_wheel_force_ratio").value
        body = result.channels["body_acc"].period_std.max if "body_acc" in result.channels else 0.0
        forces = [
            result.channels[c].period_std.max / self.params.static_wheel_load_n
            for c in result.channels
            if CHANNELS[c].kind == "contact_force"
        ]
        ratio = max(forces, default=0.0)
        wz_limit = self.get_parameter("limit_sperling_wz").value
        unloading_limit = self.get_parameter("limit_unloading_ratio").value
        wz = result.indicators.sperling_wz or 0.0
        unloading = max(result.indicators.unloading_peaks().values(), default=0.0)
        if (
            body > 1.5 * body_limit
            or ratio > 1.5 * ratio_limit
            or wz > wz_limit + 0.25
            or unloading > 1.5 * unloading_limit
        ):
            return DiagnosticStatus.ERROR, "predicted vibration far above the limits"
        if body > body_limit or ratio > ratio_limit or wz > wz_limit or unloading > unloading_limit:
            return DiagnosticStatus.WARN, "predicted vibration above the limits"
        return DiagnosticStatus.OK, "predicted vibration within the limits"

    def _publish_diagnostics(self) -> None:
        with self._lock:
            now = self._now_s()
            done, total = self.progress
            values = {
                "speed_mps": self.monitor.speed_mps,
                "track_class": self.monitor.track_class,
                "spectrum": self._spectrum,
                "precompute": "failed" if done < 0 else f"{done}/{total} speeds",
                "cache": self.predictor.cache_problem or "ok",
                "last_decision": getattr(self.last_decision, "action", "none"),
                **{k: v for k, v in sorted(self.monitor.counts.items())},
            }
            if self.monitor.stale(now):
                level, text = DiagnosticStatus.STALE, "no input within the timeout"
            elif self.last_decision is not None and self.last_decision.action == "standstill":
                level, text = DiagnosticStatus.OK, "standstill: no spectrum is published"
            elif self.last_result is None:
                level, text = DiagnosticStatus.OK, "waiting for inputs or precomputation"
            else:
                level, text = self._level(self.last_result)
                values.update(
                    {
                        f"comfort {k}": f"{v:.4g}"
                        for k, v in self.last_result.indicators.comfort_values().items()
                    }
                )
                values.update(
                    {
                        f"{k} expected peak dP/P0": f"{v:.4g}"
                        for k, v in self.last_result.indicators.unloading_peaks().items()
                    }
                )
                for name, c in self.last_result.channels.items():
                    values[f"{name} std t0/mean/min/max"] = (
                        f"{c.std:.6g}/{c.period_std.mean:.6g}/"
                        f"{c.period_std.min:.6g}/{c.period_std.max:.6g} {c.unit}"
                    )
            array = DiagnosticArray()
            array.header.stamp = self.get_clock().now().to_msg()
            array.status = [messages.status(level, "ridepsd: ride prediction", text, values)]
            if self.observation is not None:
                array.status.append(self._measured_status())
        self.diagnostics_pub.publish(array)

    def _measured_status(self):
        """The measured side: ERROR on a vehicle fault, WARN on a band beyond its
        false-alarm threshold, OK otherwise; the last section's figures as key/values."""
        estimate = self.last_estimate
        counts = self.observation.counts
        values = {
            "class used by the predictions": (
                "track_class input" if self.monitor.class_from_input else "estimated"
            ),
            "sections waiting for grid speeds": len(self.observation.pending),
            **{k: v for k, v in sorted(counts.items()) if v and not k.endswith(":batches")},
        }
        if estimate is None:
            return messages.status(
                DiagnosticStatus.OK, "ridepsd: measured ride", "no section completed yet", values
            )
        r, s = estimate.roughness, estimate.section
        low, high = r.intervals[0.95]
        values.update(
            {
                "section": (
                    f"{s.index} ({s.start_m:.0f}-{s.end_m:.0f} m, {3.6 * s.speed_mps:.1f} km/h)"
                ),
                "A_v cm2 rad/m (95 %)": f"{r.a_v:.4g} [{low:.4g}, {high:.4g}]",
                "track vs reference": f"{r.db:+.2f} dB, {r.track}",
                "most probable class": r.most_probable_class,
                **{f"P(class {c})": f"{p:.3f}" for c, p in r.class_probabilities.items()},
                "vehicle fault p": f"{estimate.fault_p_value:.3g}",
                "channels set aside": ",".join(estimate.excluded_channels) or "none",
                "element diagnosis": (
                    estimate.diagnosis.text() if estimate.diagnosis is not None else "no reference"
                ),
            }
        )
        deviating = sum(b.deviates for fit in estimate.channels.values() for b in fit.bands)
        values["deviating bands"] = deviating
        rate = self.observation.settings.estimator.band_false_alarm
        # a channel whose spectrum's shape misfits at the stated false-alarm rate (single
        # bands deviate at that rate each: with ~90 bands one per section is expected)
        misfits = [n for n, fit in estimate.channels.items() if fit.p_value < rate]
        values.update({f"{n} fit p": f"{fit.p_value:.3g}" for n, fit in estimate.channels.items()})
        if estimate.fault and estimate.diagnosis is not None and estimate.diagnosis.element:
            level, text = DiagnosticStatus.ERROR, f"vehicle fault: {estimate.diagnosis.text()}"
        elif estimate.fault:
            level, text = DiagnosticStatus.ERROR, "the vehicle does not behave like the model"
        elif misfits:
            level = DiagnosticStatus.WARN
            text = f"measured spectrum of {', '.join(misfits)} deviates (p < {rate:g})"
        else:
            level, text = DiagnosticStatus.OK, "measured ride as predicted"
        return messages.status(level, "ridepsd: measured ride", text, values)

    def shutdown(self) -> None:
        """Stop background work: the precompute's worker processes end now."""
        self._stop.set()
        self.predictor.cancel()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd-node`` and ``python -m ridepsd_ros`` (takes --ros-args)."""
    args = list(sys.argv[1:] if argv is None else argv[1:])
    own = args[: args.index("--ros-args")] if "--ros-args" in args else args
    if "-h" in own or "--help" in own:
        print(__doc__.split("\n\n")[0])
        print(
            "\nusage: ridepsd-node [--ros-args --params-file FILE -p NAME:=VALUE -r FROM:=TO]"
            "\n(parameters and topics: ros_pkg/ride_monitor.params.yaml and the README)"
        )
        return 0
    single_blas_thread()  # small products: BLAS helper threads would only spin
    rclpy.init(args=argv if argv is not None else sys.argv)
    logger = rclpy.logging.get_logger("ride_monitor")
    route_warnings(logger.warning)  # the core's warnings (cache, undamped rail) in the log
    # SIGTERM (service managers) ends the node like SIGINT: clean shutdown, exit 0
    signal.signal(signal.SIGTERM, lambda signum, frame: rclpy.try_shutdown())
    node = None
    try:
        node = RideMonitorNode()
        path = node.get_parameter("params_file").value
        node.get_logger().info(
            f"started: parameters {path or 'monitor defaults'}"
            + (" (an identified vehicle)" if path and read_identification(path) else "")
            + f", measured channels {','.join(node.measured_inputs) or 'none'}"
        )
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:  # refused before any work starts
        print(f"ridepsd-node: error: {error}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.get_logger().info("shutting down")
            node.shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
