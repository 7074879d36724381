"""The node's topics and the labels of their arrays: one table for the node, the message
builders, offline bag analysis and the main job (no ROS imports)."""

from __future__ import annotations

from ridepsd.indicators.ride import COMFORT_TOPICS
from ridepsd.model.channels import CHANNELS

__all__ = [
    "ARRAY",
    "FLOAT64",
    "FREQUENCY_LABEL",
    "UINT8",
    "output_topics",
    "psd_label",
    "std_label",
    "unloading_label",
]

FLOAT64 = "std_msgs/msg/Float64"
UINT8 = "std_msgs/msg/UInt8"
ARRAY = "std_msgs/msg/Float64MultiArray"
FREQUENCY_LABEL = "frequency_hz"


def output_topics(channels, node_name: str = "ride_monitor") -> dict[str, str]:
    """Every per-update topic of the node (name -> message type), in publication order;
    what offline analysis writes and a live replay records."""
    base = f"/{node_name}"
    return {
        f"{base}/frequencies": ARRAY,
        **{f"{base}/psd/{c}": ARRAY for c in channels},
        f"{base}/std": ARRAY,
        **{f"{base}/std/{c}": FLOAT64 for c in channels},
        **{f"{base}/comfort/{name}": FLOAT64 for name in COMFORT_TOPICS},
        f"{base}/comfort/unloading_ratio_peak": ARRAY,
    }


def psd_label(channel: str) -> str:
    """Label of a PSD array: channel and the unit of its one-sided per-Hz PSD."""
    return f"{channel} psd [{CHANNELS[channel].psd_unit}] at t=0"


def std_label(channels) -> str:
    """Label of the std array: the channels in order."""
    return "std period mean: " + ",".join(channels)


def unloading_label(wheels) -> str:
    """Label of the expected-unloading array: the wheels in order."""
    return "expected peak dP/P0: " + ",".join(wheels)
