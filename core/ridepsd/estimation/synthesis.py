"""Ground truth, statistics tier: stationary Gaussian records of known roughness.

Each section of a route is synthesised on its own, at its own constant speed and
roughness scale theta (A_v = theta A_v(configured)): a random-phase irregularity
spectrum X_k (complex Gaussian, E|X_k|² = theta S_long(f_k) + S_short(f_k) in the
one-sided per-Hz convention, times fs n / 2) drives every channel through the square root
of its unit gain, y_c = irfft(sqrt(G_c(f_k)) X_k), plus white sensor noise. All channels
share X, so they are as coherent as channels driven by one irregularity are. Runs of
sections at one speed are synthesised together, from a circular record at least
:data:`PAD` times longer than a section: a circular record of the section's own length
would be a sum of lines spaced v / L, only a few per Welch bin, whose amplitudes every
segment shares (its Welch estimate scattered 15-40 % more than the chi-square law of a
continuous spectrum says, with 8 times 25 % more). This is not the estimator:
it draws spectra, where the estimator (Welch, bands, likelihood) measures them.

The physics tier (the time-domain simulator rolling over a profile) is independent of
the frequency-domain models; this tier tests the estimator's statistics (bias, scatter,
interval coverage) on many sections in seconds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.fft

from ridepsd.estimation.models import GainSource
from ridepsd.estimation.parametric import GRID_RANGE_HZ, TransferGrid
from ridepsd.estimation.records import MeasuredRecord
from ridepsd.model.channels import AXLE_BOX_CHANNELS, BOGIE_CHANNELS, CAR_BODY_CHANNELS
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.spectra import roughness_class, spectrum_by_name

__all__ = ["DEFAULT_NOISE_PSD", "RouteSection", "Truth", "random_route", "synthesize_route"]

PAD = 32


# white noise floors of the synthetic sensors, (m/s²)²/Hz, for every measurable channel:
# good MEMS car-body sensors, bogie and axle-box piezo accelerometers (the defaults of the
# generator and the node)
DEFAULT_NOISE_PSD = {
    **dict.fromkeys(CAR_BODY_CHANNELS, 1e-7),
    **dict.fromkeys(BOGIE_CHANNELS, 1e-6),
    **dict.fromkeys(AXLE_BOX_CHANNELS, 1e-4),
}


@dataclass(frozen=True)
class RouteSection:
    """One section of a synthetic route: constant speed (m/s) and roughness scale."""

    speed_mps: float
    theta: float


def random_route(
    speeds_kmh, per_speed: int, seed: int, low: float = 0.2, high: float = 5.0
) -> list[RouteSection]:
    """Runs of ``per_speed`` sections at each speed (km/h), each section's roughness scale
    drawn log-uniform in [low, high] (seeded): the routes the estimator's statistics are
    measured on.

    Examples
    --------
    >>> [round(s.speed_mps * 3.6) for s in random_route((40, 300), 2, seed=0)]
    [40, 40, 300, 300]
    """
    rng = np.random.default_rng(seed)
    return [
        RouteSection(v / 3.6, float(np.exp(rng.uniform(np.log(low), np.log(high)))))
        for v in speeds_kmh
        for _ in range(per_speed)
    ]


@dataclass(frozen=True)
class Truth:
    """What a generated record was made from, per section (arrays (n_sections,)).

    ``a_v`` in cm²·rad/m (theta times the configured ``spectrum``'s), ``true_class`` the
    FRA class whose range holds it, ``start_m``/``end_m`` the sections' track distance,
    m; ``fault``: the simulated vehicle differs from the model.
    """

    spectrum: str
    start_m: np.ndarray
    end_m: np.ndarray
    speed_mps: np.ndarray
    theta: np.ndarray
    a_v: np.ndarray
    true_class: np.ndarray
    fault: bool = False

    def to_dict(self) -> dict:
        """JSON-ready (the ``truth.json`` of ``ridepsd synthesize``; :meth:`read`)."""
        return {
            "spectrum": self.spectrum,
            "start_m": self.start_m.tolist(),
            "end_m": self.end_m.tolist(),
            "speed_mps": self.speed_mps.tolist(),
            "theta": self.theta.tolist(),
            "a_v_cm2_rad_per_m": self.a_v.tolist(),
            "true_class": [int(c) for c in self.true_class],
            "fault": bool(self.fault),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Truth:
        """From :meth:`to_dict`'s form; KeyError or TypeError when it is not one."""
        return cls(
            spectrum=str(data["spectrum"]),
            start_m=np.asarray(data["start_m"], dtype=float),
            end_m=np.asarray(data["end_m"], dtype=float),
            speed_mps=np.asarray(data["speed_mps"], dtype=float),
            theta=np.asarray(data["theta"], dtype=float),
            a_v=np.asarray(data["a_v_cm2_rad_per_m"], dtype=float),
            true_class=np.asarray(data["true_class"], dtype=int),
            fault=bool(data["fault"]),
        )

    @classmethod
    def read(cls, path) -> Truth:
        """A truth file (JSON written from :meth:`to_dict`); ValueError if it is not one."""
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (KeyError, TypeError) as error:
            raise ValueError(f"{path}: not a truth file ({error!r})") from None


def synthesize_route(
    route: list[RouteSection],
    gains: GainSource,
    *,
    spectrum: str = "fra4",
    channels: tuple[str, ...] = ("bogie1_acc", "wheel1_acc"),
    section_length_m: float = 200.0,
    sample_rate_hz: float = 2048.0,
    noise_psd: dict | None = None,
    seed: int = 0,
    onset: tuple | None = None,
    phase: tuple | None = None,
) -> tuple[MeasuredRecord, Truth]:
    """A record of consecutive sections and its truth.

    Parameters
    ----------
    route : list of RouteSection
    gains : callable
        Gain source (:mod:`ridepsd.estimation.models`), the model the records follow.
    spectrum : str
        Configured spectrum; section k has ``theta_k`` times its roughness-scaled part.
    channels : tuple of str
    section_length_m, sample_rate_hz : float
    noise_psd : dict of str -> float, optional
        White sensor noise per channel, (m/s²)²/Hz.
    seed : int
    onset : (int, callable), optional
        ``(section, gains)``: from that section on the record follows another gain
        source (a vehicle whose damper gave way part-way along the route).
    phase : (ModelParameters, ModelParameters or None), optional
        Give each channel the phase of the fixed-vehicle model of these parameters
        (before and after ``onset``) at 0.2-1100 Hz instead of none: the channels'
        cross-spectra then carry the transmissibilities of that car (its auto-spectra
        stay those of ``gains``).

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> from ridepsd.estimation.models import fixed_gains
    >>> gains = fixed_gains(monitor_parameters())
    >>> record, truth = synthesize_route([RouteSection(30.0, 1.0)], gains)
    >>> record.n_samples, int(truth.true_class[0])
    (13653, 4)
    """
    track = spectrum_by_name(spectrum)
    noise_psd = noise_psd or {}
    rng = np.random.default_rng(seed)
    # samples per section: section k ends where the integrated speed reaches (k + 1) L
    lengths, distance, starts = [], 0.0, []
    for k, section in enumerate(route):
        n = round(sample_rate_hz * ((k + 1) * section_length_m - distance) / section.speed_mps)
        starts.append(distance)
        lengths.append(n)
        distance += n * section.speed_mps / sample_rate_hz
    pieces = {name: [] for name in channels}
    change = len(route) if onset is None else int(onset[0])
    if not 0 <= change <= len(route):
        raise ValueError(f"onset at section {change}: the route has sections 0-{len(route) - 1}")
    first = 0
    while first < len(route):  # runs of sections at one speed (and vehicle) share one synthesis
        last = first
        while (
            last + 1 < len(route)
            and route[last + 1].speed_mps == route[first].speed_mps
            and last + 1 != change
        ):
            last += 1
        run = _synthesize_run(
            route[first : last + 1],
            lengths[first : last + 1],
            gains if first < change else onset[1],
            track,
            channels,
            sample_rate_hz,
            noise_psd,
            rng,
            None if phase is None else phase[0] if first < change else phase[1],
        )
        for name in channels:
            pieces[name].append(run[name])
        first = last + 1
    speeds = [np.full(n, s.speed_mps, dtype=float) for s, n in zip(route, lengths, strict=True)]
    record = MeasuredRecord(
        sample_rate_hz=float(sample_rate_hz),
        start_s=0.0,
        speed_mps=np.concatenate(speeds),
        channels={name: np.concatenate(p) for name, p in pieces.items()},
    )
    theta = np.array([s.theta for s in route], dtype=float)
    a_v = theta * track.roughness
    starts = np.array(starts)
    truth = Truth(
        spectrum=spectrum,
        start_m=starts,
        end_m=np.append(starts[1:], distance),
        speed_mps=np.array([s.speed_mps for s in route], dtype=float),
        theta=theta,
        a_v=a_v,
        true_class=np.array([roughness_class(a) for a in a_v]),
        fault=change < len(route),
    )
    return record, truth


def _phases(params, channels, f: np.ndarray, speed_mps: float) -> dict:
    """{channel: (f.size,) unit complex}: the phase of the fixed model's H_c at ``f``
    (1 outside the transfer grid's 0.2-1100 Hz)."""
    grid = TransferGrid(params, channels)
    t = grid.transfers({})
    inside = (f >= GRID_RANGE_HZ[0]) & (f <= GRID_RANGE_HZ[1])
    position = np.interp(
        np.log(f[inside]), np.log(grid.frequencies_hz), np.arange(grid.frequencies_hz.size)
    )
    lower = np.minimum(np.floor(position).astype(int), grid.frequencies_hz.size - 2)
    frac = (position - lower)[:, None]
    lags = wheel_positions(params).time_lags_s(speed_mps)
    e = np.exp(-2j * np.pi * f[inside, None] * lags[None, :])
    out = {}
    for name in channels:
        h = np.sum((t[name][lower] * (1.0 - frac) + t[name][lower + 1] * frac) * e, axis=1)
        phase = np.ones(f.size, complex)
        phase[inside] = np.exp(1j * np.angle(h))
        out[name] = phase
    return out


def _synthesize_run(sections, lengths, gains, track, channels, fs, noise_psd, rng, params=None):
    """Records (dict channel -> (sum(lengths),)) of consecutive sections at one speed.

    The roughness-scaled and the fixed part are synthesised separately over the whole run
    (one circular record of at least :data:`PAD` times the longest section), and the
    scaled part multiplied by sqrt(theta_k) in section k: each section is exactly
    stationary with its own spectrum, and the lines of the circular record are dense
    against any Welch resolution.
    """
    v = float(sections[0].speed_mps)
    total = int(sum(lengths))
    n_fft = scipy.fft.next_fast_len(max(total, PAD * max(lengths)), real=True)
    f = np.fft.rfftfreq(n_fft, 1.0 / fs)
    parts = track.temporal_parts_per_hz(f[1:], v)
    unit = gains(v)
    scale = np.repeat(np.sqrt([s.theta for s in sections]), lengths)
    drawn = {}
    for part in ("long", "short"):
        psd = np.concatenate([[0.0], parts[part]])
        if n_fft % 2 == 0:
            psd[-1] = 0.0  # no Nyquist term
        x = rng.normal(size=f.size) + 1j * rng.normal(size=f.size)
        drawn[part] = x * np.sqrt(psd * fs * n_fft / 4.0)  # E|X_k|^2 = S fs n / 2
    phases = _phases(params, channels, f[1:], v) if params is not None else {}
    out = {}
    for name in channels:
        root = np.sqrt(np.concatenate([[0.0], unit.at(name, f[1:])]))
        if name in phases:
            root = root * np.concatenate([[1.0], phases[name]])
        long = np.fft.irfft(root * drawn["long"], n_fft)[:total]
        short = np.fft.irfft(root * drawn["short"], n_fft)[:total]
        sigma = np.sqrt(noise_psd.get(name, 0.0) * fs / 2.0)
        out[name] = scale * long + short + sigma * rng.normal(size=total)
    return out
