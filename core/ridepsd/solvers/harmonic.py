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
forces from their harmonics; the track under bogie 1 from the loads its wheels put on
each reduced cell, sum_{k,n} L_k(n m - r) F_{k,n}: the rail acceleration under wheel 1
(at the moving contact, the material acceleration: R replaced by -w_r² R, observed with
O_1), the sleeper and ballast of wheel 1's bay (node 0 for 0 <= t < T, the PEM
convention) with the sleeper and ballast rows of the reduced cell's receptance, at
frequencies w_r.

**Track maps.** Everything the track contributes is linear in the receptances along the
Doppler comb of one absolute frequency W = w + n Omega (r = n m - q, w_r = W - q Omega
/ m): per W, the kernel factors G[s, d] (:func:`moving_point_kernel`), the same with
w_r² (the rail acceleration under wheel 1 per force of a bogie-1 wheel) and the sleeper
and ballast accelerations of wheel 1's bay at the sample times per force of a bogie-1
wheel. These maps mu(W) are a function of W alone; a frequency w needs mu(w + n Omega),
n = -K..K.

**Track side on a grid.** mu(W) is analytic with poles i lambda_j,p + r Omega / m, no
closer to the real axis than the least damped cell pole's decay rate sigma (17 rad/s
for the monitor's track, the ballast modes near 64 Hz; every other family decays at
118 rad/s or more), so it is interpolated: the maps are computed on the nodes W = k h,
h = Omega / N_h at most sigma / 2, N_h a multiple of 24 (the predictor's wavenumber
points, spaced Omega / 24, then fall on nodes and need no interpolation), and every
w + n Omega takes the Lagrange interpolant through the 8 nodes around it. For one pole
1 / (W - z) the relative error is |omega(W) / omega(z)|, omega the node polynomial:
at most 1e-2 of that pole's peak with z sigma above W (far less for every other pole);
measured, 2.5e-3 of a channel's largest pseudo-response at worst and 1e-5 on the
predictor's stds (docs/performance.md). N_h being whole, node k + n N_h is node k a
whole passing period higher: the nodes of one residue class k mod N_h share one run of
pole factors along their Doppler comb, computed once and summed block by block. The
node products are formed in single precision (6e-8, far below the interpolation error).

