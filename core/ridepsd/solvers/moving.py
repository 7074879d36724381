"""The moving-vehicle model at one speed, by either solver: one options object, one
dispatch.

- ``period``: the paper's method (:mod:`ridepsd.solvers.coupled`,
  :mod:`ridepsd.solvers.period`, :mod:`ridepsd.solvers.pem`; eqs. 26-59);
- ``harmonic``: harmonic balance over the sleeper-passing harmonics
  (:mod:`ridepsd.solvers.harmonic`).

Both give a :class:`ridepsd.results.UnitSpectrumResponse`; a spectrum then makes it a
:class:`ridepsd.results.SpectralResult` (eq. 59).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.grids import spectrum_grid
from ridepsd.model.channels import PREDICTED_CHANNELS
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import TrackSpectrum
from ridepsd.model.track import PAPER_RING_CELLS
from ridepsd.results import SpectralResult, UnitSpectrumResponse
from ridepsd.solvers.harmonic import (
    DEFAULT_HARMONICS,
    harmonic_model,
    harmonic_unit_spectrum_response,
)
from ridepsd.solvers.pem import (
    DEFAULT_SAMPLES,
    DEFAULT_STEPS_PER_CYCLE,
    moving_period_matrices,
    unit_spectrum_response,
)

__all__ = ["SOLVERS", "MovingOptions", "moving_unit_response", "predict_moving"]

SOLVERS = ("period", "harmonic")
RING_LAYOUTS = ("per_bogie", "per_wheel")


@dataclass(frozen=True)
class MovingOptions:
    """How the moving-vehicle model is solved (validated once, here).

    Attributes
    ----------
    solver : {"period", "harmonic"}
    m : int
        Floquet ring cells (propagation constants) per ring; the paper's 20.
    steps : int, optional
        Period solver: time steps per sleeper period s (default: ``steps_per_cycle``
        per cycle of the top frequency, :func:`ridepsd.solvers.pem.steps_per_period`).
    steps_per_cycle : float
        Period solver: steps per cycle of the top frequency when ``steps`` is None.
    n_samples : int
        Output instants over the period (K; K + 1 with both ends).
    ring_layout : {"per_bogie", "per_wheel"}
        Period solver: one ring per bogie, or the paper's literal one ring per wheel.
    harmonics : int, optional
        Harmonic solver: sleeper-passing harmonics K (default 4).

    Examples
    --------
    >>> from ridepsd.solvers.moving import MovingOptions
    >>> MovingOptions(solver="harmonic", m=40).settings()
    {'solver': 'harmonic', 'm': 40, 'n_samples': 16, 'harmonics': 4}
    """

    solver: str = "period"
    m: int = PAPER_RING_CELLS
    steps: int | None = None
    steps_per_cycle: float = DEFAULT_STEPS_PER_CYCLE
    n_samples: int = DEFAULT_SAMPLES
    ring_layout: str = "per_bogie"
    harmonics: int | None = None

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver = {self.solver!r}; allowed: {', '.join(SOLVERS)}")
        if self.ring_layout not in RING_LAYOUTS:
            raise ValueError(
                f"ring_layout = {self.ring_layout!r}; allowed: {', '.join(RING_LAYOUTS)}"
            )
        for name in ("m", "n_samples"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} = {value!r}: need an integer >= 1")
        for name in ("steps", "harmonics"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int) and value >= 0):
                raise ValueError(f"{name} = {value!r}: need an integer >= 0 or None")
        if not self.steps_per_cycle > 0:
            raise ValueError(f"steps_per_cycle = {self.steps_per_cycle!r}: need > 0")

    @property
    def harmonics_used(self) -> int:
        """K of the harmonic solver (its default when ``harmonics`` is None)."""
        return DEFAULT_HARMONICS if self.harmonics is None else self.harmonics

    def settings(self) -> dict:
        """What a result records of these options (the ``settings`` of JSON files)."""
        settings = {"solver": self.solver, "m": self.m, "n_samples": self.n_samples}
        if self.solver == "harmonic":
            settings["harmonics"] = self.harmonics_used
        return settings


def moving_unit_response(
    params: ModelParameters,
    speed_mps: float,
    frequencies_hz: np.ndarray,
    *,
    options: MovingOptions | None = None,
    channels: tuple[str, ...] | None = None,
) -> tuple[UnitSpectrumResponse, dict]:
    """Unit-spectrum responses at ``speed_mps`` (m/s) on ``frequencies_hz`` (Hz, n_freq),
    and the settings that produced them.

    ``gain`` of the response has shape (K + 1, n_channels, n_freq): output PSD per unit
    input PSD at K + 1 instants of the sleeper period.
    """
    options = options or MovingOptions()
    names = tuple(channels) if channels is not None else PREDICTED_CHANNELS
    settings = options.settings()
    if options.solver == "harmonic":
        model = harmonic_model(params, speed_mps, m=options.m, harmonics=options.harmonics_used)
        response = harmonic_unit_spectrum_response(model, frequencies_hz, names, options.n_samples)
        return response, settings
    matrices = moving_period_matrices(
        params,
        speed_mps,
        float(np.max(frequencies_hz)),
        m=options.m,
        steps=options.steps,
        steps_per_cycle=options.steps_per_cycle,
        n_samples=options.n_samples,
        channels=names,
        ring_layout=options.ring_layout,
    )
    settings.update(steps=matrices.steps, ring_layout=options.ring_layout)
    return unit_spectrum_response(matrices, frequencies_hz), settings


def predict_moving(
    params: ModelParameters,
    speed_mps: float,
    spectrum: TrackSpectrum,
    frequencies_hz: np.ndarray | None = None,
    *,
    options: MovingOptions | None = None,
    channels: tuple[str, ...] | None = None,
    **option_fields,
) -> SpectralResult:
    """PSDs and standard deviations of the moving-vehicle model at one speed (eq. 59).

    Parameters
    ----------
    params : ModelParameters
    speed_mps : float
        Vehicle speed, m/s.
    spectrum : TrackSpectrum
        Vertical irregularity spectrum.
    frequencies_hz : ndarray, optional
        Frequency grid, Hz (default :func:`ridepsd.grids.spectrum_grid` over 0.5-2000 Hz).
    options : MovingOptions, optional
        How to solve; or give its fields as keywords (``solver="harmonic"``, ``m=40``).
    channels : tuple of str, optional
        Default: :data:`ridepsd.model.channels.PREDICTED_CHANNELS` (the paper's outputs).

    Returns
    -------
    SpectralResult
        ``psd`` and ``std`` at t = 0 (wheel 1 above a sleeper); each channel's
        ``period_std`` holds the period mean, minimum and maximum.

    Examples
    --------
    >>> import numpy as np
    >>> from ridepsd import default_parameters, predict_moving, spectrum_by_name
    >>> result = predict_moving(default_parameters(), 100 / 3.6, spectrum_by_name("fra6"),
    ...                         np.geomspace(0.5, 20.0, 60), solver="harmonic")
    >>> f"{result.std('body_acc'):.3f} m/s^2"  # the fixed model's 0.112 at low frequency
    '0.112 m/s^2'
    """
    if options is None:
        options = MovingOptions(**option_fields)
    elif option_fields:
        raise TypeError("give either options or its fields as keywords, not both")
    if frequencies_hz is None:
        frequencies_hz = spectrum_grid(speed_mps, params.track.sleeper_spacing_m, spectrum)
    frequencies_hz = np.asarray(frequencies_hz, dtype=float)
    response, settings = moving_unit_response(
        params, speed_mps, frequencies_hz, options=options, channels=channels
    )
    settings.update(
        band_hz=[float(frequencies_hz[0]), float(frequencies_hz[-1])],
        n_freq=int(frequencies_hz.size),
    )
    return response.to_result(spectrum, settings=settings)
