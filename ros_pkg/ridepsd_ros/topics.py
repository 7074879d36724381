"""The node's topics and the labels of their arrays: one table for the node, the message
builders, offline bag analysis and the main job (no ROS imports)."""

from __future__ import annotations

from ridepsd.estimation.diagnosis import ELEMENTS
from ridepsd.indicators.ride import COMFORT_TOPICS
from ridepsd.model.channels import CHANNELS

__all__ = [
    "ARRAY",
    "BAND_COLUMNS",
    "DEVIATION_COLUMNS",
    "FAULT_ELEMENTS",
    "FAULT_KEYS",
    "FLOAT64",
    "FREQUENCY_LABEL",
    "ROUGHNESS_KEYS",
    "UINT8",
    "deviation_topic",
    "fault_topic",
    "measured_input_topic",
    "measured_output_topics",
    "measured_psd_topic",
    "output_topics",
    "psd_label",
    "roughness_topic",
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


# ---- measured accelerations ---------------------------------------------------------
# columns of the per-band arrays and keys of the per-section arrays (the labels say them)
BAND_COLUMNS = (
    "centre_hz",
    "lower_hz",
    "upper_hz",
    "measured",
    "measured_low",
    "measured_high",
    "predicted_configured",
    "predicted_estimated",
    "dof",
)
DEVIATION_COLUMNS = ("centre_hz", "ratio", "ratio_low", "ratio_high", "deviates")
ROUGHNESS_KEYS = (
    "section",
    "start_m",
    "end_m",
    "speed_mps",
    "a_v",
    "a_v_low_95",
    "a_v_high_95",
    "db",
    "most_probable_class",
    *[f"p_class_{c}" for c in range(1, 7)],
    "bands",
)
FAULT_KEYS = (
    "section",
    "fault",
    "p_value",
    "excluded_channels",
    "sections_accumulated",
    "element",
    "factor",
    "factor_low",
    "factor_high",
)
# ``element`` of FAULT_KEYS: 0 when no element is named, else 1 + its position here
FAULT_ELEMENTS = ELEMENTS


def measured_input_topic(channel: str) -> str:
    """Default topic of a measured channel (relative: remappable, under the namespace)."""
    return f"measured/{channel}"


def measured_psd_topic(node_name: str, channel: str) -> str:
    return f"/{node_name}/measured/psd/{channel}"


def deviation_topic(node_name: str, channel: str) -> str:
    return f"/{node_name}/measured/deviation/{channel}"


def roughness_topic(node_name: str) -> str:
    return f"/{node_name}/track_roughness"


def fault_topic(node_name: str) -> str:
    return f"/{node_name}/vehicle_fault"


def measured_output_topics(channels, node_name: str = "ride_monitor") -> dict[str, str]:
    """Every per-section topic of the node (name -> type), in publication order."""
    return {
        **{
            topic: ARRAY
            for c in channels
            for topic in (measured_psd_topic(node_name, c), deviation_topic(node_name, c))
        },
        roughness_topic(node_name): ARRAY,
        fault_topic(node_name): ARRAY,
    }
