"""Measured accelerometer inputs and the per-section outputs, without ROS imports.

Used alike by the node (rclpy messages) and by offline bag analysis (rosbags messages):
both kinds have the same field names, so the conversion is written once.

**Inputs** (vertical acceleration, m/s²), per channel one topic of one kind:

- ``imu``: ``sensor_msgs/msg/Imu``, one sample per message, ``linear_acceleration.z``
  at ``header.stamp``. As IMU drivers report it (REP 145) the value includes gravity:
  ``gravity_mps2`` (default 9.80665) is subtracted. A unit error (g instead of m/s²) or a
  driver that already removed gravity then leaves a mean offset of about 9 m/s², and the
  core drops the channel from the section (``<channel>:offset``).
- ``batch``: ``sensor_msgs/msg/LaserScan`` used as a batch of uniformly spaced float32
  samples (the one common-interfaces message that carries a header, a sample interval and
  a float32 array): ``header.stamp`` = first sample, ``time_increment`` = 1 / sample rate,
  ``scan_time`` = samples x time_increment, ``ranges`` = the samples (m/s², gravity
  removed, as from an AC-coupled axle-box or bogie accelerometer), ``range_min`` /
  ``range_max`` = -/+ the sensor's full scale, the angle fields 0, ``intensities``
  empty. Gaps between batches are found from the stamps.

Both: ``header.frame_id`` must be the channel's configured frame (a message from another
sensor is refused and counted, ``<channel>:wrong_frame``).

**Outputs** per completed section (:func:`section_arrays`): name -> (dimensions, values) of
a labelled array, the node publishes each as a ``std_msgs/msg/Float64MultiArray``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ridepsd.estimation.models import positioned_gains
from ridepsd.estimation.roughness import EstimatorOptions, SectionEstimate
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.online.observer import ObserverSettings, StreamSpec

from .topics import (
    BAND_COLUMNS,
    DEVIATION_COLUMNS,
    FAULT_ELEMENTS,
    FAULT_KEYS,
    ROUGHNESS_KEYS,
    deviation_topic,
    fault_topic,
    measured_psd_topic,
    roughness_topic,
)

__all__ = [
    "BATCH",
    "GRAVITY_MPS2",
    "IMU",
    "KINDS",
    "InputRejected",
    "MeasuredInput",
    "gain_source",
    "observe",
    "observer_settings",
    "samples_of",
    "section_arrays",
]

IMU = "sensor_msgs/msg/Imu"
BATCH = "sensor_msgs/msg/LaserScan"
KINDS = {"imu": IMU, "batch": BATCH}
GRAVITY_MPS2 = 9.80665


class InputRejected(ValueError):
    """A measured message that cannot be taken; ``reason`` is the counter's name."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


@dataclass(frozen=True)
class MeasuredInput:
    """One measured channel's input.

    Attributes
    ----------
    channel : str
        A name of :data:`ridepsd.model.channels.MEASURABLE_CHANNELS`.
    topic : str
    kind : str
        ``imu`` or ``batch`` (module docstring).
    frame_id : str
        The sensor's frame; messages from another frame are refused.
    sample_rate_hz : float
    full_scale_mps2 : float or None
        Sensor range, m/s² (None: saturation found from runs at the largest value).
    noise_psd : float
        Sensor noise floor, (m/s²)²/Hz, white.
    gravity_mps2 : float
        Subtracted from ``imu`` samples.
    position_m : float
        Car body only: the sensor's position ahead of the body's centre, m (backwards
        negative; 0: above the centre, the ``body_acc`` channel).
    """

    channel: str
    topic: str
    kind: str
    frame_id: str
    sample_rate_hz: float
    full_scale_mps2: float | None = None
    noise_psd: float = 0.0
    gravity_mps2: float = GRAVITY_MPS2
    position_m: float = 0.0

    def __post_init__(self):
        if self.channel not in MEASURABLE_CHANNELS:
            raise ValueError(
                f"channel {self.channel!r} cannot be measured; allowed: "
                f"{', '.join(MEASURABLE_CHANNELS)}"
            )
        if self.kind not in KINDS:
            raise ValueError(f"{self.channel}: kind {self.kind!r}; allowed: {', '.join(KINDS)}")
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"{self.channel}: sample_rate_hz {self.sample_rate_hz!r}: need > 0")
        if self.noise_psd < 0:
            raise ValueError(f"{self.channel}: noise_psd {self.noise_psd!r}: need >= 0")
        if self.position_m and self.channel != "body_acc":
            raise ValueError(
                f"{self.channel}: position_m {self.position_m!r}: only the car body's sensor "
                "(body_acc) may sit anywhere; the others are where the model has them"
            )

    @property
    def msgtype(self) -> str:
        return KINDS[self.kind]


def observer_settings(inputs: dict, **options) -> ObserverSettings:
    """The observer of ``inputs`` (channel -> MeasuredInput): their rates, full scales and
    noise floors; ``options`` go to :class:`ObserverSettings` (``sections``, ...)."""
    estimator = options.pop("estimator", EstimatorOptions())
    noise = {**estimator.noise_psd, **{c: i.noise_psd for c, i in inputs.items() if i.noise_psd}}
    return ObserverSettings(
        streams={c: StreamSpec(i.sample_rate_hz, i.full_scale_mps2) for c, i in inputs.items()},
        estimator=replace(estimator, noise_psd=noise),
        **options,
    )


