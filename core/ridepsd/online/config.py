"""The monitor's configuration, declared once.

Every setting of the ride monitor (the ROS node's parameters) is one :class:`Setting`
here: name, default, unit, description, allowed range or choices, and whether it may
change while running. The node declares its parameters from :data:`SETTINGS` and
:func:`measured_settings`; offline analysis reads the node's own YAML file with
:meth:`MonitorConfig.from_yaml`; both validate through :meth:`MonitorConfig.from_values`,
so a value the node refuses is refused offline with the same line, and a file that
runs the node reproduces its outputs offline.

Examples
--------
>>> from ridepsd.online.config import MonitorConfig
>>> config = MonitorConfig.from_values({"max_rate_hz": 5, "measured_channels": "body_acc"})
>>> config["max_rate_hz"], config.measured_inputs()["body_acc"].sample_rate_hz
(5.0, 256.0)
>>> MonitorConfig.from_values({"max_rate_hz": -1.0})
Traceback (most recent call last):
...
ridepsd.online.config.ConfigError: max_rate_hz = -1.0 is out of range: 0.01 .. 1000 Hz
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD
from ridepsd.indicators import limits
from ridepsd.indicators.ride import IndicatorSettings
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.online.monitor import MonitorSettings
from ridepsd.online.predictor import DEFAULT_SPEEDS, PredictorConfig
from ridepsd.solvers.moving import SOLVERS

__all__ = [
    "GRAVITY_MPS2",
    "MEASURED_KINDS",
    "SETTINGS",
    "ConfigError",
    "MeasuredInput",
    "MonitorConfig",
    "Setting",
    "measured_input_topic",
    "measured_settings",
    "setting",
]

GRAVITY_MPS2 = 9.80665
MEASURED_KINDS = ("imu", "batch")


class ConfigError(ValueError):
    """A setting that cannot be taken: unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class Setting:
    """One setting: its type is that of ``default`` (str, int or float; an int given
    for a float is taken).

    Attributes
    ----------
    name, default, unit, description
    low, high : float or None
        Allowed range, inclusive.
    choices : tuple of str
        Allowed values of a text setting (empty: any).
    runtime : bool
        May change while running (else read at start only).
    """

    name: str
    default: str | int | float
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    runtime: bool = False

    @property
    def type_name(self) -> str:
        return type(self.default).__name__

    def check(self, value):
        """``value`` as this setting's type, or :class:`ConfigError` naming the problem."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            raise ConfigError(
                f"{self.name} = {value!r} is a {type(value).__name__}; expected a {kind.__name__}"
            )
        if kind is float and not math.isfinite(value):
            raise ConfigError(f"{self.name} = {value!r} is not finite")
        if (self.low is not None and value < self.low) or (
            self.high is not None and value > self.high
        ):
            raise ConfigError(
                f"{self.name} = {value!r} is out of range: {self.low:g} .. {self.high:g}"
                + (f" {self.unit}" if self.unit else "")
            )
        if self.choices and value not in self.choices:
            raise ConfigError(f"{self.name} = {value!r}; allowed: {', '.join(self.choices)}")
        return value


def _s(name, default, unit, description, low=None, high=None, choices=(), runtime=False):
    return Setting(name, default, unit, description, low, high, tuple(choices), runtime)


_PREDICTOR, _MONITOR = PredictorConfig(), MonitorSettings()  # their defaults are the defaults
SETTINGS: tuple[Setting, ...] = (
    # read at start
    _s(
        "params_file",
        "",
        "",
        "vehicle/track parameter file (TOML; one from 'ridepsd identify' brings its "
        "discrepancy and fault reference); empty: the paper's with a damped rail",
    ),
    _s("speeds_kmh", DEFAULT_SPEEDS, "km/h", "speed grid: 'start:stop:step' pieces or speeds"),
    _s("solver", _PREDICTOR.solver, "", "moving-vehicle solver", choices=SOLVERS),
    _s("spectrum", "fra", "", "'fra' (class + short wave), 'fra_only', or a spectrum name"),
    _s("cache_dir", "", "", "predictor cache folder; empty: the user's cache dir"),
    _s("channels", "", "", "comma-separated channels to publish; empty: all"),
    _s("precompute_jobs", 2, "", "processes for precomputing missing speeds", 1, 64),
    _s("f_min_hz", _PREDICTOR.f_min_hz, "Hz", "bottom of the frequency band", 0.01, 100.0),
    _s("f_max_hz", _PREDICTOR.f_max_hz, "Hz", "top of the frequency band", 10.0, 10000.0),
    _s(
        "n_frequencies",
        _PREDICTOR.n_log,
        "",
        "log-spaced frequencies of the output grid",
        10,
        20000,
    ),
    _s(
        "indicator_window_s",
        IndicatorSettings().window_s,
        "s",
        "window of the expected wheel-unloading peak",
        1.0,
        86400.0,
    ),
    _s("diagnostics_rate_hz", 1.0, "Hz", "diagnostics publication rate", 0.1, 100.0),
    _s(
        "measured_channels",
        "",
        "",
        "comma-separated measured accelerometer channels (body_acc, bogie1_acc, wheel1_acc, "
        "...); each has measured.<channel>.* settings; empty: prediction only",
    ),
    _s(
        "section_length_m",
        SectionOptions().section_length_m,
        "m",
        "track length of a measured section",
        10.0,
        100000.0,
    ),
    _s(
        "reference_spectrum",
        EstimatorOptions().spectrum,
        "",
        "the spectrum measured roughness is relative to",
    ),
    _s(
        "fault_window_sections",
        EstimatorOptions().fault_window,
        "",
        "sections the vehicle-fault tests accumulate (5 of 200 m: 1 km; a longer window "
        "sees smaller changes and reports them later)",
        1,
        500,
    ),
    # may change while running
    *(
        _s(name, default, unit, text, low, high, runtime=True)
        for name, default, unit, text, low, high in (
            (
                "speed_hysteresis_mps",
                _MONITOR.speed_hysteresis_mps,
                "m/s",
                "republish when the speed moved more",
                0.0,
                20.0,
            ),
            (
                "max_rate_hz",
                _MONITOR.max_rate_hz,
                "Hz",
                "at most this many publications per second",
                0.01,
                1000.0,
            ),
            (
                "input_timeout_s",
                _MONITOR.input_timeout_s,
                "s",
                "diagnostics STALE after this without input",
                0.01,
                600.0,
            ),
            (
                "standstill_mps",
                _MONITOR.standstill_mps,
                "m/s",
                "below this speed the train stands still",
                0.0,
                10.0,
            ),
            (
                "max_speed_mps",
                _MONITOR.max_speed_mps,
                "m/s",
                "faster than this is a sensor fault",
                1.0,
                300.0,
            ),
            (
                "limit_body_acc_mps2",
                limits.BODY_ACC_MPS2,
                "m/s^2",
                "WARN above this body-acceleration std (period max)",
                0.001,
                100.0,
            ),
            (
                "limit_wheel_force_ratio",
                limits.WHEEL_FORCE_RATIO,
                "",
                "WARN above this wheel-force std / static wheel load",
                0.001,
                10.0,
            ),
            (
                "limit_sperling_wz",
                limits.SPERLING_WZ,
                "",
                "WARN above this Sperling index (GB 5599: good)",
                0.5,
                6.0,
            ),
            (
                "limit_unloading_ratio",
                limits.UNLOADING_RATIO,
                "",
                "WARN above this expected peak dP/P0 (GB/T 5599)",
                0.01,
                2.0,
            ),
        )
    ),
)
_BY_NAME = {s.name: s for s in SETTINGS}


def setting(name: str) -> Setting:
    """The top-level setting ``name`` (KeyError if there is none)."""
    return _BY_NAME[name]


def measured_input_topic(channel: str) -> str:
    """Default topic of a measured channel (relative: remappable, under the namespace)."""
    return f"measured/{channel}"


def measured_settings(channel: str) -> tuple[Setting, ...]:
    """The settings ``measured.<channel>.*`` of one measured channel (defaults depend on
    the channel: the car body's sensor is an IMU, the others batch accelerometers)."""
    imu = channel.startswith("body")
    p = f"measured.{channel}."
    return (
        _s(p + "topic", measured_input_topic(channel), "", "input topic (relative: remappable)"),
        _s(
            p + "kind",
            "imu" if imu else "batch",
            "",
            "'imu' (sensor_msgs/Imu per sample, gravity included) or 'batch' "
            "(sensor_msgs/LaserScan as a batch of samples)",
            choices=MEASURED_KINDS,
        ),
        _s(p + "frame_id", channel, "", "the sensor's frame: messages from another are refused"),
        _s(p + "sample_rate_hz", 256.0 if imu else 2048.0, "Hz", "sample rate", 1.0, 1.0e6),
        _s(p + "full_scale_mps2", 0.0, "m/s^2", "sensor range; 0: found from runs", 0.0, 1.0e6),
        _s(
            p + "noise_psd",
            DEFAULT_NOISE_PSD.get(channel, 0.0),
            "(m/s^2)^2/Hz",
            "sensor noise floor",
            0.0,
            1.0e3,
        ),
        _s(p + "gravity_mps2", GRAVITY_MPS2, "m/s^2", "subtracted from imu samples", -20.0, 20.0),
        _s(
            p + "position_m",
            0.0,
            "m",
            "car body only: the sensor's position ahead of the body centre (off the centre: "
            "body_front_acc and body_rear_acc must be among 'channels')",
            -50.0,
            50.0,
        ),
    )


@dataclass(frozen=True)
class MeasuredInput:
    """One measured channel's input (its ``measured.<channel>.*`` settings).

    Attributes
    ----------
    channel : str
        A name of :data:`ridepsd.model.channels.MEASURABLE_CHANNELS`.
    topic : str
    kind : str
        ``imu`` or ``batch``.
    frame_id : str
        The sensor's frame; messages from another frame are refused.
    sample_rate_hz : float
    full_scale_mps2 : float or None
        Sensor range, m/s² (None: saturation found from runs at the largest value).
    noise_psd : float
        Sensor noise floor, (m/s²)²/Hz, white.
    gravity_mps2 : float
        Subtracted from ``imu`` samples.
    position_m : float
        Car body only: the sensor's position ahead of the body's centre, m (backwards
        negative; 0: above the centre, the ``body_acc`` channel).
    """

    channel: str
    topic: str
    kind: str
    frame_id: str
    sample_rate_hz: float
    full_scale_mps2: float | None = None
    noise_psd: float = 0.0
    gravity_mps2: float = GRAVITY_MPS2
    position_m: float = 0.0

    def __post_init__(self):
        if self.channel not in MEASURABLE_CHANNELS:
            raise ConfigError(
                f"channel {self.channel!r} cannot be measured; allowed: "
                f"{', '.join(MEASURABLE_CHANNELS)}"
            )
        if self.kind not in MEASURED_KINDS:
            raise ConfigError(
                f"{self.channel}: kind {self.kind!r}; allowed: {', '.join(MEASURED_KINDS)}"
            )
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ConfigError(f"{self.channel}: sample_rate_hz {self.sample_rate_hz!r}: need > 0")
        if self.noise_psd < 0:
            raise ConfigError(f"{self.channel}: noise_psd {self.noise_psd!r}: need >= 0")
        if self.position_m and self.channel != "body_acc":
            raise ConfigError(
                f"{self.channel}: position_m {self.position_m!r}: only the car body's sensor "
                "(body_acc) may sit anywhere; the others are where the model has them"
            )

    def settings(self) -> dict:
        """This input as ``measured.<channel>.*`` values (the inverse of
        :meth:`MonitorConfig.measured_inputs`)."""
        p = f"measured.{self.channel}."
        return {
            p + "topic": self.topic,
            p + "kind": self.kind,
            p + "frame_id": self.frame_id,
            p + "sample_rate_hz": float(self.sample_rate_hz),
            p + "full_scale_mps2": float(self.full_scale_mps2 or 0.0),
            p + "noise_psd": float(self.noise_psd),
            p + "gravity_mps2": float(self.gravity_mps2),
            p + "position_m": float(self.position_m),
        }


def _channels(text: str) -> tuple[str, ...]:
    return tuple(c.strip() for c in text.split(",") if c.strip())


@dataclass(frozen=True)
class MonitorConfig:
    """Validated values of every setting (defaults filled in); read with ``config[name]``.
    Build it with :meth:`from_values` or :meth:`from_yaml`."""

    values: Mapping[str, object] = field(default_factory=dict)

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> MonitorConfig:
        """Check ``values`` (name -> value; missing names take their defaults) against
        the schema: :class:`ConfigError` for an unknown name (naming the closest), a
        wrong type or a value out of range."""
        values = dict(values)
        out = {s.name: s.default for s in SETTINGS}
        measured = _channels(str(values.get("measured_channels", "")))
        for channel in measured:
            if channel not in MEASURABLE_CHANNELS:
                raise ConfigError(
                    f"measured_channels: {channel!r} cannot be measured; allowed: "
                    f"{', '.join(MEASURABLE_CHANNELS)}"
                )
        schema = dict(_BY_NAME)
        for channel in measured:
            schema.update({s.name: s for s in measured_settings(channel)})
            out.update({s.name: s.default for s in measured_settings(channel)})
        unknown = sorted(set(values) - set(schema))
        if unknown:
            named = []
            for name in unknown:
                close = difflib.get_close_matches(name, schema, n=1)
                named.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise ConfigError(f"unknown setting {', '.join(named)}")
        for name, value in values.items():
            out[name] = schema[name].check(value)
        config = cls(out)
        config.measured_inputs()  # the inputs themselves are consistent
        if config["f_min_hz"] >= config["f_max_hz"]:
            raise ConfigError(
                f"f_min_hz = {config['f_min_hz']!r} must be below f_max_hz = {config['f_max_hz']!r}"
            )
        return config

    @classmethod
    def from_yaml(cls, path: str | Path, node_name: str = "ride_monitor") -> MonitorConfig:
        """The settings of a ROS 2 parameter file (``<node>: ros__parameters: ...``, or
        ``/**``), nested names flattened with dots as ROS does."""
        import yaml

        path = Path(path)
        try:
            document = yaml.safe_load(path.read_text())
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError(f"{path}: cannot read ({error.strerror or error})") from None
        except yaml.YAMLError as error:
            raise ConfigError(f"{path}: not YAML ({str(error).splitlines()[0]})") from None
        if not isinstance(document, dict):
            raise ConfigError(f"{path}: not a ROS 2 parameter file (no '<node>:' mapping)")
        section = next(
            (document[k] for k in (node_name, f"/{node_name}", "/**") if k in document), None
        )
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ConfigError(
                f"{path}: no '{node_name}: ros__parameters:' section; it has {sorted(document)}"
            )
        try:
            return cls.from_values(_flatten(section["ros__parameters"]))
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from None

    def __getitem__(self, name: str):
        return self.values[name]

    def replace(self, changes: Mapping[str, object]) -> MonitorConfig:
        """This configuration with runtime ``changes`` (a start-only setting refused)."""
        fixed = sorted(n for n in changes if n in _BY_NAME and not _BY_NAME[n].runtime)
        if fixed:
            raise ConfigError(f"{', '.join(fixed)}: read at start only")
        return MonitorConfig.from_values({**self.changed(), **changes})

    def changed(self) -> dict:
        """The values that differ from their defaults (what a YAML must say)."""
        defaults = {s.name: s.default for s in SETTINGS}
        for channel in self.measured_channels:
            defaults.update({s.name: s.default for s in measured_settings(channel)})
        return {k: v for k, v in self.values.items() if k not in defaults or defaults[k] != v}

    @property
    def measured_channels(self) -> tuple[str, ...]:
        return _channels(self["measured_channels"])

    @property
    def channels(self) -> tuple[str, ...]:
        """Channels to publish (empty: the predictor's default set)."""
        return _channels(self["channels"])

    def measured_inputs(self) -> dict[str, MeasuredInput]:
        """channel -> :class:`MeasuredInput` of the measured channels, in order."""
        out = {}
        for channel in self.measured_channels:
            v = {s.name.rsplit(".", 1)[1]: self[s.name] for s in measured_settings(channel)}
            v["full_scale_mps2"] = v["full_scale_mps2"] or None
            out[channel] = MeasuredInput(channel=channel, **v)
        return out

    def limits(self) -> limits.Limits:
        """The WARN limits of the health statuses."""
        return limits.Limits(
            body_acc_mps2=self["limit_body_acc_mps2"],
            wheel_force_ratio=self["limit_wheel_force_ratio"],
            sperling_wz=self["limit_sperling_wz"],
            unloading_ratio=self["limit_unloading_ratio"],
        )


def _flatten(mapping: Mapping, prefix: str = "") -> dict:
    out = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out
