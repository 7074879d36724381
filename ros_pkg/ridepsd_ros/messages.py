"""Core outputs and statuses as rclpy messages (no physics here)."""

from __future__ import annotations

import array

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from ridepsd.online.health import Status
from ridepsd.online.outputs import Output

__all__ = ["output_message", "status_message", "table_message"]


def _doubles(values: np.ndarray) -> array.array:
    """The values as the array.array rclpy stores a float64[] field in: taken as it is,
    where a list is checked element by element (docs/performance.md)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def table_message(dims, values: np.ndarray) -> Float64MultiArray:
    """A labelled array of any rank: ``dims`` [(label, size), ...] outermost first,
    ``values`` flat, row-major (strides as the MultiArrayLayout convention has them)."""
    sizes = [size for _, size in dims]
    layout = MultiArrayLayout(
        dim=[
            MultiArrayDimension(label=label, size=size, stride=int(np.prod(sizes[k:])))
            for k, (label, size) in enumerate(dims)
        ],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=_doubles(values))


def output_message(output: Output) -> Float64 | Float64MultiArray:
    """An output as its message: a scalar as Float64, an array as Float64MultiArray."""
    if output.scalar:
        return Float64(data=float(output.values))
    return table_message(output.dims, output.values)


def status_message(status: Status) -> DiagnosticStatus:
    """A status with its key/value pairs (values formatted as text)."""
    return DiagnosticStatus(
        level=int(status.level).to_bytes(1, "little"),
        name=status.name,
        message=status.message,
        hardware_id="ridepsd",
        values=[KeyValue(key=str(k), value=str(v)) for k, v in status.values.items()],
    )
