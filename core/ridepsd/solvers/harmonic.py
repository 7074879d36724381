"""A second exact solver: harmonic balance over the sleeper-passing harmonics.

The coupled system is linear and T-periodic (T = l / v), and the pseudo-excitation is
harmonic, so every pseudo-response is u(t) exp(i w t) with u T-periodic (eqs. 49-52).
No time stepping is needed: only a truncation in harmonics.

**Unknowns.** The four contact forces (compression positive)

    f_i(t) = exp(i w t) sum_{n=-K..K} F_{i,n} exp(i n Omega t),   Omega = 2 pi / T.

**Vehicle.** Time invariant: wheel displacements z_w = H_w(w + n Omega) F_n harmonic by
harmonic (H_w the 4x4 wheel receptance of eq. 26).

**Track.** The Floquet ring of m cells of each bogie (the paper's track, eqs. 15-25),
loaded by the bogie's two wheels (one ring per bogie is the superposition of eqs. 31-32,
see :mod:`ridepsd.solvers.coupled`). A unit upward force at position p (in cells, in the
track-fixed frame) gives the reduced cell of propagation constant theta_j the interface
load g_j(p) = exp(-i theta_j floor p) [N1 + e^{-i theta_j} N3, N2 + e^{-i theta_j} N4](zeta),
and the rail deflection at p' is (1/m) sum_j conj(g_j(p'))^T R_j Y_j, where R_j(w) is the
2x2 interface receptance of the reduced cell (sleeper and ballast condensed; eq. 22-23).
g_j(p) exp(i theta_j p) is 1-periodic, so, unfolding (j, J) into the wavenumbers
kappa_q = 2 pi q / m (q = j + m J),

    g_j(p) = sum_J Q(kappa) exp(-i kappa p),
    Q(kappa) = int_0^1 exp(i kappa z) [N1 + e^{-i kappa} N3, N2 + e^{-i kappa} N4](z) dz

(computed with Gauss-Legendre). A load at p_k + t/T with harmonic n excites the
component kappa_q at the Doppler-shifted frequency w + n Omega - kappa_q / T; observed at
the moving point p_i + t/T it returns at harmonic n' = n + (q' - q) / m. With
r = n m - q the shifted frequency is w_r = w + r Omega / m and the propagation constant
index is j = (-r) mod m, so the moving-point receptance kernel is

    A_ik(n', n) = (1/m) sum_r O_i(n' m - r)^T R_{j(r)}(w_r) L_k(n m - r),
    L_k(q) = Q(kappa_q) exp(-i kappa_q p_k),   O_i(q) = conj(Q(kappa_q)) exp(i kappa_q p_i).

O and L are frequency independent (precomputed once per speed); per frequency only the
R_j(w_r) (one 4x4 solve per shifted frequency) and contractions remain. The sums over q
are truncated at |q| <= q_max (Q decays as kappa^-3 and R as the Doppler shift squared).

**Contact** (eq. 30), harmonic by harmonic, with the unit irregularity r_i = exp(i w (t - t_i)):

    [I / k_h + H_w(w + n Omega) delta_{n n'} + A(n', n)] F = E,
    E_{i,n} = exp(-i w t_i) delta_{n 0}.

**Outputs** at the sample instants t_q of the period: vehicle accelerations and contact
forces from their harmonics; the rail acceleration under wheel 1 (at the moving contact,
the material acceleration: R replaced by -w_r² R); the sleeper and ballast of wheel 1's
bay (node 0 for 0 <= t < T, the PEM convention) from the same sums with the sleeper and
ballast rows of the reduced cell's receptance, at frequencies w_r.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.model.channels import PREDICTED_CHANNELS, channel
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.params import ModelParameters
from ridepsd.model.track import (
    PAPER_RING_CELLS,
    cell_matrices,
    floquet_constraint,
    hermite_shape_functions,
)
from ridepsd.model.vehicle import WHEEL_DOFS, vehicle_channel_weights, vehicle_matrices
from ridepsd.results import UnitSpectrumResponse

__all__ = [
    "HarmonicModel",
    "harmonic_model",
    "harmonic_pseudo_responses",
    "harmonic_unit_spectrum_response",
    "moving_point_kernel",
    "shape_transform",
]

DEFAULT_HARMONICS = 4
_GAUSS_POINTS = 64
_BOGIES = ((0, 1), (2, 3))


def shape_transform(kappa: np.ndarray, length_m: float) -> np.ndarray:
    """Q(kappa) of the module docstring for wavenumbers per cell ``kappa``: (n, 2) complex."""
    nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
    z = 0.5 * (nodes + 1.0)
    w = 0.5 * weights
    shapes = hermite_shape_functions(z, length_m)  # (n_points, 4)
    kappa = np.asarray(kappa, dtype=float)[:, None]
    wave = np.exp(1j * kappa * z[None, :]) * w[None, :]  # (n, n_points)
    back = np.exp(-1j * kappa)  # e^{-i kappa} on the right-node shape functions
    rail_w = wave @ shapes[:, 0] + back[:, 0] * (wave @ shapes[:, 2])
    rail_theta = wave @ shapes[:, 1] + back[:, 0] * (wave @ shapes[:, 3])
    return np.stack([rail_w, rail_theta], axis=1)


@dataclass(frozen=True)
class HarmonicModel:
    """Frequency-independent data of the harmonic solver at one speed.

    Attributes
    ----------
    speed_mps, period_s : float
    harmonics : int
        K: harmonics -K..K of the sleeper-passing frequency.
    m : int
        Cells of each bogie's ring.
    r : ndarray of int, (n_r,)
        Doppler indices r (shifted frequency w + r Omega / m).
    theta_index : ndarray of int, (n_r,)
        j(r) = (-r) mod m.
    load : ndarray, (4, 2K+1, n_r, 2) complex
        L_k(n m - r) (zero where |q| > q_max).
    shape : ndarray, (n_q, 2) complex
        Q(kappa_q) for q = -q_max..q_max.
    reversed_maps : ndarray, (4 n_q, n_lags (4K+1)) complex
        The factored kernel (:func:`moving_point_kernel`): V[(q, a, b), (s, d)] =
        Q(kappa_q)_b W[q, a, s, d], rows in decreasing q (so that r = n m - q increases),
        W[q, a, s, d] = conj(Q(kappa_{q + d m}))_a exp(i kappa_q lag_s) / m (zero where
        |q + d m| > q_max).
    lags : ndarray, (n_lags,)
        The distinct p_i - p_k (cells) of wheels i, k on one bogie.
    lag_index : ndarray of int, (4, 4)
        Index into ``lags`` of p_i - p_k (-1 for wheels of different bogies).
    poles : ndarray, (n_r, 8) complex
        State-space poles of the reduced cell j(r).
    residues : ndarray, (n_r, 8, 4, 2) complex
        Their residues: R_j(w)[:, (w_a, theta_a)] = sum_p residues_p / (i w - pole_p).
    vehicle : VehicleMatrices
    vehicle_parameters : VehicleParameters
        (for the channels at a position on the car body)
    contact_stiffness_n_per_m : float
    wheel_lags_s : ndarray, (4,)
    positions : ndarray, (4,)
        p_i: wheel positions in cells (track-fixed frame, node 0 = wheel 1).
    """

    speed_mps: float
    period_s: float
    harmonics: int
    m: int
    r: np.ndarray
    theta_index: np.ndarray
    load: np.ndarray
    shape: np.ndarray
    reversed_maps: np.ndarray
    lags: np.ndarray
    lag_index: np.ndarray
    positions: np.ndarray
    poles: np.ndarray
    residues: np.ndarray
    vehicle: object
    vehicle_parameters: object
    contact_stiffness_n_per_m: float
    wheel_lags_s: np.ndarray


def harmonic_model(
    params: ModelParameters,
    speed_mps: float,
    m: int = PAPER_RING_CELLS,
    harmonics: int = DEFAULT_HARMONICS,
    q_max: int | None = None,
) -> HarmonicModel:
    """Precompute the harmonic solver at one speed (``q_max`` defaults to 4 m)."""
    if not speed_mps > 0.0 or not np.isfinite(speed_mps):
        raise ValueError(f"speed_mps = {speed_mps!r}: must be a finite speed > 0 m/s")
    if not isinstance(m, int | np.integer) or m < 2:
        raise ValueError(f"m = {m!r}: need an integer >= 2")
    if not isinstance(harmonics, int | np.integer) or harmonics < 0:
        raise ValueError(f"harmonics = {harmonics!r}: need an integer >= 0")
    q_max = 4 * m if q_max is None else int(q_max)
    spacing = params.track.sleeper_spacing_m
    wheels = wheel_positions(params)
    positions = wheels.x_m / spacing  # p_i in cells, track-fixed frame, node 0 = wheel 1
    n_values = np.arange(-harmonics, harmonics + 1)
    r = np.arange(-(harmonics * m + q_max), harmonics * m + q_max + 1)
    q = n_values[:, None] * m - r[None, :]  # (2K+1, n_r)
    inside = np.abs(q) <= q_max
    kappa = 2.0 * np.pi * q / m
    shape = shape_transform(kappa.ravel(), spacing).reshape(*q.shape, 2)
    shape = np.where(inside[..., None], shape, 0.0)
    phase = np.exp(1j * kappa[None] * positions[:, None, None])  # (4, 2K+1, n_r)
    load = shape[None] * np.conj(phase)[..., None]

    lags, lag_index = _bogie_lags(positions)
    q_all = np.arange(-q_max, q_max + 1)
    kappa_q = 2.0 * np.pi * q_all / m
    shape_q = shape_transform(kappa_q, spacing)  # (n_q, 2)
    # W[q, a, s, d]: Q(kappa_{q + d m}) is Q(kappa_q + 2 pi d); zero outside |q + d m| <= q_max
    d_values = np.arange(-2 * harmonics, 2 * harmonics + 1)
    q_shift = q_all[:, None] + d_values[None, :] * m  # (n_q, n_d)
    shifted = shape_transform(2.0 * np.pi * q_shift.ravel() / m, spacing).reshape(*q_shift.shape, 2)
    shifted = np.where((np.abs(q_shift) <= q_max)[..., None], shifted, 0.0)
    lag_phase = np.exp(1j * kappa_q[:, None] * lags[None, :])  # (n_q, n_lags)
    observe = np.conj(shifted).transpose(0, 2, 1)[:, :, None, :] * lag_phase[:, None, :, None] / m
    maps = shape_q[:, None, :, None, None] * observe[:, :, None]  # (n_q, a, b, s, d)
    reversed_maps = np.ascontiguousarray(maps[::-1].reshape(4 * q_all.size, -1))
    poles, residues = _cell_poles(params, m)
    vehicle = vehicle_matrices(params.vehicle)
    j = np.mod(-r, m)
    return HarmonicModel(
        speed_mps=float(speed_mps),
        period_s=spacing / speed_mps,
        harmonics=int(harmonics),
        m=int(m),
        r=r,
        theta_index=j,
        load=load,
        shape=shape_q,
        reversed_maps=reversed_maps,
        lags=lags,
        lag_index=lag_index,
        positions=positions,
        poles=poles[j],
        residues=residues[j],
        vehicle=vehicle,
        vehicle_parameters=params.vehicle,
        contact_stiffness_n_per_m=params.contact_stiffness_n_per_m,
        wheel_lags_s=wheels.time_lags_s(speed_mps),
    )


def _poles_residues(mass, damping, stiffness, load_columns):
    """Poles (2n,) and residues (2n, n, len(load_columns)) of (K - w² M + i w C)^-1.

    (K - w² M + i w C)^-1 = sum_p v_p u_p^T / (i w - lambda_p), from the eigenpairs of
    the first-order form; only the columns of ``load_columns`` are kept.
    """
    n = mass.shape[0]
    inverse_mass = np.linalg.inv(mass)
    state = np.block(
        [[np.zeros((n, n)), np.eye(n)], [-inverse_mass @ stiffness, -inverse_mass @ damping]]
    )
    lam, vectors = np.linalg.eig(state)
    inputs = np.linalg.solve(vectors, np.vstack([np.zeros((n, n)), inverse_mass]))
    return lam, vectors[:n, :].T[:, :, None] * inputs[:, None, load_columns]


def _cell_poles(params: ModelParameters, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Poles (m, 8) and residues (m, 8, 4, 2) of the reduced cells' receptances
    (eqs. 19, 24: M_j, C_j, K_j = T_j^H (M, C, K) T_j; loads on the rail interface)."""
    cell = cell_matrices(params.track)
    poles = np.empty((m, 8), dtype=complex)
    residues = np.empty((m, 8, 4, 2), dtype=complex)
    for j in range(m):
        t_j = floquet_constraint(np.exp(2j * np.pi * j / m))  # eq. 19
        reduced = (t_j.conj().T @ a @ t_j for a in (cell.mass, cell.damping, cell.stiffness))
        poles[j], residues[j] = _poles_residues(*reduced, [0, 1])
    return poles, residues


