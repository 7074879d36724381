"""Speed-indexed predictor: precompute once per grid speed, answer (speed, spectrum) fast.

For every grid speed the moving-vehicle solver's **unit-spectrum responses** (output PSD
per unit input PSD at 17 instants of the sleeper period, all channels) are computed on a
speed-specific frequency grid (the fixed output grid plus the sleeper-passing multiples
and the 1 m spectrum switch of that speed), over a band widened by the largest ratio
between neighbouring grid speeds. They are cached on disk (:mod:`ridepsd.online.cache`). A
track class or spectrum then only multiplies them (eq. 59).

**Between grid speeds** the query interpolates at fixed *wavenumber* (f / v): the
wheelbase filtering (time lags t_i = d_i / v) and the sleeper-passing harmonics (at
multiples of 1/l in wavenumber) are exact there, only the vehicle and track resonances
(fixed in f) move. With cubic Lagrange weights c_n over the 4 grid speeds around v,

    gain_v(f) = sum_n c_n gain_n(f v_n / v)

and, because S_t(f; v) df = S_s(2 pi f / v) 2 pi df / v is invariant under that mapping,
the variance over the band [f1, f2] is exactly the same blend of each neighbour's
variance over its mapped band [f1 v_n / v, f2 v_n / v] (linear interpolation left
wheel-force errors of 1.8 % at mid-grid with 5 km/h steps; the cubic one is measured in
the tests). At a grid speed the result is
that speed's exact one. **Outside the grid** the query raises ValueError (no silent
extrapolation); everywhere the same rule applies.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
import warnings
from collections import OrderedDict
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field

import numpy as np

from ridepsd.errors import CacheWarning, NotPreparedError, UndampedRailWarning
from ridepsd.estimation.models import UnitGains, blend_gains
from ridepsd.grids import (
    P2_BAND_HZ,
    P2_BAND_STEP_HZ,
    WAVENUMBER_POINTS_PER_BAY,
    band_weights,
    frequency_grid,
    interpolate_rows,
    lagrange_weights,
)
from ridepsd.indicators.ride import IndicatorSettings, IndicatorWeights, ride_indicators
from ridepsd.model.channels import CHANNELS, MEASURABLE_CHANNELS, PREDICTED_CHANNELS
from ridepsd.model.params import ModelParameters, monitor_parameters
from ridepsd.model.spectra import FRA_CLASSES, TrackSpectrum, spectrum_by_name
from ridepsd.online.cache import ResponseCache, cache_key, default_cache_dir
from ridepsd.online.workers import terminate_workers, worker_pool
from ridepsd.results import SpectralResult, period_channel_spectra
from ridepsd.solvers.moving import SOLVERS, MovingOptions, moving_unit_response
from ridepsd.solvers.pem import DEFAULT_SAMPLES, DEFAULT_STEPS_PER_CYCLE

__all__ = [
    "DEFAULT_SPEEDS",
    "PREDICTOR_RING_CELLS",
    "Predictor",
    "PredictorConfig",
    "exact_result",
    "precompute_speed",
    "speed_grid_kmh",
]


DEFAULT_SPEEDS = "20:80:1,82.5:150:2.5,155:400:5"

# Floquet ring cells of the predictor. With the monitor's damped rail, against m = 160:
# every channel and period statistic within 0.14 % at m = 40, but up to 3.5 % at the
# paper's m = 20 (the rail under the wheel between sleepers, and wheel1_acc at 302 km/h;
# 42, 100, 118.75, 302 km/h; scripts/ring_convergence.py).
PREDICTOR_RING_CELLS = 40


UNDAMPED_RAIL_WARNING = (
    "the rail has no damping (rail_damping = rail_stiffness_damping = 0, as in the paper): "
    "the rail acceleration under the wheel between sleepers (rail1_acc period statistics) "
    "then depends on the ring size and the frequency grid by several percent; "
    "ridepsd.model.params.monitor_parameters() damps it"
)


def speed_grid_kmh(text: str) -> tuple[float, ...]:
    """Speeds in km/h from ``'start:stop:step'`` (stop included), ``'80,160,250'``, or
    comma-separated pieces of both (``'20:80:1,82.5:150:2.5,155:400:5'``)."""
    speeds = []
    try:
        for piece in text.split(","):
            if ":" in piece:
                start, stop, step = (float(x) for x in piece.split(":"))
                if step <= 0 or stop < start:
                    raise ValueError
                count = round((stop - start) / step) + 1
                speeds += [float(start + i * step) for i in range(count)]
            else:
                speeds.append(float(piece))
    except ValueError:
        raise ValueError(
            f"speed grid {text!r}: expected 'start:stop:step' or 'v1,v2,...' in km/h"
        ) from None
    return tuple(sorted(set(speeds)))


@dataclass(frozen=True)
class PredictorConfig:
    """Everything that defines the precomputed responses (and so the cache key).

    Speeds in km/h (at the edge, like the CLI); band in Hz. ``n_log`` log points make
    the output grid (the PSDs a query returns) and the base of each grid speed's
    quadrature grid, to which ``quadrature_points_per_bay`` points per 1/l of
    wavenumber are added above 200 Hz (:func:`ridepsd.grids.frequency_grid`). Against
    9600 log points, the rail acceleration under the wheel moved by up to 0.8 % with
    the log grid alone (0.36 % with 2400 log points), by 0.06 % with 24 per bay added
    (25, 77, 119, 302 km/h).

    Examples
    --------
    >>> from ridepsd import PredictorConfig
    >>> config = PredictorConfig()  # the default: 139 speeds, 20-400 km/h
    >>> len(config.speeds_kmh), config.speeds_kmh[0], config.speeds_kmh[-1], config.solver
    (139, 20.0, 400.0, 'harmonic')
    >>> PredictorConfig(speeds_kmh=(100.0, 120.0), n_log=120, f_max_hz=200.0).m
    40
    """

    speeds_kmh: tuple[float, ...] = speed_grid_kmh(DEFAULT_SPEEDS)
    f_min_hz: float = 0.5
    f_max_hz: float = 2000.0
    n_log: int = 1200
    quadrature_points_per_bay: int = WAVENUMBER_POINTS_PER_BAY
    m: int = PREDICTOR_RING_CELLS
    solver: str = "harmonic"
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE
    harmonics: int = 4
    n_samples: int = DEFAULT_SAMPLES
    channels: tuple[str, ...] = PREDICTED_CHANNELS

    def __post_init__(self):
        speeds = np.asarray(self.speeds_kmh, dtype=float)
        if speeds.size < 1 or np.any(~(speeds > 0)) or np.any(np.diff(speeds) <= 0):
            raise ValueError(f"speeds_kmh {self.speeds_kmh}: need increasing speeds > 0")
        if not 0 < self.f_min_hz < self.f_max_hz:
            raise ValueError(f"band ({self.f_min_hz}, {self.f_max_hz}) Hz: need 0 < f_min < f_max")
        points = self.quadrature_points_per_bay
        if not (isinstance(points, int) and points >= 0):
            raise ValueError(f"quadrature_points_per_bay = {points!r}: need an integer >= 0")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver = {self.solver!r}; allowed: {', '.join(SOLVERS)}")
        unknown = set(self.channels) - set(CHANNELS)
        if unknown:
            raise ValueError(f"unknown channels {sorted(unknown)}; allowed: {', '.join(CHANNELS)}")

    @property
    def moving_options(self) -> MovingOptions:
        """The solver options of every grid speed."""
        return MovingOptions(
            solver=self.solver,
            m=self.m,
            steps_per_cycle=self.steps_per_cycle,
            n_samples=self.n_samples,
            harmonics=self.harmonics,
        )

    @property
    def widening(self) -> float:
        """Factor by which each speed's band is widened (largest neighbour speed ratio)."""
        speeds = np.asarray(self.speeds_kmh)
        return float(np.max(speeds[1:] / speeds[:-1])) if speeds.size > 1 else 1.0


