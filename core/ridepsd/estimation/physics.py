"""Ground truth, physics tier: the vehicle rolling over a random profile, in time.

Independent of both frequency-domain solvers: :func:`ridepsd.solvers.route_simulation.
simulate_route` integrates the 10-dof vehicle on a physical FE track window that follows
it. Here a route is laid out and measured:

- **profile**: one continuous random profile (:mod:`ridepsd.model.profiles`) in two
  independent parts, the roughness-scaled long waves (>= 1 m) and the fixed short waves,
  on a 2.5 mm grid; section k scales the long part by sqrt(theta_k), faded over
  ``fade_m`` at each boundary; the irregularity under each wheel is interpolated;
- **speed**: constant in each section, with a linear ramp of ``ramp_m`` at the start of
  a section whose speed differs from the previous one (the estimator discards segments
  whose speed leaves +-5 %); a warm-up run-in of ``warmup_m`` before the first section,
  with the irregularity switched on over its first 5 m;
- **sampling**: integrated at ``simulation_rate_hz`` and decimated (FIR, zero phase) to
  ``sample_rate_hz`` for every channel (car body, bogie and axle box alike), plus white
  sensor noise;
- **faults**: any parameter set for the simulated vehicle only (e.g. a degraded damper),
  while the estimator keeps the model's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from ridepsd.estimation.records import MeasuredRecord
from ridepsd.estimation.synthesis import RouteSection, Truth
from ridepsd.model.params import ModelParameters
from ridepsd.model.profiles import profile_sample
from ridepsd.model.spectra import SWITCH_WAVELENGTH_M, roughness_class, spectrum_by_name
from ridepsd.solvers.route_simulation import simulate_route

__all__ = ["PhysicsOptions", "simulate_measured_route"]

PROFILE_STEP_M = 0.0025


@dataclass(frozen=True)
class PhysicsOptions:
    """How the physics-tier route is simulated and sampled.

    Attributes
    ----------
    simulation_rate_hz : float
        Integration rate (Newmark; its period error at f is about (2 pi f dt)² / 12:
        0.5 % at 200 Hz for 8192 Hz).
    sample_rate_hz : float
        Output rate of every channel (an integer divisor of the simulation rate).
    top_frequency_hz : float
        Profile wavelengths shorter than (slowest speed) / this are left out.
    longest_wavelength_m : float
        Profile wavelengths longer than this are left out (the car body's lowest
        estimator band, 0.5 Hz, is at 139 m at 250 km/h). Without a bound the profile
        reached a quarter of its own length (10 km on a 24 km route), whose variance
        grows without limit and leaked through every roughness step at a section
        boundary (a change of scale of the long waves) into the car body's bands:
        +0.8, +1.5, +4.8 dB median excess in the body for small, medium and large
        steps, none in the bogie, on a 24 km route.
    ramp_m, fade_m, warmup_m : float
        Speed ramp at a change of speed; roughness fade at a section boundary; run-in.
    """

    simulation_rate_hz: float = 8192.0
    sample_rate_hz: float = 2048.0
    top_frequency_hz: float = 1000.0
    longest_wavelength_m: float = 300.0
    ramp_m: float = 60.0
    fade_m: float = 2.0
    warmup_m: float = 60.0

    def __post_init__(self):
        ratio = self.simulation_rate_hz / self.sample_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError("simulation_rate_hz must be an integer multiple of sample_rate_hz")


class _Part:
    """One part of a spectrum, as ``profile_sample`` wants it."""

    def __init__(self, spectrum, long: bool):
        self.spectrum, self.long = spectrum, long

    def spatial_psd(self, omega):
        omega = np.asarray(omega, dtype=float)
        psd = self.spectrum.spatial_psd(omega)
        if self.spectrum.family != "combined":
            return psd if self.long else np.zeros_like(psd)
        switch = 2.0 * np.pi / SWITCH_WAVELENGTH_M
        return np.where((omega <= switch) == self.long, psd, 0.0)


def _speed_at(x, starts, speeds, ramp_m):
    """Speed (m/s) at distance x: constant per section, ramped at changes."""
    k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, len(speeds) - 1)
    v = speeds[k]
    previous = speeds[np.maximum(k - 1, 0)]
    into = x - starts[k]
    ramping = (k > 0) & (into < ramp_m) & (previous != v)
    fraction = np.clip(into / ramp_m, 0.0, 1.0)
    return np.where(ramping, previous + (v - previous) * fraction, v)


def simulate_measured_route(
    params: ModelParameters,
    route: list[RouteSection],
    *,
    spectrum: str = "fra4",
    channels: tuple[str, ...] = ("body_acc", "bogie1_acc", "wheel1_acc"),
    section_length_m: float = 200.0,
    noise_psd: dict | None = None,
    vehicle: ModelParameters | None = None,
    options: PhysicsOptions | None = None,
    seed: int = 0,
    progress=None,
) -> tuple[MeasuredRecord, Truth]:
    """A measured record of ``route`` from the time-domain simulator, and its truth.

    Parameters
    ----------
    params : ModelParameters
        The track (and the vehicle unless ``vehicle`` is given).
    route : list of RouteSection
        Speed (m/s) and roughness scale theta of each section.
    spectrum : str
        The configured spectrum: theta scales its long-wave part.
    channels : tuple of str
    section_length_m : float
    noise_psd : dict of str -> float, optional
        White sensor noise per channel, (m/s²)²/Hz.
    vehicle : ModelParameters, optional
        Parameters of the simulated vehicle (a fault), default ``params``.
    options : PhysicsOptions, optional
    seed : int
    progress : callable, optional
        ``progress(fraction)`` during the integration.
    """
    options = options or PhysicsOptions()
    vehicle = vehicle or params
    track = spectrum_by_name(spectrum)
    rng = np.random.default_rng(seed)
    speeds = np.array([s.speed_mps for s in route], dtype=float)
    thetas = np.array([s.theta for s in route], dtype=float)
    length = section_length_m * len(route)
    starts = section_length_m * np.arange(len(route))
    back = max(vehicle.vehicle.wheel_offsets_m) + options.warmup_m + 1.0
    # the profile over [-back, length + 1], two independent parts
    n_points = int(2 ** np.ceil(np.log2((length + back + 2.0) / PROFILE_STEP_M)))
    top = 2.0 * np.pi * options.top_frequency_hz / speeds.min()
    low = max(2.0 * np.pi / options.longest_wavelength_m, 8.0 * np.pi / (n_points * PROFILE_STEP_M))
    parts = []
    for long in (True, False):
        band = (low, min(top, 0.9 * np.pi / PROFILE_STEP_M))
        sample = profile_sample(_Part(track, long), PROFILE_STEP_M, n_points, band, rng)
        parts.append(sample.evaluate(-back))
    grid = -back + PROFILE_STEP_M * np.arange(n_points)
    # sqrt(theta) along the track, faded at the boundaries
    k = np.clip(np.searchsorted(starts, grid, side="right") - 1, 0, len(route) - 1)
    scale = np.sqrt(thetas[k])
    for b in range(1, len(route)):
        near = np.abs(grid - starts[b]) < 0.5 * options.fade_m
        w = np.sin(0.5 * np.pi * (grid[near] - starts[b] + 0.5 * options.fade_m) / options.fade_m)
        scale[near] = np.sqrt(thetas[b - 1]) * (1 - w**2) + np.sqrt(thetas[b]) * w**2
    profile = scale * parts[0] + parts[1]
    # wheel 1's travel at the simulation rate, from the warm-up start to the route's end
    dt = 1.0 / options.simulation_rate_hz
    positions = [-options.warmup_m]
    while positions[-1] < length:
        x = positions[-1]
        v = float(_speed_at(np.array([max(x, 0.0)]), starts, speeds, options.ramp_m)[0])
        positions.append(x + v * dt)
    x1 = np.array(positions)
    travel = x1 - x1[0]
    offsets = -np.asarray(vehicle.vehicle.wheel_offsets_m)
    irregularity = np.stack([np.interp(x1 + o, grid, profile) for o in offsets], axis=1)
    switch_on = np.sin(0.5 * np.pi * np.clip(travel / 5.0, 0.0, 1.0)) ** 2
    irregularity *= switch_on[:, None]
    histories = simulate_route(
        vehicle, travel, irregularity, dt, tuple(channels), progress=progress
    )
    factor = round(options.simulation_rate_hz / options.sample_rate_hz)
    first = int(np.searchsorted(x1, 0.0))
    first += (-first) % factor  # on the output grid
    data = {}
    noise_psd = noise_psd or {}
    fs = options.sample_rate_hz
    for row, name in enumerate(channels):
        y = histories[row]
        if factor > 1:
            y = scipy.signal.decimate(y, factor, ftype="fir", zero_phase=True)
        y = y[first // factor :]
        sigma = np.sqrt(noise_psd.get(name, 0.0) * fs / 2.0)
        data[name] = y + sigma * rng.normal(size=y.size)
    x_out = x1[first::factor][: data[channels[0]].size]
    v_out = np.gradient(x_out, 1.0 / fs)
    record = MeasuredRecord(fs, 0.0, v_out, {n: d[: x_out.size] for n, d in data.items()})
    a_v = thetas * track.roughness
    truth = Truth(
        spectrum=spectrum,
        start_m=starts,
        end_m=starts + section_length_m,
        speed_mps=speeds,
        theta=thetas,
        a_v=a_v,
        true_class=np.array([roughness_class(a) for a in a_v]),
        fault=vehicle != params,
    )
    return record, truth
