"""One monitor session: stamped events in, labelled outputs and health statuses out.

The ROS node and offline bag analysis run the same :class:`MonitorSession`: the node turns
messages into its event calls and the returned :class:`~ridepsd.online.outputs.Output`
into messages; bag analysis does the same with recorded messages and writes a bag. So
both publish the same values for the same inputs and configuration.

Events (``now_s``: the caller's clock, s; ``stamp_ns``: the causing message's stamp,
carried into its outputs):

- :meth:`MonitorSession.on_speed` (m/s), :meth:`MonitorSession.on_class` (FRA class),
- :meth:`MonitorSession.on_samples` (measured accelerations, m/s²) and
  :meth:`MonitorSession.reject_samples` (a measured message that cannot be taken).

The decisions are :class:`~ridepsd.online.monitor.Monitor`'s; a ``publish`` queries the
:class:`~ridepsd.online.predictor.Predictor` for the class's spectrum; completed measured
sections come from :class:`~ridepsd.online.observer.Observation` and their most probable
class drives the predictions while no class input is present.

Examples
--------
>>> import tempfile
>>> from ridepsd.online.config import MonitorConfig
>>> from ridepsd.online.session import MonitorSession, build_predictor
>>> config = MonitorConfig.from_values(
...     {"speeds_kmh": "100:120:10", "n_frequencies": 120, "f_max_hz": 200.0,
...      "channels": "body_acc,wheel1_force", "cache_dir": tempfile.mkdtemp()})
>>> session = MonitorSession(config, build_predictor(config).prepare(jobs=1))
>>> session.on_class(0.0, 6)
[]
>>> [output.name for output in session.on_speed(0.1, 30.0)][:3]
['psd/body_acc', 'psd/wheel1_force', 'std']
>>> [status.level.name for status in session.statuses(0.2)]
['OK']
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, replace

from ridepsd.errors import NotPreparedError
from ridepsd.estimation.diagnosis import learned_options
from ridepsd.estimation.models import positioned_gains
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.indicators.ride import IndicatorSettings
from ridepsd.model.channels import PREDICTED_CHANNELS
from ridepsd.model.params import load_parameters, monitor_parameters, read_identification
from ridepsd.model.spectra import check_spectrum_family, spectrum_for_class
from ridepsd.online import health
from ridepsd.online.config import ConfigError, MonitorConfig
from ridepsd.online.monitor import Action, Monitor, MonitorSettings
from ridepsd.online.observer import Observation, ObserverSettings, StreamSpec
from ridepsd.online.outputs import Output, frequency_output, prediction_outputs, section_outputs
from ridepsd.online.predictor import Predictor, PredictorConfig, speed_grid_kmh

__all__ = [
    "MonitorSession",
    "Publication",
    "build_predictor",
    "estimator_options",
    "gain_source",
    "observer_settings",
]

# the latest section estimates kept for listeners (bounded: the node runs for months)
RECENT_ESTIMATES = 64
_PREPARE_JOIN_S = 30.0  # a cancelled precompute stops within 0.2 s; this bounds a wedged one


@dataclass(frozen=True)
class Publication:
    """One published prediction: the clock time of the input that caused it (s), what it
    was computed for, and its health level (:class:`~ridepsd.online.health.Level`)."""

    time_s: float
    speed_mps: float
    track_class: int
    level: int


def build_predictor(config: MonitorConfig) -> Predictor:
    """The predictor ``config`` describes (not prepared: call ``prepare``)."""
    path = config["params_file"]
    params = load_parameters(path) if path else monitor_parameters()
    predictor_config = PredictorConfig(
        speeds_kmh=speed_grid_kmh(config["speeds_kmh"]),
        solver=config["solver"],
        f_min_hz=config["f_min_hz"],
        f_max_hz=config["f_max_hz"],
        n_log=config["n_frequencies"],
        channels=config.channels or PREDICTED_CHANNELS,
    )
    return Predictor(
        params,
        predictor_config,
        cache_dir=config["cache_dir"] or None,
        indicator_settings=IndicatorSettings(window_s=config["indicator_window_s"]),
    )


def gain_source(predictor: Predictor, inputs: dict):
    """The gains an observation of ``inputs`` (channel ->
    :class:`~ridepsd.online.config.MeasuredInput`) uses: the predictor's period means
    (:meth:`~ridepsd.online.predictor.Predictor.unit_gains`), the car body's at its
    sensor's position (:func:`ridepsd.estimation.models.positioned_gains`). Raises
    :class:`~ridepsd.online.config.ConfigError` naming what the predictor lacks."""
    channels = predictor.config.channels
    missing = [c for c in inputs if c not in channels]
    body = inputs.get("body_acc")
    if body is not None and body.position_m:
        missing += [c for c in ("body_front_acc", "body_rear_acc") if c not in channels]
    if missing:
        raise ConfigError(
            f"measured channels need {missing} among the predictor's channels "
            f"{list(channels)}: add them to 'channels'"
        )
    if body is None or not body.position_m:
        return predictor.unit_gains
    half = 0.5 * predictor.params.vehicle.bogie_spacing_m
    return positioned_gains(predictor.unit_gains, body.position_m, half)


def _observation(config: MonitorConfig, predictor: Predictor) -> Observation | None:
    """The measured side (None without measured channels)."""
    inputs = config.measured_inputs()
    if not inputs:
        return None
    gains = gain_source(predictor, inputs)
    sections = SectionOptions(section_length_m=config["section_length_m"])
    settings = observer_settings(inputs, sections=sections, estimator=estimator_options(config))
    return Observation(settings, gains, predictor.params)


def estimator_options(config: MonitorConfig) -> EstimatorOptions:
    """The estimator ``config`` asks for: its reference spectrum and fault window, and,
    when ``params_file`` is an identified vehicle's, that vehicle's discrepancy and fault
    reference (:func:`~ridepsd.estimation.diagnosis.learned_options`).

    Examples
    --------
    >>> from ridepsd.online.config import MonitorConfig
    >>> estimator_options(MonitorConfig.from_values({"fault_window_sections": 25})).fault_window
    25
    """
    path = config["params_file"]
    return learned_options(
        read_identification(path) if path else None,
        EstimatorOptions(
            spectrum=config["reference_spectrum"], fault_window=config["fault_window_sections"]
        ),
    )


def observer_settings(
    inputs: dict,
    *,
    sections: SectionOptions | None = None,
    estimator: EstimatorOptions | None = None,
) -> ObserverSettings:
    """The observer of ``inputs`` (channel -> :class:`~ridepsd.online.config.MeasuredInput`):
    their rates, full scales and noise floors (a sensor's own floor replaces the
    estimator's)."""
    estimator = estimator or EstimatorOptions()
    noise = {**estimator.noise_psd, **{c: i.noise_psd for c, i in inputs.items() if i.noise_psd}}
    return ObserverSettings(
        streams={c: StreamSpec(i.sample_rate_hz, i.full_scale_mps2) for c, i in inputs.items()},
        sections=sections or SectionOptions(),
        estimator=replace(estimator, noise_psd=noise),
    )


class MonitorSession:
    """The monitor between events and outputs (module docstring).

    Parameters
    ----------
    config : MonitorConfig
    predictor : Predictor, optional
        Default: :func:`build_predictor` of ``config`` (its missing speeds computed by
        :meth:`prepare`).
    log : callable, optional
        ``log(kind, text)`` for what an operator should read: ``kind`` is ``rejected``
        (a refused input), ``not_ready`` (a prediction waits for its grid speeds),
        ``measured_rejected``, ``precompute`` or ``precompute_failed``.
    history : int or None
        Section estimates kept in :attr:`recent_estimates` (None: all, for offline runs).

    Attributes
    ----------
    monitor, observation, predictor, channels, limits
    last_decision, last_result, last_publication, last_estimate
    measured_taken : Counter
        Measured messages taken per channel (refused ones included).
    progress : (int, int)
        Grid speeds computed / to compute by :meth:`prepare` (-1 done: it failed).
    prepared : bool
        :meth:`prepare` has finished: every grid speed is in the predictor.
    """

    def __init__(
        self,
        config: MonitorConfig,
        predictor: Predictor | None = None,
        *,
        log: Callable[[str, str], None] | None = None,
        history: int | None = RECENT_ESTIMATES,
    ):
        self.config = config
        self.predictor = predictor or build_predictor(config)
        self.predictor.check_cache()  # a read-only or full cache is reported, not fatal
        self.channels = tuple(self.predictor.config.channels)
        self.spectrum = check_spectrum_family(config["spectrum"])
        self.limits = config.limits()
        self.monitor = Monitor(self._monitor_settings(config))
        self.observation = _observation(config, self.predictor)
        self._log = log or (lambda kind, text: None)
        self.last_decision = None
        self.last_result = None
        self.last_publication: Publication | None = None
        self.last_estimate = None
        self.recent_estimates: deque = deque(maxlen=history)
        self.measured_taken: Counter = Counter()
        self.progress = (0, 0)
        self.prepared = False
        self._stop = threading.Event()
        self._prepare_thread: threading.Thread | None = None

    # ---- configuration ------------------------------------------------------------
    def _monitor_settings(self, config: MonitorConfig) -> MonitorSettings:
        speeds = self.predictor.speeds_mps
        grid = (float(speeds[0]), float(speeds[-1]))
        if config["standstill_mps"] > grid[0]:
            raise ConfigError(
                f"standstill_mps must stay below the grid's lowest speed {grid[0]:.4g} m/s"
            )
        if config["max_speed_mps"] < grid[1]:
            raise ConfigError(
                f"max_speed_mps must not be below the grid's highest speed {grid[1]:.4g} m/s"
            )
        return MonitorSettings(
            speed_hysteresis_mps=config["speed_hysteresis_mps"],
            max_rate_hz=config["max_rate_hz"],
            input_timeout_s=config["input_timeout_s"],
            standstill_mps=config["standstill_mps"],
            max_speed_mps=config["max_speed_mps"],
            grid_mps=grid,
        )

    def check_changes(self, changes: dict) -> str | None:
        """Why runtime ``changes`` (name -> value) cannot be taken, or None."""
        try:
            self._monitor_settings(self.config.replace(changes))
        except ConfigError as error:
            return str(error)
        return None

    def apply_changes(self, changes: dict) -> None:
        """Take runtime ``changes`` (checked by :meth:`check_changes`)."""
        self.config = self.config.replace(changes)
        self.monitor.settings = self._monitor_settings(self.config)
        self.limits = self.config.limits()

    # ---- precompute -----------------------------------------------------------------
    def prepare(self, jobs: int) -> None:
        """Compute the predictor's missing grid speeds on ``jobs`` processes, those the
        latest speed needs first (run it in a thread; :meth:`cancel` ends it). Failure is
        logged and shown in :attr:`progress`, not raised."""
        try:
            missing = len(self.predictor.missing_speeds_kmh())
            self.progress = (0, missing)
            if missing:
                self._log("precompute", f"precomputing {missing} grid speeds on {jobs} processes")
            if not self._stop.is_set():  # a cancel that came while the cache was read
                self.predictor.prepare(jobs=jobs, progress=self._on_progress)
            if self._stop.is_set():
                return  # stopped: what was finished stays cached, nothing more to say
            self.prepared = True
            self._log(
                "precompute",
                f"ready: {len(self.predictor.speeds_mps)} grid speeds in "
                f"{self.predictor.cache.directory}",
            )
        except KeyboardInterrupt:
            pass  # shutting down
        except Exception as error:  # reported in the statuses; the session keeps running
            self._log("precompute_failed", f"precompute failed: {error}")
            self.progress = (-1, self.progress[1])

    def _on_progress(self, done: int, total: int) -> None:
        self.progress = (done, total)
        if self._stop.is_set():
            raise KeyboardInterrupt  # leave the precompute loop

    def start_prepare(self, jobs: int) -> None:
        """Run :meth:`prepare` on a background thread (:meth:`cancel` ends it)."""
        self._prepare_thread = threading.Thread(
            target=self.prepare, args=(jobs,), name="ridepsd-precompute", daemon=True
        )
        self._prepare_thread.start()

    def cancel(self) -> None:
        """Stop a running :meth:`prepare`: its worker processes end within 0.2 s, and when
        this returns a background one (:meth:`start_prepare`) has shut their pool down
        (or 30 s have passed: a bound for a wedged one)."""
        self._stop.set()
        self.predictor.cancel()
        if self._prepare_thread is not None:
            self._prepare_thread.join(timeout=_PREPARE_JOIN_S)

    # ---- events ---------------------------------------------------------------------
    def frequencies(self, stamp_ns: int = 0) -> Output:
        """The frequency axis of every PSD output (published once)."""
        return frequency_output(self.predictor.frequencies_hz, stamp_ns)

    @property
    def inputs_handled(self) -> int:
        """Speed and class messages taken so far (rejected ones included)."""
        return self.monitor.counts["speed_messages"] + self.monitor.counts["class_messages"]

    def on_speed(self, now_s: float, speed_mps: float, stamp_ns: int = 0) -> list[Output]:
        """A speed message (m/s)."""
        self.predictor.focus(speed_mps)  # a running precompute serves this speed next
        out = self._act(now_s, self.monitor.on_speed(now_s, speed_mps), stamp_ns)
        if self.observation is not None:
            estimates = self.observation.on_speed(now_s, speed_mps)
            out += self._observed(now_s, estimates, stamp_ns)
        return out

    def on_class(self, now_s: float, track_class: int, stamp_ns: int = 0) -> list[Output]:
        """A track-class message."""
        return self._act(now_s, self.monitor.on_class(now_s, int(track_class)), stamp_ns)

    def on_samples(
        self, now_s: float, channel: str, start_s: float, rate_hz: float, values, stamp_ns=0
    ) -> list[Output]:
        """Measured samples (m/s²) of ``channel`` from ``start_s`` (the sensor's clock)."""
        self.measured_taken[channel] += 1
        estimates = self.observation.on_samples(channel, start_s, rate_hz, values)
        return self._observed(now_s, estimates, stamp_ns)

    def reject_samples(self, channel: str, reason: str, text: str) -> None:
        """A measured message of ``channel`` that cannot be taken (counted as
        ``<channel>:<reason>``)."""
        self.measured_taken[channel] += 1
        self.observation.reject(channel, reason)
        self._log("measured_rejected", text)

    def _observed(self, now_s: float, estimates, stamp_ns: int) -> list[Output]:
        """The outputs of each section estimated now; its class is the predictions' class
        while no class input is present."""
        out = []
        for estimate in estimates:
            self.last_estimate = estimate
            self.recent_estimates.append(estimate)
            out += section_outputs(estimate, stamp_ns)
            cls = estimate.roughness.most_probable_class
            out += self._act(now_s, self.monitor.on_estimated_class(now_s, cls), stamp_ns)
        return out

    def _act(self, now_s: float, decision, stamp_ns: int) -> list[Output]:
        self.last_decision = decision
        if decision.action == Action.REJECT:
            self._log("rejected", decision.reason)
            return []
        if not decision.publish:
            return []
        spectrum = spectrum_for_class(self.spectrum, decision.track_class)
        try:
            result = self.predictor.query(decision.speed_mps, spectrum)
        except NotPreparedError as error:  # needed speeds still being computed
            self.monitor.defer()
            self._log("not_ready", str(error))
            return []
        level, _ = health.prediction_level(
            result, self.limits, self.predictor.params.static_wheel_load_n
        )
        self.last_result = result
        self.last_publication = Publication(
            now_s, decision.speed_mps, decision.track_class, int(level)
        )
        return prediction_outputs(result, self.channels, stamp_ns)

    # ---- health ---------------------------------------------------------------------
    def statuses(self, now_s: float) -> list[health.Status]:
        """The health statuses at ``now_s``: the prediction's, and the measured ride's
        when channels are measured."""
        out = [health.prediction_status(self, now_s)]
        if self.observation is not None:
            out.append(health.measured_status(self))
        return out