def _output_grid(config: PredictorConfig) -> np.ndarray:
    """The fixed output frequency grid (Hz): log points plus the P2 band."""
    log = np.geomspace(config.f_min_hz, config.f_max_hz, config.n_log)
    lo, hi = P2_BAND_HZ
    band = np.arange(lo, hi + 0.5 * P2_BAND_STEP_HZ, P2_BAND_STEP_HZ)
    band = band[(band >= config.f_min_hz) & (band <= config.f_max_hz)]
    return np.unique(np.concatenate([log, band]))


def _speed_grid(params: ModelParameters, config: PredictorConfig, speed_mps: float):
    """Frequencies (Hz) computed at one grid speed: the widened band, accurate points."""
    widen = config.widening
    lo, hi = config.f_min_hz / widen, config.f_max_hz * widen
    output = _output_grid(config)
    grid = frequency_grid(
        lo,
        hi,
        config.n_log,
        speed_mps=speed_mps,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=(speed_mps / 1.0,),  # the 1 m switch of the combined spectra
        points_per_bay=config.quadrature_points_per_bay,
    )
    return np.unique(np.concatenate([grid, output]))


def _compute(params: ModelParameters, config: PredictorConfig, speed_mps: float):
    """(frequencies, gain (K+1, n_channels, n_freq)) at one grid speed."""
    frequencies = _speed_grid(params, config, speed_mps)
    result_gain = _unit_gain(params, config, speed_mps, frequencies)
    return frequencies, result_gain


