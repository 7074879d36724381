"""Vehicle, track and contact parameters (SI units) and their parameter files.

A parameter file is TOML with the sections ``[vehicle]``, ``[track]``, ``[contact]`` and
``[half_model]``. Every quantity is written with its unit, ``name = { value = 34e3,
unit = "kg" }``; a few common multiples are accepted (``t``, ``kN/m``, ``MN/m``, ...)
and converted to SI here, at the edge. ``[half_model].halve`` lists the fields that are
multiplied by 0.5 to go from the printed full-vehicle values to the one-rail model the
paper analyses. The bundled default (:func:`default_parameters`) holds the paper's
Tables 1 and 2 as printed plus that rule. :func:`monitor_parameters` adds the one thing
the monitor needs beyond the paper: a damped rail (see there).

Every bad input raises :class:`ParameterError` naming the field, the value and what is
allowed; nothing is clipped.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

__all__ = [
    "MONITOR_RAIL_LOSS_FACTOR",
    "MONITOR_RAIL_LOSS_FREQUENCY_HZ",
    "ContactParameters",
    "ModelParameters",
    "ParameterError",
    "TrackParameters",
    "VehicleParameters",
    "default_parameters",
    "format_parameters",
    "load_parameters",
    "monitor_parameters",
    "parameters_from_dict",
    "rail_stiffness_damping_s",
    "read_identification",
]


class ParameterError(ValueError):
    """A parameter file or value is invalid; the message names field, value and rule."""


# Accepted units per physical dimension: unit string -> factor to SI.
_UNITS: dict[str, dict[str, float]] = {
    "mass": {"kg": 1.0, "t": 1.0e3},
    "inertia": {"kg m^2": 1.0, "t m^2": 1.0e3},
    "stiffness": {"N/m": 1.0, "kN/m": 1.0e3, "MN/m": 1.0e6},
    "damping": {"N s/m": 1.0, "kN s/m": 1.0e3},
    "length": {"m": 1.0, "mm": 1.0e-3},
    "bending_stiffness": {"N m^2": 1.0, "MN m^2": 1.0e6},
    "mass_per_length": {"kg/m": 1.0},
    "damping_per_length": {"N s/m^2": 1.0},
    "contact_constant": {"m/N^(2/3)": 1.0},
    "acceleration": {"m/s^2": 1.0},
    "time": {"s": 1.0, "ms": 1.0e-3, "us": 1.0e-6},
}


@dataclass(frozen=True)
class _Field:
    attr: str
    dimension: str
    low: float
    high: float
    low_inclusive: bool = False

    def describe(self) -> str:
        bracket = "[" if self.low_inclusive else "("
        return f"{bracket}{self.low:g}, {self.high:g}] {self.si_unit}"

    @property
    def si_unit(self) -> str:
        return next(iter(_UNITS[self.dimension]))

    def admits(self, value: float) -> bool:
        above = value >= self.low if self.low_inclusive else value > self.low
        return math.isfinite(value) and above and value <= self.high


_VEHICLE_FIELDS = {
    "body_mass": _Field("body_mass_kg", "mass", 0.0, 1.0e6),
    "body_pitch_inertia": _Field("body_pitch_inertia_kgm2", "inertia", 0.0, 1.0e9),
    "bogie_mass": _Field("bogie_mass_kg", "mass", 0.0, 1.0e5),
    "bogie_pitch_inertia": _Field("bogie_pitch_inertia_kgm2", "inertia", 0.0, 1.0e7),
    "wheelset_mass": _Field("wheelset_mass_kg", "mass", 0.0, 1.0e5),
    "primary_stiffness": _Field("primary_stiffness_n_per_m", "stiffness", 0.0, 1.0e9),
    "primary_damping": _Field(
        "primary_damping_ns_per_m", "damping", 0.0, 1.0e8, low_inclusive=True
    ),
    "secondary_stiffness": _Field("secondary_stiffness_n_per_m", "stiffness", 0.0, 1.0e9),
    "secondary_damping": _Field(
        "secondary_damping_ns_per_m", "damping", 0.0, 1.0e8, low_inclusive=True
    ),
    "wheelset_spacing": _Field("wheelset_spacing_m", "length", 0.0, 10.0),
    "bogie_spacing": _Field("bogie_spacing_m", "length", 0.0, 100.0),
}
_TRACK_FIELDS = {
    "rail_bending_stiffness": _Field("rail_bending_stiffness_nm2", "bending_stiffness", 0.0, 1.0e9),
    "rail_mass_per_length": _Field("rail_mass_per_length_kg_per_m", "mass_per_length", 0.0, 1.0e3),
    "sleeper_spacing": _Field("sleeper_spacing_m", "length", 0.0, 5.0),
    "sleeper_mass": _Field("sleeper_mass_kg", "mass", 0.0, 1.0e4),
    "ballast_mass": _Field("ballast_mass_kg", "mass", 0.0, 1.0e5),
    "railpad_stiffness": _Field("railpad_stiffness_n_per_m", "stiffness", 0.0, 1.0e11),
    "railpad_damping": _Field(
        "railpad_damping_ns_per_m", "damping", 0.0, 1.0e8, low_inclusive=True
    ),
    "ballast_stiffness": _Field("ballast_stiffness_n_per_m", "stiffness", 0.0, 1.0e11),
    "ballast_damping": _Field(
        "ballast_damping_ns_per_m", "damping", 0.0, 1.0e8, low_inclusive=True
    ),
    "subgrade_stiffness": _Field("subgrade_stiffness_n_per_m", "stiffness", 0.0, 1.0e11),
    "subgrade_damping": _Field(
        "subgrade_damping_ns_per_m", "damping", 0.0, 1.0e8, low_inclusive=True
    ),
    "rail_damping": _Field(
        "rail_damping_ns_per_m2", "damping_per_length", 0.0, 1.0e6, low_inclusive=True
    ),
    "rail_stiffness_damping": _Field(
        "rail_stiffness_damping_s", "time", 0.0, 1.0e-3, low_inclusive=True
    ),
}
_CONTACT_FIELDS = {
    "hertz_constant": _Field("hertz_constant_m_per_n23", "contact_constant", 0.0, 1.0e-5),
    "gravity": _Field("gravity_m_per_s2", "acceleration", 0.0, 100.0),
}


@dataclass(frozen=True)
class VehicleParameters:
    """Half-vehicle (one rail) parameters, SI units.

    Masses in kg, pitch inertias in kg m², stiffnesses in N/m (per spring: primary per
    axle box, secondary per bogie side), dampings in N s/m, spacings in m
    (``wheelset_spacing_m`` = 2 l_t, ``bogie_spacing_m`` = 2 l_c).
    """

    body_mass_kg: float
    body_pitch_inertia_kgm2: float
    bogie_mass_kg: float
    bogie_pitch_inertia_kgm2: float
    wheelset_mass_kg: float
    primary_stiffness_n_per_m: float
    primary_damping_ns_per_m: float
    secondary_stiffness_n_per_m: float
    secondary_damping_ns_per_m: float
    wheelset_spacing_m: float
    bogie_spacing_m: float

    @property
    def total_mass_kg(self) -> float:
        """Mass of the half vehicle (body + 2 bogies + 4 wheelsets), kg."""
        return self.body_mass_kg + 2.0 * self.bogie_mass_kg + 4.0 * self.wheelset_mass_kg

    @property
    def wheel_offsets_m(self) -> tuple[float, float, float, float]:
        """Distance of wheels 1-4 behind the leading wheel 1, m (eq. 13 times v)."""
        a, b = self.wheelset_spacing_m, self.bogie_spacing_m
        return (0.0, a, b, a + b)


@dataclass(frozen=True)
class TrackParameters:
    """One-rail periodic track cell (fig. 3), SI units.

    ``rail_bending_stiffness_nm2`` EI in N m², ``rail_mass_per_length_kg_per_m`` rho*A,
    ``sleeper_spacing_m`` l; sleeper and ballast masses per rail seat in kg; railpad,
    ballast and subgrade springs per rail seat in N/m and dashpots in N s/m;
    ``rail_damping_ns_per_m2`` a viscous damping per rail length (N s/m²), 0 in the paper;
    ``rail_stiffness_damping_s`` the rail's stiffness-proportional damping beta in s
    (C_rail = beta K_rail, loss factor 2 pi f beta at f Hz), 0 in the paper.
    """

    rail_bending_stiffness_nm2: float
    rail_mass_per_length_kg_per_m: float
    sleeper_spacing_m: float
    sleeper_mass_kg: float
    ballast_mass_kg: float
    railpad_stiffness_n_per_m: float
    railpad_damping_ns_per_m: float
    ballast_stiffness_n_per_m: float
    ballast_damping_ns_per_m: float
    subgrade_stiffness_n_per_m: float
    subgrade_damping_ns_per_m: float
    rail_damping_ns_per_m2: float = 0.0
    rail_stiffness_damping_s: float = 0.0

    @property
    def rail_undamped(self) -> bool:
        """True when the rail itself has no damping (the paper's track): its pinned-pinned
        modes then have none at all (their nodes sit on the railpads)."""
        return self.rail_damping_ns_per_m2 == 0.0 and self.rail_stiffness_damping_s == 0.0


@dataclass(frozen=True)
class ContactParameters:
    """Hertz contact constant G in m/N^(2/3) and gravity in m/s²."""

    hertz_constant_m_per_n23: float
    gravity_m_per_s2: float


@dataclass(frozen=True)
class ModelParameters:
    """Everything the vehicle-track model needs, already in the one-rail (half) model.

    ``halved_fields`` records which printed values were halved to get here.
    """

    vehicle: VehicleParameters
    track: TrackParameters
    contact: ContactParameters
    halved_fields: tuple[str, ...] = ()

    @property
    def static_wheel_load_n(self) -> float:
        """P0: static wheel load, N (half-vehicle weight over its 4 wheels)."""
        return self.vehicle.total_mass_kg * self.contact.gravity_m_per_s2 / 4.0

    @property
    def contact_stiffness_n_per_m(self) -> float:
        """Linearised Hertz stiffness k_h = 1.5 P0^(1/3) / G, N/m (section 2.2)."""
        return 1.5 * self.static_wheel_load_n ** (1.0 / 3.0) / self.contact.hertz_constant_m_per_n23

    def replace(self, **changes: float) -> ModelParameters:
        """Copy with fields changed, e.g. ``replace(track__rail_damping_ns_per_m2=10.0)``."""
        groups: dict[str, dict[str, float]] = {"vehicle": {}, "track": {}, "contact": {}}
        for key, value in changes.items():
            group, _, name = key.partition("__")
            if group not in groups or not name:
                raise ParameterError(f"replace(): {key!r} is not of the form <group>__<field>")
            groups[group][name] = value
        return dataclasses.replace(
            self,
            vehicle=dataclasses.replace(self.vehicle, **groups["vehicle"]),
            track=dataclasses.replace(self.track, **groups["track"]),
            contact=dataclasses.replace(self.contact, **groups["contact"]),
        )


_SECTIONS = {
    "vehicle": (_VEHICLE_FIELDS, VehicleParameters),
    "track": (_TRACK_FIELDS, TrackParameters),
    "contact": (_CONTACT_FIELDS, ContactParameters),
}
_OPTIONAL = {"track.rail_damping": 0.0, "track.rail_stiffness_damping": 0.0}


def _read_quantity(path: str, raw: object, spec: _Field) -> float:
    if not isinstance(raw, dict) or set(raw) != {"value", "unit"}:
        raise ParameterError(
            f'{path}: expected {{ value = <number>, unit = "{spec.si_unit}" }}, got {raw!r}'
        )
    value, unit = raw["value"], raw["unit"]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{path}: value {value!r} is not a number")
    allowed = _UNITS[spec.dimension]
    if unit not in allowed:
        raise ParameterError(
            f"{path}: unit {unit!r} is not a unit of {spec.dimension.replace('_', ' ')}; "
            f"allowed: {', '.join(repr(u) for u in allowed)}"
        )
    return float(value) * allowed[unit]


def parameters_from_dict(document: dict) -> ModelParameters:
    """Build and validate :class:`ModelParameters` from a parsed parameter document.

    Parameters
    ----------
    document : dict
        The parsed TOML (sections ``vehicle``, ``track``, ``contact``, ``half_model``).

    Raises
    ------
    ParameterError
        Missing or unknown section/key, wrong unit, non-number, value out of range,
        inconsistent geometry.
    """
    unknown_sections = set(document) - set(_SECTIONS) - {"half_model", "identification"}
    if unknown_sections:
        raise ParameterError(
            f"unknown section(s) {sorted(unknown_sections)}; allowed: "
            f"{sorted([*_SECTIONS, 'half_model', 'identification'])}"
        )
    if not isinstance(document.get("identification", {}), dict):
        raise ParameterError("[identification] must be a table")
    halve = document.get("half_model", {}).get("halve", [])
    extra = set(document.get("half_model", {})) - {"halve"}
    if extra:
        raise ParameterError(f"half_model: unknown key(s) {sorted(extra)}; allowed: ['halve']")
    known_paths = {f"{s}.{k}" for s, (fields, _) in _SECTIONS.items() for k in fields}
    for entry in halve:
        if entry not in known_paths:
            raise ParameterError(
                f"half_model.halve: {entry!r} is not a parameter; allowed: {sorted(known_paths)}"
            )

    built = {}
    for section, (fields, cls) in _SECTIONS.items():
        table = document.get(section)
        if not isinstance(table, dict):
            raise ParameterError(f"missing section [{section}]")
        unknown = set(table) - set(fields)
        if unknown:
            raise ParameterError(
                f"{section}: unknown key(s) {sorted(unknown)}; allowed: {sorted(fields)}"
            )
        values = {}
        for key, spec in fields.items():
            path = f"{section}.{key}"
            if key not in table:
                if path in _OPTIONAL:
                    value = _OPTIONAL[path]
                else:
                    raise ParameterError(f"{path}: missing (unit {spec.si_unit!r})")
            else:
                value = _read_quantity(path, table[key], spec)
            if not spec.admits(value):
                raise ParameterError(
                    f"{path} = {value:g} {spec.si_unit} is outside the allowed range "
                    f"{spec.describe()}"
                )
            values[spec.attr] = 0.5 * value if path in halve else value
        built[section] = cls(**values)

    vehicle = built["vehicle"]
    if vehicle.wheelset_spacing_m >= vehicle.bogie_spacing_m:
        raise ParameterError(
            f"vehicle.wheelset_spacing = {vehicle.wheelset_spacing_m:g} m must be smaller than "
            f"vehicle.bogie_spacing = {vehicle.bogie_spacing_m:g} m (the bogies would overlap)"
        )
    return ModelParameters(
        vehicle=vehicle, track=built["track"], contact=built["contact"], halved_fields=tuple(halve)
    )


def load_parameters(path: str | Path) -> ModelParameters:
    """Read and validate a TOML parameter file (see the module docstring for its format).

    Parameters
    ----------
    path : str or Path
        A file in the format of the bundled one (:func:`default_parameter_file`): every
        value with its unit, the half-model rule explicit.

    Returns
    -------
    ModelParameters

    Raises
    ------
    ParameterError
        Naming the field, the value and the allowed range.

    Examples
    --------
    >>> from ridepsd import default_parameters, load_parameters
    >>> from ridepsd.model.params import default_parameter_file
    >>> load_parameters(default_parameter_file()) == default_parameters()
    True
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            document = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"parameter file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ParameterError(f"parameter file {str(path)!r} is a folder, not a file") from None
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"parameter file {str(path)!r} is not valid TOML: {error}") from None
    try:
        return parameters_from_dict(document)
    except ParameterError as error:
        raise ParameterError(f"{path}: {error}") from None