**Vehicle side.** The vehicle's receptance (eq. 26) is a function of W too, with poles
no higher than its bogie modes (|lambda| = 55 rad/s for the monitor's vehicle) and its
rigid-body poles at 0: where |W| is at least 4 times its largest pole (and 12 node
spacings), it is interpolated from the same nodes (solved there, the interpolation
error of a pole that far away is below 1e-8); below, it is solved at each W. The contact
solve stays per frequency. A track without damping in its cells (the paper's undamped
rail: poles on the axis) is computed frequency by frequency, as is
:func:`moving_point_kernel`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse
from threadpoolctl import threadpool_limits

from ridepsd.grids import WAVENUMBER_POINTS_PER_BAY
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
# Track side on a grid (module docstring): Lagrange interpolation through this many
# equally spaced nodes, spaced at most the least damped track pole's decay rate / 2
INTERPOLATION_NODES = 8
_SPACING_PER_DECAY = 2.0
# a frequency within this fraction of a node spacing of a node is taken on the node
_ON_NODE = 1e-6
# the vehicle's columns are interpolated from the nodes above this many times its
# largest pole (module docstring)
_VEHICLE_SMOOTH = 4.0
# vehicle solves per batch (a batch's matrices stay in cache)
_VEHICLE_CHUNK = 1024
# the node products in single precision: 6e-8 relative, below the interpolation's 1e-6
_NODE_DTYPE = np.complex64
# more nodes per passing period than this: every frequency's maps computed exactly
_MAX_NODES_PER_TURN = 1536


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
    q_max : int
        Wavenumbers kappa_q, |q| <= q_max, kept in every sum over q.
    shape_blocks : ndarray, (blocks, m, 2) complex
        Q(kappa_q) in the order of a row's Doppler run: entry (beta, i) is
        q = q_max - beta m - i (zero beyond -q_max).
    kernel_rows : ndarray, (2 blocks m, n_lags (4K+1)) complex
        W[q, a, s, d] = conj(Q(kappa_{q + d m}))_a exp(i kappa_q lag_s) / m (zero where
        |q + d m| > q_max), rows (a, beta, i) in the run's block order (q = q_max - beta
        m - i): the kernel factors are G[s, d] = sum_{q, a} (R Q)_a W[q, a, s, d]
        (:func:`moving_point_kernel`), all blocks in one product.
    acc_rows : ndarray, (2 blocks m, 2 (4K+1)) complex
        The columns of ``kernel_rows`` of the lags from wheel 1 to the wheels of bogie 1
        (the rail acceleration under wheel 1).
    lags : ndarray, (n_lags,)
        The distinct p_i - p_k (cells) of wheels i, k on one bogie.
    lag_index : ndarray of int, (4, 4)
        Index into ``lags`` of p_i - p_k (-1 for wheels of different bogies).
    positions : ndarray, (4,)
        p_i: wheel positions in cells (track-fixed frame, node 0 = wheel 1).
    poles : ndarray, (m, 8) complex
        State-space poles of the reduced cell of each propagation constant j.
    folded_residues : ndarray, (blocks, m, 8, 4) complex
        Their residues times Q for the run's entries: R_j(w) Q(kappa_q) =
        sum_p folded_residues[beta, i, p] / (i w - poles[j, p]) for q = q_max - beta m - i,
        j = (q_max - i) mod m; rows w_a, theta_a, sleeper, ballast (the reduced cell's
        response to the load Q on the rail interface).
    node_spacing_rad_s : float
        Largest spacing of the track-map nodes: the least damped cell pole's decay rate
        / 2 (module docstring, "Track side on a grid").
    vehicle_pole_rad_s : float
        The magnitude of the vehicle's largest pole (eq. 26 without the track).
    vehicle : VehicleMatrices
    vehicle_parameters : VehicleParameters
        (for the channels at a position on the car body)
    contact_stiffness_n_per_m : float
    wheel_lags_s : ndarray, (4,)
    """

    speed_mps: float
    period_s: float
    harmonics: int
    m: int
    q_max: int
    shape_blocks: np.ndarray
    kernel_rows: np.ndarray
    acc_rows: np.ndarray
    lags: np.ndarray
    lag_index: np.ndarray
    positions: np.ndarray
    poles: np.ndarray
    folded_residues: np.ndarray
    node_spacing_rad_s: float
    vehicle_pole_rad_s: float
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
    wheels = wheel_positions(params)
    return HarmonicModel(
        speed_mps=float(speed_mps),
        period_s=params.track.sleeper_spacing_m / speed_mps,
        **_speed_free(params, int(m), int(harmonics), q_max),
        wheel_lags_s=wheels.time_lags_s(speed_mps),
    )


@functools.lru_cache(maxsize=4)
def _speed_free(params: ModelParameters, m: int, harmonics: int, q_max: int) -> dict:
    """The fields of :class:`HarmonicModel` that do not depend on the speed (computed
    once per parameter set; the arrays are read-only)."""
    spacing = params.track.sleeper_spacing_m
    wheels = wheel_positions(params)
    positions = wheels.x_m / spacing  # p_i in cells, track-fixed frame, node 0 = wheel 1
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
    # the run's order (decreasing q), padded with zeros to whole blocks of m
    blocks = -(-q_all.size // m)
    pad = blocks * m - q_all.size
    observe = np.concatenate([observe[::-1], np.zeros((pad, *observe.shape[1:]))])
    shape_blocks = np.concatenate([shape_q[::-1], np.zeros((pad, 2))]).reshape(blocks, m, 2)
    kernel_maps = observe.reshape(blocks, 2 * m, lags.size * d_values.size)
    acc_lags = [lag_index[0, k] for k in _BOGIES[0]]
    acc_maps = observe[:, :, acc_lags, :].reshape(blocks, 2 * m, -1)
    poles, residues = _cell_poles(params, m)  # (m, 8), (m, 8, 4, 2)
    # sum_b residues[j, p, row, b] Q_b of the run's entries (j = (q_max - i) mod m)
    j = np.mod(q_max - np.arange(m), m)
    folded_residues = np.ascontiguousarray(np.einsum("ipab,kib->kipa", residues[j], shape_blocks))
    vehicle = vehicle_matrices(params.vehicle)
    vehicle_poles, _ = _poles_residues(vehicle.mass, vehicle.damping, vehicle.stiffness, [0])
    fields = dict(
        harmonics=harmonics,
        m=m,
        q_max=q_max,
        shape_blocks=shape_blocks,
        kernel_rows=_part_major(kernel_maps, blocks, m),
        acc_rows=_part_major(acc_maps, blocks, m),
        lags=lags,
        lag_index=lag_index,
        positions=positions,
        poles=poles,
        folded_residues=folded_residues,
        node_spacing_rad_s=float(np.min(-poles.real)) / _SPACING_PER_DECAY,
        vehicle_pole_rad_s=float(np.max(np.abs(vehicle_poles))),
        vehicle=vehicle,
        vehicle_parameters=params.vehicle,
        contact_stiffness_n_per_m=params.contact_stiffness_n_per_m,
    )
    for value in fields.values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return fields


def _part_major(maps: np.ndarray, blocks: int, m: int) -> np.ndarray:
    """Maps (blocks, 2 m, n) with rows (beta, i, a) -> (2 blocks m, n), rows (a, beta, i)."""
    return np.ascontiguousarray(
        maps.reshape(blocks, m, 2, -1).transpose(2, 0, 1, 3).reshape(2 * blocks * m, -1)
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


def harmonic_pseudo_responses(
    model: HarmonicModel,
    frequencies_hz: np.ndarray,
    channels: tuple[str, ...] = PREDICTED_CHANNELS,
    n_samples: int = 16,
    chunk: int = 256,
    *,
    interpolate: bool = True,
) -> np.ndarray:
    """Pseudo-responses at t_q = q T / n_samples, q = 0..n_samples: (K + 1, n_channels, nf).

    Same layout as :func:`ridepsd.solvers.pem.pseudo_responses`. With ``interpolate``
    (the default) the track maps come from the node grid of the module docstring ("Track
    side on a grid"); without, every frequency's own maps are computed (exact, slower).
    A frequency's responses do not depend on the other frequencies of the call.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    # one BLAS thread: a threaded product sums in another order, and the responses must
    # be the same bits in every process (the cache, the committed bags, a replay)
    with threadpool_limits(limits=1, user_api="blas"):
        return _pseudo_responses(model, 2.0 * np.pi * f, channels, n_samples, chunk, interpolate)


def _pseudo_responses(model, w, channels, n_samples, chunk, interpolate):
    times = np.arange(n_samples + 1) * model.period_s / n_samples  # 0..T, as in pem
    local_maps = _local_maps(model, times)
    interpolate = interpolate and _nodes_per_turn(model) is not None
    grid = _node_grid(model, w, local_maps) if interpolate else None
    big_k = model.harmonics
    w_harmonic = w[:, None] + np.arange(-big_k, big_k + 1) * (2.0 * np.pi / model.period_s)
    # vehicle columns solved where the grid does not interpolate them (all without one)
    solved = np.ones(w_harmonic.shape, bool) if grid is None else grid.vehicle_solved(w_harmonic)
    vehicle, which = _vehicle_columns(
        model, w_harmonic[solved], None if grid is None else grid.spacing
    )
    slot = np.full(w_harmonic.shape, -1)
    slot[solved] = which
    assembly = _assembly(model)
    out = np.empty((times.size, len(channels), w.size), dtype=complex)
    for start in range(0, w.size, chunk):
        members = np.arange(start, min(start + chunk, w.size))
        if grid is None:
            maps = _track_rows(model, w[members], -big_k, 2 * big_k + 1, local_maps)
            wheel_cols = vehicle[slot[members]]
        else:
            maps, wheel_cols = grid.maps(members, big_k)
            here = solved[members]
            wheel_cols[here] = vehicle[slot[members][here]]
        out[:, :, members] = _responses(
            model, assembly, w[members], maps, wheel_cols, channels, times
        )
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
        gain=y.real**2 + y.imag**2,
    )