# threads that read and verify cache files at a warm start (one per core: measured on
# 2 cores, 1.16 s with one thread, 0.76 s with two, 0.82 s with four)
_LOAD_THREADS = min(4, os.cpu_count() or 1)
_CANCEL_POLL_S = 0.2  # how soon a running prepare notices a cancel from another thread

# Unit-spectrum responses are stored (on disk and in memory) in single precision: a
# relative rounding of 6e-8 is far below any model or quadrature error, and it halves
# the memory of the default grid. Exact reference results are rounded the same way.
GAIN_DTYPE = np.float32


def _unit_gain(params, config, speed_mps, frequencies):
    response, _ = moving_unit_response(
        params, speed_mps, frequencies, options=config.moving_options, channels=config.channels
    )
    return response.gain.astype(GAIN_DTYPE)


def _key(params: ModelParameters, config: PredictorConfig, speed_kmh: float) -> str:
    fields = dataclasses.asdict(config)
    fields.pop("speeds_kmh")
    fields["widening"] = config.widening  # depends on the whole speed grid
    return cache_key(
        {"params": dataclasses.asdict(params), "config": fields, "speed_kmh": speed_kmh}
    )


def precompute_speed(
    params: ModelParameters, config: PredictorConfig, speed_kmh: float, cache_dir
) -> float:
    """Compute one grid speed of ``config`` and write its cache file (atomically) under
    ``cache_dir``; returns ``speed_kmh``. What :meth:`Predictor.prepare` runs per speed,
    usable from any process or cluster worker."""
    frequencies, gain = _compute(params, config, speed_kmh / 3.6)
    ResponseCache(cache_dir).save(
        _key(params, config, speed_kmh), {"frequencies_hz": frequencies, "gain": gain}
    )
    return speed_kmh


def _worker(args):
    """One grid speed in a worker: ``(speed_kmh, None, None)`` once its cache file is
    written, or ``(speed_kmh, arrays, reason)`` when the cache cannot take it (read-only
    or full), so the caller keeps the result in memory."""
    params, config, speed_kmh, cache_dir = args
    frequencies, gain = _compute(params, config, speed_kmh / 3.6)
    arrays = {"frequencies_hz": frequencies, "gain": gain}
    try:
        ResponseCache(cache_dir).save(_key(params, config, speed_kmh), arrays)
    except OSError as error:
        return speed_kmh, arrays, f"{type(error).__name__}: {error}"
    return speed_kmh, None, None


