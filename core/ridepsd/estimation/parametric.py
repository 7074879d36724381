"""Measured bands as functions of the vehicle's parameters.

Identification (:mod:`~ridepsd.estimation.identify`) and fault diagnosis
(:mod:`~ridepsd.estimation.diagnosis`) need the expected band means of every channel of a
section for many parameter sets, in milliseconds each. The estimator's bands
(:mod:`~ridepsd.estimation.roughness`) come from a gain source at one parameter set (the
*base*: the moving model's period mean, or the predictor's cache); here they are scaled
by how the fixed-vehicle model's band changes with the parameters:

    a_b(x) = a_b(base) * F_b(x) / F_b(0),

with x the natural logarithms of the parameters' factors against the base
(:data:`PARAMETERS`) and F_b the fixed-vehicle model's band mean computed exactly as a
Welch band: the PSD smoothed by the Hann window's kernel, averaged over the band's bins.
The moving model differs from the fixed one by its parametric (sleeper-passing)
excitation, which the vehicle's suspension hardly changes; the ratio keeps that part of
the base and takes the parameters' effect from the fixed model.

**Speed-independent transfer.** The fixed model's response of a vehicle channel is
T_c(f) . E(f) with E_i = exp(-i 2 pi f t_i) the wheels' delays (eq. 30,
:func:`ridepsd.solvers.fixed.wheel_input_transfer`): T_c is smooth in f (resonances
only) and independent of the speed; the wheelbase and bogie-centre fringes sit in E. So

    F_b = sum_f w_b(f) S(f) sum_ij Re[Q_ij(f) E_i(f) conj(E_j(f))],  Q_ij = T_i conj(T_j),

with w_b the band's window weights on the Welch fine grid and Q interpolated (linear in
log f) from a log grid of :data:`GRID_POINTS` frequencies. The coefficients of Q in every
band are fixed per section (:class:`SectionModel`); a parameter set costs one 10 x 10
and one 4 x 4 solve per grid frequency and a contraction per band.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ridepsd.estimation.models import GainSource
from ridepsd.estimation.roughness import EstimatorOptions, channel_bands
from ridepsd.estimation.spectra import OVERSAMPLE, SectionSpectra, window_transform
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.params import ModelParameters
from ridepsd.solvers.fixed import wheel_input_transfer

__all__ = [
    "GRID_POINTS",
    "PARAMETERS",
    "ChannelBands",
    "Parameter",
    "SectionModel",
    "TransferGrid",
    "apply_factors",
    "parameter",
]

GRID_POINTS = 1200  # log grid of the speed-independent transfer, 0.2-1100 Hz
GRID_RANGE_HZ = (0.2, 1100.0)


@dataclass(frozen=True)
class Parameter:
    """One parameter the vehicle's spectra depend on.

    Attributes
    ----------
    key : str
        Name in the parameter file (``[vehicle]`` or ``[track]`` key).
    group : str
        ``vehicle`` or ``track``.
    attr : str
        The :class:`~ridepsd.model.params.ModelParameters` field (SI).
    label : str
        What a user reads.
    element : bool
        A suspension element that degrades in service (a fault candidate).
    """

    key: str
    group: str
    attr: str
    label: str
    element: bool = False


PARAMETERS = (
    Parameter("body_mass", "vehicle", "body_mass_kg", "car-body mass"),
    Parameter("body_pitch_inertia", "vehicle", "body_pitch_inertia_kgm2", "car-body pitch inertia"),
    Parameter("bogie_mass", "vehicle", "bogie_mass_kg", "bogie mass"),
    Parameter("bogie_pitch_inertia", "vehicle", "bogie_pitch_inertia_kgm2", "bogie pitch inertia"),
    Parameter("wheelset_mass", "vehicle", "wheelset_mass_kg", "wheelset mass"),
    Parameter(
        "secondary_stiffness", "vehicle", "secondary_stiffness_n_per_m", "secondary stiffness", True
    ),
    Parameter(
        "secondary_damping", "vehicle", "secondary_damping_ns_per_m", "secondary damping", True
    ),
    Parameter(
        "primary_stiffness", "vehicle", "primary_stiffness_n_per_m", "primary stiffness", True
    ),
    Parameter("primary_damping", "vehicle", "primary_damping_ns_per_m", "primary damping", True),
    Parameter("railpad_stiffness", "track", "railpad_stiffness_n_per_m", "railpad stiffness"),
    Parameter("ballast_stiffness", "track", "ballast_stiffness_n_per_m", "ballast stiffness"),
)
_BY_KEY = {p.key: p for p in PARAMETERS}
TRACK_KEYS = tuple(p.key for p in PARAMETERS if p.group == "track")


def parameter(key: str) -> Parameter:
    """The :class:`Parameter` named ``key``; ValueError naming the known ones."""
    if key not in _BY_KEY:
        raise ValueError(f"{key!r} is not an identifiable parameter; known: {', '.join(_BY_KEY)}")
    return _BY_KEY[key]


def apply_factors(params: ModelParameters, factors: dict) -> ModelParameters:
    """``params`` with each named parameter multiplied by its factor (``{key: factor}``).

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> base = monitor_parameters()
    >>> apply_factors(base, {"secondary_damping": 0.5}).vehicle.secondary_damping_ns_per_m
    40000.0
    """
    changes = {}
    for key, factor in factors.items():
        p = parameter(key)
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"factor of {key} = {factor!r}: need a finite factor > 0")
        value = getattr(getattr(params, p.group), p.attr) * float(factor)
        changes[f"{p.group}__{p.attr}"] = value
    return params.replace(**changes) if changes else params


class TransferGrid:
    """Q_ij = T_i conj(T_j) of each channel on the log grid, per parameter set.

    Parameters
    ----------
    base : ModelParameters
        The parameters the factors multiply.
    channels : tuple of str
        Vehicle acceleration channels.

    The last 256 parameter sets asked are kept (a window's fault fits ask again).
    """

    def __init__(self, base: ModelParameters, channels: tuple[str, ...]):
        self.base = base
        self.channels = tuple(channels)
        self.frequencies_hz = np.geomspace(*GRID_RANGE_HZ, GRID_POINTS)
        self._store: dict = {}

    def _entry(self, factors: dict) -> tuple[dict, dict]:
        key = tuple(sorted((k, round(float(v), 12)) for k, v in factors.items() if v != 1.0))
        if key not in self._store:
            if len(self._store) >= 256:
                self._store.pop(next(iter(self._store)))
            params = apply_factors(self.base, dict(key))
            t = wheel_input_transfer(params, self.frequencies_hz, self.channels)
            self._store[key] = (t, {c: _pack(t[c]) for c in self.channels})
        return self._store[key]

    def q(self, factors: dict) -> dict:
        """{channel: (GRID_POINTS, 16) real}: Re and Im of Q_ij packed as in
        :func:`_pack`, for the base with ``factors`` applied."""
        return self._entry(factors)[1]

    def transfers(self, factors: dict) -> dict:
        """{channel: (GRID_POINTS, 4) complex}: T_c per unit irregularity under each
        wheel (:func:`~ridepsd.solvers.fixed.wheel_input_transfer`), for the base with
        ``factors`` applied."""
        return self._entry(factors)[0]


def _pack(t: np.ndarray) -> np.ndarray:
    """(nf, 16) real from T (nf, 4): [Re Q_ij, Im Q_ij] over i, j, so that
    Re(Q_ij X_ij) = Re Q_ij Re X_ij - Im Q_ij Im X_ij pairs with :func:`_pack_phase`."""
    q = t[:, :, None] * np.conj(t[:, None, :])
    return np.concatenate([q.real.reshape(-1, 16), q.imag.reshape(-1, 16)], axis=1)


def _pack_phase(e: np.ndarray) -> np.ndarray:
    """(n, 32) real from E (n, 4): the coefficients of :func:`_pack`'s Q in
    sum_ij Re[Q_ij E_i conj(E_j)]."""
    x = e[:, :, None] * np.conj(e[:, None, :])
    return np.concatenate([x.real.reshape(-1, 16), -x.imag.reshape(-1, 16)], axis=1)


@dataclass(frozen=True)
class _ChannelMap:
    """Coefficients of the packed Q on the grid per band, for one channel in one
    section: band value = sum over rows of coeff[row] . Q[grid[row]] for the rows of the
    band (rows sorted by band; ``starts`` the first row of each)."""

    starts: np.ndarray  # (n_bands,) first row of each band
    grid: np.ndarray  # (rows,) grid index
    long: np.ndarray  # (rows, 32) coefficients for the roughness-scaled part
    short: np.ndarray  # (rows, 32) for the fixed short-wave part

    def values(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(long, short) band values (n_bands,) for one packed Q (n_grid, 32)."""
        long, short = self.values_many(q[None])
        return long[0], short[0]

    def values_many(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(long, short) band values (n_sets, n_bands) for packed Qs (n_sets, n_grid, 32)."""
        rows = qs[:, self.grid]  # (n_sets, rows, 32)
        long = np.add.reduceat(np.einsum("rk,srk->sr", self.long, rows), self.starts, axis=1)
        short = np.add.reduceat(np.einsum("rk,srk->sr", self.short, rows), self.starts, axis=1)
        return long, short


def _channel_map(bands: list, spectrum, options: EstimatorOptions, lags_s, grid_hz) -> _ChannelMap:
    """The :class:`_ChannelMap` of one channel's bands (:class:`BandFit` list)."""
    last_bin = max(int(b.bin_index.max()) for b in bands)
    fine = spectrum.fine_frequencies_hz(last_bin)
    kernel = np.abs(window_transform(spectrum.nperseg)) ** 2  # (65,), fine offsets
    positive = fine > 0
    parts = options.track.temporal_parts_per_hz(np.where(positive, fine, 1.0), spectrum.speed_mps)
    gain = float(options.calibration.get(spectrum.channel, 1.0))
    inside = positive & (fine >= grid_hz[0]) & (fine <= grid_hz[-1])
    position = np.zeros(fine.size)
    position[inside] = np.interp(np.log(fine[inside]), np.log(grid_hz), np.arange(grid_hz.size))
    lower = np.minimum(np.floor(position).astype(int), grid_hz.size - 2)
    frac = position - lower
    starts, grids, longs, shorts, count = [], [], [], [], 0
    for band in bands:
        # the band's bins on the fine grid (bin i covers fine 8 i .. 8 i + 64), each
        # weighted by the window's kernel, averaged over the bins
        marks = np.zeros(fine.size - kernel.size + 1)
        marks[OVERSAMPLE * band.bin_index] = 1.0 / band.bin_index.size
        weights = np.convolve(marks, kernel)
        points = np.flatnonzero((weights > 0) & inside)
        e = np.exp(-2j * np.pi * fine[points, None] * lags_s[None, :])
        phase = _pack_phase(e) * (gain * weights[points])[:, None]
        # linear interpolation onto grid points lower and lower + 1, summed per point
        index = np.concatenate([lower[points], lower[points] + 1])
        share = np.concatenate([1.0 - frac[points], frac[points]])
        unique, inverse = np.unique(index, return_inverse=True)
        for part, out in ((parts["long"], longs), (parts["short"], shorts)):
            rows = np.concatenate([phase, phase]) * (share * np.tile(part[points], 2))[:, None]
            summed = np.zeros((unique.size, rows.shape[1]))
            order = np.argsort(inverse, kind="stable")
            cuts = np.flatnonzero(np.diff(inverse[order], prepend=-1))
            summed[:] = np.add.reduceat(rows[order], cuts, axis=0)
            out.append(summed)
        starts.append(count)
        grids.append(unique)
        count += unique.size
    return _ChannelMap(
        starts=np.array(starts),
        grid=np.concatenate(grids),
        long=np.concatenate(longs),
        short=np.concatenate(shorts),
    )


@dataclass(frozen=True)
class ChannelBands:
    """One channel's bands of one section in arrays (n_bands,): measured band means,
    the base model's expected parts, noise floor, dof, centres; the fixed model's parts
    at the base (the denominators of the ratio) and the band list itself."""

    channel: str
    measured: np.ndarray
    base_long: np.ndarray
    base_short: np.ndarray
    noise: np.ndarray
    dof: np.ndarray
    centre_hz: np.ndarray
    fixed_long: np.ndarray
    fixed_short: np.ndarray
    bands: tuple
    mapping: _ChannelMap

    def expected(self, theta: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mu, mu_long) at roughness scale ``theta`` for the packed Q ``q``: the band
        means and their roughness-scaled part."""
        long, short = self.mapping.values(q)
        a_long = self.base_long * _ratio(long, self.fixed_long)
        a_short = self.base_short * _ratio(short, self.fixed_short)
        return theta * a_long + a_short + self.noise, theta * a_long


def _ratio(value, reference):
    return np.divide(value, reference, out=np.ones_like(value), where=reference > 0)


class SectionModel:
    """Every channel's bands of one section as functions of the parameter factors.

    Parameters
    ----------
    section : SectionSpectra
    gains : callable
        The base gain source (the model at the base parameters).
    transfer : TransferGrid
        The fixed model's Q on the grid at the same base parameters.
    options : EstimatorOptions

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> from ridepsd.estimation.models import fixed_gains
    >>> from ridepsd.estimation.spectra import section_spectra
    >>> from ridepsd.estimation.synthesis import RouteSection, synthesize_route
    >>> params = monitor_parameters()
    >>> gains = fixed_gains(params)
    >>> record, _ = synthesize_route([RouteSection(30.0, 1.0)], gains, channels=("body_acc",))
    >>> section = section_spectra(record)[0]
    >>> model = SectionModel(section, gains, TransferGrid(params, ("body_acc",)))
    >>> mu, _ = model.channels["body_acc"].expected(1.0, model.transfer.q({})["body_acc"])
    >>> bands = model.channels["body_acc"]
    >>> bool(np.allclose(mu, bands.base_long + bands.base_short + bands.noise))
    True
    """

    def __init__(
        self,
        section: SectionSpectra,
        gains: GainSource,
        transfer: TransferGrid,
        options: EstimatorOptions | None = None,
        params: ModelParameters | None = None,
    ):
        options = options or EstimatorOptions()
        params = params or transfer.base
        self.section = section
        self.transfer = transfer
        self.options = options
        reference = transfer.q({})
        self.channels: dict[str, ChannelBands] = {}
        for name, spectrum in section.spectra.items():
            if name not in transfer.channels:
                continue
            found = channel_bands(
                spectrum, gains(spectrum.speed_mps), options, params.track.sleeper_spacing_m
            )
            if not found:
                continue
            lags = wheel_positions(transfer.base).time_lags_s(spectrum.speed_mps)
            mapping = _channel_map(found, spectrum, options, lags, transfer.frequencies_hz)
            fixed_long, fixed_short = mapping.values(reference[name])
            self.channels[name] = ChannelBands(
                channel=name,
                measured=np.array([b.measured for b in found]),
                base_long=np.array([b.expected_long for b in found]),
                base_short=np.array([b.expected_short for b in found]),
                noise=np.array([b.noise for b in found]),
                dof=np.array([b.dof for b in found]),
                centre_hz=np.array([b.centre_hz for b in found]),
                fixed_long=fixed_long,
                fixed_short=fixed_short,
                bands=tuple(found),
                mapping=mapping,
            )

    @property
    def band_keys(self) -> tuple:
        """(channel, centre Hz rounded to 1e-6) of every band, channels in order: a
        band's identity across sections (its model discrepancy is shared by them)."""
        return tuple(
            (name, round(float(f), 6)) for name, c in self.channels.items() for f in c.centre_hz
        )

    def per_band(self, values: dict, default: float = 0.0) -> np.ndarray:
        """Each band's entry of a per-channel mapping ``values`` (channel -> float),
        (n_bands_total,), channels in order."""
        return np.concatenate(
            [
                np.full(c.measured.size, values.get(name, default))
                for name, c in self.channels.items()
            ]
        )

    def parts_many(self, factor_sets: list) -> tuple[np.ndarray, np.ndarray]:
        """The roughness-scaled part at theta = 1 and the fixed part with the noise of
        every band (channels in order), for each of ``factor_sets``: two arrays
        (n_sets, n_bands_total)."""
        long_all, fixed_all = [], []
        qs = [self.transfer.q(f) for f in factor_sets]
        for name, c in self.channels.items():
            long, short = c.mapping.values_many(np.stack([q[name] for q in qs]))
            long_all.append(c.base_long * _ratio(long, c.fixed_long))
            fixed_all.append(c.base_short * _ratio(short, c.fixed_short) + c.noise)
        return np.concatenate(long_all, axis=1), np.concatenate(fixed_all, axis=1)

    def expected(self, theta: float, factors: dict) -> dict:
        """{channel: (mu, mu_long)} at roughness scale ``theta`` and ``factors``."""
        q = self.transfer.q(factors)
        return {name: c.expected(theta, q[name]) for name, c in self.channels.items()}

    def bands_at(self, theta: float, factors: dict) -> dict:
        """{channel: list of BandFit} with the expected parts at ``factors`` (the
        relative covariance kept: the Welch tables scaled by the band means)."""
        q = self.transfer.q(factors)
        out = {}
        for name, c in self.channels.items():
            long, short = c.mapping.values(q[name])
            a_long = c.base_long * _ratio(long, c.fixed_long)
            a_short = c.base_short * _ratio(short, c.fixed_short)
            out[name] = [
                dataclasses.replace(
                    b, expected_long=float(al), expected_short=float(ash), rescaled=True
                )
                for b, al, ash in zip(c.bands, a_long, a_short, strict=True)
            ]
        return out
