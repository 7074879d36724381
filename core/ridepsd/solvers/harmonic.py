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

**Shared track side.** Everything above that depends on the track (the receptances
R_j(w_r) and the kernel) depends on w only through the shifted frequencies
w + r Omega / m, and A(n', n) at w + J Omega is A(n' + J, n + J) at w (put r' = r + J m).
So frequencies a whole number J of passing periods apart (the grid's wavenumber points,
spaced Omega / 24) share one base frequency w0 = w - J Omega: its receptances are computed
once along the run of Doppler indices the absolute harmonics J + n need, and its kernel
rows once per absolute harmonic; the vehicle side and the solve stay per frequency. The
responses are the same as each frequency's own computation to round-off.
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
    poles : ndarray, (m, 8) complex
        State-space poles of the reduced cell of each propagation constant j.
    residues : ndarray, (m, 8, 8) complex
        Their residues, entries (row, column) flattened: R_j(w)[row, column] =
        sum_p residues[j, p, 2 row + column] / (i w - poles[j, p]); rows w_a, theta_a,
        sleeper, ballast; columns the unit loads on w_a, theta_a.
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
    return HarmonicModel(
        speed_mps=float(speed_mps),
        period_s=spacing / speed_mps,
        harmonics=int(harmonics),
        m=int(m),
        r=r,
        load=load,
        shape=shape_q,
        reversed_maps=reversed_maps,
        lags=lags,
        lag_index=lag_index,
        positions=positions,
        poles=poles,
        residues=residues.reshape(m, 8, 8),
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


def harmonic_pseudo_responses(
    model: HarmonicModel,
    frequencies_hz: np.ndarray,
    channels: tuple[str, ...] = PREDICTED_CHANNELS,
    n_samples: int = 16,
    chunk: int = 256,
) -> np.ndarray:
    """Pseudo-responses at t_q = q T / n_samples, q = 0..n_samples: (K + 1, n_channels, nf).

    Same layout as :func:`ridepsd.solvers.pem.pseudo_responses`. Frequencies a whole
    number of sleeper-passing periods apart share their track side (module docstring).
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    out = np.empty((n_samples + 1, len(channels), f.size), dtype=complex)
    w = 2.0 * np.pi * f
    for members, track in _track_sides(model, w, chunk):
        out[:, :, members] = _responses(model, w[members], track, channels, n_samples)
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
    bogie, the same on both bogies).
    """
    w = np.asarray(angular_frequency_rad_s, dtype=float)
    kernel = np.empty((w.size, 4, 2 * model.harmonics + 1, 4, 2 * model.harmonics + 1), complex)
    for members, track in _track_sides(model, w, chunk=256):
        kernel[members] = _kernel(model, track.factors)
    return kernel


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


@dataclass(frozen=True)
class _Task:
    """Frequencies whose track side is computed together.

    ``base_w`` (nb,): base frequencies w0 (rad/s); absolute harmonics ``n_lo`` ..
    ``n_lo + n_count - 1`` of every base; ``members`` (nf,): indices of the frequencies
    w = w0 + J Omega, ``member_base`` (nf,) their base, ``turns`` (nf,) their J;
    ``alone``: one frequency per base (its own, J = 0), in order.
    """

    base_w: np.ndarray
    n_lo: int
    n_count: int
    members: np.ndarray
    member_base: np.ndarray
    turns: np.ndarray
    alone: bool = False


@dataclass(frozen=True)
class _TrackSide:
    """The track side of some frequencies (nf): everything that depends on the track.

    ``shifted`` (nf, n_r): w_r = w + r Omega / m; ``cell`` (nf, n_r, 4, 2): the reduced
    cells' receptances there; ``factors`` (nf, 2K+1, n_lags, 4K+1): the kernel factors
    G[n, s, d] of :func:`moving_point_kernel`.
    """

    shifted: np.ndarray
    cell: np.ndarray
    factors: np.ndarray


# Frequencies whose distance is a whole number of passing periods up to this fraction of
# Omega (rounding of the grid's arithmetic) share one base frequency.
_SAME_BASE = 1e-10
# Kernel rows (base, absolute harmonic) computed in one product: ~40 MB of receptances.
_ROWS_PER_TASK = 2304


def _tasks(model: HarmonicModel, w: np.ndarray, chunk: int) -> list[_Task]:
    """Group the frequencies ``w`` (rad/s) by their base w0 = w mod Omega.

    The frequencies of one base whose turns J lie within 2K + 1 of each other form a
    cluster: its kernel rows are computed once for every absolute harmonic J + n it
    needs (never more rows than its members alone would need). A frequency without a
    partner keeps w as its base (J = 0); those are computed ``chunk`` at a time.
    """
    big_k = model.harmonics
    n_h = 2 * big_k + 1
    big_omega = 2.0 * np.pi / model.period_s
    turns = np.floor(w / big_omega).astype(int)
    base = w - turns * big_omega
    # sort by base, then by turns; a new cluster where the base changes or J jumps
    order = np.lexsort((turns, base))
    new_base = np.diff(base[order], prepend=-np.inf) > _SAME_BASE * big_omega
    jump = np.diff(turns[order], prepend=0) > n_h
    clusters = np.split(order, np.flatnonzero(new_base | jump)[1:])
    alone = np.sort(np.concatenate([c for c in clusters if c.size == 1] or [np.empty(0, int)]))
    tasks = [
        _Task(w[part], -big_k, n_h, part, np.arange(part.size), np.zeros(part.size, int), True)
        for part in (alone[i : i + chunk] for i in range(0, alone.size, chunk))
    ]
    shared = sorted((c for c in clusters if c.size > 1), key=lambda c: turns[c[0]])

    def rows(group: list[np.ndarray]) -> int:
        index = np.concatenate(group)
        return len(group) * (turns[index].max() - turns[index].min() + n_h)

    pending: list[np.ndarray] = []
    for cluster in shared:
        trial = [*pending, cluster]
        # clusters of similar turns share one run (padding at most 10 %)
        alone_rows = sum(rows([c]) for c in trial)
        if pending and (rows(trial) > _ROWS_PER_TASK or rows(trial) > 1.1 * alone_rows):
            tasks.append(_shared_task(pending, base, turns, big_k))
            trial = [cluster]
        pending = trial
    if pending:
        tasks.append(_shared_task(pending, base, turns, big_k))
    return tasks


def _shared_task(clusters: list[np.ndarray], base, turns, big_k: int) -> _Task:
    index = np.concatenate(clusters)
    low, high = turns[index].min(), turns[index].max()
    return _Task(
        base_w=np.array([base[c[0]] for c in clusters]),
        n_lo=int(low) - big_k,
        n_count=int(high - low) + 2 * big_k + 1,
        members=index,
        member_base=np.repeat(np.arange(len(clusters)), [c.size for c in clusters]),
        turns=turns[index],
    )


def _track_sides(model: HarmonicModel, w: np.ndarray, chunk: int):
    """Yield (indices into ``w``, :class:`_TrackSide`) for at most ``chunk`` frequencies
    at a time, every frequency once."""
    m, big_k = model.m, model.harmonics
    n_h = 2 * big_k + 1
    n_q = model.shape.shape[0]
    q_max = (n_q - 1) // 2
    step = 2.0 * np.pi / (model.period_s * m)  # Omega / m
    for task in _tasks(model, w, chunk):
        # the run of Doppler indices every absolute harmonic of the task needs
        r_run = task.n_lo * m - q_max + np.arange((task.n_count - 1) * m + n_q)
        cell = _cell_receptance(model, task.base_w, r_run)
        factors = _kernel_factors(model, cell, task.n_count)
        if task.alone:  # one frequency per base, at J = 0: the run is its own
            yield task.members, _TrackSide(task.base_w[:, None] + r_run * step, cell, factors)
            continue
        for i in range(0, task.members.size, chunk):
            part = slice(i, i + chunk)
            base = task.member_base[part]
            first = task.turns[part] - task.n_lo - big_k  # absolute harmonic J - K
            run = first[:, None] * m + np.arange(model.r.size)
            yield (
                task.members[part],
                _TrackSide(
                    shifted=task.base_w[base, None] + r_run[run] * step,
                    cell=cell[base[:, None], run],
                    factors=factors[base[:, None], first[:, None] + np.arange(n_h)],
                ),
            )


def _cell_receptance(model: HarmonicModel, base_w: np.ndarray, r_run: np.ndarray) -> np.ndarray:
    """Receptances R_{j(r)}(w0 + r Omega / m) of the reduced cells for the bases ``base_w``
    (nb,) and the Doppler indices ``r_run`` (n,): (nb, n, 4, 2), from poles and residues.

    Columns: unit loads on the rail interface (w_a, theta_a); rows: w_a, theta_a,
    sleeper, ballast (sleeper and ballast respond; they carry no load).
    """
    j = np.mod(-r_run, model.m)
    shifted = base_w[:, None] + r_run[None, :] * (2.0 * np.pi / (model.period_s * model.m))
    factors = 1.0 / (1j * shifted[:, :, None] - model.poles[j][None])  # (nb, n, 8)
    values = np.matmul(factors.transpose(1, 0, 2), model.residues[j])  # (n, nb, 8)
    return np.ascontiguousarray(values.transpose(1, 0, 2)).reshape(base_w.size, r_run.size, 4, 2)


def _kernel_factors(model: HarmonicModel, cell: np.ndarray, n_count: int) -> np.ndarray:
    """Kernel factors G[b, N, s, d] (nb, n_count, n_lags, 4K+1) of the absolute harmonics
    N = n_lo .. n_lo + n_count - 1 from the cell receptances of their run (nb, n, 4, 2).

    For harmonic N the run r = N m - q, q = q_max .. -q_max, is contiguous and starts
    m entries after harmonic N - 1's. Few harmonics of many bases: one product per
    harmonic over all bases. Many harmonics of few bases: the rows of consecutive
    harmonics overlap, so the run is cut into blocks of m entries and the product is
    summed over the blocks each row spans (no copy of overlapping rows).
    """
    nb, n_run = cell.shape[:2]
    m, maps = model.m, model.reversed_maps
    n_q = model.shape.shape[0]
    out = np.empty((nb, n_count, maps.shape[1]), dtype=complex)
    if n_count <= nb:
        rail = np.ascontiguousarray(cell[:, :, :2, :]).reshape(nb, 4 * n_run)
        for t in range(n_count):
            out[:, t] = rail[:, 4 * t * m : 4 * (t * m + n_q)] @ maps
        return out.reshape(nb, n_count, model.lags.size, -1)
    blocks, rest = divmod(n_q, m)
    rail = np.zeros((nb, n_count + blocks, 4 * m), dtype=complex)
    rail.reshape(nb, -1, 4)[:, :n_run] = cell[:, :, :2, :].reshape(nb, n_run, 4)
    out[:] = rail[:, :n_count] @ maps[: 4 * m]
    for beta in range(1, blocks):
        out += rail[:, beta : beta + n_count] @ maps[4 * beta * m : 4 * (beta + 1) * m]
    if rest:
        out += rail[:, blocks : blocks + n_count, : 4 * rest] @ maps[4 * blocks * m :]
    return out.reshape(nb, n_count, model.lags.size, -1)


def _kernel(model: HarmonicModel, factors: np.ndarray) -> np.ndarray:
    """The kernel A (nf, 4, 2K+1, 4, 2K+1) from its factors G (nf, 2K+1, n_lags, 4K+1)."""
    nf, n_h = factors.shape[:2]
    big_k = model.harmonics
    # G[f, n, s, d] -> [f, n', n] with d = n' - n
    n_index = np.arange(n_h)
    d_index = n_index[:, None] - n_index[None, :] + 2 * big_k  # (n', n)
    d_values = np.arange(-2 * big_k, 2 * big_k + 1)
    wheel_phase = np.exp(2j * np.pi * np.outer(model.positions, d_values))[:, d_index]
    kernel = np.zeros((nf, 4, n_h, 4, n_h), dtype=complex)
    for bogie in _BOGIES:
        for i in bogie:
            for k in bogie:
                block = factors[:, n_index[None, :], model.lag_index[i, k], d_index]
                kernel[:, i, :, k, :] = wheel_phase[i] * block
    return kernel


def _responses(model, w, track: _TrackSide, channels, n_samples):
    k_h = model.contact_stiffness_n_per_m
    n_h = 2 * model.harmonics + 1
    nf = w.size
    big_omega = 2.0 * np.pi / model.period_s
    w_harmonic = w[:, None] + np.arange(-model.harmonics, model.harmonics + 1) * big_omega
    kernel = _kernel(model, track.factors)

    # vehicle response to the wheel forces at w + n Omega (eq. 26); a direct solve (a
    # partial-fraction sum would lose the body's tiny high-frequency response)
    unit = np.zeros((10, 4))
    unit[list(WHEEL_DOFS), range(4)] = 1.0
    dynamic = model.vehicle.dynamic_stiffness(w_harmonic.ravel())
    wheel_cols = np.linalg.solve(dynamic, np.broadcast_to(unit, (dynamic.shape[0], 10, 4)))
    wheel_cols = wheel_cols.reshape(nf, n_h, 10, 4)
    wheel = wheel_cols[:, :, list(WHEEL_DOFS), :]  # H_w, (nf, n_h, 4, 4)

    size = 4 * n_h
    system = kernel.reshape(nf, size, size)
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
    # the track under bogie 1 from its wheels' downward forces, per Doppler index:
    # loads (nf, n_r, 2) on the reduced cells, their rail, sleeper and ballast responses
    first = list(_BOGIES[0])
    n_r = model.r.size
    load = model.load[first].reshape(2 * n_h, n_r * 2)
    loaded = (forces[:, first, :].reshape(nf, 2 * n_h) @ load).reshape(nf, n_r, 2)
    acceleration = -(track.shifted**2)[:, :, None] / model.m
    cell = track.cell
    response = acceleration * (
        cell[..., 0] * loaded[:, :, None, 0] + cell[..., 1] * loaded[:, :, None, 1]
    )
    # rail under wheel 1, material acceleration at the moving contact (downward force):
    # harmonic n' observes O_1(n' m - r) = conj(L_1(n' m - r))
    observe = np.conj(model.load[0]).reshape(n_h, n_r * 2)
    rail_acc = -(np.ascontiguousarray(response[:, :, :2]).reshape(nf, n_r * 2) @ observe.T)
    local_acc = -response[:, :, 2:]  # sleeper and ballast of node 0, (nf, n_r, 2)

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