@dataclass
class _SpeedData:
    speed_mps: float
    frequencies_hz: np.ndarray
    gain: np.ndarray
    log_frequencies: np.ndarray = field(init=False)
    gain_rows: np.ndarray = field(init=False)  # (K+1) * n_channels rows, for one gemv

    def __post_init__(self):
        self.log_frequencies = np.log(self.frequencies_hz)
        self.gain_rows = np.ascontiguousarray(self.gain.reshape(-1, self.frequencies_hz.size))
        self._period_mean: UnitGains | None = None

    def period_mean(self, channels: tuple[str, ...]) -> UnitGains:
        """The measurable channels' period-mean gains (trapezoid over the K + 1 instants
        of the sleeper period; the gain's channel axis is ``channels``)."""
        if self._period_mean is None:
            trapezoid = np.ones(self.gain.shape[0])
            trapezoid[[0, -1]] = 0.5
            mean = np.tensordot(trapezoid / trapezoid.sum(), self.gain, axes=1).astype(float)
            gains = {c: mean[i] for i, c in enumerate(channels) if c in MEASURABLE_CHANNELS}
            self._period_mean = UnitGains(self.speed_mps, self.frequencies_hz, gains)
        return self._period_mean


class Predictor:
    """Precomputed moving-vehicle responses over a speed grid.

    Parameters
    ----------
    params : ModelParameters, optional
        Vehicle and track (default: :func:`ridepsd.model.params.monitor_parameters`, the paper's
        with a damped rail).
    config : PredictorConfig, optional
    cache_dir : path, optional
        Default :func:`ridepsd.online.cache.default_cache_dir`.
    indicator_settings : IndicatorSettings, optional
        How each query's comfort and safety indicators are evaluated (not cached: they
        are computed from the PSDs at query time).

    Call :meth:`prepare` (computes missing speeds, loads the rest) before :meth:`query`.

    Examples
    --------
    A two-speed grid on a light frequency grid (seconds to compute):

    >>> import tempfile
    >>> from ridepsd import Predictor, PredictorConfig
    >>> config = PredictorConfig(speeds_kmh=(100.0, 120.0), n_log=120, f_max_hz=200.0)
    >>> predictor = Predictor(config=config, cache_dir=tempfile.mkdtemp()).prepare(jobs=1)
    >>> result = predictor.query(110 / 3.6, 6)  # m/s, FRA class 6
    >>> f"{result.channels['body_acc'].period_std.mean:.3f} m/s^2"
    '0.116 m/s^2'
    >>> predictor.query(130 / 3.6, 6)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: speed 36.1... m/s is outside the precomputed grid 27.78-33.33 m/s (100-120 km/h)
    """

    def __init__(self, params=None, config=None, *, cache_dir=None, indicator_settings=None):
        self.params = params or monitor_parameters()
        if self.params.track.rail_undamped:
            warnings.warn(UNDAMPED_RAIL_WARNING, UndampedRailWarning, stacklevel=2)
        self.config = config or PredictorConfig()
        self.indicator_settings = indicator_settings or IndicatorSettings()
        self.cache = ResponseCache(cache_dir or default_cache_dir())
        self.frequencies_hz = _output_grid(self.config)
        self._log_output = np.log(self.frequencies_hz)
        self._indicator_weights = IndicatorWeights(self.frequencies_hz, self.indicator_settings)
        self._speeds_mps = np.asarray(self.config.speeds_kmh) / 3.6
        self._data: dict[int, _SpeedData] = {}
        # variance pieces per (spectrum, grid speed), the most recently used kept: a
        # query reuses those of its neighbours; memory stays bounded on a long run
        self._spectrum_cache = _RecentlyUsed(SPECTRUM_CACHE_SPECTRA * self._speeds_mps.size)
        self.timings_s: dict[str, float] = {}
        self._cancel = threading.Event()
        self._focus_mps: float | None = None
        self.cache_problem: str | None = None  # why results are kept in memory only

    @property
    def speeds_mps(self) -> np.ndarray:
        """Grid speeds, m/s."""
        return self._speeds_mps

    @property
    def ready(self) -> bool:
        """True when every grid speed is loaded."""
        return len(self._data) == self._speeds_mps.size

    def missing_speeds_kmh(self) -> list[float]:
        """Grid speeds whose cache file is absent or invalid (invalid ones are removed)."""
        wanted = [i for i in range(len(self.config.speeds_kmh)) if i not in self._data]
        # files read and verified on threads (reading and the checksum release the GIL):
        # the warm start of the default grid is 139 files, 518 MB
        with ThreadPoolExecutor(max_workers=_LOAD_THREADS) as pool:
            found = list(pool.map(self._read, wanted))
        return [
            self.config.speeds_kmh[index]
            for index, arrays in zip(wanted, found, strict=True)
            if not self._take_loaded(index, arrays)
        ]

    def prepare(self, *, jobs: int = 1, progress=None) -> Predictor:
        """Load every cached speed and compute (in ``jobs`` processes) the missing ones.

        The speeds the current :meth:`focus` needs are computed first, then the others
        nearest to it (without a focus: in grid order), so a live user gets the first
        answer after a few speeds rather than after the whole grid. Finished speeds are
        written to the cache one by one, so an interrupted run resumes where it stopped;
        if the cache cannot be written (read-only, full), the results are kept in
        memory, :attr:`cache_problem` says why and a :class:`CacheWarning` is issued
        once. ``progress(done, total)`` is called after each speed. :meth:`cancel` (from
        another thread) ends the workers at once and makes this return early.
        """
        self._cancel.clear()  # a cancel stops the prepare that runs when it comes
        start = time.perf_counter()
        pending = self.missing_speeds_kmh()
        self.timings_s["load_s"] = time.perf_counter() - start
        total, done = len(pending), 0
        start = time.perf_counter()
        pool = worker_pool(jobs) if jobs > 1 and total > 1 else None
        running = {}  # future -> speed (km/h)
        try:
            while pending or running:
                if pool is None:
                    finished = [_worker(self._task(self._next_speed(pending)))]
                else:
                    while pending and len(running) < jobs:
                        kmh = self._next_speed(pending)
                        running[pool.submit(_worker, self._task(kmh))] = kmh
                    ready = ()
                    while not ready and not self._cancel.is_set():
                        ready, _ = wait(running, _CANCEL_POLL_S, FIRST_COMPLETED)
                    finished = [future.result() for future in ready]
                    for future in ready:
                        del running[future]
                for kmh, arrays, problem in finished:
                    self._take(kmh, arrays, problem)
                    done += 1
                    if progress is not None:
                        progress(done, total)
                if self._cancel.is_set():
                    if pool is not None:
                        terminate_workers(pool)  # do not wait for the running speeds
                    break
        except BaseException:
            if pool is not None:
                terminate_workers(pool)  # Ctrl-C or an error: do not wait for running speeds
            raise
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
        self.timings_s["compute_s"] = time.perf_counter() - start
        return self

    def focus(self, speed_mps: float) -> None:
        """Tell a running (or later) :meth:`prepare` which speed (m/s) is wanted now: the
        grid speeds a query there needs are computed next. Ignored outside the grid."""
        speeds = self._speeds_mps
        if np.isfinite(speed_mps) and speeds[0] <= speed_mps <= speeds[-1]:
            self._focus_mps = float(speed_mps)

    def ready_for(self, speed_mps: float) -> bool:
        """True when a query at ``speed_mps`` (m/s, inside the grid) can be answered."""
        return all(i in self._data for i, _ in lagrange_weights(self._speeds_mps, speed_mps))

    def _next_speed(self, pending: list[float]) -> float:
        """Take the next speed (km/h) to compute from ``pending``: those the focus needs,
        then the nearest to it; in grid order without a focus."""
        focus = self._focus_mps
        if focus is None:
            return pending.pop(0)
        needed = {self.config.speeds_kmh[i] for i, _ in lagrange_weights(self._speeds_mps, focus)}
        best = min(pending, key=lambda kmh: (kmh not in needed, abs(kmh / 3.6 - focus)))
        pending.remove(best)
        return best

    def _task(self, speed_kmh: float) -> tuple:
        return (self.params, self.config, speed_kmh, self.cache.directory)

    def _take(self, speed_kmh: float, arrays, problem) -> None:
        """Load a speed a worker finished (from its file, or from memory)."""
        index = self.config.speeds_kmh.index(speed_kmh)
        if arrays is not None:
            self._keep_in_memory(problem)
            accepted = self._accept(index, arrays)
        else:
            accepted = self._load(index)
        if not accepted:
            raise RuntimeError(f"speed {speed_kmh} km/h: the file just written did not verify")

    def cancel(self) -> None:
        """Stop a running :meth:`prepare` (from another thread): within 0.2 s its own
        thread, which owns the worker pool, ends the workers (in-process, without a pool:
        after the speed being computed); what was finished stays loaded and cached."""
        self._cancel.set()

    def check_cache(self) -> str | None:
        """Try writing to the cache folder now (before any long work): None if it can be
        written, else the reason, which is also kept in :attr:`cache_problem` (results
        are then kept in memory only)."""
        try:
            self.cache.check_writable()
        except OSError as error:
            self.cache_problem = (
                f"cache {self.cache.directory} cannot be written ({type(error).__name__}: {error})"
            )
        return self.cache_problem

    def _keep_in_memory(self, problem: str) -> None:
        if self.cache_problem is None:
            self.cache_problem = f"cache {self.cache.directory} cannot be written ({problem})"
            warnings.warn(
                f"{self.cache_problem}: results are kept in memory only", CacheWarning, stacklevel=3
            )

    def _load(self, index: int) -> bool:
        return self._take_loaded(index, self._read(index))

    def _read(self, index: int) -> dict | None:
        """A speed's verified arrays from the cache, or None."""
        return self.cache.load(_key(self.params, self.config, self.config.speeds_kmh[index]))

    def _take_loaded(self, index: int, arrays: dict | None) -> bool:
        if arrays is None:
            return False
        if not self._accept(index, arrays):
            kmh = self.config.speeds_kmh[index]
            self.cache.discard(
                _key(self.params, self.config, kmh), "arrays do not match the configuration"
            )
            return False
        return True

    def _accept(self, index: int, arrays: dict) -> bool:
        """Take a speed's arrays if they fit the configuration."""
        n_k, n_c = self.config.n_samples + 1, len(self.config.channels)
        gain, frequencies = arrays.get("gain"), arrays.get("frequencies_hz")
        if (
            gain is None
            or frequencies is None
            or gain.dtype != GAIN_DTYPE
            or gain.shape[:2] != (n_k, n_c)
            or (gain.shape[2] != frequencies.size)
        ):
            return False
        self._data[index] = _SpeedData(self.config.speeds_kmh[index] / 3.6, frequencies, gain)
        return True

    def query(self, speed_mps: float, spectrum: int | str | TrackSpectrum) -> SpectralResult:
        """PSDs (t = 0, on :attr:`frequencies_hz`), stds and ride indicators
        (``result.indicators``, :mod:`ridepsd.indicators.ride`) of every channel.

        ``spectrum``: an FRA class 1-6 (the paper's combined spectrum ``fraN``), a name of
        :func:`ridepsd.model.spectra.spectrum_names`, or a TrackSpectrum. Raises ValueError for a
        speed outside the grid or an unknown spectrum, NotPreparedError if a grid speed it needs
        is not prepared yet (so a node can answer while :meth:`prepare` still runs).
        """
        track = _spectrum(spectrum)
        blend = self._blend(speed_mps)
        result = _combine(
            blend,
            speed_mps,
            track,
            self.config,
            self.frequencies_hz,
            self._log_output,
            self._spectrum_cache,
        )
        indicators = ride_indicators(
            result,
            self.params.static_wheel_load_n,
            self.indicator_settings,
            self._indicator_weights,
        )
        return dataclasses.replace(result, indicators=indicators)

    def unit_gains(self, speed_mps: float) -> UnitGains:
        """Period-mean output PSD per unit irregularity PSD at ``speed_mps`` (m/s), for
        the measurable channels among :attr:`config.channels`: what a Welch estimate over
        many sleeper periods measures (eq. 59 averaged over the period, trapezoid over the
        K + 1 instants), blended between grid speeds at fixed wavenumber exactly as
        :meth:`query` blends (see the module docstring). A gain source for
        :mod:`ridepsd.estimation` (``predictor.unit_gains`` is a callable
        ``speed_mps -> UnitGains``) that needs no solver run once the grid is ready.

        Raises ValueError outside the grid, NotPreparedError when a grid speed it needs is
        not prepared yet.
        """
        blend = self._blend(speed_mps)
        return blend_gains(
            [(data.period_mean(self.config.channels), w) for data, w in blend], speed_mps
        )

    def _blend(self, speed_mps: float) -> list[tuple[_SpeedData, float]]:
        """The grid speeds a result at ``speed_mps`` blends, with their cubic weights;
        ValueError outside the grid, NotPreparedError when one is not prepared yet."""
        speeds = self._speeds_mps
        if not (np.isfinite(speed_mps) and speeds[0] <= speed_mps <= speeds[-1]):
            raise ValueError(
                f"speed {speed_mps!r} m/s is outside the precomputed grid "
                f"{speeds[0]:.4g}-{speeds[-1]:.4g} m/s ({self.config.speeds_kmh[0]:g}-"
                f"{self.config.speeds_kmh[-1]:g} km/h)"
            )
        weights = lagrange_weights(speeds, speed_mps)
        missing = [self.config.speeds_kmh[i] for i, _ in weights if i not in self._data]
        if missing:
            raise NotPreparedError(
                f"grid speeds {missing} km/h are not prepared yet: call prepare() first",
                missing_kmh=tuple(missing),
            )
        return [(self._data[i], w) for i, w in weights]