def read_identification(path: str | Path) -> dict | None:
    """The ``[identification]`` table of a parameter file written by ``ridepsd identify``
    (per parameter its factor against the base, ln standard error and identifiability;
    the model discrepancy per channel), or None if the file has none."""
    load_parameters(path)
    with Path(path).open("rb") as handle:
        return tomllib.load(handle).get("identification")


def format_parameters(
    params: ModelParameters, *, header: str = "", identification: dict | None = None
) -> str:
    """``params`` as a parameter file :func:`load_parameters` reads back to the same values
    (the halved fields written as full-vehicle values with the same ``[half_model]`` rule),
    with an optional ``[identification]`` table (plain keys, numbers, booleans, strings).

    Examples
    --------
    >>> import tomllib
    >>> from ridepsd import default_parameters
    >>> params = default_parameters()
    >>> parameters_from_dict(tomllib.loads(format_parameters(params))) == params
    True
    """
    lines = [f"# {line}" for line in header.splitlines()] + [""]
    for section, (fields, _) in _SECTIONS.items():
        lines.append(f"[{section}]")
        group = getattr(params, section)
        for key, spec in fields.items():
            value = getattr(group, spec.attr)
            if f"{section}.{key}" in params.halved_fields:
                value *= 2.0
            lines.append(f'{key} = {{ value = {value!r}, unit = "{spec.si_unit}" }}')
        lines.append("")
    lines += ["[half_model]", f"halve = {_toml_value(list(params.halved_fields))}", ""]
    if identification:
        lines += _toml_table("identification", identification)
    return "\n".join(lines)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if math.isfinite(value) else '"nan"'
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def _toml_table(name: str, table: dict) -> list[str]:
    plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
    nested = {k: v for k, v in table.items() if isinstance(v, dict)}
    lines = [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in plain.items()] + [""]
    for key, sub in nested.items():
        lines += _toml_table(f"{name}.{key}", sub)
    return lines


