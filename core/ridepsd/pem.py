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

from dataclasses import dataclass

import numpy as np

from .channels import CHANNELS
from .coupled import coupled_system
from .grids import integrate_psd, spectrum_grid
from .params import ModelParameters
from .period import PeriodMatrices, period_matrices
from .result import SpectralResult, period_channel_spectra
from .spectra import TrackSpectrum

__all__ = [
    "SOLVERS",
    "UnitSpectrumResponse",
    "moving_period_matrices",
    "moving_unit_response",
    "predict_moving",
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


@dataclass(frozen=True)
class UnitSpectrumResponse:
    """|pseudo-response|² per unit input PSD over the period, for one speed.

    Attributes
    ----------
    speed_mps : float
    frequencies_hz : ndarray, (n_freq,)
    channels : tuple of str
    sample_times_s : ndarray, (K + 1,)
        Instants 0..T of the period, uniformly spaced (t = 0: wheel 1 above a sleeper;
        t = T: the left limit, before the next sleeper is reached).
    gain : ndarray, (K + 1, n_channels, n_freq)
        Output PSD per unit input PSD (both one-sided, per Hz), unit²/m².
    """

    speed_mps: float
    frequencies_hz: np.ndarray
    channels: tuple[str, ...]
    sample_times_s: np.ndarray
    gain: np.ndarray

    def to_result(self, spectrum: TrackSpectrum, settings: dict | None = None) -> SpectralResult:
        """PSDs (t = 0) and standard deviations (t = 0, period mean/min/max) for a spectrum."""
        input_psd = spectrum.temporal_psd_per_hz(self.frequencies_hz, self.speed_mps)
        psd_over_period = self.gain * input_psd  # eq. 59
        variance = integrate_psd(psd_over_period, self.frequencies_hz)  # (K + 1, n_channels)
        spectra = period_channel_spectra(self.channels, psd_over_period[0], variance)
        return SpectralResult(
            model="moving",
            speed_mps=self.speed_mps,
            spectrum=spectrum.name,
            frequencies_hz=self.frequencies_hz,
            input_psd_per_hz=input_psd,
            channels=spectra,
            settings=dict(settings or {}),
        )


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
    m: int = 20,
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
    names = tuple(channels) if channels is not None else tuple(CHANNELS)
    system = coupled_system(params, speed_mps, steps, m=m, ring_layout=ring_layout)
    return period_matrices(system, names, n_samples=n_samples)


SOLVERS = ("period", "harmonic")


def moving_unit_response(
    params: ModelParameters,
    speed_mps: float,
    frequencies_hz: np.ndarray,
    solver: str = "period",
    m: int = 20,
    steps: int | None = None,
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE,
    n_samples: int = DEFAULT_SAMPLES,
    channels: tuple[str, ...] = tuple(CHANNELS),
    ring_layout: str = "per_bogie",
    harmonics: int | None = None,
) -> tuple[UnitSpectrumResponse, dict]:
    """Unit-spectrum responses of either solver, and the settings that produced them."""
    if solver not in SOLVERS:
        raise ValueError(f"solver = {solver!r}; allowed: {', '.join(SOLVERS)}")
    settings = {"solver": solver, "m": m, "n_samples": n_samples}
    if solver == "harmonic":
        from .harmonic import DEFAULT_HARMONICS, harmonic_model, harmonic_unit_spectrum_response

        k = DEFAULT_HARMONICS if harmonics is None else harmonics
        model = harmonic_model(params, speed_mps, m=m, harmonics=k)
        settings["harmonics"] = k
        return harmonic_unit_spectrum_response(model, frequencies_hz, channels, n_samples), settings
    matrices = moving_period_matrices(
        params,
        speed_mps,
        float(np.max(frequencies_hz)),
        m,
        steps,
        steps_per_cycle,
        n_samples,
        channels,
        ring_layout,
    )
    settings.update(steps=matrices.steps, ring_layout=ring_layout)
    return unit_spectrum_response(matrices, frequencies_hz), settings


def predict_moving(
    params: ModelParameters,
    speed_mps: float,
    spectrum: TrackSpectrum,
    frequencies_hz: np.ndarray | None = None,
    m: int = 20,
    steps: int | None = None,
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE,
    n_samples: int = DEFAULT_SAMPLES,
    channels: tuple[str, ...] | None = None,
    ring_layout: str = "per_bogie",
    solver: str = "period",
    harmonics: int | None = None,
) -> SpectralResult:
    """PSDs and standard deviations of the moving-vehicle model at one speed.

    ``solver`` is ``period`` (the paper's period matrices; ``steps``, ``steps_per_cycle``
    and ``ring_layout`` as in :func:`moving_period_matrices`) or ``harmonic``
    (:mod:`ridepsd.harmonic`; ``harmonics`` K, default 4). ``frequencies_hz`` defaults to
    :func:`ridepsd.grids.frequency_grid` over 0.5-2000 Hz. The result's ``psd_per_hz``
    and ``std`` are at t = 0 (wheel 1 above a sleeper); ``period_std`` holds the period
    mean, minimum and maximum.
    """
    if frequencies_hz is None:
        frequencies_hz = spectrum_grid(speed_mps, params.track.sleeper_spacing_m, spectrum)
    frequencies_hz = np.asarray(frequencies_hz, dtype=float)
    names = tuple(channels) if channels is not None else tuple(CHANNELS)
    response, settings = moving_unit_response(
        params,
        speed_mps,
        frequencies_hz,
        solver,
        m,
        steps,
        steps_per_cycle,
        n_samples,
        names,
        ring_layout,
        harmonics,
    )
    settings.update(
        band_hz=[float(frequencies_hz[0]), float(frequencies_hz[-1])],
        n_freq=int(frequencies_hz.size),
    )
    return response.to_result(spectrum, settings=settings)
