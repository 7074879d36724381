"""Pseudo-excitation responses of the moving-vehicle model (eqs. 14, 45-59).

For each frequency w the pseudo-excitation of unit amplitude (eq. 14) gives load
samples g_k = E(w) exp(i w t_k), E_i = exp(-i w t_i). With the period matrices:

    r_T = P sum_k G_k g_k                              (eq. 46)
    (exp(i w T) I - T) w0 = U^H D^-1 r_T,  v(0) = D U w0   (eqs. 53-58; D balancing)
    y(t_q) = O_q Phi[t_q, 0] v(0) + sum_k H_qk g_k      (outputs over the period)

|y(t_q)|² is the *unit-spectrum response*: the output PSD per unit input PSD at the
instant t_q. Any spectrum S_r (one-sided, per Hz) then gives S_y(f, t_q) = |y|² S_r(f)
(eq. 59), and a track class change is a multiply.
"""

from __future__ import annotations

import numpy as np

from ridepsd.model.channels import PREDICTED_CHANNELS
from ridepsd.model.params import ModelParameters
from ridepsd.model.track import PAPER_RING_CELLS
from ridepsd.results import UnitSpectrumResponse
from ridepsd.solvers.coupled import coupled_system
from ridepsd.solvers.period import PeriodMatrices, period_matrices

__all__ = [
    "moving_period_matrices",
    "pseudo_responses",
    "steps_per_period",
    "unit_spectrum_response",
]

DEFAULT_STEPS_PER_CYCLE = 20  # docs/design.md pitfall 5: s >= ~20 f_max T
DEFAULT_SAMPLES = 16


def steps_per_period(
    speed_mps: float,
    sleeper_spacing_m: float,
    f_max_hz: float,
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE,
    multiple_of: int = DEFAULT_SAMPLES,
) -> int:
    """Time steps per period s: ``steps_per_cycle`` steps per cycle of f_max, rounded up
    to a multiple of ``multiple_of`` (the period samples), at least 2 * multiple_of."""
    period_s = sleeper_spacing_m / speed_mps
    raw = int(np.ceil(steps_per_cycle * f_max_hz * period_s))
    return max(2 * multiple_of, -(-raw // multiple_of) * multiple_of)


def _upper_triangular_solve(t: np.ndarray, z: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve (z_f I - T) x_f = rhs[:, f] for every column f (T upper triangular)."""
    n = t.shape[0]
    x = np.zeros_like(rhs)
    diagonal = z[None, :] - np.diag(t)[:, None]
    for i in range(n - 1, -1, -1):
        x[i] = (rhs[i] + t[i, i + 1 :] @ x[i + 1 :]) / diagonal[i]
    return x


def pseudo_responses(matrices: PeriodMatrices, frequencies_hz: np.ndarray) -> np.ndarray:
    """Pseudo-responses of every channel at the K sample instants of the period.

    Returns complex (K + 1, n_channels, n_freq): response per unit irregularity amplitude.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or np.any(~(f > 0.0)):
        raise ValueError("frequencies_hz must be a 1-D array of positive frequencies")
    w = 2.0 * np.pi * f
    steps = matrices.steps
    t_k = np.arange(steps + 1) * (matrices.period_s / steps)
    phase = np.exp(1j * np.outer(t_k, w))  # (s+1, nf): exp(i w t_k), eq. 45
    lag = np.exp(-1j * np.outer(matrices.wheel_lags_s, w))  # (4, nf): E(w), eq. 34
    n2 = matrices.n_state

    def contract(load: np.ndarray) -> np.ndarray:
        """sum_k sum_i load[..., i, k] E_i exp(i w t_k) for every frequency."""
        flat = load.reshape(-1, steps + 1)
        summed = flat @ phase.real + 1j * (flat @ phase.imag)
        return np.einsum("aif,if->af", summed.reshape(-1, 4, f.size), lag)

    end_load = contract(matrices.load_state)  # r_T, (2n, nf), eq. 46
    rhs = matrices.schur_u.conj().T @ (end_load / matrices.balance[:, None])  # eq. 57
    w0 = _upper_triangular_solve(matrices.schur_t, np.exp(1j * w * matrices.period_s), rhs)
    v0 = matrices.balance[:, None] * (matrices.schur_u @ w0)  # eq. 58
    k_samples, n_channels = matrices.output_state.shape[:2]
    free = (matrices.output_state.reshape(-1, n2) @ v0).reshape(k_samples, n_channels, -1)
    forced = contract(matrices.output_load).reshape(k_samples, n_channels, -1)
    return free + forced


def unit_spectrum_response(
    matrices: PeriodMatrices, frequencies_hz: np.ndarray
) -> UnitSpectrumResponse:
    """Unit-spectrum responses of the period matrices on a frequency grid."""
    y = pseudo_responses(matrices, frequencies_hz)
    return UnitSpectrumResponse(
        speed_mps=matrices.speed_mps,
        frequencies_hz=np.asarray(frequencies_hz, dtype=float),
        channels=matrices.channels,
        sample_times_s=matrices.sample_steps * (matrices.period_s / matrices.steps),
        gain=np.abs(y) ** 2,
    )


def moving_period_matrices(
    params: ModelParameters,
    speed_mps: float,
    f_max_hz: float = 2000.0,
    *,
    m: int = PAPER_RING_CELLS,
    steps: int | None = None,
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE,
    n_samples: int = DEFAULT_SAMPLES,
    channels: tuple[str, ...] | None = None,
    ring_layout: str = "per_bogie",
) -> PeriodMatrices:
    """Period matrices of the moving-vehicle model at one speed.

    ``steps`` (s) defaults to :func:`steps_per_period` for ``f_max_hz``, the top of the
    band the matrices will be used for.
    """
    if steps is None:
        steps = steps_per_period(
            speed_mps, params.track.sleeper_spacing_m, f_max_hz, steps_per_cycle, n_samples
        )
    names = tuple(channels) if channels is not None else PREDICTED_CHANNELS
    system = coupled_system(params, speed_mps, steps, m=m, ring_layout=ring_layout)
    return period_matrices(system, names, n_samples=n_samples)