def default_parameter_file() -> Path:
    """Path of the bundled parameter file (paper Tables 1-2 plus the half-model rule)."""
    return Path(str(resources.files("ridepsd.model") / "data" / "default_params.toml"))


def default_parameters() -> ModelParameters:
    """The paper's vehicle and track (Tables 1-2) in the one-rail model.

    Read from the bundled parameter file (:func:`default_parameter_file`), with the
    half-model rule applied (docs/design.md, "Reading of the paper's parameters").

    Returns
    -------
    ModelParameters
        SI units throughout; the rail is undamped, as in the paper.

    Examples
    --------
    >>> from ridepsd import default_parameters
    >>> params = default_parameters()
    >>> params.track.sleeper_spacing_m  # m
    0.545
    >>> round(params.static_wheel_load_n)  # N: the vehicle's weight over 8 wheels
    55917
    """
    return load_parameters(default_parameter_file())


# The monitor's rail damping: loss factor 0.02 at 2 kHz, stiffness-proportional (so 5e-4
# at 50 Hz). With the paper's undamped rail, the pinned-pinned modes (1.9-2.0 kHz, nodes
# on the railpads) have no damping at all, and the rail acceleration under the wheel
# between sleepers depends on the ring size m and the frequency grid by several percent;
# with this damping it converges to 0.1 % and every other channel moves by < 0.1 %
# (scripts/ring_convergence.py --rail-loss-factor).
MONITOR_RAIL_LOSS_FACTOR = 0.02
MONITOR_RAIL_LOSS_FREQUENCY_HZ = 2000.0


