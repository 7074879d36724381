"""The fixed-vehicle model (the paper's section 6.2 comparator).

The vehicle stands still relative to the track, wheel 1 above a sleeper and wheels 2-4
at their true offsets; the irregularity moves backwards at speed v, so wheel i sees
r(t - t_i) (eqs. 11-13). The model is time invariant and solved per frequency. With the
pseudo-excitation (eq. 14) of unit amplitude, the contact forces P (positive in
compression; up on the wheel, down on the rail) satisfy

    (I / k_h + alpha(w) + H_w(w)) P = E(w),   E_i = exp(-i w t_i)      (eq. 30)

where H_w is the wheel receptance of the vehicle (eq. 26) and alpha the rail receptance
of the Floquet-reduced track between the wheel positions (eqs. 21, 31-32: only wheels
within ~10 bays of each other interact). All outputs are linear in P. Transfer
functions are per unit irregularity amplitude (m of input), so a PSD is
``|H|² S_r`` for any one-sided per-Hz input spectrum S_r.
"""

from __future__ import annotations

import numpy as np

from ridepsd.grids import integrate_psd, spectrum_grid
from ridepsd.model.channels import CHANNELS, PREDICTED_CHANNELS
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import TrackSpectrum
from ridepsd.model.track import (
    BALLAST_DOF,
    PAPER_RING_CELLS,
    SLEEPER_DOF,
    floquet_track,
    hermite_shape_functions,
)
from ridepsd.model.vehicle import WHEEL_DOFS, vehicle_channel_weights, vehicle_matrices
from ridepsd.results import ChannelSpectrum, SpectralResult

__all__ = ["fixed_transfer_functions", "predict_fixed", "wheel_input_transfer"]


def fixed_transfer_functions(
    params: ModelParameters, speed_mps: float, frequencies_hz: np.ndarray, m: int = PAPER_RING_CELLS
) -> dict[str, np.ndarray]:
    """Complex transfer functions of every channel per unit irregularity amplitude.

    Parameters
    ----------
    params : ModelParameters
    speed_mps : float
        Speed, m/s (> 0); sets the time lags of eq. 13.
    frequencies_hz : ndarray, (n_freq,)
        Frequencies, Hz (> 0).
    m : int
        Number of propagation constants of the Floquet-reduced track.

    Returns
    -------
    dict of str -> ndarray (n_freq,) complex
        Channel name -> response per metre of irregularity amplitude (m/s² per m,
        N per m, ...).
    """
    if not speed_mps > 0.0:
        raise ValueError(f"speed_mps = {speed_mps!r}: must be > 0 m/s")
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    w = 2.0 * np.pi * f
    wheels = wheel_positions(params)
    wheel_columns, cell_dofs, system = _contact_system(params, w, wheels, m)
    n_freq, spacing = f.size, params.track.sleeper_spacing_m
    lags = wheels.time_lags_s(speed_mps)
    excitation = np.exp(-1j * w[:, None] * lags[None, :])  # E of eq. 34, unit sqrt(S)
    force = np.linalg.solve(system, excitation[:, :, None])[:, :, 0]  # (nf, 4)

    vehicle_displacement = np.einsum("fdk,fk->fd", wheel_columns, force)
    vehicle_acc = -(w**2)[:, None] * vehicle_displacement

    # Track under wheel 1: the rail force on the track is -P (downwards).
    track_displacement = np.zeros((n_freq, 6), dtype=complex)
    for k in range(4):
        if wheels.coupled[0, k]:
            track_displacement -= cell_dofs(k, wheels.bay[0]) * force[:, k : k + 1]
    rail1 = track_displacement[:, :4] @ hermite_shape_functions(wheels.zeta[0], spacing)
    acc = -(w**2)
    out = {
        name: vehicle_acc @ vehicle_channel_weights(name, params.vehicle)
        for name, spec in CHANNELS.items()
        if spec.kind == "vehicle"
    }
    out |= {
        "rail1_acc": acc * rail1,
        "sleeper1_acc": acc * track_displacement[:, SLEEPER_DOF],
        "ballast1_acc": acc * track_displacement[:, BALLAST_DOF],
    }
    for k in range(4):
        out[f"wheel{k + 1}_force"] = force[:, k]
    return {name: out[name] for name in CHANNELS}