def _combine(blend, speed_mps, track, config, frequencies_hz, log_output, spectrum_cache):
    """The result at ``speed_mps`` from weighted grid speeds (see the module docstring).

    ``blend``: (grid-speed data, cubic weight). The variances use all of them; the PSD
    curve (for display) blends the two bracketing speeds linearly.
    """
    variance = 0.0
    for data, weight in blend:
        ratio = data.speed_mps / speed_mps
        parts = spectrum_cache.get(
            (track.name, data.speed_mps), lambda d=data: _SpectrumParts(d, track, config)
        )
        variance = variance + weight * parts.variance(ratio)
    variance = variance.reshape(config.n_samples + 1, len(config.channels))
    gain_t0 = 0.0
    for data, weight in _bracketing(blend, speed_mps):
        gain_t0 = gain_t0 + weight * interpolate_rows(
            data.log_frequencies, data.gain[0], log_output + np.log(data.speed_mps / speed_mps)
        )
    input_psd = track.temporal_psd_per_hz(frequencies_hz, speed_mps)
    # cubic weights can undershoot in a steep valley of a PSD: a PSD is never negative
    psd = np.maximum(gain_t0, 0.0) * input_psd
    variance = np.maximum(variance, 0.0)
    channels = period_channel_spectra(config.channels, psd, variance)
    return SpectralResult(
        model="moving",
        speed_mps=float(speed_mps),
        spectrum=track.name,
        frequencies_hz=frequencies_hz,
        input_psd_per_hz=input_psd,
        channels=channels,
        settings={
            "solver": config.solver,
            "interpolated": len(blend) > 1,
            "grid_speeds_kmh": [round(data.speed_mps * 3.6, 9) for data, _ in blend],
        },
    )


