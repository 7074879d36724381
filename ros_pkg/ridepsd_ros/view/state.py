"""What the live view shows, kept from the node's messages (no ROS, no web imports).

:class:`ViewState` takes decoded messages (rclpy's or rosbags': the same field names) by
topic and keeps, bounded however long it runs:

- the latest speed and track-class inputs, and the class the predictions use;
- per update, over the last :attr:`ViewState.window_s` seconds: the std of every channel,
  the comfort indices and the largest expected wheel unloading;
- the latest PSD of every channel with the frequency axis, and the latest measured band
  PSDs with their intervals;
- the last :data:`SECTIONS` measured sections' A_v with its interval and the last
  section's class probabilities; the vehicle-fault state;
- the diagnostics statuses (level, message, key values).

:meth:`ViewState.snapshot` is the page's JSON.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ridepsd.estimation.diagnosis import ELEMENTS
from ridepsd.indicators.limits import ERROR_FACTOR, WZ_ERROR_MARGIN, Limits
from ridepsd.model.spectra import FRA_CLASSES, roughness_class_bounds
from ridepsd.online.outputs import BAND_COLUMNS, FAULT_KEYS, ROUGHNESS_KEYS

__all__ = ["HISTORY", "SECTIONS", "ViewState"]

HISTORY = 6000  # updates kept for the time series (10 min at the node's 10 Hz)
SECTIONS = 2000  # measured sections kept (400 km of 200 m sections)
LEVELS = ("OK", "WARN", "ERROR", "STALE")


def _label(message) -> str:
    return message.layout.dim[0].label if message.layout.dim else ""


def _channels(label: str) -> list[str]:
    """The names after the colon of a label ("std period mean: a,b")."""
    return [c for c in label.split(":", 1)[-1].strip().split(",") if c]


def _finite(value):
    value = float(value)
    return value if math.isfinite(value) else None


def _listed(values: np.ndarray) -> list:
    """An array as a JSON-able list, non-finite values as None."""
    out = values.tolist()
    if not np.all(np.isfinite(values)):
        out = [v if math.isfinite(v) else None for v in out]
    return out


@dataclass
class ViewState:
    """The view's memory (module docstring). Thread safe: the ROS side calls
    :meth:`take`, the web side :meth:`snapshot`."""

    node_name: str = "ride_monitor"
    limits: Limits = field(default_factory=Limits)
    window_s: float = 600.0
    history: int = HISTORY

    def __post_init__(self):
        self._lock = threading.Lock()
        self.version = 0  # incremented by every message taken
        self.time_s: float | None = None  # stamp of the latest message, s
        self.speed = None  # (time s, m/s)
        self.track_class = None  # (time s, class) of the track_class input
        self.frequencies = np.zeros(0)
        self.psd: dict[str, np.ndarray] = {}
        self.psd_units: dict[str, str] = {}
        self.updates: deque = deque(maxlen=self.history)  # (t, {quantity: value})
        self._pending: dict = {}  # the parts of the update being assembled
        self.measured: dict[str, dict] = {}
        self.sections: deque = deque(maxlen=SECTIONS)
        self.fault: dict | None = None
        self.statuses: dict[str, dict] = {}
        self.messages = 0
        self.n_updates = self.n_sections = 0  # appended so far (the deltas' cursors)
        self.psd_version = self.measured_version = 0

    # ---- messages in ----------------------------------------------------------------
    def take(self, topic: str, message, time_s: float) -> None:
        """One message of ``topic`` received (or recorded) at ``time_s``."""
        base = f"/{self.node_name}/"
        with self._lock:
            self.messages += 1
            self.version += 1
            self.time_s = time_s
            if topic == "/speed":
                self.speed = (time_s, _finite(message.data))
            elif topic == "/track_class":
                self.track_class = (time_s, int(message.data))
            elif topic == "/diagnostics":
                self._diagnostics(message)
            elif topic.startswith(base):
                self._output(topic[len(base) :], message, time_s)

    def _output(self, name: str, message, time_s: float) -> None:
        if name == "frequencies":
            self.frequencies = np.array(message.data, dtype=float)
        elif name.startswith("psd/"):
            channel = name[4:]
            self.psd[channel] = np.array(message.data, dtype=float)  # a list when sent
            self.psd_version += 1
            label = _label(message)
            self.psd_units[channel] = label[label.find("[") + 1 : label.find("]")]
        elif name == "std":
            # an update starts with its std array (the per-channel scalars repeat it)
            values = dict(zip(_channels(_label(message)), message.data, strict=False))
            self._pending = {"t": time_s, **{f"std:{c}": _finite(v) for c, v in values.items()}}
            self.updates.append(self._pending)
            self.n_updates += 1
        elif name.startswith("comfort/") and self._pending:
            key = name[len("comfort/") :]
            if key == "unloading_ratio_peak":
                self._pending[key] = max((_finite(v) for v in message.data), default=None)
            else:
                self._pending[key] = _finite(message.data)
        elif name.startswith("measured/psd/"):
            self._measured_bands(name[len("measured/psd/") :], message)
        elif name == "track_roughness":
            self._roughness(message)
        elif name == "vehicle_fault":
            self._fault(message)

    def _measured_bands(self, channel: str, message) -> None:
        n = len(BAND_COLUMNS)
        rows = [list(message.data[i : i + n]) for i in range(0, len(message.data), n)]
        columns = {c: [_finite(r[k]) for r in rows] for k, c in enumerate(BAND_COLUMNS)}
        self.measured[channel] = columns
        self.measured_version += 1

    def _roughness(self, message) -> None:
        row = dict(zip(ROUGHNESS_KEYS, (_finite(v) for v in message.data), strict=False))
        self.n_sections += 1
        self.sections.append(
            {
                "section": int(row["section"]),
                "start_m": row["start_m"],
                "end_m": row["end_m"],
                "speed_mps": row["speed_mps"],
                "a_v": row["a_v"],
                "low": row["a_v_low_95"],
                "high": row["a_v_high_95"],
                "db": row["db"],
                "class": int(row["most_probable_class"]),
                "p": [row[f"p_class_{c}"] for c in FRA_CLASSES],
            }
        )

    def _fault(self, message) -> None:
        row = dict(zip(FAULT_KEYS, (float(v) for v in message.data), strict=False))
        element = int(row["element"])
        self.fault = {
            "section": int(row["section"]),
            "fault": bool(row["fault"]),
            "p_value": _finite(row["p_value"]),
            "excluded_channels": int(row["excluded_channels"]),
            "element": ELEMENTS[element - 1] if element else None,
            "factor": _finite(row["factor"]),
            "factor_low": _finite(row["factor_low"]),
            "factor_high": _finite(row["factor_high"]),
        }

    def _diagnostics(self, message) -> None:
        for status in message.status:
            level = status.level
            level = level[0] if isinstance(level, bytes | bytearray) else int(level)
            self.statuses[status.name] = {
                "level": LEVELS[level] if level < len(LEVELS) else str(level),
                "message": status.message,
                "values": {kv.key: kv.value for kv in status.values},
            }

    # ---- the page's JSON ----------------------------------------------------------------
    def _limits(self) -> dict:
        lim = self.limits
        return {
            "body_acc_mps2": [lim.body_acc_mps2, ERROR_FACTOR * lim.body_acc_mps2],
            "sperling_wz": [lim.sperling_wz, lim.sperling_wz + WZ_ERROR_MARGIN],
            "unloading_ratio_peak": [lim.unloading_ratio, ERROR_FACTOR * lim.unloading_ratio],
            "wheel_force_ratio": [lim.wheel_force_ratio, ERROR_FACTOR * lim.wheel_force_ratio],
        }

    def _spectra(self) -> dict:
        return {
            "frequencies": _listed(self.frequencies),
            "psd": {c: _listed(v) for c, v in self.psd.items()},
            "psd_units": dict(self.psd_units),
            "measured": self.measured,
        }

    def _small(self) -> dict:
        """What every message to the page carries: the latest values, not the series."""
        return {
            "version": self.version,
            "node": self.node_name,
            "time_s": self.time_s,
            "messages": self.messages,
            "speed": self.speed,
            "track_class": self.track_class,
            "estimated_class": self.sections[-1]["class"] if self.sections else None,
            "fault": self.fault,
            "statuses": self.statuses,
            "limits": self._limits(),
            "window_s": self.window_s,
        }

    def delta(self, cursor: dict | None, now_s: float, spectra_every_s: float = 1.0):
        """What a page that has seen up to ``cursor`` needs (None: everything, the
        :meth:`snapshot`): the new updates and sections, and the spectra when they
        changed, at most every ``spectra_every_s`` of ``now_s`` (a monotonic clock).
        Returns (message, the new cursor). Keeps a long-running page's traffic to what
        changed: one update is a few hundred bytes, the spectra tens of kB."""
        if cursor is None:
            message = self.snapshot()
            with self._lock:
                return message, self._cursor(now_s, message["version"])
        with self._lock:
            message = {**self._small(), "full": False}
            new = min(self.n_updates - cursor["updates"], len(self.updates))
            message["updates"] = list(self.updates)[len(self.updates) - new :] if new else []
            new = min(self.n_sections - cursor["sections"], len(self.sections))
            message["sections"] = list(self.sections)[len(self.sections) - new :] if new else []
            due = now_s - cursor["spectra_s"] >= spectra_every_s
            changed = (self.psd_version, self.measured_version) != cursor["spectra"]
            spectra_s = cursor["spectra_s"]
            if due and changed:
                message.update(self._spectra())
                spectra_s = now_s
            next_cursor = self._cursor(spectra_s, self.version)
            if not (due and changed):
                next_cursor["spectra"] = cursor["spectra"]
            return message, next_cursor

    def _cursor(self, spectra_s: float, version: int) -> dict:
        return {
            "updates": self.n_updates,
            "sections": self.n_sections,
            "spectra": (self.psd_version, self.measured_version),
            "spectra_s": spectra_s,
            "version": version,
        }

    def snapshot(self) -> dict:
        """Everything the page draws, as JSON-able values (the time series trimmed to the
        last ``window_s`` of updates)."""
        with self._lock:
            recent = list(self.updates)
            if recent:
                start = recent[-1]["t"] - self.window_s
                recent = [u for u in recent if u["t"] >= start]
            return {
                **self._small(),
                "full": True,
                "updates": recent,
                **self._spectra(),
                "sections": list(self.sections),
                "class_bounds": {
                    str(c): [lo, hi if math.isfinite(hi) else None]
                    for c, (lo, hi) in roughness_class_bounds().items()
                },
            }
