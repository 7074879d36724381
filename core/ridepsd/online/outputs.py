"""The monitor's outputs as labelled arrays: one home for their names, labels and columns.

An :class:`Output` is what one topic carries for one update: its ``name`` relative to the
monitor (the ROS node publishes it on ``~/<name>``), the array's dimensions (label, size),
outermost first, and the values (flat, row-major); ``dims`` is None for a scalar
(``std_msgs/Float64``). No ROS types here: the node and offline analysis convert an
Output into their message types.

Names and contents

- ``frequencies``: the frequency axis, Hz (once);
- per prediction: ``psd/<channel>`` (one-sided per Hz at t = 0), ``std`` (period-mean std
  per channel), ``std/<channel>`` (scalar), ``comfort/<name>`` (scalars, EN 12299 Wb rms,
  N_MV vertical, Sperling Wz), ``comfort/unloading_ratio_peak`` (expected peak dP/P0 per
  wheel, when wheels are predicted);
- per measured section: ``measured/psd/<channel>`` (:data:`BAND_COLUMNS` per band),
  ``measured/deviation/<channel>`` (:data:`DEVIATION_COLUMNS`), ``track_roughness``
  (:data:`ROUGHNESS_KEYS`), ``vehicle_fault`` (:data:`FAULT_KEYS`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.estimation.diagnosis import ELEMENTS
from ridepsd.indicators.ride import COMFORT_TOPICS
from ridepsd.model.channels import CHANNELS
from ridepsd.model.spectra import FRA_CLASSES

__all__ = [
    "BAND_COLUMNS",
    "DEVIATION_COLUMNS",
    "FAULT_ELEMENTS",
    "FAULT_KEYS",
    "FREQUENCIES",
    "FREQUENCY_LABEL",
    "ROUGHNESS",
    "ROUGHNESS_KEYS",
    "STD",
    "UNLOADING",
    "VEHICLE_FAULT",
    "Output",
    "deviation_name",
    "frequency_output",
    "measured_psd_name",
    "prediction_names",
    "prediction_outputs",
    "psd_label",
    "psd_name",
    "section_names",
    "section_outputs",
    "std_channel_name",
]

FREQUENCIES = "frequencies"
FREQUENCY_LABEL = "frequency_hz"
STD = "std"
UNLOADING = "comfort/unloading_ratio_peak"
ROUGHNESS = "track_roughness"
VEHICLE_FAULT = "vehicle_fault"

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
    *[f"p_class_{c}" for c in FRA_CLASSES],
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


@dataclass(frozen=True)
class Output:
    """One topic's content for one update (module docstring); ``stamp_ns`` is the
    stamp of the input that caused it (offline analysis writes it as the bag time)."""

    name: str
    dims: tuple[tuple[str, int], ...] | None
    values: np.ndarray | float
    stamp_ns: int = 0

    @property
    def scalar(self) -> bool:
        return self.dims is None


def _array(name, label, values, stamp_ns) -> Output:
    values = np.ascontiguousarray(values, dtype=np.float64)
    return Output(name, ((label, values.size),), values, stamp_ns)


def psd_label(channel: str) -> str:
    """Label of a PSD array: channel and the unit of its one-sided per-Hz PSD."""
    return f"{channel} psd [{CHANNELS[channel].psd_unit}] at t=0"


def psd_name(channel: str) -> str:
    return f"psd/{channel}"


def std_channel_name(channel: str) -> str:
    return f"std/{channel}"


def measured_psd_name(channel: str) -> str:
    return f"measured/psd/{channel}"


def deviation_name(channel: str) -> str:
    return f"measured/deviation/{channel}"


def prediction_names(channels) -> tuple[str, ...]:
    """Every output of a prediction, in publication order (the frequency axis first)."""
    return (
        FREQUENCIES,
        *(psd_name(c) for c in channels),
        STD,
        *(std_channel_name(c) for c in channels),
        *(f"comfort/{k}" for k in COMFORT_TOPICS),
        UNLOADING,
    )


def section_names(channels) -> tuple[str, ...]:
    """Every output of a measured section, in publication order."""
    per_channel = (n for c in channels for n in (measured_psd_name(c), deviation_name(c)))
    return (*per_channel, ROUGHNESS, VEHICLE_FAULT)


def frequency_output(frequencies_hz: np.ndarray, stamp_ns: int = 0) -> Output:
    """The frequency axis, Hz."""
    return _array(FREQUENCIES, FREQUENCY_LABEL, frequencies_hz, stamp_ns)


def prediction_outputs(result, channels, stamp_ns: int = 0) -> list[Output]:
    """The outputs of one prediction (:class:`ridepsd.results.SpectralResult` with its
    indicators), in publication order (:func:`prediction_names` after the axis)."""
    out = [_array(psd_name(c), psd_label(c), result.psd(c), stamp_ns) for c in channels]
    means = [float(result.channels[c].period_std.mean) for c in channels]
    out.append(_array(STD, "std period mean: " + ",".join(channels), means, stamp_ns))
    out += [
        Output(std_channel_name(c), None, m, stamp_ns) for c, m in zip(channels, means, strict=True)
    ]
    out += [
        Output(f"comfort/{k}", None, float(v), stamp_ns)
        for k, v in result.indicators.comfort_values().items()
    ]
    peaks = result.indicators.unloading_peaks()
    if peaks:
        label = "expected peak dP/P0: " + ",".join(peaks)
        out.append(_array(UNLOADING, label, list(peaks.values()), stamp_ns))
    return out


def section_outputs(estimate, stamp_ns: int = 0) -> list[Output]:
    """The outputs of one measured section
    (:class:`ridepsd.estimation.roughness.SectionEstimate`), in publication order:

    - ``measured/psd/<channel>``: per band :data:`BAND_COLUMNS` (measured band mean PSD
      with its interval at 1 - band false-alarm rate, predicted at the configured and at
      the estimated roughness, (m/s²)²/Hz, and the dof);
    - ``measured/deviation/<channel>``: per band :data:`DEVIATION_COLUMNS` (measured /
      predicted at the configured roughness, its interval, 1 when the band deviates);
    - ``track_roughness``: :data:`ROUGHNESS_KEYS`;
    - ``vehicle_fault``: :data:`FAULT_KEYS`.
    """
    r = estimate.roughness
    theta = r.theta if r is not None else 1.0
    out = []
    for name, fit in estimate.channels.items():
        rows, deviation = [], []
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
        for output, table, columns in (
            (measured_psd_name(name), rows, BAND_COLUMNS),
            (deviation_name(name), deviation, DEVIATION_COLUMNS),
        ):
            dims = (("band", len(table)), (",".join(columns), len(columns)))
            out.append(Output(output, dims, np.array(table, dtype=float).ravel(), stamp_ns))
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
        *[r.class_probabilities[c] for c in FRA_CLASSES],
        r.bands,
    ]
    out.append(
        _array(ROUGHNESS, "track roughness: " + ",".join(ROUGHNESS_KEYS), roughness, stamp_ns)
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
    out.append(_array(VEHICLE_FAULT, label, fault, stamp_ns))
    return out