def moving_point_kernel(model: HarmonicModel, angular_frequency_rad_s: np.ndarray):
    """A_ik(n', n): rail deflection at wheel i, harmonic n', per unit upward force of
    wheel k at harmonic n (m/N), for each frequency: (nf, 4, 2K+1, 4, 2K+1). Exact
    (each frequency's own maps, no interpolation).

    Wheels of different bogies do not interact (eqs. 31-32: separate rings).

    Computed in factored form. With q = n m - r the load wavenumber, the observation
    wavenumber is q + d m (d = n' - n), kappa_{q + d m} = kappa_q + 2 pi d, and so

        A_ik(n', n) = exp(i 2 pi d p_i) sum_{q, a} W[q, a, s_ik, d] Y_n(q)_a,
        Y_n(q) = R_{j(r)}(w_r) Q(kappa_q),   s_ik = p_i - p_k,

    with W frequency independent (:attr:`HarmonicModel.kernel_rows`): per frequency and
    harmonic one product of (4 n_q) numbers by (2 n_q, n_lags (4K+1)); the wheels enter
    only through the lag s between them (3 lags for the 4 wheel pairs of a bogie, the
    same on both bogies).
    """
    w = np.asarray(angular_frequency_rad_s, dtype=float)
    big_k = model.harmonics
    n_h = 2 * big_k + 1
    with threadpool_limits(limits=1, user_api="blas"):  # the same bits in every process
        maps = _track_rows(model, w, -big_k, n_h, None)
    factors = maps[..., : model.kernel_rows.shape[-1]].reshape(w.size, -1)
    return _kernel(model, _assembly(model), factors).reshape(w.size, 4, n_h, 4, n_h)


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


