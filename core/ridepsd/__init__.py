"""ridepsd: random vibration of a railway vehicle on an infinite periodic track.

Predicts one-sided per-Hz PSDs and standard deviations of car-body, bogie and wheel
accelerations, wheel-rail forces and rail, sleeper and ballast accelerations of a 10-dof
half vehicle on an infinite periodic rail/sleeper/ballast track under random vertical
irregularity, with the paper's method (pseudo-excitation, symplectic Floquet reduction,
periodic state transition matrix, Schur decomposition) and a harmonic-balance solver.

The entry points a user needs:

- parameters: :func:`default_parameters` (the paper's Tables 1-2), :func:`monitor_parameters`
  (the same with a damped rail), :func:`load_parameters` (a TOML file);
- inputs: :func:`spectrum_by_name` (FRA classes, German spectra), :func:`frequency_grid`,
  :data:`CHANNELS` (names and units of every response channel);
- one speed: :func:`predict_fixed` (fixed-vehicle comparator), :func:`predict_moving`
  (moving vehicle; :class:`MovingOptions` says how it is solved);
- many speeds, fast: :class:`Predictor` with its :class:`PredictorConfig`;
- results: :class:`SpectralResult` (PSDs, stds, period statistics, JSON, ``.plot()``).

The layers below are importable on their own: ``ridepsd.model``, ``ridepsd.solvers``,
``ridepsd.indicators``, ``ridepsd.online``, ``ridepsd.studies``, ``ridepsd.app``.
"""

from ridepsd._version import __version__
from ridepsd.errors import NotPreparedError, RidepsdWarning
from ridepsd.grids import frequency_grid
from ridepsd.model.channels import CHANNELS
from ridepsd.model.params import default_parameters, load_parameters, monitor_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd.results import SpectralResult
from ridepsd.solvers.fixed import predict_fixed
from ridepsd.solvers.moving import MovingOptions, predict_moving

__all__ = [
    "CHANNELS",
    "MovingOptions",
    "NotPreparedError",
    "Predictor",
    "PredictorConfig",
    "RidepsdWarning",
    "SpectralResult",
    "__version__",
    "default_parameters",
    "frequency_grid",
    "load_parameters",
    "monitor_parameters",
    "predict_fixed",
    "predict_moving",
    "spectrum_by_name",
]