def _cell_receptance(model: HarmonicModel, w_shifted: np.ndarray) -> np.ndarray:
    """Receptance of the reduced cells j(r) at w_r: (nf, n_r, 4, 2) (from poles/residues).

    Columns: unit loads on the rail interface (w_a, theta_a); rows: w_a, theta_a,
    sleeper, ballast (sleeper and ballast respond; they carry no load).
    """
    factors = 1.0 / (1j * w_shifted[:, :, None] - model.poles[None])  # (nf, n_r, 8)
    flat = model.residues.reshape(model.r.size, 8, 8)
    return (
        np.matmul(factors.transpose(1, 0, 2), flat)
        .transpose(1, 0, 2)
        .reshape((*w_shifted.shape, 4, 2))
    )


def harmonic_pseudo_responses(
    model: HarmonicModel,
    frequencies_hz: np.ndarray,
    channels: tuple[str, ...] = PREDICTED_CHANNELS,
    n_samples: int = 16,
    chunk: int = 256,
) -> np.ndarray:
    """Pseudo-responses at t_q = q T / n_samples, q = 0..n_samples: (K + 1, n_channels, nf).

    Same layout as :func:`ridepsd.solvers.pem.pseudo_responses`.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    out = np.empty((n_samples + 1, len(channels), f.size), dtype=complex)
    for start in range(0, f.size, chunk):
        part = slice(start, start + chunk)
        out[:, :, part] = _responses(model, 2.0 * np.pi * f[part], channels, n_samples)
    return out


def harmonic_unit_spectrum_response(
    model: HarmonicModel,
    frequencies_hz: np.ndarray,
    channels: tuple[str, ...] = PREDICTED_CHANNELS,
    n_samples: int = 16,
) -> UnitSpectrumResponse:
    """Unit-spectrum responses (same object as the period-matrix solver's)."""
    y = harmonic_pseudo_responses(model, frequencies_hz, channels, n_samples)
    return UnitSpectrumResponse(
        speed_mps=model.speed_mps,
        frequencies_hz=np.asarray(frequencies_hz, dtype=float),
        channels=tuple(channels),
        sample_times_s=np.arange(n_samples + 1) * model.period_s / n_samples,
        gain=np.abs(y) ** 2,
    )


def _shifted_frequencies(model: HarmonicModel, w: np.ndarray):
    """w + n Omega (nf, 2K+1) and the Doppler-shifted w_r = w + r Omega / m (nf, n_r)."""
    big_omega = 2.0 * np.pi / model.period_s
    harmonics = np.arange(-model.harmonics, model.harmonics + 1)
    return (
        w[:, None] + harmonics[None, :] * big_omega,
        w[:, None] + model.r[None, :] * big_omega / model.m,
    )


def moving_point_kernel(model: HarmonicModel, angular_frequency_rad_s: np.ndarray):
    """A_ik(n', n): rail deflection at wheel i, harmonic n', per unit upward force of
    wheel k at harmonic n (m/N), for each frequency: (nf, 4, 2K+1, 4, 2K+1).

    Wheels of different bogies do not interact (eqs. 31-32: separate rings).

    Computed in factored form. With q = n m - r the load wavenumber, the observation
    wavenumber is q + d m (d = n' - n), kappa_{q + d m} = kappa_q + 2 pi d, and so

        A_ik(n', n) = exp(i 2 pi d p_i) sum_{q, a} W[q, a, s_ik, d] Y_n(q)_a,
        Y_n(q) = R_{j(r)}(w_r) Q(kappa_q),   s_ik = p_i - p_k,

    with W frequency independent (:attr:`HarmonicModel.reversed_maps`, R and Q folded
    into one product). Per frequency and harmonic n, the run r = n m - q is contiguous,
    so the whole kernel is 2K+1 products of (nf, 4 n_q) by (4 n_q, n_lags (4K+1)): the
    wheels enter only through the lag s between them (3 lags for the 4 wheel pairs of a
    bogie, the same on both bogies), about half the arithmetic of contracting every
    (wheel, harmonic) pair of each bogie over all 4 n_r receptance entries.
    """
    w = np.asarray(angular_frequency_rad_s, dtype=float)
    _, w_shifted = _shifted_frequencies(model, w)
    rail = _cell_receptance(model, w_shifted)[:, :, :2, :]
    return _kernel(model, rail, w_shifted)[0]


def _bogie_lags(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct lags p_i - p_k (cells) between wheels of one bogie and their index (4, 4)
    (-1 for wheels of different bogies)."""
    lags: list[float] = []
    index = np.full((4, 4), -1)
    for bogie in _BOGIES:
        for i in bogie:
            for k in bogie:
                lag = positions[i] - positions[k]
                same = [s for s, known in enumerate(lags) if abs(known - lag) <= 1e-9]
                if not same:
                    lags.append(lag)
                index[i, k] = same[0] if same else len(lags) - 1
    return np.array(lags), index


def _kernel(model: HarmonicModel, rail: np.ndarray, w_shifted: np.ndarray):
    """The kernel A (nf, 4, 2K+1, 4, 2K+1) and the rail-acceleration kernel of wheel 1
    (nf, 2K+1, 4, 2K+1) (R replaced by -w_r² R) from the rail receptances
    ``rail`` (nf, n_r, 2, 2) at the Doppler-shifted frequencies ``w_shifted`` (nf, n_r)."""
    nf, big_k, m = rail.shape[0], model.harmonics, model.m
    n_h, n_q = 2 * big_k + 1, model.shape.shape[0]
    q_max = (n_q - 1) // 2
    # the receptances and their -w_r² multiples: rows (kernel, acceleration) x frequency
    both = np.concatenate([rail, rail * (-(w_shifted**2))[:, :, None, None]]).reshape(
        2 * nf, model.r.size, 4
    )
    g = np.empty((2 * nf, n_h, model.reversed_maps.shape[1]), dtype=complex)
    for h, n in enumerate(range(-big_k, big_k + 1)):
        # r = n m - q for q = q_max..-q_max: a contiguous run of r (a view, no copy)
        first = n * m - q_max - model.r[0]
        g[:, h] = both[:, first : first + n_q].reshape(2 * nf, 4 * n_q) @ model.reversed_maps
    g = g.reshape(2, nf, n_h, model.lags.size, 4 * big_k + 1)
    # G[f, n, s, d] -> [f, n', n] with d = n' - n
    n_index = np.arange(n_h)
    d_index = n_index[:, None] - n_index[None, :] + 2 * big_k  # (n', n)
    d_values = np.arange(-2 * big_k, 2 * big_k + 1)
    wheel_phase = np.exp(2j * np.pi * np.outer(model.positions, d_values))[:, d_index]
    kernel = np.zeros((nf, 4, n_h, 4, n_h), dtype=complex)
    rail_acc = np.zeros((nf, n_h, 4, n_h), dtype=complex)
    for bogie in _BOGIES:
        for i in bogie:
            for k in bogie:
                block = wheel_phase[i] * g[:, :, n_index[None, :], model.lag_index[i, k], d_index]
                kernel[:, i, :, k, :] = block[0]
                if i == 0:
                    rail_acc[:, :, k, :] = block[1]
    return kernel, rail_acc


def _responses(model, w, channels, n_samples):
    k_h = model.contact_stiffness_n_per_m
    n_h = 2 * model.harmonics + 1
    nf = w.size
    w_harmonic, w_shifted = _shifted_frequencies(model, w)
    cell = _cell_receptance(model, w_shifted)  # (nf, n_r, 4, 2)
    rail = cell[:, :, :2, :]  # (nf, n_r, 2, 2)
    # and the rail under wheel 1, material acceleration: R replaced by -w_r² R
    kernel, rail_acc_kernel = _kernel(model, rail, w_shifted)

    # vehicle response to the wheel forces at w + n Omega (eq. 26); a direct solve (a
    # partial-fraction sum would lose the body's tiny high-frequency response)
    unit = np.zeros((10, 4))
    unit[list(WHEEL_DOFS), range(4)] = 1.0
    dynamic = model.vehicle.dynamic_stiffness(w_harmonic.ravel())
    wheel_cols = np.linalg.solve(dynamic, np.broadcast_to(unit, (dynamic.shape[0], 10, 4)))
    wheel_cols = wheel_cols.reshape(nf, n_h, 10, 4)
    wheel = wheel_cols[:, :, list(WHEEL_DOFS), :]  # H_w, (nf, n_h, 4, 4)

    size = 4 * n_h
    system = kernel.reshape(nf, size, size).copy()
    system += np.eye(size) / k_h
    for h in range(n_h):
        index = np.arange(4) * n_h + h
        system[np.ix_(range(nf), index, index)] += wheel[:, h]
    rhs = np.zeros((nf, 4, n_h), dtype=complex)
    rhs[:, :, model.harmonics] = np.exp(-1j * np.outer(w, model.wheel_lags_s))
    forces = np.linalg.solve(system, rhs.reshape(nf, size)[..., None])[..., 0]
    forces = forces.reshape(nf, 4, n_h)  # F_{i,n}

    times = np.arange(n_samples + 1) * model.period_s / n_samples  # 0..T, as in pem
    harmonic_phase = np.exp(1j * w_harmonic[:, None, :] * times[None, :, None])  # (nf, K, n_h)
    # exp(i w_r t) = exp(i w t) exp(i r Omega t / m): the second factor is frequency free
    carrier = np.exp(1j * np.outer(w, times))  # (nf, K)
    doppler = np.exp(2j * np.pi * np.outer(model.r, times) / (model.m * model.period_s))

    vehicle_acc = -(w_harmonic**2)[:, :, None] * np.einsum("fhdk,fkh->fhd", wheel_cols, forces)
    rail_acc = -np.einsum("fnkm,fkm->fn", rail_acc_kernel, forces)  # downward force on rail
    # sleeper and ballast of node 0 from the wheels of bogie 1: loads per wavenumber
    first = list(_BOGIES[0])
    n_r = model.r.size
    load = model.load[first].reshape(2 * n_h, n_r * 2)
    loaded = (forces[:, first, :].reshape(nf, 2 * n_h) @ load).reshape(nf, n_r, 2)
    inner = cell[:, :, 2:, :]  # sleeper and ballast rows, (nf, n_r, 2, 2)
    local = -(inner[..., 0] * loaded[:, :, None, 0] + inner[..., 1] * loaded[:, :, None, 1])
    local_acc = -(w_shifted**2)[:, :, None] * local / model.m  # (nf, n_r, 2)

    out = np.empty((n_samples + 1, len(channels), nf), dtype=complex)
    for row, name in enumerate(channels):
        spec = channel(name)
        if spec.kind == "vehicle":
            weights = vehicle_channel_weights(name, model.vehicle_parameters)
            values = np.einsum("fh,fkh->fk", vehicle_acc @ weights, harmonic_phase)
        elif spec.kind == "contact_force":
            values = np.einsum("fh,fkh->fk", forces[:, spec.wheel, :], harmonic_phase)
        elif spec.kind == "rail":
            values = np.einsum("fh,fkh->fk", rail_acc, harmonic_phase)
        else:
            c = 0 if spec.kind == "sleeper" else 1
            values = carrier * (local_acc[:, :, c] @ doppler)
        out[:, row, :] = values.T
    return out