def rail_stiffness_damping_s(loss_factor: float, frequency_hz: float) -> float:
    """Stiffness-proportional damping beta (s) with ``loss_factor`` (= 2 zeta) at
    ``frequency_hz``: beta = eta / (2 pi f)."""
    if not (loss_factor >= 0.0 and frequency_hz > 0.0):
        raise ParameterError(
            f"rail loss factor {loss_factor!r} at {frequency_hz!r} Hz: need eta >= 0, f > 0"
        )
    return loss_factor / (2.0 * math.pi * frequency_hz)


def monitor_parameters(rail_loss_factor: float = MONITOR_RAIL_LOSS_FACTOR) -> ModelParameters:
    """The paper's parameters with a damped rail.

    Parameters
    ----------
    rail_loss_factor : float
        Loss factor of the rail at :data:`MONITOR_RAIL_LOSS_FREQUENCY_HZ` (default
        :data:`MONITOR_RAIL_LOSS_FACTOR`; 0 gives the paper's undamped set), as a
        stiffness-proportional damping C = beta K_rail.

    Returns
    -------
    ModelParameters
        The default of the predictor and of everything built on it (node, bag analysis,
        sweep).

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> params = monitor_parameters()
    >>> params.track.rail_undamped
    False
    >>> f"{params.track.rail_stiffness_damping_s:.3g} s"  # beta = 0.02 / (2 pi 2 kHz)
    '1.59e-06 s'
    """
    beta = rail_stiffness_damping_s(rail_loss_factor, MONITOR_RAIL_LOSS_FREQUENCY_HZ)
    return default_parameters().replace(track__rail_stiffness_damping_s=beta)