def _track_side(params: ModelParameters, w: np.ndarray, wheels, m: int):
    """The track's cell response ``cell_dofs(load_wheel, observed_bay) -> (nf, 6)`` and
    the rail receptance alpha between the wheels (nf, 4, 4) of eq. 30 at ``w`` (rad/s)."""
    track = floquet_track(params.track, m)
    modal_receptance = track.modal_receptance(w)  # (nf, m, 4, 4)
    spacing = params.track.sleeper_spacing_m

    def cell_dofs(load_wheel: int, observed_bay: int) -> np.ndarray:
        """Dofs (nf, 6) of ``observed_bay`` per unit upward rail force of a wheel."""
        modal = np.einsum(
            "fjkl,jl->fjk", modal_receptance, track.load_vector(wheels.zeta[load_wheel])
        )
        offset = int(observed_bay - wheels.bay[load_wheel])
        return np.einsum("jdk,fjk->fd", track.cell_operator(offset), modal)

    rail_receptance = np.zeros((w.size, 4, 4), dtype=complex)
    for i in range(4):
        shape_i = hermite_shape_functions(wheels.zeta[i], spacing)
        for k in range(4):
            if wheels.coupled[i, k]:
                rail_receptance[:, i, k] = cell_dofs(k, wheels.bay[i])[:, :4] @ shape_i
    return cell_dofs, rail_receptance


def _contact_system(params: ModelParameters, w: np.ndarray, wheels, m: int, rail=None):
    """The vehicle's wheel columns (nf, 10, 4) of its receptance, the track's
    ``cell_dofs`` (:func:`_track_side`; None when ``rail``, a precomputed alpha, is
    given) and the contact system I / k_h + alpha + H_w (nf, 4, 4) of eq. 30."""
    vehicle = vehicle_matrices(params.vehicle)
    vehicle_receptance = np.linalg.inv(vehicle.dynamic_stiffness(w))  # (nf, 10, 10)
    wheel_columns = vehicle_receptance[:, :, list(WHEEL_DOFS)]  # response per wheel force
    wheel_receptance = wheel_columns[:, list(WHEEL_DOFS), :]  # H_w, (nf, 4, 4)
    cell_dofs = None
    if rail is None:
        cell_dofs, rail = _track_side(params, w, wheels, m)
    system = np.eye(4) / params.contact_stiffness_n_per_m + rail + wheel_receptance
    return wheel_columns, cell_dofs, system


_RAIL_CACHE: dict = {}


def _rail_receptance(params: ModelParameters, w: np.ndarray, wheels, m: int) -> np.ndarray:
    """alpha (nf, 4, 4) of :func:`_track_side`, the last 8 (track, geometry, grid) kept:
    a vehicle-parameter study asks for the same track again and again."""
    key = (params.track, params.vehicle.wheel_offsets_m, m, w.tobytes())
    if key not in _RAIL_CACHE:
        if len(_RAIL_CACHE) >= 8:
            _RAIL_CACHE.pop(next(iter(_RAIL_CACHE)))
        _RAIL_CACHE[key] = _track_side(params, w, wheels, m)[1]
    return _RAIL_CACHE[key]


