"""Conversion between ridepsd results and standard ROS messages (no physics here)."""

from __future__ import annotations

import array

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from .topics import FREQUENCY_LABEL, psd_label, std_label, unloading_label

__all__ = [
    "comfort_messages",
    "frequencies_message",
    "psd_message",
    "status",
    "std_message",
    "std_messages",
    "table_message",
    "unloading_message",
]


def _doubles(values: np.ndarray) -> array.array:
    """The values as the array.array rclpy stores a float64[] field in: taken as it is,
    where a list is checked element by element (58 against 4 us for 1800 values)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _array(values: np.ndarray, label: str) -> Float64MultiArray:
    values = np.asarray(values, dtype=float)
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=label, size=values.size, stride=values.size)],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=_doubles(values))


def table_message(dims: list, values: np.ndarray) -> Float64MultiArray:
    """A labelled array of any rank: ``dims`` [(label, size), ...] outermost first,
    ``values`` flat, row-major (strides as the MultiArrayLayout convention has them)."""
    values = np.asarray(values, dtype=float)
    sizes = [size for _, size in dims]
    strides = [int(np.prod(sizes[k:])) for k in range(len(sizes))]
    layout = MultiArrayLayout(
        dim=[
            MultiArrayDimension(label=label, size=size, stride=stride)
            for (label, size), stride in zip(dims, strides, strict=True)
        ],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=_doubles(values))


def frequencies_message(frequencies_hz: np.ndarray) -> Float64MultiArray:
    """The frequency axis, Hz."""
    return _array(frequencies_hz, FREQUENCY_LABEL)


def psd_message(result, channel: str) -> Float64MultiArray:
    """One-sided PSD per Hz of a channel, labelled with channel and unit."""
    return _array(result.psd(channel), psd_label(channel))


def std_message(result, channels: tuple[str, ...]) -> Float64MultiArray:
    """Period-mean std of every channel; the label lists the channels in order."""
    values = [result.channels[c].period_std.mean for c in channels]
    return _array(np.array(values), std_label(channels))


def std_messages(result, channels: tuple[str, ...]) -> dict[str, Float64]:
    """Per channel: the period-mean std as a Float64."""
    return {c: Float64(data=float(result.channels[c].period_std.mean)) for c in channels}


def comfort_messages(result) -> dict[str, Float64]:
    """Per comfort scalar (``wb_rms``, ``n_mv_vertical``, ``sperling_wz``): a Float64."""
    return {k: Float64(data=float(v)) for k, v in result.indicators.comfort_values().items()}


def unloading_message(result) -> Float64MultiArray:
    """Expected peak dP/P0 per wheel over the indicator window; the label lists the wheels."""
    peaks = result.indicators.unloading_peaks()
    return _array(np.array(list(peaks.values())), unloading_label(peaks))


def status(level: int, name: str, message: str, values: dict) -> DiagnosticStatus:
    """A DiagnosticStatus with key/value pairs (values formatted as text)."""
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id="ridepsd",
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )
