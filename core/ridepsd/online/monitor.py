"""Decision logic between raw (speed, track class) inputs and published predictions.

Framework-free so that the live ROS node and offline bag analysis run the same code:
feed it timestamped messages, it says what to do with each and keeps the counters that
diagnostics report. Times are in seconds of whatever clock the caller uses (the node
clock, so bag replay with simulated time works).

Rules, in the order they are applied to every message:

1. A speed that is NaN or infinite, negative, or above ``max_speed_mps`` is rejected
   (``speed_not_finite``, ``speed_negative``, ``speed_absurd``); a track class outside
   :data:`~ridepsd.model.spectra.FRA_CLASSES` is rejected (``class_out_of_range``). A
   rejected message changes nothing.
2. An accepted value becomes the current input. Then a prediction is
   - ``waiting``: no speed or no class received yet;
   - ``standstill``: speed below ``standstill_mps`` (no spectrum is published: the
     model has no meaning at rest);
   - ``outside_grid``: speed outside the predictor's grid (counted as a rejection);
   - ``unchanged``: class equal and speed within ``speed_hysteresis_mps`` of the last
     publication;
   - ``rate_limited``: less than 1 / ``max_rate_hz`` since the last publication (the
     change is kept pending and published by the next message or :meth:`poll` after
     the interval);
   - ``publish``: otherwise.
3. With measured accelerations, :meth:`on_estimated_class` gives the class estimated for
   a section; it is the current class as long as no class message has been accepted.
4. :meth:`stale` is true when no accepted input arrived for ``input_timeout_s``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import StrEnum

from ridepsd.model.spectra import FRA_CLASSES

__all__ = ["Action", "Decision", "Monitor", "MonitorSettings"]

REJECTIONS = (
    "speed_not_finite",
    "speed_negative",
    "speed_absurd",
    "class_out_of_range",
    "outside_grid",
)


@dataclass(frozen=True)
class MonitorSettings:
    """Thresholds of the decision logic (SI units).

    Attributes
    ----------
    speed_hysteresis_mps : float
        Republish when the speed moved by more than this since the last publication.
    max_rate_hz : float
        At most this many publications per second.
    input_timeout_s : float
        Inputs older than this make the monitor stale.
    standstill_mps : float
        Below this speed the train is at a standstill.
    max_speed_mps : float
        Faster than this is not a train speed (a sensor fault).
    grid_mps : (float, float)
        Speed range the predictor covers.
    """

    speed_hysteresis_mps: float = 0.5
    max_rate_hz: float = 10.0
    input_timeout_s: float = 2.0
    standstill_mps: float = 0.5
    max_speed_mps: float = 150.0
    grid_mps: tuple[float, float] = (20.0 / 3.6, 400.0 / 3.6)

    def __post_init__(self):
        checks = {
            "speed_hysteresis_mps": self.speed_hysteresis_mps >= 0,
            "max_rate_hz": self.max_rate_hz > 0,
            "input_timeout_s": self.input_timeout_s > 0,
            "standstill_mps": self.standstill_mps >= 0,
            "max_speed_mps": self.max_speed_mps > 0,
            "grid_mps": 0 < self.grid_mps[0] <= self.grid_mps[1],
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name} = {getattr(self, name)!r} is not allowed")


class Action(StrEnum):
    """What to do after a message (module docstring)."""

    WAITING = "waiting"
    STANDSTILL = "standstill"
    OUTSIDE_GRID = "outside_grid"
    UNCHANGED = "unchanged"
    RATE_LIMITED = "rate_limited"
    PUBLISH = "publish"
    REJECT = "reject"
    IGNORED = "ignored"


@dataclass(frozen=True)
class Decision:
    """What to do after one message: ``action`` is one of the names in the module
    docstring (``publish`` means: query the predictor at ``speed_mps``, ``track_class``)."""

    action: Action
    speed_mps: float | None = None
    track_class: int | None = None
    reason: str = ""

    @property
    def publish(self) -> bool:
        """True when a prediction should be published now."""
        return self.action == Action.PUBLISH


@dataclass
class Monitor:
    """The decision state machine (see the module docstring)."""

    settings: MonitorSettings = field(default_factory=MonitorSettings)
    speed_mps: float | None = None
    track_class: int | None = None
    last_input_s: float | None = None
    published: tuple[float, int, float] | None = None  # (speed, class, time)
    class_from_input: bool = False  # a track-class message was accepted
    counts: Counter = field(default_factory=Counter)

    def on_speed(self, time_s: float, speed_mps: float) -> Decision:
        """A speed message (m/s) at ``time_s``."""
        self.counts["speed_messages"] += 1
        try:
            value = float(speed_mps)
        except (TypeError, ValueError):
            return self._reject("speed_not_finite", f"speed {speed_mps!r} is not a number")
        if not math.isfinite(value):
            return self._reject("speed_not_finite", f"speed {value} m/s is not finite")
        if value < 0:
            return self._reject("speed_negative", f"speed {value} m/s is negative")
        if value > self.settings.max_speed_mps:
            return self._reject(
                "speed_absurd",
                f"speed {value} m/s exceeds the plausible {self.settings.max_speed_mps} m/s",
            )
        self.speed_mps = value
        self.last_input_s = time_s
        return self._decide(time_s)

    def on_class(self, time_s: float, track_class: int) -> Decision:
        """A track-class message (an FRA class, :data:`~ridepsd.model.spectra.FRA_CLASSES`)
        at ``time_s``."""
        self.counts["class_messages"] += 1
        if (
            isinstance(track_class, bool)
            or not isinstance(track_class, int)
            or track_class not in FRA_CLASSES
        ):
            return self._reject("class_out_of_range", _not_a_class(track_class))
        self.track_class = int(track_class)
        self.class_from_input = True
        self.last_input_s = time_s
        return self._decide(time_s)

    def on_estimated_class(self, time_s: float, track_class: int) -> Decision:
        """The most probable class estimated from measured accelerations at ``time_s``:
        the class predictions use while no track-class message has been accepted (a
        class input, once there, always wins: ``ignored``)."""
        self.counts["class_estimates"] += 1
        if self.class_from_input:
            return Decision(Action.IGNORED, reason="a track-class input is present")
        if int(track_class) not in FRA_CLASSES:
            return self._reject("class_out_of_range", _not_a_class(track_class))
        self.track_class = int(track_class)
        return self._decide(time_s)

    def defer(self) -> None:
        """The last ``publish`` could not be answered yet (its grid speeds are still being
        computed): publish at the next message, whatever the hysteresis says."""
        self.published = None
        self.counts["not_ready"] += 1

    def poll(self, time_s: float) -> Decision:
        """Re-decide without a new message (publishes a rate-limited pending change)."""
        return self._decide(time_s)

    def stale(self, time_s: float) -> bool:
        """True when no accepted input arrived for ``input_timeout_s``."""
        return self.last_input_s is None or (
            time_s - self.last_input_s > self.settings.input_timeout_s
        )

    def _reject(self, reason: str, text: str) -> Decision:
        self.counts[f"rejected_{reason}"] += 1
        return Decision(Action.REJECT, reason=text)

    def _decide(self, time_s: float) -> Decision:
        s = self.settings
        if self.speed_mps is None or self.track_class is None:
            missing = "speed" if self.speed_mps is None else "track class"
            return Decision(Action.WAITING, reason=f"no {missing} received yet")
        speed, track_class = self.speed_mps, self.track_class
        if speed < s.standstill_mps:
            self.published = None  # moving off again republishes at once
            return Decision(Action.STANDSTILL, speed, track_class, f"standstill ({speed:.3g} m/s)")
        low, high = s.grid_mps
        if not low <= speed <= high:
            self.counts["rejected_outside_grid"] += 1
            return Decision(
                Action.OUTSIDE_GRID,
                speed,
                track_class,
                f"speed {speed:.4g} m/s is outside the predictor grid {low:.4g}-{high:.4g} m/s",
            )
        if self.published is not None:
            last_speed, last_class, last_time = self.published
            if last_class == track_class and abs(speed - last_speed) <= s.speed_hysteresis_mps:
                return Decision(Action.UNCHANGED, speed, track_class)
            if time_s - last_time < 1.0 / s.max_rate_hz:
                self.counts["rate_limited"] += 1
                return Decision(Action.RATE_LIMITED, speed, track_class)
        self.published = (speed, track_class, time_s)
        self.counts["published"] += 1
        return Decision(Action.PUBLISH, speed, track_class)


def _not_a_class(track_class) -> str:
    return f"track class {track_class!r} is not {FRA_CLASSES[0]}..{FRA_CLASSES[-1]}"
