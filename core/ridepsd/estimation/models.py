"""The model side of an estimate: output PSD per unit irregularity PSD at one speed.

A :class:`UnitGains` holds, per measurable channel, the (period-mean) ratio of output PSD
to irregularity PSD on a frequency grid; a *gain source* is any callable
``speed_mps -> UnitGains``. Two are built here from the solvers:

- :func:`fixed_gains`: the fixed-vehicle model's |H|² (:mod:`ridepsd.solvers.fixed`;
  time invariant, about 0.2 s per speed);
- :func:`moving_gains`: the moving model's period mean (the harmonic solver, a few s per
  speed), which is what a Welch estimate over many sleeper periods measures.

The fixed model is computed at every speed asked; the moving model at multiples of
``speed_step_mps``, blending the four around the asked speed at fixed wavenumber
(:func:`blend_gains`, the predictor's rule): taking the nearest multiple instead put the
fringes of a 60 km/h section 0.5 % off in frequency and band gains up to 13 % off.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ridepsd.grids import frequency_grid, interpolate_rows, lagrange_weights
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import ModelParameters
from ridepsd.solvers.fixed import fixed_transfer_functions
from ridepsd.solvers.moving import MovingOptions, moving_unit_response

__all__ = [
    "GainSource",
    "UnitGains",
    "blend_gains",
    "fixed_gains",
    "gain_grid",
    "moving_gains",
    "positioned_gains",
]


@dataclass(frozen=True)
class UnitGains:
    """Output PSD per unit irregularity PSD of the measurable channels at one speed.

    Attributes
    ----------
    speed_mps : float
    frequencies_hz : ndarray, (n,)
        Increasing, Hz.
    gains : dict of str -> ndarray (n,)
        Per channel, (m/s²)² per m² (PSD ratio).
    """

    speed_mps: float
    frequencies_hz: np.ndarray
    gains: dict

    def at(self, name: str, frequencies_hz: np.ndarray) -> np.ndarray:
        """Gain of ``name`` at ``frequencies_hz`` (linear in log f; 0 outside the grid)."""
        f = np.asarray(frequencies_hz, dtype=float)
        log_grid = np.log(self.frequencies_hz)
        inside = (f >= self.frequencies_hz[0]) & (f <= self.frequencies_hz[-1])
        out = np.zeros_like(f)
        out[inside] = np.interp(np.log(f[inside]), log_grid, self.gains[name])
        return out


GainSource = Callable[[float], UnitGains]


def gain_grid(params: ModelParameters, speed_mps: float, f_max_hz: float) -> np.ndarray:
    """The frequencies a gain source computes at one speed: 0.2 Hz to ``f_max_hz``, log
    points plus 24 points per sleeper bay of wavenumber above 200 Hz (the wheelbase
    fringes) and the sleeper-passing multiples (:func:`ridepsd.grids.frequency_grid`)."""
    return frequency_grid(
        0.2,
        f_max_hz,
        1500,
        speed_mps=speed_mps,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        points_per_bay=24,
    )


def blend_gains(nodes: list[tuple[UnitGains, float]], speed_mps: float) -> UnitGains:
    """Gains at ``speed_mps`` from gains at nearby speeds with weights ``[(gains, c), ...]``
    (cubic Lagrange, :func:`ridepsd.grids.lagrange_weights`), blended at fixed wavenumber:
    gain_v(f) = sum_n c_n gain_n(f v_n / v). The wheelbase and bogie-centre fringes
    (time lags d / v) and the sleeper-passing features sit at fixed f / v, so they are
    exact; only the resonances, fixed in f, are interpolated (as the predictor does).
    The points are the nearest speed's, mapped to ``speed_mps``; negative undershoots of
    the cubic weights are cut at 0."""
    nearest = min(nodes, key=lambda node: abs(node[0].speed_mps - speed_mps))[0]
    frequencies = nearest.frequencies_hz * (speed_mps / nearest.speed_mps)
    names = list(nearest.gains)
    total = 0.0
    for gains, weight in nodes:
        rows = np.array([gains.gains[name] for name in names])
        at = np.log(frequencies * (gains.speed_mps / speed_mps))
        total = total + weight * interpolate_rows(np.log(gains.frequencies_hz), rows, at)
    total = np.maximum(total, 0.0)
    return UnitGains(float(speed_mps), frequencies, dict(zip(names, total, strict=True)))


def positioned_gains(source: GainSource, position_m: float, half_spacing_m: float) -> GainSource:
    """``source`` with ``body_acc`` replaced by the car body's vertical acceleration at
    ``position_m`` ahead of its centre (m, backwards negative), z + x phi.

    From the PSDs above the pivots, S_f = |a + b|² and S_r = |a - b|² (a = H_z,
    b = l_c H_phi, l_c = ``half_spacing_m``), and at the centre S_c = |a|²: |b|² =
    (S_f + S_r) / 2 - S_c and Re(a b*) = (S_f - S_r) / 4, so that with u = x / l_c

        S(x) = S_c + u (S_f - S_r) / 2 + u² ((S_f + S_r) / 2 - S_c),

    exact for any linear model and for period means (they are second moments too).
    ``source`` must give ``body_acc``, ``body_front_acc`` and ``body_rear_acc``.

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> params = monitor_parameters()
    >>> l_c = 0.5 * params.vehicle.bogie_spacing_m
    >>> at_pivot = positioned_gains(fixed_gains(params), l_c, l_c)(30.0)
    >>> bool(np.allclose(at_pivot.gains["body_acc"], at_pivot.gains["body_front_acc"]))
    True
    """
    if not half_spacing_m > 0:
        raise ValueError(f"half_spacing_m = {half_spacing_m!r}: need > 0")
    u = float(position_m) / half_spacing_m

    def positioned(speed_mps: float) -> UnitGains:
        gains = source(speed_mps)
        missing = {"body_acc", "body_front_acc", "body_rear_acc"} - set(gains.gains)
        if missing:
            raise ValueError(
                f"a car-body sensor off the centre needs the gains of {sorted(missing)} too"
            )
        c, f, r = (gains.gains[k] for k in ("body_acc", "body_front_acc", "body_rear_acc"))
        at = c + u * 0.5 * (f - r) + u * u * (0.5 * (f + r) - c)
        return UnitGains(
            gains.speed_mps, gains.frequencies_hz, {**gains.gains, "body_acc": np.maximum(at, 0.0)}
        )

    return positioned


def _check_speed(speed_mps: float) -> None:
    if not (np.isfinite(speed_mps) and speed_mps > 0):
        raise ValueError(f"speed {speed_mps!r} m/s: need a finite speed > 0")


def _lattice(compute: Callable[[float], UnitGains], speed_step_mps: float) -> GainSource:
    """A gain source computing at multiples of ``speed_step_mps`` (each once, the last
    512 kept) and blending the 4 around the asked speed (:func:`blend_gains`)."""
    store: dict[int, UnitGains] = {}

    def node(k: int) -> UnitGains:
        if k not in store:
            if len(store) > 512:
                store.pop(next(iter(store)))
            store[k] = compute(k * speed_step_mps)
        return store[k]

    def source(speed_mps: float) -> UnitGains:
        _check_speed(speed_mps)
        first = max(int(np.floor(speed_mps / speed_step_mps)) - 1, 1)
        lattice = np.arange(first, first + 4) * speed_step_mps
        weights = lagrange_weights(lattice, speed_mps)
        return blend_gains([(node(first + i), w) for i, w in weights], speed_mps)

    return source


def fixed_gains(params: ModelParameters, *, f_max_hz: float = 1100.0) -> GainSource:
    """Gain source of the fixed-vehicle model: |H_c(f)|² per channel, computed at every
    speed asked (about 0.2 s each; the last 512 kept).

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> gains = fixed_gains(monitor_parameters())(30.0)
    >>> sorted(gains.gains) == sorted(MEASURABLE_CHANNELS), float(gains.frequencies_hz[0])
    (True, 0.2)
    """

    def compute(speed_mps: float) -> UnitGains:
        f = gain_grid(params, speed_mps, f_max_hz)
        h = fixed_transfer_functions(params, speed_mps, f)
        return UnitGains(speed_mps, f, {c: np.abs(h[c]) ** 2 for c in MEASURABLE_CHANNELS})

    store: dict[float, UnitGains] = {}

    def source(speed_mps: float) -> UnitGains:
        _check_speed(speed_mps)
        if speed_mps not in store:
            if len(store) > 512:
                store.pop(next(iter(store)))
            store[speed_mps] = compute(float(speed_mps))
        return store[speed_mps]

    return source


def moving_gains(
    params: ModelParameters,
    *,
    options: MovingOptions | None = None,
    f_max_hz: float = 1100.0,
    speed_step_mps: float = 0.25,
) -> GainSource:
    """Gain source of the moving model: the period mean of the unit-spectrum responses
    (eq. 59 averaged over the sleeper period), by default with the harmonic solver."""
    options = options or MovingOptions(solver="harmonic", m=40)

    def compute(speed_mps: float) -> UnitGains:
        f = gain_grid(params, speed_mps, f_max_hz)
        response, _ = moving_unit_response(
            params, speed_mps, f, options=options, channels=MEASURABLE_CHANNELS
        )
        weights = np.ones(response.gain.shape[0])
        weights[[0, -1]] = 0.5
        mean = np.tensordot(weights / weights.sum(), response.gain, axes=1)
        return UnitGains(speed_mps, f, dict(zip(MEASURABLE_CHANNELS, mean, strict=True)))

    return _lattice(compute, speed_step_mps)