# Variance pieces kept: those of 6 spectra (the FRA classes of a family) at every grid
# speed, so a node switching classes at any speed never rebuilds them; more spectra (any
# number of custom ones) evict the least recently used. About 0.1-1 MB each on the
# default grid (the edge strips dominate).
SPECTRUM_CACHE_SPECTRA = 6


class _RecentlyUsed:
    """At most ``size`` values, the least recently used dropped first."""

    def __init__(self, size: int):
        self.size = size
        self._values: OrderedDict = OrderedDict()

    def get(self, key, make):
        """The value of ``key``, made by ``make()`` when missing."""
        if key in self._values:
            self._values.move_to_end(key)
            return self._values[key]
        value = self._values[key] = make()
        if len(self._values) > self.size:
            self._values.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._values)


class _SpectrumParts:
    """Variance pieces of one grid speed and one spectrum, so that a query only adds the
    two thin edge strips of its mapped band [f1 rho, f2 rho] (rho = v_n / v) to a
    precomputed interior integral over [f1 w, f2 / w] (w: the band widening)."""

    def __init__(self, data: _SpeedData, track: TrackSpectrum, config: PredictorConfig):
        f = data.frequencies_hz
        widen = config.widening
        self.inner = (config.f_min_hz * widen, config.f_max_hz / widen)
        self.config = config
        psd = track.temporal_psd_per_hz(f, data.speed_mps)
        interior = band_weights(f, *self.inner) * psd
        self.interior = data.gain_rows @ interior
        self.strips = []
        for lo, hi in (
            (config.f_min_hz / widen, self.inner[0]),
            (self.inner[1], config.f_max_hz * widen),
        ):
            first = max(int(np.searchsorted(f, lo)) - 1, 0)
            last = min(int(np.searchsorted(f, hi)) + 1, f.size)
            rows = data.gain_rows[:, first:last] * psd[first:last]
            self.strips.append(_Strip(f[first:last], rows))
        # the inner ends are the same for every query
        self.low_to_inner = self.strips[0].from_start(self.inner[0])
        self.high_to_inner = self.strips[1].from_start(self.inner[1])

    def variance(self, ratio: float) -> np.ndarray:
        """Variance over [f_min ratio, f_max ratio] of every (instant, channel) row."""
        low = self.low_to_inner - self.strips[0].from_start(self.config.f_min_hz * ratio)
        high = self.strips[1].from_start(self.config.f_max_hz * ratio) - self.high_to_inner
        return self.interior + low + high