def _track_rows(
    model: HarmonicModel,
    base_w: np.ndarray,
    n_lo: int,
    n_count: int,
    local_maps,
    dtype=np.complex128,
):
    """The track maps mu(w0 + N Omega) (module docstring) for the bases ``base_w`` (nb,)
    (rad/s) and N = n_lo .. n_lo + n_count - 1: (nb, n_count, n_mu) complex.

    ``local_maps`` (blocks, m, 2 n_t): the sleeper and ballast maps of the sample times
    (:func:`_local_maps`), or None for the kernel and rail maps alone; ``dtype`` of the
    products (the shifted frequencies and their distances to the poles are formed in
    double precision). Each row sums over
    the Doppler indices r = N m - q, q = q_max .. -q_max, which for consecutive N
    overlap: the pole factors 1 / (i w_r - lambda) are computed once along the run, in
    blocks of m indices (block beta of row N is block N - n_lo + beta of the run), and
    the products summed block by block.
    """
    m, blocks = model.m, model.shape_blocks.shape[0]
    nb, n_run = base_w.size, n_count + blocks - 1
    n_rows = n_count * nb
    step = 2.0 * np.pi / (model.period_s * m)  # Omega / m
    first = n_lo * m - model.q_max  # r of the run's first entry
    # x[i, t, b]: shifted frequency of run entry t m + i of base b; its propagation
    # constant j = (-r) mod m = (q_max - i) mod m depends on i alone
    i = np.arange(m)[:, None, None]
    x = base_w[None, None, :] + (first + i + m * np.arange(n_run)[None, :, None]) * step
    poles = model.poles[np.mod(model.q_max - np.arange(m), m)][:, None, None, :]
    gap = x[..., None] - poles.imag  # 1 / (i x - lambda), in real arithmetic
    real = np.finfo(dtype).dtype
    scale = (1.0 / (poles.real**2 + gap**2)).astype(real)
    factors = np.empty(gap.shape, dtype=dtype)  # (m, n_run, nb, 8)
    np.multiply(-poles.real.astype(real), scale, out=factors.real)
    np.multiply(-gap.astype(real), scale, out=factors.imag)
    # w_r², in the rows' layout (t, b, i)
    squared = np.ascontiguousarray((x**2).astype(real).transpose(1, 2, 0))
    residues = model.folded_residues.astype(dtype, copy=False)
    # R Q of every block, rows (part, beta, i) with the parts w_a, theta_a, sleeper,
    # ballast: the products over all blocks at once
    folded = np.empty((n_rows, 4, blocks, m), dtype=dtype)
    product = np.empty((m, n_rows, 4), dtype=dtype)
    for beta in range(blocks):
        run = factors[:, beta : beta + n_count].reshape(m, n_rows, 8)
        np.matmul(run, residues[beta], out=product)
        folded[:, :, beta] = product.transpose(1, 2, 0)
    flat = folded.reshape(n_rows, 4 * blocks * m)
    rail = 2 * blocks * m
    pieces = [flat[:, :rail] @ model.kernel_rows.astype(dtype, copy=False)]
    # w_r² R Q: the accelerations of the rail and of the sleeper and ballast
    for beta in range(blocks):
        folded[:, :, beta] *= squared[beta : beta + n_count].reshape(n_rows, 1, m)
    pieces.append(flat[:, :rail] @ model.acc_rows.astype(dtype, copy=False))
    if local_maps is not None:
        local = local_maps.astype(dtype, copy=False).reshape(blocks * m, -1)
        pieces += [flat[:, (2 + c) * blocks * m : (3 + c) * blocks * m] @ local for c in range(2)]
    return np.concatenate(pieces, axis=1).reshape(n_count, nb, -1).transpose(1, 0, 2)