def gain_source(predictor, inputs: dict):
    """The gains an observation of ``inputs`` uses: the predictor's period means
    (:meth:`ridepsd.online.predictor.Predictor.unit_gains`), the car body's at its
    sensor's position (:func:`ridepsd.estimation.models.positioned_gains`). Raises
    ValueError naming what the predictor lacks."""
    missing = [c for c in inputs if c not in predictor.config.channels]
    body = inputs.get("body_acc")
    if body is not None and body.position_m:
        missing += [
            c for c in ("body_front_acc", "body_rear_acc") if c not in predictor.config.channels
        ]
    if missing:
        raise ValueError(
            f"measured channels need {missing} among the predictor's channels "
            f"{list(predictor.config.channels)}: add them to 'channels'"
        )
    if body is None or not body.position_m:
        return predictor.unit_gains
    half = 0.5 * predictor.params.vehicle.bogie_spacing_m
    return positioned_gains(predictor.unit_gains, body.position_m, half)


def _stamp_s(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def samples_of(message, spec: MeasuredInput) -> tuple[float, float, np.ndarray]:
    """``(first-sample stamp s, sample rate Hz, samples m/s²)`` of a measured message
    (rclpy or rosbags), or :class:`InputRejected` (wrong frame, wrong sample interval)."""
    if message.header.frame_id != spec.frame_id:
        raise InputRejected(
            "wrong_frame",
            f"{spec.channel}: frame {message.header.frame_id!r}, expected {spec.frame_id!r}",
        )
    start = _stamp_s(message.header)
    if spec.kind == "imu":
        value = float(message.linear_acceleration.z) - spec.gravity_mps2
        return start, spec.sample_rate_hz, np.array([value])
    step = float(message.time_increment)
    # time_increment is float32: 1 / 2000 Hz is stored 1e-8 off
    if not (step > 0 and math.isclose(step * spec.sample_rate_hz, 1.0, rel_tol=1e-5)):
        raise InputRejected(
            "wrong_rate",
            f"{spec.channel}: time_increment {step!r} s, expected 1/{spec.sample_rate_hz:g} s",
        )
    return start, spec.sample_rate_hz, np.asarray(message.ranges, dtype=float)


def observe(observation, spec: MeasuredInput, message, on_reject=None) -> list:
    """Take one measured message (rclpy or rosbags) into ``observation``
    (:class:`ridepsd.online.observer.Observation`); the section estimates it completes.
    A refused message is counted under ``<channel>:<reason>`` and given to
    ``on_reject(error)``."""
    try:
        start, rate, values = samples_of(message, spec)
    except InputRejected as error:
        observation.reject(spec.channel, error.reason)
        if on_reject is not None:
            on_reject(error)
        return []
    return observation.on_samples(spec.channel, start, rate, values)


def section_arrays(
    estimate: SectionEstimate, node_name: str = "ride_monitor"
) -> dict[str, tuple[list, np.ndarray]]:
    """The labelled arrays published for one section: topic -> (dimensions
    ``[(label, size), ...]``, values (flat, row-major)).

    - ``<node>/measured/psd/<channel>``: per band :data:`~ridepsd_ros.topics.BAND_COLUMNS`
      (measured band mean PSD with its interval at 1 - band false-alarm rate, predicted at
      the configured and at the estimated roughness, (m/s²)²/Hz, and the dof);
    - ``<node>/measured/deviation/<channel>``: per band
      :data:`~ridepsd_ros.topics.DEVIATION_COLUMNS` (measured / predicted at the configured
      roughness, its interval, 1 when the band deviates);
    - ``<node>/track_roughness``: :data:`~ridepsd_ros.topics.ROUGHNESS_KEYS`;
    - ``<node>/vehicle_fault``: :data:`~ridepsd_ros.topics.FAULT_KEYS`.
    """
    r = estimate.roughness
    theta = r.theta if r is not None else 1.0
    out = {}
    for name, fit in estimate.channels.items():
        rows = []
        deviation = []
        for b in fit.bands:
            low, high = b.ratio_low / b.ratio * b.measured, b.ratio_high / b.ratio * b.measured
            rows.append(
                [
                    b.centre_hz,
                    b.lower_hz,
                    b.upper_hz,
                    b.measured,
                    low,
                    high,
                    b.expected(1.0),
                    b.expected(theta),
                    b.dof,
                ]
            )
            deviation.append([b.centre_hz, b.ratio, b.ratio_low, b.ratio_high, float(b.deviates)])
        out[measured_psd_topic(node_name, name)] = (
            [("band", len(rows)), (",".join(BAND_COLUMNS), len(BAND_COLUMNS))],
            np.array(rows, dtype=float).ravel(),
        )
        out[deviation_topic(node_name, name)] = (
            [("band", len(deviation)), (",".join(DEVIATION_COLUMNS), len(DEVIATION_COLUMNS))],
            np.array(deviation, dtype=float).ravel(),
        )
    s = estimate.section
    roughness = [
        s.index,
        s.start_m,
        s.end_m,
        s.speed_mps,
        r.a_v,
        *r.intervals[0.95],
        r.db,
        r.most_probable_class,
        *[r.class_probabilities[c] for c in range(1, 7)],
        r.bands,
    ]
    out[roughness_topic(node_name)] = (
        [("track roughness: " + ",".join(ROUGHNESS_KEYS), len(ROUGHNESS_KEYS))],
        np.array(roughness, dtype=float),
    )
    d = estimate.diagnosis
    named = estimate.fault and d is not None and d.element is not None
    fault = [
        s.index,
        float(estimate.fault),
        estimate.fault_p_value,
        len(estimate.excluded_channels),
        estimate.fault_sections,
        FAULT_ELEMENTS.index(d.element) + 1 if named else 0,
        d.factor if named else np.nan,
        d.low if named else np.nan,
        d.high if named else np.nan,
    ]
    label = f"vehicle fault: {','.join(FAULT_KEYS)} (element 1..: {','.join(FAULT_ELEMENTS)})"
    out[fault_topic(node_name)] = ([(label, len(FAULT_KEYS))], np.array(fault, dtype=float))
    return out