class _Strip:
    """Rows y (n_rows, n) piecewise linear in f (n,): the integral between any two
    frequencies (clipped to the strip; signed) in O(n_rows), from cumulative trapezoids
    and the exact quadratic inside the cut segment — the integral :func:`band_weights`
    gives, without a pass over the strip per query."""

    def __init__(self, frequencies_hz: np.ndarray, rows: np.ndarray):
        self.f = frequencies_hz
        self.y = rows
        segments = 0.5 * np.diff(frequencies_hz) * (rows[:, 1:] + rows[:, :-1])
        self.cumulative = np.concatenate(
            [np.zeros((rows.shape[0], 1)), np.cumsum(segments, axis=1)], axis=1
        )

    def from_start(self, x: float) -> np.ndarray:
        """Integral from the strip's first frequency to ``x`` Hz, every row."""
        f = self.f
        if f.size < 2:  # a strip of zero width (a one-speed grid): nothing to add
            return np.zeros(self.y.shape[0])
        x = min(max(x, f[0]), f[-1])
        k = min(max(int(np.searchsorted(f, x)) - 1, 0), f.size - 2)
        h = f[k + 1] - f[k]
        t = (x - f[k]) / h
        y0, y1 = self.y[:, k], self.y[:, k + 1]
        return self.cumulative[:, k] + h * t * (y0 + 0.5 * t * (y1 - y0))

    def integral(self, lo_hz: float, hi_hz: float) -> np.ndarray:
        return self.from_start(hi_hz) - self.from_start(lo_hz)


