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

from ridepsd.model.channels import CHANNELS, channel
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.params import ModelParameters
from ridepsd.model.track import (
    PAPER_RING_CELLS,
    cell_matrices,
    floquet_constraint,
    hermite_shape_functions,
)
from ridepsd.model.vehicle import (
    ACCELERATION_CHANNEL_DOFS,
    WHEEL_DOFS,
    vehicle_matrices,
)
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
    kernel_maps : ndarray, (2, (2 (2K+1))², 4 n_r) complex
        Per bogie: A(i n', k n) = kernel_maps @ R, R the rail receptances R_ab(r)
        flattened over (r, a, b) (frequency independent).
    rail_maps : ndarray, (2 (2K+1)², 4 n_r) complex
        The same for the rail under wheel 1 from the wheels of bogie 1.
    poles : ndarray, (n_r, 8) complex
        State-space poles of the reduced cell j(r).
    residues : ndarray, (n_r, 8, 4, 2) complex
        Their residues: R_j(w)[:, (w_a, theta_a)] = sum_p residues_p / (i w - pole_p).
    vehicle : VehicleMatrices
    contact_stiffness_n_per_m : float
    wheel_lags_s : ndarray, (4,)
    """

    speed_mps: float
    period_s: float
    harmonics: int
    m: int
    r: np.ndarray
    theta_index: np.ndarray
    load: np.ndarray
    kernel_maps: np.ndarray
    rail_maps: np.ndarray
    poles: np.ndarray
    residues: np.ndarray
    vehicle: object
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
    observe = np.conj(shape)[None] * phase[..., None]

    n_h = n_values.size
    kernel_maps = np.empty((len(_BOGIES), (2 * n_h) ** 2, 4 * r.size), dtype=complex)
    for index, bogie in enumerate(_BOGIES):
        b = list(bogie)
        # G[(i n'), (k n), r, a, b] = O_i(n' m - r)_a L_k(n m - r)_b / m
        g = np.einsum("iNra,knrb->iNknrab", observe[b], load[b]) / m
        kernel_maps[index] = g.reshape((2 * n_h) ** 2, 4 * r.size)
    rail = np.einsum("Nra,knrb->Nknrab", observe[0], load[list(_BOGIES[0])]) / m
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
        kernel_maps=kernel_maps,
        rail_maps=rail.reshape(2 * n_h * n_h, 4 * r.size),
        poles=poles[j],
        residues=residues[j],
        vehicle=vehicle,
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
    channels: tuple[str, ...] = tuple(CHANNELS),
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
    channels: tuple[str, ...] = tuple(CHANNELS),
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
    """
    w = np.asarray(angular_frequency_rad_s, dtype=float)
    _, w_shifted = _shifted_frequencies(model, w)
    rail = _cell_receptance(model, w_shifted)[:, :, :2, :]
    return _kernel(model, rail)


def _kernel(model: HarmonicModel, rail: np.ndarray) -> np.ndarray:
    nf, n_h = rail.shape[0], 2 * model.harmonics + 1
    rail_flat = rail.reshape(nf, -1).T  # (4 n_r, nf): R_ab(r) per frequency
    kernel = np.zeros((nf, 4, n_h, 4, n_h), dtype=complex)
    for index, bogie in enumerate(_BOGIES):
        block = (model.kernel_maps[index] @ rail_flat).T.reshape(nf, 2, n_h, 2, n_h)
        kernel[np.ix_(range(nf), list(bogie), range(n_h), list(bogie), range(n_h))] = block
    return kernel


def _responses(model, w, channels, n_samples):
    k_h = model.contact_stiffness_n_per_m
    n_h = 2 * model.harmonics + 1
    nf = w.size
    w_harmonic, w_shifted = _shifted_frequencies(model, w)
    cell = _cell_receptance(model, w_shifted)  # (nf, n_r, 4, 2)
    rail = cell[:, :, :2, :]  # (nf, n_r, 2, 2)
    kernel = _kernel(model, rail)
    # rail under wheel 1, material acceleration: R replaced by -w_r² R
    rail_acc_flat = (rail * (-(w_shifted**2))[:, :, None, None]).reshape(nf, -1).T
    rail_acc_kernel = np.zeros((nf, n_h, 4, n_h), dtype=complex)
    rail_acc_kernel[:, :, list(_BOGIES[0]), :] = (model.rail_maps @ rail_acc_flat).T.reshape(
        nf, n_h, 2, n_h
    )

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
            values = np.einsum(
                "fh,fkh->fk", vehicle_acc[:, :, ACCELERATION_CHANNEL_DOFS[name]], harmonic_phase
            )
        elif spec.kind == "contact_force":
            values = np.einsum("fh,fkh->fk", forces[:, spec.wheel, :], harmonic_phase)
        elif spec.kind == "rail":
            values = np.einsum("fh,fkh->fk", rail_acc, harmonic_phase)
        else:
            c = 0 if spec.kind == "sleeper" else 1
            values = carrier * (local_acc[:, :, c] @ doppler)
        out[:, row, :] = values.T
    return out
