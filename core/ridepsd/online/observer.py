"""Online observation: measured sample streams and the speed in, one estimate per section
of track out.

Framework free, so that the live node and offline bag analysis run the same code on the
same messages in the same order and get the same estimates, bit for bit. Times are the
messages' stamps (s); nothing depends on when a message arrives.

- **Speed** messages (t, v) define the track distance: the speed is linear between
  messages and integrated exactly (trapezoid). Sections are consecutive stretches of
  ``sections.section_length_m``; the first starts at the first speed message. A speed
  message that is not finite or negative, or older than the last one, is rejected
  (counted); a silence longer than ``speed_timeout_s``, or a speed below
  ``sections.min_speed_mps`` (standstill), abandons the section being filled (counted)
  and the next one starts when the speed is back.
- **Sample** batches (first-sample stamp, sample rate, values) per channel, one sample or
  thousands: each sample gets its index on the channel's own grid (stamp x rate,
  rounded), so gaps become NaN (``<channel>:gap_samples``), samples behind the ones
  already taken are dropped (``<channel>:out_of_order``), a batch at another rate than
  the channel's is refused (``<channel>:wrong_rate``), and a jump of more than
  ``max_gap_s`` restarts the channel's grid instead of filling it (``<channel>:restarts``).
- A section **closes** when the speed has passed its end and every channel has delivered
  samples up to the time it was passed, or ``channel_timeout_s`` later (by the newest
  stamp seen) for a channel that stopped: its missing samples are NaN. At closing every
  channel's samples are checked (:func:`ridepsd.estimation.records.mark_bad_samples`:
  non-finite, saturated, stalled), a channel whose mean is off zero by more than
  ``max_offset_mps2`` (a unit error, gravity not removed) is dropped from the section
  (``<channel>:offset``), and the Welch spectra are taken
  (:func:`ridepsd.estimation.spectra.channel_spectrum`) — the same as offline
  :func:`ridepsd.estimation.spectra.section_spectra`, to rounding, on a record of one rate
  at constant speed, with the cross-spectra of its transmissibility pairs
  (:func:`ridepsd.estimation.spectra.cross_spectrum`) for two channels on one sample grid.

:func:`estimate_observed` then estimates a closed section
(:func:`ridepsd.estimation.roughness.estimate_section`) and drops a channel whose own
roughness scale is implausible (more than ``max_level_db`` from the configured spectrum:
FRA classes 1-6 span 8 dB on either side of class 4; a factor 1000 is a unit error).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field, replace

import numpy as np

from ridepsd.errors import NotPreparedError
from ridepsd.estimation.models import GainSource
from ridepsd.estimation.records import RecordChecks, mark_bad_samples
from ridepsd.estimation.roughness import EstimatorOptions, SectionEstimate, estimate_section
from ridepsd.estimation.spectra import (
    SectionOptions,
    SectionSpectra,
    channel_spectrum,
    cross_spectrum,
)
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import ModelParameters

__all__ = ["Observation", "Observer", "ObserverSettings", "StreamSpec", "estimate_observed"]


@dataclass(frozen=True)
class StreamSpec:
    """One measured channel's sensor.

    Attributes
    ----------
    sample_rate_hz : float
        Its sample rate, Hz.
    full_scale_mps2 : float or None
        Its range, m/s²: samples at or beyond it are saturated (None: saturation is
        recognised by runs at the section's largest magnitude).
    """

    sample_rate_hz: float
    full_scale_mps2: float | None = None

    def __post_init__(self):
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz = {self.sample_rate_hz!r}: need > 0")
        if self.full_scale_mps2 is not None and not self.full_scale_mps2 > 0:
            raise ValueError(f"full_scale_mps2 = {self.full_scale_mps2!r}: need > 0 or None")


@dataclass(frozen=True)
class ObserverSettings:
    """What an :class:`Observer` watches and how.

    Attributes
    ----------
    streams : dict of str -> StreamSpec
        The measured channels (names of :data:`ridepsd.model.channels.MEASURABLE_CHANNELS`).
    sections : SectionOptions
    checks : RecordChecks
        ``full_scale`` is taken from the streams.
    estimator : EstimatorOptions
    channel_timeout_s : float
        A channel this far behind the newest stamp at a section's end has stopped.
    speed_timeout_s : float
        Speed messages further apart leave the distance unknown.
    max_gap_s : float
        A channel's jump beyond this restarts its sample grid.
    max_offset_mps2 : float
        A channel whose section mean is further from 0 is dropped from the section.
    max_level_db : float
        A channel whose own roughness scale is further from the configured is dropped.
    """

    streams: dict
    sections: SectionOptions = field(default_factory=SectionOptions)
    checks: RecordChecks = field(default_factory=RecordChecks)
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    channel_timeout_s: float = 2.0
    speed_timeout_s: float = 1.0
    max_gap_s: float = 10.0
    max_offset_mps2: float = 1.0
    max_level_db: float = 20.0

    def __post_init__(self):
        if not self.streams:
            raise ValueError("streams: name at least one measured channel")
        unknown = sorted(set(self.streams) - set(MEASURABLE_CHANNELS))
        if unknown:
            raise ValueError(
                f"channels {unknown} cannot be measured; allowed: {', '.join(MEASURABLE_CHANNELS)}"
            )
        for name in ("channel_timeout_s", "speed_timeout_s", "max_gap_s", "max_offset_mps2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)!r}: need > 0")

    @property
    def record_checks(self) -> RecordChecks:
        """The sample checks with every stream's full scale."""
        full_scale = {
            name: spec.full_scale_mps2
            for name, spec in self.streams.items()
            if spec.full_scale_mps2 is not None
        }
        return replace(self.checks, full_scale={**self.checks.full_scale, **full_scale})


class _Stream:
    """One channel's samples on its own index grid: index k is at origin + k / fs."""

    def __init__(self, name: str, spec: StreamSpec):
        self.name, self.fs = name, spec.sample_rate_hz
        self.origin_s: float | None = None
        self.base = 0  # index of values[0]
        self.values = np.empty(0)
        self.newest_s = -math.inf

    @property
    def next_index(self) -> int:
        return self.base + self.values.size

    def time_of(self, index: int) -> float:
        return self.origin_s + index / self.fs

    def index_at(self, time_s: float) -> int:
        """First index at or after ``time_s``."""
        return math.ceil((time_s - self.origin_s) * self.fs - 1e-6)

    def take(self, start_s: float, values: np.ndarray, counts: Counter, max_gap_s: float) -> None:
        if self.origin_s is None:
            self.origin_s = start_s
        first = round((start_s - self.origin_s) * self.fs)
        gap = first - self.next_index
        if gap > max_gap_s * self.fs:  # a long silence: a new grid, nothing filled
            counts[f"{self.name}:restarts"] += 1
            self.origin_s, first, gap = start_s, 0, 0
            self.base, self.values = 0, np.empty(0)
        if first < self.next_index:  # behind what was taken: dropped
            late = min(self.next_index - first, values.size)
            counts[f"{self.name}:out_of_order"] += late
            values, first = values[late:], first + late
            if values.size == 0:
                return
            gap = 0
        if gap > 0:
            counts[f"{self.name}:gap_samples"] += gap
            values = np.concatenate([np.full(gap, np.nan), values])
        self.values = np.concatenate([self.values, values])
        self.newest_s = max(self.newest_s, self.time_of(self.next_index - 1))

    def cut(self, k0: int, k1: int) -> np.ndarray:
        """Samples k0..k1-1 (NaN where there are none) and forget those before k1."""
        out = np.full(k1 - k0, np.nan)
        lo, hi = max(k0, self.base), min(k1, self.next_index)
        if hi > lo:
            out[lo - k0 : hi - k0] = self.values[lo - self.base : hi - self.base]
        keep = max(k1 - self.base, 0)
        self.values = self.values[keep:]
        self.base += keep
        return out


class Observer:
    """Sections of measured spectra from sample streams and the speed (module docstring).

    Examples
    --------
    Two 200 m sections at 20 m/s from one axle-box channel at 2048 Hz, fed in batches:

    >>> import numpy as np
    >>> observer = Observer(ObserverSettings(streams={"wheel1_acc": StreamSpec(2048.0)}))
    >>> rng = np.random.default_rng(0)
    >>> closed = []
    >>> for k in range(210):  # 21 s in 0.1 s steps
    ...     closed += observer.on_speed(0.1 * k, 20.0)
    ...     closed += observer.on_samples("wheel1_acc", 0.1 * k, 2048.0, rng.normal(size=205))
    >>> [(s.index, s.start_m, s.end_m) for s in closed]
    [(0, 0.0, 200.0), (1, 200.0, 400.0)]
    >>> closed[0].spectra["wheel1_acc"].segments
    15
    """

    def __init__(self, settings: ObserverSettings):
        self.settings = settings
        self._checks = settings.record_checks
        self.counts: Counter = Counter()
        self._streams = {name: _Stream(name, spec) for name, spec in settings.streams.items()}
        self._times: list[float] = []  # speed messages of the section being filled
        self._speeds: list[float] = []
        self._distances: list[float] = []
        self._start: tuple[float, float] | None = None  # (time, distance) of its start
        self._index = 0
        self.newest_s = -math.inf

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(self._streams)

    def on_speed(self, time_s: float, speed_mps: float) -> list[SectionSpectra]:
        """A speed message (m/s, stamp ``time_s``); returns the sections it closes."""
        self.counts["speed_messages"] += 1
        if not (math.isfinite(speed_mps) and speed_mps >= 0 and math.isfinite(time_s)):
            self.counts["speed_rejected"] += 1
            return []
        if self._times and time_s <= self._times[-1]:
            self.counts["speed_out_of_order"] += 1
            return []
        self.newest_s = max(self.newest_s, time_s)
        if self._times and time_s - self._times[-1] > self.settings.speed_timeout_s:
            self._abandon("speed_gap")
        if speed_mps < self.settings.sections.min_speed_mps:
            self._abandon("standstill")
            return []
        if self._start is None:
            self._start = (time_s, self._distances[-1] if self._distances else 0.0)
            self._times, self._speeds, self._distances = [time_s], [speed_mps], [self._start[1]]
            return self._close_ready()
        dt = time_s - self._times[-1]
        self._distances.append(self._distances[-1] + 0.5 * (self._speeds[-1] + speed_mps) * dt)
        self._times.append(time_s)
        self._speeds.append(speed_mps)
        return self._close_ready()

    def on_samples(
        self, name: str, start_s: float, sample_rate_hz: float, values
    ) -> list[SectionSpectra]:
        """A batch of ``name``'s samples (m/s², first at ``start_s``, at
        ``sample_rate_hz``); returns the sections it closes."""
        stream = self._streams.get(name)
        if stream is None:
            raise ValueError(f"channel {name!r} is not observed; observed: {self.channels}")
        values = np.asarray(values, dtype=float).ravel()
        self.counts[f"{name}:batches"] += 1
        if not math.isclose(sample_rate_hz, stream.fs, rel_tol=1e-6) or not math.isfinite(start_s):
            self.counts[f"{name}:wrong_rate"] += 1
            return []
        stream.take(start_s, values, self.counts, self.settings.max_gap_s)
        self.newest_s = max(self.newest_s, stream.newest_s)
        if self._start is None and stream.origin_s is not None:
            # no section being filled (no speed yet, standstill): keep only what a section
            # starting with the next speed message could need
            horizon = (
                self.newest_s - self.settings.speed_timeout_s - self.settings.channel_timeout_s
            )
            k = stream.index_at(horizon)
            if k > stream.base:
                self.counts[f"{name}:outside_sections"] += min(k, stream.next_index) - stream.base
                stream.cut(k, k)
        return self._close_ready()

    # ---- sections ---------------------------------------------------------------------
    def _abandon(self, reason: str) -> None:
        if self._start is not None and len(self._times) > 1:
            self.counts[f"sections_abandoned:{reason}"] += 1
        last = self._distances[-1] if self._distances else 0.0
        self._start = None
        self._times, self._speeds, self._distances = [], [], [last]

    def _end_time(self, end_m: float) -> float | None:
        """When the distance reached ``end_m`` (None: not yet)."""
        d = self._distances
        if d[-1] < end_m:
            return None
        k = int(np.searchsorted(d, end_m))  # d[k-1] < end_m <= d[k]
        if k == 0:
            return self._times[0]
        t0, v0, v1 = self._times[k - 1], self._speeds[k - 1], self._speeds[k]
        dt = self._times[k] - t0
        a = (v1 - v0) / dt
        remaining = end_m - d[k - 1]
        # v0 tau + a tau² / 2 = remaining, the stable root
        return t0 + 2.0 * remaining / (v0 + math.sqrt(max(v0 * v0 + 2.0 * a * remaining, 0.0)))

    def _close_ready(self) -> list[SectionSpectra]:
        out = []
        while self._start is not None:
            start_s, start_m = self._start
            end_m = start_m + self.settings.sections.section_length_m
            end_s = self._end_time(end_m)
            if end_s is None:
                break
            late = self.newest_s - end_s > self.settings.channel_timeout_s
            behind = [
                s
                for s in self._streams.values()
                if s.origin_s is None or s.time_of(s.next_index) < end_s
            ]
            if behind and not late:
                break
            for stream in behind:
                self.counts[f"{stream.name}:late_at_section_end"] += 1
            out.append(self._close(start_s, start_m, end_s, end_m))
        return out

    def _close(self, start_s, start_m, end_s, end_m) -> SectionSpectra:
        options = self.settings.sections
        spectra, discarded, kept = {}, {}, {}
        for name, stream in self._streams.items():
            if stream.origin_s is None:
                discarded[f"{name}:dropped"] = 1
                continue
            k0, k1 = stream.index_at(start_s), stream.index_at(end_s)
            before = max(k0 - stream.base, 0)
            if before:
                self.counts[f"{name}:outside_sections"] += before
            x = stream.cut(k0, k1)
            if x.size < 2:
                discarded[f"{name}:dropped"] = 1
                continue
            infinite = np.isinf(x)
            self.counts[f"{name}:nonfinite"] += int(np.count_nonzero(infinite))
            x[infinite] = np.nan
            x = mark_bad_samples(name, x, self._checks, self.counts)
            nonfinite = int(np.count_nonzero(np.isnan(x)))
            self.counts[f"{name}:bad_or_missing_samples"] += nonfinite  # every reason
            good = x[np.isfinite(x)]
            if good.size and abs(float(good.mean())) > self.settings.max_offset_mps2:
                self.counts[f"{name}:offset"] += 1
                discarded[f"{name}:offset"] = 1
                discarded[f"{name}:dropped"] = 1
                continue
            times = stream.origin_s + np.arange(k0, k1) / stream.fs
            speed = np.interp(times, self._times, self._speeds)
            result = channel_spectrum(name, x, speed, stream.fs, options, discarded)
            if result is not None:
                spectra[name] = result
            kept[name] = (x, speed, stream.fs, times[0])
        section = SectionSpectra(
            index=self._index,
            start_m=float(start_m),
            end_m=float(end_m),
            start_s=float(start_s),
            end_s=float(end_s),
            speed_mps=float((end_m - start_m) / (end_s - start_s)),
            spectra=spectra,
            discarded=discarded,
            cross=_cross_spectra(kept, options),
        )
        self._index += 1
        self.counts["sections_closed"] += 1
        # the next section starts here; speed messages before the end are not needed
        k = max(int(np.searchsorted(self._times, end_s, side="right")) - 1, 0)
        self._times, self._speeds = self._times[k:], self._speeds[k:]
        self._distances = self._distances[k:]
        self._start = (end_s, end_m)
        return section


def _cross_spectra(kept: dict, options: SectionOptions) -> dict:
    """The section's cross-spectra of ``options.transmissibility_pairs`` from the kept
    channels ({name: (samples, speed, rate, first sample's time)}), as
    :func:`~ridepsd.estimation.spectra.section_spectra` takes them: for a pair sampled on
    one grid (equal rates, first samples within half a sample, equal lengths) only."""
    out = {}
    for pair in options.transmissibility_pairs:
        if not all(c in kept for c in pair):
            continue
        (x, speed, fs, t0), (y, _, fs_y, t0_y) = kept[pair[0]], kept[pair[1]]
        if fs == fs_y and abs(t0 - t0_y) < 0.5 / fs and x.size == y.size:
            found = cross_spectrum(tuple(pair), x, y, speed, fs, options)
            if found is not None:
                out[tuple(pair)] = found
    return out


def estimate_observed(
    section: SectionSpectra,
    gains: GainSource,
    params: ModelParameters,
    settings: ObserverSettings,
    counts: Counter | None = None,
    previous: tuple = (),
) -> SectionEstimate | None:
    """The estimate of a closed section, or None when no channel is left.

    A channel whose own roughness scale is more than ``settings.max_level_db`` from the
    configured spectrum is dropped (counted ``<channel>:implausible_level`` in ``counts``)
    and the section estimated again without it. ``previous``: the estimates before it
    (:func:`ridepsd.estimation.roughness.estimate_section`).
    """
    counts = counts if counts is not None else Counter()
    spectra, discarded = dict(section.spectra), dict(section.discarded)
    while spectra:
        current = replace(section, spectra=dict(spectra), discarded=dict(discarded))
        estimate = estimate_section(current, gains, params, settings.estimator, previous=previous)
        implausible = [
            name
            for name, fit in estimate.channels.items()
            if not (fit.theta > 0 and abs(10 * np.log10(fit.theta)) <= settings.max_level_db)
        ]
        if not implausible:
            return estimate if estimate.roughness is not None else None
        for name in implausible:
            counts[f"{name}:implausible_level"] += 1
            discarded[f"{name}:implausible_level"] = 1
            del spectra[name]
    return None


MAX_WAITING = 100  # closed sections kept while their gains are not ready (20 km of track)


class Observation:
    """An :class:`Observer` and the estimation of the sections it closes: what the node
    and offline bag analysis both run.

    A closed section waits (in order) while the gain source raises
    :class:`~ridepsd.errors.NotPreparedError` (the predictor's grid speeds it needs are
    still being computed) and is estimated by the first call after they are ready; a
    section whose speed is outside the gain source's range is dropped
    (``sections_outside_model``), one with no usable channel too
    (``sections_without_estimate``). Nothing is estimated out of order.

    Parameters
    ----------
    settings : ObserverSettings
    gains : callable
        Gain source, ``speed_mps -> UnitGains`` (e.g. :meth:`Predictor.unit_gains`).
    params : ModelParameters

    Examples
    --------
    A synthetic record of three 200 m sections at 30 m/s (A_v 1.27 x fra4's: class 3),
    sent as 1 s batches with the speed at 10 Hz; the third section would close with the
    next data:

    >>> from ridepsd import monitor_parameters
    >>> from ridepsd.estimation.models import fixed_gains
    >>> from ridepsd.estimation.synthesis import RouteSection, synthesize_route
    >>> params = monitor_parameters()
    >>> gains = fixed_gains(params)
    >>> record, truth = synthesize_route([RouteSection(30.0, 1.27)] * 3, gains, seed=1)
    >>> settings = ObserverSettings(streams={c: StreamSpec(2048.0) for c in record.channels})
    >>> observation = Observation(settings, gains, params)
    >>> found = []
    >>> for i in range(0, record.n_samples, 2048):
    ...     t0 = float(record.time_s[i])
    ...     for k in range(10):
    ...         found += observation.on_speed(t0 + 0.1 * k, 30.0)
    ...     for name, x in record.channels.items():
    ...         found += observation.on_samples(name, t0, 2048.0, x[i : i + 2048])
    >>> [(e.section.index, e.roughness.most_probable_class) for e in found]
    [(0, 3), (1, 3)]
    """

    def __init__(self, settings: ObserverSettings, gains: GainSource, params: ModelParameters):
        self.observer = Observer(settings)
        self.gains, self.params = gains, params
        self.pending: list[SectionSpectra] = []
        # the estimates the next section's vehicle-fault flag accumulates
        self.recent: deque = deque(maxlen=max(settings.estimator.fault_window - 1, 0))

    @property
    def settings(self) -> ObserverSettings:
        return self.observer.settings

    @property
    def counts(self) -> Counter:
        return self.observer.counts

    def on_speed(self, time_s: float, speed_mps: float) -> list[SectionEstimate]:
        """A speed message; the sections estimated now."""
        self._wait(self.observer.on_speed(time_s, speed_mps))
        return self.estimate_pending()

    def on_samples(self, name: str, start_s: float, sample_rate_hz: float, values):
        """A batch of samples; the sections estimated now."""
        self._wait(self.observer.on_samples(name, start_s, sample_rate_hz, values))
        return self.estimate_pending()

    def _wait(self, closed: list[SectionSpectra]) -> None:
        """Queue closed sections; beyond :data:`MAX_WAITING` (the grid never comes: a
        failed precompute) the oldest are dropped and counted, so memory stays bounded."""
        self.pending += closed
        excess = len(self.pending) - MAX_WAITING
        if excess > 0:
            self.counts["sections_dropped_waiting"] += excess
            del self.pending[:excess]

    def reject(self, name: str, reason: str) -> None:
        """Count a message of ``name`` refused before it reached the observer."""
        self.counts[f"{name}:{reason}"] += 1

    def estimate_pending(self) -> list[SectionEstimate]:
        """Estimate the waiting sections whose gains are ready, in order."""
        out = []
        while self.pending:
            section = self.pending[0]
            try:
                estimate = estimate_observed(
                    section,
                    self.gains,
                    self.params,
                    self.settings,
                    self.counts,
                    previous=tuple(self.recent),
                )
            except NotPreparedError:
                break
            except ValueError:
                self.counts["sections_outside_model"] += 1
                estimate = None
            else:
                if estimate is None:
                    self.counts["sections_without_estimate"] += 1
            self.pending.pop(0)
            if estimate is not None:
                self.counts["sections_estimated"] += 1
                self.recent.append(estimate)
                out.append(estimate)
        return out