def _bracketing(blend, speed_mps):
    """The one or two grid speeds around ``speed_mps`` with linear weights."""
    if len(blend) == 1:
        return blend
    below = max((d for d, _ in blend if d.speed_mps < speed_mps), key=lambda d: d.speed_mps)
    above = min((d for d, _ in blend if d.speed_mps > speed_mps), key=lambda d: d.speed_mps)
    lam = (speed_mps - below.speed_mps) / (above.speed_mps - below.speed_mps)
    return [(below, 1.0 - lam), (above, lam)]


def _spectrum(spectrum) -> TrackSpectrum:
    if isinstance(spectrum, TrackSpectrum):
        return spectrum
    if isinstance(spectrum, int | np.integer) and not isinstance(spectrum, bool):
        if spectrum not in FRA_CLASSES:
            raise ValueError(f"track class {spectrum!r}: FRA classes are {FRA_CLASSES}")
        return spectrum_by_name(f"fra{int(spectrum)}")
    return spectrum_by_name(str(spectrum))


def exact_result(params, config: PredictorConfig, speed_mps: float, spectrum) -> SpectralResult:
    """The solver's result at ``speed_mps`` computed directly (no speed grid), on the same
    kind of frequency grid and band as a grid speed: the reference for interpolation."""
    frequencies = _speed_grid(params, config, speed_mps)
    data = _SpeedData(speed_mps, frequencies, _unit_gain(params, config, speed_mps, frequencies))
    output = _output_grid(config)
    result = _combine(
        [(data, 1.0)],
        speed_mps,
        _spectrum(spectrum),
        config,
        output,
        np.log(output),
        _RecentlyUsed(1),
    )
    return dataclasses.replace(
        result, indicators=ride_indicators(result, params.static_wheel_load_n)
    )
