"""Measured accelerometer messages as samples, without ROS imports.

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

The channels' settings (``measured.<channel>.*``) are
:class:`ridepsd.online.config.MeasuredInput`; what a section publishes is
:func:`ridepsd.online.outputs.section_outputs`.
"""

from __future__ import annotations

import math

import numpy as np

from ridepsd.online.config import MeasuredInput

__all__ = ["BATCH", "IMU", "KINDS", "InputRejected", "samples_of", "take"]

IMU = "sensor_msgs/msg/Imu"
BATCH = "sensor_msgs/msg/LaserScan"
KINDS = {"imu": IMU, "batch": BATCH}  # a measured channel's kind -> its message type


class InputRejected(ValueError):
    """A measured message that cannot be taken; ``reason`` is the counter's name."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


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


def take(session, spec: MeasuredInput, message, now_s: float, stamp_ns: int = 0) -> list:
    """Take one measured message (rclpy or rosbags) into ``session``
    (:class:`ridepsd.online.session.MonitorSession`) at clock time ``now_s``; the outputs
    it completes. A refused message is counted under ``<channel>:<reason>``."""
    try:
        start, rate, values = samples_of(message, spec)
    except InputRejected as error:
        session.reject_samples(spec.channel, error.reason, str(error))
        return []
    return session.on_samples(now_s, spec.channel, start, rate, values, stamp_ns)
