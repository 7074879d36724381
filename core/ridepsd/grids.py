"""Frequency grids for response PSDs and their integration to variances.

A log grid alone misses narrow features (docs/design.md pitfall 6): the grid adds dense
points around the P2 wheel-track resonance (about 40-70 Hz), around every multiple of
the sleeper-passing frequency v/l (parametric peaks of the moving model), and both
sides of every discontinuity of the input spectrum (the 1 m wavelength switch of the
paper's combined spectrum), so that a trapezoidal integral sees the jump exactly.

Above :data:`WAVENUMBER_GRID_FROM_HZ` it can also add points evenly spaced in
wavenumber, ``points_per_bay`` per 1/l (a step of v / (N l) Hz). They resolve the
interference fringes of the wheels 2.4 m apart, periodic in wavenumber (period 1/2.4 m,
v / 2.4 m in Hz: 2.9 Hz at 25 km/h, finer than the log grid's 7 Hz at 1 kHz), that the
rail and sleeper accelerations carry; and every grid speed then integrates them at the
same wavenumbers.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "WAVENUMBER_GRID_FROM_HZ",
    "WAVENUMBER_POINTS_PER_BAY",
    "band_weights",
    "frequency_grid",
    "integrate_psd",
    "interpolate_rows",
    "lagrange_weights",
    "spectrum_grid",
    "trapezoid_weights",
]

P2_BAND_HZ = (40.0, 70.0)
P2_BAND_STEP_HZ = 0.05
WAVENUMBER_GRID_FROM_HZ = 200.0
# the predictor's wavenumber points per bay (a multiple of it also suits the harmonic
# solver's node grid, on which such points fall)
WAVENUMBER_POINTS_PER_BAY = 24
_SAME_POINT_REL = 1e-12
_PASSING_REL_OFFSETS = np.array([-0.02, -0.01, -0.004, 0.0, 0.004, 0.01, 0.02])


def frequency_grid(
    f_min_hz: float = 0.5,
    f_max_hz: float = 2000.0,
    n_log: int = 1200,
    speed_mps: float | None = None,
    sleeper_spacing_m: float | None = None,
    discontinuities_hz: tuple[float, ...] = (),
    points_per_bay: int = 0,
) -> np.ndarray:
    """Sorted frequency grid in Hz, from ``f_min_hz`` to ``f_max_hz`` inclusive.

    Parameters
    ----------
    f_min_hz, f_max_hz : float
        Band limits, Hz (0 < f_min < f_max).
    n_log : int
        Number of log-spaced base points.
    speed_mps, sleeper_spacing_m : float, optional
        If both are given, points are added around every multiple of v/l in the band.
    discontinuities_hz : tuple of float
        Frequencies where the input PSD jumps; each becomes a grid point followed by the
        next representable float, so the integral has no smeared jump.
    points_per_bay : int
        With ``speed_mps`` and ``sleeper_spacing_m``: points every v / (N l) Hz from
        :data:`WAVENUMBER_GRID_FROM_HZ` up (0: none).

    Returns
    -------
    ndarray, (n_freq,)
        Strictly increasing frequencies, Hz.

    Examples
    --------
    >>> from ridepsd import frequency_grid
    >>> grid = frequency_grid(0.5, 2000.0, 1200)
    >>> grid.size, float(grid[0]), float(grid[-1])
    (1801, 0.5, 2000.0)
    """
    if not (0.0 < f_min_hz < f_max_hz) or not np.isfinite(f_max_hz):
        raise ValueError(f"band ({f_min_hz!r}, {f_max_hz!r}) Hz: need 0 < f_min < f_max")
    if n_log < 2:
        raise ValueError(f"n_log = {n_log!r}: need at least 2 points")
    parts = [np.geomspace(f_min_hz, f_max_hz, n_log)]
    lo, hi = P2_BAND_HZ
    parts.append(np.arange(lo, hi + 0.5 * P2_BAND_STEP_HZ, P2_BAND_STEP_HZ))
    if speed_mps is not None and sleeper_spacing_m is not None:
        passing_hz = speed_mps / sleeper_spacing_m
        multiples = passing_hz * np.arange(1, int(f_max_hz / passing_hz) + 2)
        parts.append((multiples[:, None] * (1.0 + _PASSING_REL_OFFSETS)).ravel())
    if points_per_bay > 0 and speed_mps is not None and sleeper_spacing_m is not None:
        step_hz = speed_mps / (points_per_bay * sleeper_spacing_m)
        first = np.ceil(max(WAVENUMBER_GRID_FROM_HZ, f_min_hz) / step_hz)
        parts.append(step_hz * np.arange(first, np.floor(f_max_hz / step_hz) + 1))
    grid = np.unique(np.concatenate(parts))
    # pieces that meet (an offset point of one passing multiple on another multiple, a
    # wavenumber point on a multiple) differ by rounding only: keep one, not a second
    # solver frequency 1e-13 Hz away
    grid = grid[np.diff(grid, prepend=-np.inf) > _SAME_POINT_REL * grid]
    jumps = [np.array([f, np.nextafter(f, np.inf)]) for f in discontinuities_hz]
    grid = np.unique(np.concatenate([grid, *jumps]))
    return grid[(grid >= f_min_hz) & (grid <= f_max_hz)]


def integrate_psd(psd_per_hz: np.ndarray, frequencies_hz: np.ndarray) -> np.ndarray:
    """Variance = trapezoidal integral of a one-sided per-Hz PSD over the last axis."""
    return np.trapezoid(psd_per_hz, frequencies_hz, axis=-1)


def spectrum_grid(speed_mps: float, sleeper_spacing_m: float, spectrum) -> np.ndarray:
    """The default 0.5-2000 Hz grid for a speed and a spectrum (with its discontinuities)."""
    return frequency_grid(
        speed_mps=speed_mps,
        sleeper_spacing_m=sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed_mps),
    )


def band_weights(frequencies_hz: np.ndarray, lo_hz: float, hi_hz: float) -> np.ndarray:
    """Weights w (n,) with ``w @ y`` = the integral over [lo, hi] of the piecewise-linear
    y(f) through the grid points: the trapezoid rule, with band ends cut exactly between
    grid points (signed: lo > hi gives minus the integral over [hi, lo]). Unchecked, for
    hot paths; see :func:`trapezoid_weights`."""
    f0, f1 = frequencies_hz[:-1], frequencies_hz[1:]
    h = f1 - f0
    x0 = np.clip(lo_hz, f0, f1)
    x1 = np.clip(hi_hz, f0, f1)
    t0, t1 = (x0 - f0) / h, (x1 - f0) / h
    right = h * 0.5 * (t1**2 - t0**2)
    left = h * (t1 - t0) - right
    weights = np.zeros_like(frequencies_hz)
    weights[:-1] += left
    weights[1:] += right
    return weights


def trapezoid_weights(
    frequencies_hz: np.ndarray, band_hz: tuple[float, float] = (0.0, np.inf)
) -> np.ndarray:
    """:func:`band_weights` over ``band_hz`` after checking the input: raises ValueError
    for a grid that is not an increasing 1-D array of >= 2 points, or a band that does
    not overlap it."""
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0):
        raise ValueError("frequencies_hz must be an increasing 1-D array of >= 2 points")
    lo, hi = band_hz
    if not (lo < hi and lo < f[-1] and hi > f[0]):
        raise ValueError(
            f"the band {tuple(band_hz)} Hz does not overlap the grid {f[0]:g}-{f[-1]:g} Hz"
        )
    return band_weights(f, lo, hi)


def lagrange_weights(speeds: np.ndarray, speed: float) -> list[tuple[int, float]]:
    """Cubic Lagrange weights ``[(index, weight), ...]`` over the 4 grid speeds of the
    increasing ``speeds`` around ``speed`` (fewer near the ends of the grid; a single
    weight 1 at a grid speed): how responses between grid speeds are blended.

    Examples
    --------
    >>> lagrange_weights(np.array([10.0, 20.0, 30.0, 40.0]), 20.0)
    [(1, 1.0)]
    >>> [(i, round(w, 4)) for i, w in lagrange_weights(np.array([10.0, 20.0, 30.0, 40.0]), 25.0)]
    [(0, -0.0625), (1, 0.5625), (2, 0.5625), (3, -0.0625)]
    """
    hit = np.flatnonzero(np.abs(speeds - speed) <= 1e-12 * abs(speed))  # isclose, cheaper
    if hit.size:
        return [(int(hit[0]), 1.0)]
    upper = int(np.searchsorted(speeds, speed))
    indices = [i for i in range(upper - 2, upper + 2) if 0 <= i < speeds.size]
    weights = []
    for i in indices:
        others = [speeds[j] for j in indices if j != i]
        weights.append((i, float(np.prod([(speed - o) / (speeds[i] - o) for o in others]))))
    return weights


def interpolate_rows(log_x: np.ndarray, rows: np.ndarray, log_at: np.ndarray) -> np.ndarray:
    """Linear interpolation of every row of ``rows`` (n_rows, n) given at the increasing
    ``log_x`` (n,) (log frequencies) at ``log_at`` (m,), clamped to the ends: (n_rows, m)."""
    # the fractional position among the points (clamped at the ends): np.interp's merge
    # of two sorted arrays instead of a binary search per point
    position = np.interp(log_at, log_x, np.arange(log_x.size, dtype=float))
    index = np.minimum(position.astype(np.intp), log_x.size - 2)
    t = position - index
    below, above = rows.take(index, axis=1), rows.take(index + 1, axis=1)
    return below + (above - below) * t
