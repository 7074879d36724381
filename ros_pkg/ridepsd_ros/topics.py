"""The node's topics: the message type of each output and its full name (no ROS imports).

What each output holds, its labels and columns: :mod:`ridepsd.online.outputs`.
"""

from __future__ import annotations

from ridepsd.online.outputs import (
    FREQUENCIES,
    ROUGHNESS,
    STD,
    VEHICLE_FAULT,
    prediction_names,
    section_names,
)

__all__ = [
    "ARRAY",
    "DIAGNOSTICS",
    "FLOAT64",
    "NODE_NAME",
    "UINT8",
    "fault_topic",
    "frequencies_topic",
    "measured_output_topics",
    "message_type",
    "output_topics",
    "resolve",
    "roughness_topic",
    "std_topic",
    "topic",
]

FLOAT64 = "std_msgs/msg/Float64"
UINT8 = "std_msgs/msg/UInt8"
ARRAY = "std_msgs/msg/Float64MultiArray"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
NODE_NAME = "ride_monitor"


def message_type(name: str) -> str:
    """The message type of an output (:class:`ridepsd.online.outputs.Output` ``name``):
    the per-channel stds and the comfort scalars are Float64, the rest arrays."""
    scalar = name.startswith("std/") or (
        name.startswith("comfort/") and name != "comfort/unloading_ratio_peak"
    )
    return FLOAT64 if scalar else ARRAY


def topic(name: str, node_name: str = NODE_NAME) -> str:
    """The full topic of output ``name`` of the node ``node_name`` (``~/<name>``)."""
    return f"/{node_name}/{name}"


def resolve(name: str, node_name: str = NODE_NAME) -> str:
    """A topic name as the node at the root namespace resolves it (``~/x`` private,
    ``x`` relative to ``/``), for matching a configured input topic to a bag's topic."""
    if name.startswith("~/"):
        return topic(name[2:], node_name)
    return name if name.startswith("/") else f"/{name}"


def output_topics(channels, node_name: str = NODE_NAME) -> dict[str, str]:
    """Every per-prediction topic of the node (name -> message type), in publication
    order; what offline analysis writes and a live replay records."""
    return {topic(n, node_name): message_type(n) for n in prediction_names(channels)}


def measured_output_topics(channels, node_name: str = NODE_NAME) -> dict[str, str]:
    """Every per-section topic of the node (name -> type), in publication order."""
    return {topic(n, node_name): message_type(n) for n in section_names(channels)}


def frequencies_topic(node_name: str = NODE_NAME) -> str:
    return topic(FREQUENCIES, node_name)


def std_topic(node_name: str = NODE_NAME) -> str:
    return topic(STD, node_name)


def roughness_topic(node_name: str = NODE_NAME) -> str:
    return topic(ROUGHNESS, node_name)


def fault_topic(node_name: str = NODE_NAME) -> str:
    return topic(VEHICLE_FAULT, node_name)