def wheel_input_transfer(
    params: ModelParameters,
    frequencies_hz: np.ndarray,
    channels: tuple[str, ...],
    m: int = PAPER_RING_CELLS,
) -> dict[str, np.ndarray]:
    """Vehicle channels per unit irregularity under each wheel, speed independent.

    The fixed-vehicle model's response of a vehicle channel is T_c(w) . E(w) with
    E_i = exp(-i w t_i) (eq. 30): T_c = -w² w_c^T H_cols (I / k_h + alpha + H_w)^-1
    does not depend on the speed, only E does. So a speed's |H_c|² is E^H (T_c^H T_c) E,
    with T_c smooth in frequency (resonances only; the wheelbase fringes are in E).

    Parameters
    ----------
    params : ModelParameters
    frequencies_hz : ndarray, (nf,)
        Positive frequencies, Hz.
    channels : tuple of str
        Vehicle acceleration channels (:func:`ridepsd.model.vehicle.vehicle_channel_weights`).
    m : int
        Propagation constants of the Floquet track.

    Returns
    -------
    dict of str -> ndarray (nf, 4) complex
        m/s² per m of irregularity under wheel i.

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd import monitor_parameters
    >>> params, f, v = monitor_parameters(), np.array([1.0, 8.0]), 30.0
    >>> t = wheel_input_transfer(params, f, ("body_acc",))["body_acc"]
    >>> lags = -np.asarray(wheel_positions(params).x_m) / v
    >>> e = np.exp(-2j * np.pi * f[:, None] * lags[None, :])
    >>> full = fixed_transfer_functions(params, v, f)["body_acc"]
    >>> bool(np.allclose(np.sum(t * e, axis=1), full, rtol=1e-12))
    True
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    w = 2.0 * np.pi * f
    wheels = wheel_positions(params)
    rail = _rail_receptance(params, w, wheels, m)
    wheel_columns, _, system = _contact_system(params, w, wheels, m, rail=rail)
    # per unit E_i: P = system^-1 e_i, so the wheel-force response is system^-1 itself
    inverse = np.linalg.inv(system)  # (nf, 4, 4): P per unit E
    displacement = wheel_columns @ inverse  # (nf, 10, 4)
    out = {}
    for name in channels:
        weights = vehicle_channel_weights(name, params.vehicle)
        out[name] = -(w**2)[:, None] * np.einsum("d,fdk->fk", weights, displacement)
    return out


def predict_fixed(
    params: ModelParameters,
    speed_mps: float,
    spectrum: TrackSpectrum,
    frequencies_hz: np.ndarray | None = None,
    *,
    m: int = PAPER_RING_CELLS,
    channels: list[str] | None = None,
) -> SpectralResult:
    """PSDs and standard deviations of the fixed-vehicle model (the paper's
    section 6.2 comparator: the vehicle stands, the irregularity moves under it).

    Parameters
    ----------
    params : ModelParameters
    speed_mps : float
        Speed of the irregularity under the vehicle, m/s.
    spectrum : TrackSpectrum
    frequencies_hz : ndarray, optional
        Frequency grid, Hz; default :func:`ridepsd.grids.frequency_grid` over
        0.5-2000 Hz with the spectrum's switch frequency. The stds integrate over it.
    m : int
        Propagation constants of the Floquet track (the paper's 20).
    channels : list of str, optional
        Default: every channel.

    Returns
    -------
    SpectralResult

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd import default_parameters, predict_fixed, spectrum_by_name
    >>> result = predict_fixed(default_parameters(), 100 / 3.6, spectrum_by_name("fra6"),
    ...                        np.geomspace(0.5, 20.0, 60))
    >>> f"{result.std('body_acc'):.3f} {result.channels['body_acc'].unit}"
    '0.112 m/s^2'
    """
    if frequencies_hz is None:
        frequencies_hz = spectrum_grid(speed_mps, params.track.sleeper_spacing_m, spectrum)
    frequencies_hz = np.asarray(frequencies_hz, dtype=float)
    transfer = fixed_transfer_functions(params, speed_mps, frequencies_hz, m=m)
    names = channels if channels is not None else list(PREDICTED_CHANNELS)
    input_psd = spectrum.temporal_psd_per_hz(frequencies_hz, speed_mps)
    spectra = {}
    for name in names:
        psd = np.abs(transfer[name]) ** 2 * input_psd
        spectra[name] = ChannelSpectrum(
            name=name,
            unit=CHANNELS[name].unit,
            psd_per_hz=psd,
            std=float(np.sqrt(integrate_psd(psd, frequencies_hz))),
        )
    return SpectralResult(
        model="fixed",
        speed_mps=float(speed_mps),
        spectrum=spectrum.name,
        frequencies_hz=frequencies_hz,
        input_psd_per_hz=input_psd,
        channels=spectra,
        settings={
            "m": m,
            "band_hz": [float(frequencies_hz[0]), float(frequencies_hz[-1])],
            "n_freq": int(frequencies_hz.size),
        },
    )