def _local_maps(model: HarmonicModel, times: np.ndarray) -> np.ndarray:
    """Sleeper and ballast maps (blocks, m, 2 n_t): exp(-i kappa_q p_k) exp(-i q Omega
    t / m) / m for the wheels k of bogie 1 and the sample times, in the run's block
    order (q = q_max - beta m - i; zero beyond -q_max)."""
    m, blocks = model.m, model.shape_blocks.shape[0]
    u = np.arange(blocks * m)
    q = model.q_max - u
    kappa = 2.0 * np.pi * q / m
    big_omega = 2.0 * np.pi / model.period_s
    wheel = np.exp(-1j * kappa[:, None] * model.positions[list(_BOGIES[0])][None, :])
    time = np.exp(-1j * np.outer(q * big_omega / m, times))
    maps = wheel[:, :, None] * time[:, None, :] / m
    maps[q < -model.q_max] = 0.0
    return maps.reshape(blocks, m, -1)


@dataclass(frozen=True)
class _NodeGrid:
    """The track maps on the nodes k h (k integer) the frequencies ``w`` need, and how
    each frequency's harmonics w + n Omega are interpolated from them.

    ``spacing`` h = Omega / per_turn; ``first`` (nf,): the first node k0 of each
    frequency; ``weights`` (nf, p): Lagrange weights of nodes k0 .. k0 + p - 1 (one
    weight 1 for a frequency on a node); ``nodes``: sorted node indices, ``rows`` their
    track maps (n_nodes, n_mu) and ``vehicle`` their vehicle columns (n_nodes, 10, 4),
    zero below ``vehicle_from_rad_s`` (where they are solved, not interpolated).
    """

    spacing: float
    per_turn: int
    first: np.ndarray
    weights: np.ndarray
    nodes: np.ndarray
    rows: np.ndarray
    vehicle: np.ndarray
    vehicle_from_rad_s: float

    def vehicle_solved(self, w_harmonic: np.ndarray) -> np.ndarray:
        """Which frequencies w + n Omega get their vehicle columns solved (below
        ``vehicle_from_rad_s`` in magnitude): boolean, same shape."""
        return np.abs(w_harmonic) < self.vehicle_from_rad_s

    def maps(self, members: np.ndarray, harmonics: int):
        """The interpolated track maps mu(w + n Omega) of the frequencies ``members``
        (n_members, 2K+1, n_mu) and vehicle columns (n_members, 2K+1, 10, 4)."""
        n_h = 2 * harmonics + 1
        n_values = np.arange(-harmonics, harmonics + 1)
        p = self.weights.shape[1]
        k = (
            self.first[members, None, None]
            + np.arange(p)[None, None, :]
            + self.per_turn * n_values[None, :, None]
        )  # (nf, n_h, p)
        position = np.searchsorted(self.nodes, k.ravel())
        weight = np.broadcast_to(self.weights[members, None, :], k.shape).ravel()
        keep = weight != 0.0
        matrix = scipy.sparse.csr_array(
            (weight[keep], (np.repeat(np.arange(k.size // p), p)[keep], position[keep])),
            shape=(members.size * n_h, self.nodes.size),
        )
        vehicle = matrix @ self.vehicle.reshape(self.nodes.size, -1)
        matrix.data = matrix.data.astype(self.rows.real.dtype)  # in the rows' precision
        maps = matrix @ self.rows
        return maps.reshape(members.size, n_h, -1), vehicle.reshape(members.size, n_h, 10, 4)


# Rows (base, N) of the node grid computed in one product: ~50 MB of receptances.
_ROWS_PER_TASK = 500


def _node_grid(model: HarmonicModel, w: np.ndarray, local_maps) -> _NodeGrid:
    """Plan the nodes the frequencies ``w`` (rad/s) need and compute their maps."""
    big_k, p = model.harmonics, INTERPOLATION_NODES
    per_turn = _nodes_per_turn(model)
    h = 2.0 * np.pi / model.period_s / per_turn
    x = w / h
    on_node = np.abs(x - np.rint(x)) <= _ON_NODE
    first = np.where(on_node, np.rint(x), np.floor(x) - (p // 2 - 1)).astype(np.int64)
    t = x - first  # position among the nodes first .. first + p - 1, in node spacings
    weights = np.ones((w.size, p))
    for a in range(p):
        for b in range(p):
            if b != a:
                weights[:, a] *= (t - b) / (a - b)
    weights[on_node] = 0.0
    weights[on_node, 0] = 1.0
    needed = first[:, None] + np.arange(p)
    needed = needed[weights != 0.0]
    nodes = np.unique((needed[:, None] + per_turn * np.arange(-big_k, big_k + 1)).ravel())
    size = model.kernel_rows.shape[-1] + model.acc_rows.shape[-1]
    size += 0 if local_maps is None else 2 * local_maps.shape[-1]
    rows = np.empty((nodes.size, size), dtype=_NODE_DTYPE)
    base, turn = np.mod(nodes, per_turn), np.floor_divide(nodes, per_turn)
    bases = np.unique(base)
    low = np.full(per_turn, np.iinfo(np.int64).max)
    high = np.full(per_turn, np.iinfo(np.int64).min)
    np.minimum.at(low, base, turn)
    np.maximum.at(high, base, turn)
    # bases of similar turn ranges in one product (bases sorted by their range)
    bases = bases[np.lexsort((high[bases], low[bases]))]
    slot = np.empty(per_turn, dtype=int)  # a base's place in its group
    start = 0
    while start < bases.size:
        stop = start + 1
        while stop < bases.size:
            group = bases[start : stop + 1]
            span = high[group].max() - low[group].min() + 1
            if group.size * span > _ROWS_PER_TASK:
                break
            stop += 1
        group = bases[start:stop]
        n_lo = int(low[group].min())
        n_count = int(high[group].max()) - n_lo + 1
        maps = _track_rows(model, group * h, n_lo, n_count, local_maps, _NODE_DTYPE)
        slot[group] = np.arange(group.size)
        where = np.flatnonzero(np.isin(base, group))
        rows[where] = maps[slot[base[where]], turn[where] - n_lo]
        start = stop
    # the vehicle columns where the vehicle is smooth on the nodes' scale: |W| at least
    # 4 x its largest pole (and 12 node spacings from its rigid-body poles at 0)
    vehicle_from = max(_VEHICLE_SMOOTH * model.vehicle_pole_rad_s, 12.0 * h)
    vehicle = np.zeros((nodes.size, 10, 4), dtype=complex)
    smooth = np.abs(nodes * h) >= vehicle_from - p * h
    vehicle[smooth], _ = _vehicle_columns(model, nodes[smooth] * h, None)
    return _NodeGrid(h, per_turn, first, weights, nodes, rows, vehicle, vehicle_from)


def _nodes_per_turn(model: HarmonicModel) -> int | None:
    """Nodes per passing period Omega: the smallest multiple of
    :data:`ridepsd.grids.WAVENUMBER_POINTS_PER_BAY` that spaces them at most
    ``node_spacing_rad_s``; None when that takes more than :data:`_MAX_NODES_PER_TURN`
    (a track with (nearly) undamped cell modes: computed frequency by frequency)."""
    big_omega = 2.0 * np.pi / model.period_s
    turns = big_omega / (WAVENUMBER_POINTS_PER_BAY * max(model.node_spacing_rad_s, 1e-300))
    if turns * WAVENUMBER_POINTS_PER_BAY > _MAX_NODES_PER_TURN:
        return None
    return WAVENUMBER_POINTS_PER_BAY * int(np.ceil(turns))


@dataclass(frozen=True)
class _Assembly:
    """Where the kernel factors go in the contact system (size = 4 (2K+1)).

    ``kernel_place``, ``kernel_index``, ``kernel_phase`` (n_nonzero,): system.flat
    [place] = phase_i(n', n) G[n, s_ik, n' - n], for the wheels i, k of one bogie
    (wheels of different bogies do not interact through the track); ``vehicle_index``
    (2K+1, 4, 4): the places of H_w(w + n Omega)[i, k]; ``acc_index``, ``acc_phase``
    (2K+1, 2 (2K+1)): the rail acceleration under wheel 1 at n' per force (k, n) of the
    wheels of bogie 1.
    """

    kernel_place: np.ndarray
    kernel_index: np.ndarray
    kernel_phase: np.ndarray
    vehicle_index: np.ndarray
    acc_index: np.ndarray
    acc_phase: np.ndarray


def _assembly(model: HarmonicModel) -> _Assembly:
    big_k = model.harmonics
    n_h, n_d, n_lags = 2 * big_k + 1, 4 * big_k + 1, model.lags.size
    d_index = _d_index(n_h)  # (n', n)
    n_index = np.broadcast_to(np.arange(n_h)[None, :], (n_h, n_h))
    d_values = np.arange(-2 * big_k, 2 * big_k + 1)
    phase = np.exp(2j * np.pi * np.outer(model.positions, d_values))[:, d_index]  # (4, n', n)
    index = np.full((4, n_h, 4, n_h), -1)
    weight = np.zeros((4, n_h, 4, n_h), dtype=complex)
    for bogie in _BOGIES:
        for i in bogie:
            for k in bogie:
                index[i, :, k, :] = (n_index * n_lags + model.lag_index[i, k]) * n_d + d_index
                weight[i, :, k, :] = phase[i]
    size = 4 * n_h
    h = np.arange(n_h)[:, None, None]
    wheels = np.arange(4)
    vehicle = (wheels[None, :, None] * n_h + h) * size + wheels[None, None, :] * n_h + h
    first = _BOGIES[0]
    acc_index = np.stack([(n_index * 2 + slot) * n_d + d_index for slot in range(len(first))], 1)
    acc_phase = np.broadcast_to(phase[first[0]][:, None, :], acc_index.shape)
    place = np.flatnonzero(index.ravel() >= 0)
    return _Assembly(
        kernel_place=place,
        kernel_index=index.ravel()[place],
        kernel_phase=weight.ravel()[place],
        vehicle_index=vehicle,
        acc_index=acc_index.reshape(n_h, -1),
        acc_phase=acc_phase.reshape(n_h, -1),
    )


def _kernel(model: HarmonicModel, assembly: _Assembly, factors: np.ndarray) -> np.ndarray:
    """The kernel A (nf, 4 (2K+1), 4 (2K+1)) from its factors G (nf, n_G), rows and
    columns (wheel, harmonic)."""
    nf = factors.shape[0]
    size = 4 * (2 * model.harmonics + 1)
    # assembled in the factors' precision (the node maps are single precision)
    kernel = np.zeros((nf, size * size), dtype=factors.dtype)
    phase = assembly.kernel_phase.astype(factors.dtype)
    kernel[:, assembly.kernel_place] = factors[:, assembly.kernel_index] * phase
    return kernel.reshape(nf, size, size).astype(complex, copy=False)


def _d_index(n_h: int) -> np.ndarray:
    """Index of d = n' - n into d = -(n_h - 1) .. n_h - 1, (n', n)."""
    n_index = np.arange(n_h)
    return n_index[:, None] - n_index[None, :] + n_h - 1


def _vehicle_columns(model: HarmonicModel, w_harmonic: np.ndarray, spacing: float | None):
    """Vehicle displacements per unit wheel force at the frequencies ``w_harmonic``
    (any shape, rad/s): (..., 10, 4), eq. 26. Frequencies on one node of the grid of
    ``spacing`` (a whole number of passing periods apart from another frequency's
    harmonic) are solved once. A direct solve (a partial-fraction sum would lose the
    body's tiny high-frequency response)."""
    flat = w_harmonic.ravel()
    if flat.size == 0:
        return np.empty((0, 10, 4), dtype=complex), np.zeros(w_harmonic.shape, dtype=int)
    if spacing is None:
        first, inverse = np.arange(flat.size), np.arange(flat.size)
    else:
        x = flat / spacing
        node = np.rint(x)
        key = np.where(np.abs(x - node) <= _ON_NODE, node, np.nan)
        off = np.isnan(key)
        key[off] = np.max(np.abs(node)) + 1.0 + np.arange(np.count_nonzero(off))
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    unit = np.zeros((10, 4))
    unit[list(WHEEL_DOFS), range(4)] = 1.0
    columns = np.empty((first.size, 10, 4), dtype=complex)
    for start in range(0, first.size, _VEHICLE_CHUNK):
        part = slice(start, start + _VEHICLE_CHUNK)
        dynamic = model.vehicle.dynamic_stiffness(flat[first[part]])
        columns[part] = np.linalg.solve(dynamic, np.broadcast_to(unit, (dynamic.shape[0], 10, 4)))
    return columns, inverse.reshape(w_harmonic.shape)


def _responses(model, assembly, w, maps, wheel_cols, channels, times):
    """Pseudo-responses (n_t, n_channels, nf) of the frequencies ``w`` from their track
    maps mu(w + n Omega) (nf, 2K+1, n_mu) and vehicle columns (nf, 2K+1, 10, 4)."""
    k_h = model.contact_stiffness_n_per_m
    big_k = model.harmonics
    n_h = 2 * big_k + 1
    nf = w.size
    n_d = 4 * big_k + 1
    n_kernel = model.lags.size * n_d
    big_omega = 2.0 * np.pi / model.period_s
    w_harmonic = w[:, None] + np.arange(-big_k, big_k + 1) * big_omega

    # the contact system (eq. 30): kernel + I / k_h + H_w(w + n Omega) on the harmonics
    size = 4 * n_h
    system = _kernel(model, assembly, maps[:, :, :n_kernel].reshape(nf, -1))
    system.reshape(nf, -1)[:, :: size + 1] += 1.0 / k_h
    wheel = wheel_cols[:, :, list(WHEEL_DOFS), :]  # H_w, (nf, n_h, 4, 4)
    system.reshape(nf, -1)[:, assembly.vehicle_index] += wheel
    rhs = np.zeros((nf, 4, n_h), dtype=complex)
    rhs[:, :, big_k] = np.exp(-1j * np.outer(w, model.wheel_lags_s))
    forces = np.linalg.solve(system, rhs.reshape(nf, size)[..., None])[..., 0]
    forces = forces.reshape(nf, 4, n_h)  # F_{i,n}

    # every channel but the sleeper and ballast as harmonics (nf, n_channels, n_h), then
    # at the sample times in one product
    harmonics = np.zeros((nf, len(channels), n_h), dtype=complex)
    kinds = [channel(name) for name in channels]
    vehicle_rows = [row for row, spec in enumerate(kinds) if spec.kind == "vehicle"]
    if vehicle_rows:
        weights = np.stack(
            [
                vehicle_channel_weights(channels[row], model.vehicle_parameters)
                for row in vehicle_rows
            ]
        )  # (n_vehicle, 10)
        response = np.matmul(weights @ wheel_cols, forces.transpose(0, 2, 1)[..., None])[..., 0]
        harmonics[:, vehicle_rows] = (-(w_harmonic**2)[:, :, None] * response).transpose(0, 2, 1)
    for row, spec in enumerate(kinds):
        if spec.kind == "contact_force":
            harmonics[:, row] = forces[:, spec.wheel]
        elif spec.kind == "rail":
            # the rail acceleration under wheel 1 at harmonic n': the acceleration kernel
            # of wheel 1 and the wheels of bogie 1
            acc = maps[:, :, n_kernel : n_kernel + 2 * n_d].reshape(nf, -1)
            acc = acc[:, assembly.acc_index] * assembly.acc_phase  # (nf, n', (k, n))
            first = list(_BOGIES[0])
            harmonics[:, row] = np.matmul(acc, forces[:, first].reshape(nf, -1, 1))[..., 0]
    # exp(i (w + n Omega) t_q), t_q = q dt: powers of its first step, (nf, n_h, n_t)
    harmonic_phase = np.empty((nf, n_h, times.size), dtype=complex)
    harmonic_phase[..., 0] = 1.0
    harmonic_phase[..., 1:] = np.exp(1j * w_harmonic * times[1])[..., None]
    np.cumprod(harmonic_phase, axis=-1, out=harmonic_phase)
    values = np.matmul(harmonics, harmonic_phase)  # (nf, n_channels, n_t)
    local_rows = [row for row, spec in enumerate(kinds) if spec.kind in ("sleeper", "ballast")]
    if local_rows:
        # the sleeper and ballast of wheel 1's bay at the sample times
        first = list(_BOGIES[0])
        local = maps[..., n_kernel + 2 * n_d :].reshape(nf, n_h, 2, 2, times.size)
        phased = forces[:, first].transpose(0, 2, 1)[..., None] * harmonic_phase[:, :, None, :]
        local = np.einsum("fnkt,fnckt->fct", phased, local)
        for row in local_rows:
            values[:, row] = local[:, 0 if kinds[row].kind == "sleeper" else 1]
    return values.transpose(2, 1, 0)
