"""The vehicle learned from a reference run: its parameters, what the data cannot tell
apart, and what the learned model still misses.

**Model.** Section s, channel c, band b: the band mean P_scb is mu_scb chi²_nu / nu with
(:mod:`~ridepsd.estimation.parametric`)

    mu_scb(x, theta_s) = theta_s a_long,scb(x) + a_short,scb(x) + n_c,

x the natural logarithms of the parameters' factors against the base model
(:data:`~ridepsd.estimation.parametric.PARAMETERS`) and theta_s the section's roughness
scale: known (a track-recording run: ``thetas``) or estimated with x (the roughness is a
scale per section, the parameters change the spectra's shape and the channels' ratios).

**Estimate.** The maximum of the Gamma log-likelihood sum (nu/2)(-ln mu - P/mu) over
every band of every channel, plus a weak normal prior on x (standard deviation
``prior_sd_log``: a vehicle within a factor of ~1.6 of its drawing) that keeps the
directions the data do not see at the base; x bounded to ``factor_bounds``. Fisher
scoring, derivatives in x by central differences.

**Covariance.** The channels are driven by one irregularity, so their periodograms are
not independent and the likelihood above counts the same randomness several times
(a composite likelihood). Its covariance is the sandwich (H + P)^-1 (J + P) (H + P)^-1:
H the likelihood's Fisher information, P the prior's precision, J = sum_s G_s^T Sigma_s
G_s the variance of the score with the bands' covariance Sigma_s (Welch tables of the
estimator, the cross-channel ones of one irregularity through both channels' gains;
:func:`section_covariance`).

**Identifiability.** A parameter whose posterior variance is not below
``identifiable_ratio`` times its prior variance is reported as not identifiable, with
the best-determined product or ratio with one other parameter (a mass and the stiffness
it rides on: only their ratio shapes a transmissibility). The modes the spectra show
(:func:`ridepsd.model.vehicle.sprung_modes`) get their errors by the delta method; a
mode's frequency (damping ratio) counts as identified when its 95 % interval lies within
+-5 % (+-10 %) of the estimate (``IdentifyOptions.mode_tolerance``).

**Discrepancy.** What the identified model still misses, per channel: the residuals
e = ln(P / mu) + v / 2 (v the band's sampling variance, relative) of the reference
bands, and the random-effects variance tau_c² that makes sum e² / (v + tau²) equal its
degrees of freedom (Paule-Mandel). Later sections carry tau_c² in every band
(:attr:`~ridepsd.estimation.roughness.EstimatorOptions.discrepancy`): their intervals,
class probabilities and vehicle tests. Assumed: the model error of a band is the same
kind of error at every speed (exchangeable), independent between bands. In the
parameters' covariance it is persistent: the same in every reference section at one
speed, fading out over a tenth in ln speed (:data:`DISCREPANCY_SPEED_SCALE`), so that
a longer run at the same speeds does not average it away.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.stats

from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.models import GainSource
from ridepsd.estimation.parametric import (
    PARAMETERS,
    TRACK_KEYS,
    SectionModel,
    TransferGrid,
    apply_factors,
    parameter,
)
from ridepsd.estimation.roughness import EstimatorOptions, band_covariance
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.estimation.transmissibility import pair_groups
from ridepsd.model.channels import CAR_BODY_CHANNELS
from ridepsd.model.params import ModelParameters, format_parameters
from ridepsd.model.vehicle import SPRUNG_MODES, exciting_speeds, mode_excitation, sprung_modes
from ridepsd.results import pyplot

__all__ = [
    "IDENTIFICATION_SECTIONS",
    "IdentificationError",
    "IdentifyOptions",
    "VehicleIdentification",
    "carry_identification",
    "discrepancy_correlation",
    "identify_vehicle",
    "section_covariance",
]

CHANNEL_NAMES = {
    "body_acc": "car body",
    "body_front_acc": "car body (front)",
    "body_rear_acc": "car body (rear)",
    "bogie1_acc": "bogie",
    "bogie2_acc": "bogie 2",
    "bogie1_front_acc": "bogie (front end)",
    "wheel1_acc": "axle box",
}


# How a reference run is cut: sections of 400 m and car-body segments of 100 m, so that
# the car body's own modes (near 1 Hz) fall in its bands at the lower speeds (with 50 m
# segments in 200 m sections its lowest band with two bins is above 2 Hz at 60 km/h);
# with the cross-spectrum bogie -> car body (SectionOptions' default pairs: the secondary
# suspension's transmissibility, fitted with the bands) on 100 m segments at every speed
# (the run's 400 m sections hold three or more)
IDENTIFICATION_SECTIONS = SectionOptions(
    section_length_m=400.0,
    segment_length_m=dict.fromkeys(CAR_BODY_CHANNELS, 100.0),
    transmissibility_segment_m=100.0,
)


# speeds whose model errors are taken as related: the discrepancy of a band is the same
# in sections at one speed and unrelated beyond a factor exp(0.1) = 1.105 in speed
DISCREPANCY_SPEED_SCALE = 0.1
# a sprung mode reached by less than this share of the irregularity over the run (time-
# weighted, the wheelbase filtering of model.vehicle.mode_excitation) is named with the
# speeds that would excite it when the run does not identify it
EXCITATION_FLOOR = 0.25


class IdentificationError(ValueError):
    """A reference run from which the vehicle cannot be identified (too short, no
    channel, roughness unknown and not separable); the message says what is missing."""


@dataclass(frozen=True)
class IdentifyOptions:
    """How the vehicle is identified.

    Attributes
    ----------
    parameters : tuple of str, optional
        Keys of :data:`~ridepsd.estimation.parametric.PARAMETERS` to estimate; default:
        every vehicle parameter, and the railpad and ballast stiffness when an axle-box
        channel is measured.
    prior_sd_log : float
        Standard deviation of the prior of each ln factor (0.25: a factor 1.28, about
        twice the spread of a fleet built to +-20 % tolerances).
    factor_bounds : (float, float)
        Physical range of every factor against the base.
    identifiable_ratio : float
        Posterior / prior variance below which a parameter counts as identified.
    min_sections : int
        Fewer reference sections are refused.
    level : float
        Confidence level of the reported intervals.
    max_iterations : int
    mode_tolerance : (float, float)
        A mode's frequency (damping ratio) counts as identified when its interval at
        ``level`` lies within this relative distance of the estimate (+-5 %, +-10 %):
        a mode the reference run does not pin that closely is reported as not
        identified, with its interval, never as a number.
    bands_per_decade : int
        Band density of the fit (20: one-sixth-octave bands, 12 % wide; the estimator's
        one-third-octave bands, 26 % wide, average a resonance peak into one or two
        numbers).
    transmissibility : bool
        Fit the sections' cross-spectra as well (their transmissibilities,
        :mod:`~ridepsd.estimation.transmissibility`), where they carry them.
    """

    parameters: tuple | None = None
    prior_sd_log: float = 0.25
    factor_bounds: tuple = (0.25, 4.0)
    identifiable_ratio: float = 0.25
    min_sections: int = 3
    level: float = 0.95
    max_iterations: int = 60
    mode_tolerance: tuple = (0.05, 0.10)
    bands_per_decade: int = 20
    transmissibility: bool = True

    def __post_init__(self):
        if self.parameters is not None:
            for key in self.parameters:
                parameter(key)
        if not self.prior_sd_log > 0:
            raise ValueError(f"prior_sd_log = {self.prior_sd_log!r}: need > 0")
        low, high = self.factor_bounds
        if not 0 < low < 1 < high:
            raise ValueError(f"factor_bounds = {self.factor_bounds!r}: need 0 < low < 1 < high")
        if not 0 < self.identifiable_ratio < 1:
            raise ValueError(f"identifiable_ratio = {self.identifiable_ratio!r}: need 0..1")
        if not 0 < self.level < 1:
            raise ValueError(f"level = {self.level!r}: need 0..1")
        if len(self.mode_tolerance) != 2 or not all(0 < t < 1 for t in self.mode_tolerance):
            raise ValueError(f"mode_tolerance = {self.mode_tolerance!r}: need two values in 0..1")
        if not (isinstance(self.bands_per_decade, int) and self.bands_per_decade >= 3):
            raise ValueError(f"bands_per_decade = {self.bands_per_decade!r}: need an integer >= 3")


@dataclass(frozen=True)
class Estimate:
    """One identified quantity: value, its base value, the standard error of its
    logarithm, its interval at the options' level, and whether the data identify it."""

    name: str
    label: str
    value: float
    base: float
    se_log: float
    low: float
    high: float
    identifiable: bool

    @property
    def factor(self) -> float:
        return self.value / self.base

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "value": self.value,
            "base": self.base,
            "factor": self.factor,
            "se_log": self.se_log,
            "interval": [self.low, self.high],
            "identifiable": self.identifiable,
        }


@dataclass(frozen=True)
class VehicleIdentification:
    """What a reference run says about the vehicle.

    Attributes
    ----------
    base, params : ModelParameters
        The model the run was compared with, and the identified one (every estimated
        parameter at its estimate; the unidentified ones at their posterior mean, which
        reproduces the combination the data fixed).
    parameters : dict of str -> Estimate
        Per estimated parameter (key of :data:`PARAMETERS`).
    combinations : tuple of Estimate
        For each parameter not identified alone, the best-determined product or ratio
        with another one.
    modes : dict of str -> (Estimate, Estimate)
        :data:`~ridepsd.model.vehicle.SPRUNG_MODES` -> (frequency in Hz, damping ratio).
    covariance : ndarray (n, n)
        Of the ln factors, in the order of :attr:`parameters`.
    discrepancy : dict of str -> float
        Per channel tau_c, the model's error per band (ln scale) after identification.
    thetas : ndarray (n_sections,)
        The sections' roughness scales (given, or estimated).
    change_se_log : dict of str -> float
        Per parameter the standard error of its ln value with every other parameter
        held (sqrt(J_ii) / H_ii): how well the reference pins a change of that one
        element, which is what a later fault window is compared with (a parameter not
        identifiable alone, like a stiffness whose mass is unknown, can still be pinned
        against the rest of the identified car).
    messages : tuple of str
        What the data cannot identify, in words.
    sensors : str
        Channels and frequency ranges the identification used.
    residuals : dict
        Per channel: band centres (Hz), and per section the measured, identified and
        base band means (for :meth:`plot`).
    iterations : int
    mode_tolerance : (float, float)
        Of :class:`IdentifyOptions` (what "identified" means for a mode).
    change_bend_se : dict of str -> float
        Per suspension element kappa_e: a change of ln factor x is known against this
        reference to sqrt(change_se_log² + (kappa_e x)²). The other parameters' errors
        cancel in a small change (a healthy window reproduces the reference's spectra
        whatever they are) but bend a large one: a halved damper on a car whose bogie
        mass is 10 % off is not the same shape change as on the true car.
    parameter_se_log : dict of str -> float
        Per channel the standard error of its own ln roughness scale that the
        parameters' error causes, the mean over the reference sections: the same in
        every later section (:func:`carry_identification`).
    transmissibility : dict of str -> (float, float)
        Per secondary element (:data:`PAIR_ELEMENTS`) what the reference run's
        transmissibility alone reads against the identified car, the rest held: ln
        factor and its standard error (the run's speeds combined, widened by their
        scatter: :func:`_pair_reading`): what a fault window's own transmissibility
        reading is compared with. Empty without the pair.
    """

    base: ModelParameters
    params: ModelParameters
    parameters: dict
    combinations: tuple
    modes: dict
    covariance: np.ndarray
    discrepancy: dict
    thetas: np.ndarray
    change_se_log: dict
    messages: tuple
    sensors: str
    residuals: dict = field(repr=False, compare=False)
    iterations: int = 0
    parameter_se_log: dict = field(default_factory=dict)
    change_bend_se: dict = field(default_factory=dict)
    mode_tolerance: tuple = field(default_factory=lambda: IdentifyOptions().mode_tolerance)
    transmissibility: dict = field(default_factory=dict)

    def estimator_options(self, options: EstimatorOptions | None = None) -> EstimatorOptions:
        """``options`` carrying this identification's model discrepancy and its
        parameters' error (:func:`carry_identification`)."""
        return carry_identification(
            options or EstimatorOptions(), self.discrepancy, self.parameter_se_log
        )

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "sensors": self.sensors,
            "parameters": {k: e.to_dict() for k, e in self.parameters.items()},
            "combinations": [e.to_dict() | {"name": e.name} for e in self.combinations],
            "modes": {
                name: {"frequency_hz": f.to_dict(), "damping_ratio": z.to_dict()}
                for name, (f, z) in self.modes.items()
            },
            "discrepancy_ln": dict(self.discrepancy),
            "parameter_se_log": dict(self.parameter_se_log),
            "thetas": self.thetas.tolist(),
            "not_identifiable": list(self.messages),
            "iterations": self.iterations,
        }

    def identification_table(self) -> dict:
        """The ``[identification]`` table of the parameter file (what the fault
        diagnosis and the estimator read back): per parameter its factor against the
        base, ln standard error, identifiability, ``change_se_log`` and (elements)
        ``change_bend_se``; per channel the discrepancy and the parameters' error of its
        level (:attr:`parameter_se_log`)."""
        return {
            "sensors": self.sensors,
            "parameters": {
                k: {
                    "factor": e.factor,
                    "se_log": e.se_log,
                    "change_se_log": self.change_se_log[k],
                    **(
                        {"change_bend_se": self.change_bend_se[k]}
                        if k in self.change_bend_se
                        else {}
                    ),
                    **(
                        dict(
                            zip(
                                ("transmissibility_log", "transmissibility_se_log"),
                                self.transmissibility[k],
                                strict=True,
                            )
                        )
                        if k in self.transmissibility
                        else {}
                    ),
                    "identifiable": e.identifiable,
                }
                for k, e in self.parameters.items()
            },
            "discrepancy": dict(self.discrepancy),
            "parameter_se_log": dict(self.parameter_se_log),
            "not_identifiable": list(self.messages),
        }

    def write(self, out_dir) -> list[Path]:
        """``params.toml`` (the identified vehicle, for ``--params``), ``identification.json``
        and ``identification.png`` in ``out_dir``; returns the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        toml = out / "params.toml"
        toml.write_text(
            format_parameters(
                self.params,
                header="Identified from a reference run by ridepsd identify.",
                identification=self.identification_table(),
            )
        )
        summary = out / "identification.json"
        summary.write_text(json.dumps(self.to_dict(), indent=1))
        figure = out / "identification.png"
        self.plot(figure)
        return [toml, summary, figure]

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        out = [f"identified from {self.sensors}:"]
        for e in self.parameters.values():
            text = (
                f"  {e.label:24s} {e.factor:6.3f} x base [{e.low / e.base:.3f}, "
                f"{e.high / e.base:.3f}]"
                if e.identifiable
                else f"  {e.label:24s} not identifiable"
            )
            out.append(text)
        for e in self.combinations:
            out.append(
                f"  {e.label:24s} {e.factor:6.3f} x base [{e.low / e.base:.3f}, "
                f"{e.high / e.base:.3f}]" + ("" if e.identifiable else " (not identifiable)")
            )
        for name, (f, z) in self.modes.items():
            f_tol, z_tol = self.mode_tolerance
            out.append(
                f"  {name.replace('_', ' '):24s} {_mode_text(f, 'Hz', f_tol)}, damping ratio "
                f"{_mode_text(z, '', z_tol)}"
            )
        out.append(
            "  model discrepancy per band: "
            + ", ".join(f"{c} {10 / np.log(10) * t:.2f} dB" for c, t in self.discrepancy.items())
        )
        out += [f"  {m}" for m in self.messages]
        return out

    def plot(self, path=None):
        """Per channel: measured band spectra of every reference section against the
        identified and the base model (means over the sections at the measured
        roughness), and the residuals in dB."""
        plt = pyplot(headless=path is not None)
        names = list(self.residuals)
        fig, axes = plt.subplots(
            2,
            max(len(names), 1),
            figsize=(4.4 * max(len(names), 1), 6.2),
            squeeze=False,
            gridspec_kw={"height_ratios": [3, 1.4]},
        )
        for k, name in enumerate(names):
            top, bottom = axes[0, k], axes[1, k]
            data = self.residuals[name]
            for i, (centre, measured, fitted, base) in enumerate(data):
                top.plot(
                    centre, measured, ".", color="0.5", ms=3, label="measured" if i == 0 else None
                )
                top.plot(
                    centre, fitted, "-", color="C0", lw=0.8, label="identified" if i == 0 else None
                )
                top.plot(
                    centre, base, "--", color="C3", lw=0.8, label="base model" if i == 0 else None
                )
                bottom.plot(centre, 10 * np.log10(measured / fitted), ".", color="C0", ms=3)
                bottom.plot(centre, 10 * np.log10(measured / base), "x", color="C3", ms=3)
            for ax in (top, bottom):
                ax.set_xscale("log")
                ax.grid(True, which="both", alpha=0.3)
            top.set_yscale("log")
            top.set_title(CHANNEL_NAMES.get(name, name), fontsize=9)
            bottom.axhline(0.0, color="k", lw=0.6)
            bottom.set_xlabel("band centre (Hz)")
            bottom.set_ylabel("measured / model (dB)")
        axes[0, 0].set_ylabel("band PSD ((m/s²)²/Hz)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("reference run: measured vs identified (o) and base (x) model", fontsize=10)
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig


def _mode_text(e: Estimate, unit: str, tolerance: float) -> str:
    """``0.953 Hz [0.935, 0.971]``, or ``0.955 Hz [0.903, 1.011] (not identified to
    +-5 %)`` when the interval is wider than the mode tolerance."""
    unit = f" {unit}" if unit else ""
    text = f"{e.value:.3f}{unit} [{e.low:.3f}, {e.high:.3f}]"
    return text if e.identifiable else f"{text} (not identified to +-{100 * tolerance:.0f} %)"


def _default_keys(channels) -> tuple:
    wheel = any(c.startswith("wheel") for c in channels)
    return tuple(p.key for p in PARAMETERS if wheel or p.key not in TRACK_KEYS)


def section_covariance(
    model: SectionModel, theta: float, mu: dict, discrepancy: dict | None = None
) -> np.ndarray:
    """Covariance (N, N) of every band mean of ``model``'s section (channels in order),
    at roughness scale ``theta`` and band means ``mu`` ({channel: (n_b,)}); with
    ``discrepancy`` ({channel: tau}) each band's variance gains tau² mu².

    The estimator's Welch tables at the base give each channel's covariance and, on one
    bin grid, the cross-channel one (the statistics of their cross-spectrum,
    :meth:`~ridepsd.estimation.spectra.WelchCovariance.coherent_with`). Two channels on
    different grids (one irregularity seen through two windows) correlate their bands'
    relative spreads by the share of frequency the bands have in common, overlap /
    sqrt(width_i width_j): 1 for one band of both, 1 / sqrt(2) for one bin inside a bin
    twice as wide. That rule and the grids' own tables are two approximations that do not
    make one covariance together (the relative covariance's least eigenvalue reached
    -0.15 of its largest with three channels), so the correlation matrix is projected on
    the positive semidefinite ones: eigenvalues below zero set to zero, the diagonal
    restored to one, the bands' variances kept. Scaled to ``mu`` by the ratio of the band
    means to the base's."""
    bands, scale, grids = [], [], []
    for name, c in model.channels.items():
        bands += list(c.bands)
        scale.append(mu[name] / (theta * c.base_long + c.base_short + c.noise))
        spectrum = c.bands[0].covariance.spectrum
        grids += [(spectrum.nperseg, spectrum.sample_rate_hz)] * len(c.bands)
    cov = band_covariance(bands, theta)
    sd = np.sqrt(np.diag(cov))
    lower = np.array([b.lower_hz for b in bands])
    upper = np.array([b.upper_hz for b in bands])
    overlap = np.clip(np.minimum.outer(upper, upper) - np.maximum.outer(lower, lower), 0.0, None)
    shared = overlap / np.sqrt(np.outer(upper - lower, upper - lower)) * np.outer(sd, sd)
    grid = np.unique(np.array(grids), axis=0, return_inverse=True)[1].ravel()
    if grid.max() > 0:
        cov = _semidefinite(np.where(grid[:, None] != grid[None, :], shared, cov))
    r = np.concatenate(scale)
    cov = cov * np.outer(r, r)
    if discrepancy:
        tau = model.per_band(discrepancy)
        mu_all = np.concatenate([mu[n] for n in model.channels])
        cov[np.diag_indices_from(cov)] += (tau * mu_all) ** 2
    return cov


def _semidefinite(cov: np.ndarray) -> np.ndarray:
    """The covariance with the same variances whose correlation matrix is the nearest
    positive semidefinite one by clipping (eigenvalues below zero set to zero, the
    diagonal rescaled to one)."""
    sd = np.sqrt(np.diag(cov))
    safe = np.where(sd > 0, sd, 1.0)
    values, vectors = np.linalg.eigh(cov / np.outer(safe, safe))
    if values[0] >= 0:
        return cov
    clipped = (vectors * np.maximum(values, 0.0)) @ vectors.T
    d = np.sqrt(np.clip(np.diag(clipped), 1e-300, None))
    return clipped / np.outer(d, d) * np.outer(sd, sd)


@dataclass
class _Problem:
    """The flat band arrays of a reference run and how to evaluate them."""

    models: list
    keys: tuple
    known: list  # per section: theta or None
    unknown: list  # positions of the sections whose theta is estimated
    pairs: list = field(default_factory=list)  # transmissibility.PairGroup
    transfer: TransferGrid | None = None

    def __post_init__(self):
        self.measured = np.concatenate(
            [c.measured for m in self.models for c in m.channels.values()]
        )
        self.dof = np.concatenate([c.dof for m in self.models for c in m.channels.values()])
        self.section_of = np.concatenate(
            [
                np.full(c.measured.size, s)
                for s, m in enumerate(self.models)
                for c in m.channels.values()
            ]
        )
        self.channel_of = np.concatenate(
            [np.full(c.measured.size, n) for m in self.models for n, c in m.channels.items()]
        )

    def thetas(self, phi: np.ndarray) -> list:
        out = list(self.known)
        for k, s in enumerate(self.unknown):
            out[s] = float(np.exp(phi[k]))
        return out

    def evaluate(self, x: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        factors = dict(zip(self.keys, np.exp(x), strict=True))
        mu, long = [], []
        for model, theta in zip(self.models, self.thetas(phi), strict=True):
            for m, ml in model.expected(theta, factors).values():
                mu.append(m)
                long.append(ml)
        return np.concatenate(mu), np.concatenate(long)

    def pair_residual(self, x: np.ndarray) -> np.ndarray:
        """(M,) the transmissibilities' scaled residuals (:meth:`PairGroup.residual`)."""
        if not self.pairs:
            return np.zeros(0)
        transfers = self.transfer.transfers(dict(zip(self.keys, np.exp(x), strict=True)))
        return np.concatenate([g.residual(transfers) for g in self.pairs])

    def pair_jacobian(self, x: np.ndarray, step=0.01) -> np.ndarray:
        """d residual / d x: (M, n_x), central differences."""
        columns = []
        for i in range(x.size):
            up, down = x.copy(), x.copy()
            up[i] += step
            down[i] -= step
            columns.append((self.pair_residual(up) - self.pair_residual(down)) / (2 * step))
        return np.column_stack(columns) if columns else np.zeros((0, 0))

    def derivatives(self, x, phi, mu, long, step=0.01) -> np.ndarray:
        """d ln mu / d (x, phi): (N, n_x + n_phi)."""
        columns = []
        for i in range(x.size):
            up, down = x.copy(), x.copy()
            up[i] += step
            down[i] -= step
            columns.append(
                (np.log(self.evaluate(up, phi)[0]) - np.log(self.evaluate(down, phi)[0]))
                / (2 * step)
            )
        for s in self.unknown:
            columns.append(np.where(self.section_of == s, long / mu, 0.0))
        return np.column_stack(columns) if columns else np.zeros((mu.size, 0))


def _nll(problem: _Problem, x, phi, precision) -> float:
    mu, _ = problem.evaluate(x, phi)
    if np.any(~(mu > 0)):
        return np.inf
    r = problem.pair_residual(x)
    return float(
        np.sum(0.5 * problem.dof * (np.log(mu) + problem.measured / mu))
        + 0.5 * r @ r
        + 0.5 * x @ (precision * x)
    )


def _fit(problem: _Problem, options: IdentifyOptions):
    n_x, n_phi = len(problem.keys), len(problem.unknown)
    precision = np.full(n_x, 1.0 / options.prior_sd_log**2)
    bounds = np.log(options.factor_bounds)
    x = np.zeros(n_x)
    phi = np.zeros(n_phi)
    # start each unknown roughness at the median of its bands' moment estimates with the
    # base model, over the bands the roughness dominates (a sum over every band let the
    # axle box's short-wave part, where the base model overstates it, push the scale to
    # its floor)
    if n_phi:
        mu, long = problem.evaluate(x, phi)
        for k, s in enumerate(problem.unknown):
            inside = (problem.section_of == s) & (long >= 0.5 * mu)
            if not inside.any():
                inside = problem.section_of == s
            ratio = (problem.measured[inside] - (mu - long)[inside]) / long[inside]
            phi[k] = np.log(max(float(np.median(ratio)), 1e-3))
    value = _nll(problem, x, phi, precision)
    iterations = 0
    while iterations < options.max_iterations:
        iterations += 1
        mu, long = problem.evaluate(x, phi)
        d = problem.derivatives(x, phi, mu, long)
        w = 0.5 * problem.dof
        gradient = d.T @ (w * (1.0 - problem.measured / mu))
        gradient[:n_x] += precision * x
        info = (d * w[:, None]).T @ d
        info[np.arange(n_x), np.arange(n_x)] += precision
        if problem.pairs:
            r, jr = problem.pair_residual(x), problem.pair_jacobian(x)
            gradient[:n_x] += jr.T @ r
            info[:n_x, :n_x] += jr.T @ jr
        step = -np.linalg.solve(info, gradient)
        step = np.clip(step, -0.5, 0.5)
        improved = False
        for _ in range(12):
            new_x = np.clip(x + step[:n_x], *bounds)
            new_phi = phi + step[n_x:]
            new_value = _nll(problem, new_x, new_phi, precision)
            if new_value <= value + 1e-9:
                improved = True
                break
            step *= 0.5
        if not improved:
            break
        change = max(
            np.max(np.abs(new_x - x), initial=0.0), np.max(np.abs(new_phi - phi), initial=0.0)
        )
        x, phi, value = new_x, new_phi, new_value
        if change < 1e-5:
            break
    return x, phi, precision, iterations


def _sandwich(problem: _Problem, x, phi, precision, d, discrepancy=None):
    """(H + P)^-1 (J + P) (H + P)^-1 over (x, phi) and each parameter's error with the
    others held; ``d``: d ln mu / d (x, phi) there (:meth:`_Problem.derivatives`);
    ``discrepancy`` ({channel: tau}) adds to the score's variance as a persistent error
    (:func:`_discrepancy_score_variance`)."""
    n_x = x.size
    mu, _ = problem.evaluate(x, phi)
    w = 0.5 * problem.dof
    h = (d * w[:, None]).T @ d
    j = np.zeros_like(h)
    factors = dict(zip(problem.keys, np.exp(x), strict=True))
    thetas = problem.thetas(phi)
    scores = []
    for s, model in enumerate(problem.models):
        inside = problem.section_of == s
        expected = model.expected(thetas[s], factors)
        mu_s = {n: e[0] for n, e in expected.items()}
        sigma = section_covariance(model, thetas[s], mu_s)
        g = d[inside] * (w[inside] / mu[inside])[:, None]
        j += g.T @ sigma @ g
        scores.append(g)
    if discrepancy:
        j += _discrepancy_score_variance(problem, scores, mu, discrepancy)
    if problem.pairs:
        # the transmissibilities' own information, taken as independent of the bands'
        # (T^ is the part of the car body coherent with the bogie, a ratio the roughness
        # cancels from); its score's variance scaled by each group's chi² per degree of
        # freedom where above 1 (what the model does not explain there)
        jr = problem.pair_jacobian(x)
        r = problem.pair_residual(x)
        h[:n_x, :n_x] += jr.T @ jr
        start = 0
        for g in problem.pairs:
            rows = slice(start, start + 2 * g.t_hat.size)
            start = rows.stop
            excess = max(1.0, float(r[rows] @ r[rows]) / (2 * g.t_hat.size))
            j[:n_x, :n_x] += excess * jr[rows].T @ jr[rows]
    prior = np.zeros_like(h)
    prior[np.arange(n_x), np.arange(n_x)] = precision
    inverse = np.linalg.pinv(h + prior)
    covariance = inverse @ (j + prior) @ inverse
    # one parameter moved with the others held: sqrt(J_ii) / H_ii (what a later window
    # compares a single element's change with)
    diagonal = np.diag(h)[:n_x]
    change = np.sqrt(np.diag(j)[:n_x]) / np.where(diagonal > 0, diagonal, np.nan)
    return covariance, change


def _discrepancy_score_variance(problem: _Problem, scores, mu, discrepancy) -> np.ndarray:
    """Variance of the score that the model's discrepancy causes: tau_c mu_b in every band,
    independent between bands and channels but persistent between sections, correlated
    by their speeds' closeness (:func:`discrepancy_correlation`; one speed: the same
    error in every section; the model errs by frequency and speed, not by the stretch of
    track). ``scores``: per section d score / d P of its bands."""
    tau = np.array([discrepancy.get(str(n), 0.0) for n in problem.channel_of])
    rows: dict[tuple, list] = {}
    for s, (model, g) in enumerate(zip(problem.models, scores, strict=True)):
        inside = np.flatnonzero(problem.section_of == s)
        speed = model.section.speed_mps
        for key, k, row in zip(model.band_keys, inside, g, strict=True):
            rows.setdefault(key, []).append((speed, row * tau[k] * mu[k]))
    j = np.zeros((scores[0].shape[1],) * 2)
    for members in rows.values():
        rho = discrepancy_correlation([m[0] for m in members])
        r = np.array([m[1] for m in members])
        j += r.T @ rho @ r
    return j


def discrepancy_correlation(speeds_mps) -> np.ndarray:
    """Correlation (n, n) of one band's model discrepancy between sections at
    ``speeds_mps`` (n,): max(0, 1 - |ln(v / v')| / DISCREPANCY_SPEED_SCALE).

    Examples
    --------
    >>> discrepancy_correlation([30.0, 30.0, 31.5, 60.0]).round(2)
    array([[1.  , 1.  , 0.51, 0.  ],
           [1.  , 1.  , 0.51, 0.  ],
           [0.51, 0.51, 1.  , 0.  ],
           [0.  , 0.  , 0.  , 1.  ]])
    """
    speeds = np.log(np.asarray(speeds_mps, dtype=float))
    apart = np.abs(speeds[:, None] - speeds[None, :])
    return np.clip(1.0 - apart / DISCREPANCY_SPEED_SCALE, 0.0, 1.0)


def _estimate(name, label, value, base, se_log, z, identifiable) -> Estimate:
    return Estimate(
        name=name,
        label=label,
        value=float(value),
        base=float(base),
        se_log=float(se_log),
        low=float(value * np.exp(-z * se_log)),
        high=float(value * np.exp(z * se_log)),
        identifiable=bool(identifiable),
    )


def _mode_values(params: ModelParameters) -> np.ndarray:
    modes = sprung_modes(params.vehicle)
    return np.log(np.array([v for name in SPRUNG_MODES for v in modes[name]]))


# the sensors that see a pitch, and the one to add when none of them is in the record
_PITCH_SENSORS = {
    "body_pitch_inertia": (
        ("body_front_acc", "body_rear_acc", "body_pitch_acc"),
        "a car-body sensor above a bogie pivot (body_front_acc) sees the pitch",
    ),
    "bogie_pitch_inertia": (
        ("bogie1_front_acc",),
        "a bogie-frame sensor above wheelset 1 (bogie1_front_acc) sees the pitch",
    ),
}


def _hint(key: str, models) -> str:
    """What sensor would see ``key``, when no channel of the record does ('' else)."""
    sensors, hint = _PITCH_SENSORS.get(key, ((), ""))
    seen = {name for model in models for name in model.channels}
    return f" ({hint})" if sensors and not seen & set(sensors) else ""


def _excitation_hint(mode: str, frequency_hz: float, vehicle, models) -> list[str]:
    """A line saying that the run's speeds hardly excite ``mode`` (its time-weighted
    :func:`~ridepsd.model.vehicle.mode_excitation` below :data:`EXCITATION_FLOOR`) and
    at which speeds it would be excited fully; none when they excite it."""
    speeds = np.array([m.section.speed_mps for m in models])
    seconds = np.array([(m.section.end_m - m.section.start_m) for m in models]) / speeds
    share = float(np.sum(seconds * mode_excitation(vehicle, mode, frequency_hz, speeds)))
    share /= float(np.sum(seconds))
    if share >= EXCITATION_FLOOR:
        return []
    body = mode.startswith("body")
    supports = (
        f"the bogies {vehicle.bogie_spacing_m:g} m apart"
        if body
        else f"the wheelsets {vehicle.wheelset_spacing_m:g} m apart"
    )
    label = ("car-body " if body else "bogie ") + mode.split("_")[1]
    run = ", ".join(f"{v:.0f}" for v in sorted({round(v * 3.6) for v in speeds}))
    better = exciting_speeds(vehicle, mode, frequency_hz, float(speeds.max()))
    *faster, slowest = [f"{v * 3.6:.0f}" for v in better]  # three speeds
    advice = f"{', '.join(faster)} or {slowest}"
    return [
        f"{label} ({frequency_hz:.2f} Hz) hardly excited at this run's speeds ({run} km/h: "
        f"{100 * share:.0f} % of the irregularity reaches it, {supports} cancel it); a "
        f"stretch at {advice} km/h would excite it fully"
    ]


def _sensors(models) -> str:
    ranges: dict[str, list[float]] = {}
    for model in models:
        for name, c in model.channels.items():
            low = min(b.lower_hz for b in c.bands)
            high = max(b.upper_hz for b in c.bands)
            got = ranges.setdefault(name, [low, high])
            got[0], got[1] = min(got[0], low), max(got[1], high)
    return " + ".join(
        f"{CHANNEL_NAMES.get(n, n)} {lo:.2g}-{hi:.3g} Hz" for n, (lo, hi) in ranges.items()
    )


def identify_vehicle(
    sections,
    gains: GainSource,
    params: ModelParameters,
    *,
    thetas=None,
    estimator: EstimatorOptions | None = None,
    options: IdentifyOptions | None = None,
) -> VehicleIdentification:
    """The vehicle's parameters from the Welch spectra of a reference run.

    Parameters
    ----------
    sections : list of SectionSpectra
        The reference run (:func:`ridepsd.estimation.spectra.section_spectra`).
    gains : callable
        Gain source of the base model (``params``), e.g.
        :func:`ridepsd.estimation.models.moving_gains`.
    params : ModelParameters
        The base model (the vehicle's drawing).
    thetas : sequence of float or None, optional
        Per section its known roughness scale A_v / A_v(configured), or None where
        unknown; None for all: the roughness is estimated with the parameters.
    estimator : EstimatorOptions, optional
        Spectrum, noise floors and band limits (as the estimator's); bands of a single
        bin are used here (``min_bins = 1``: the car body's lowest bands).
    options : IdentifyOptions, optional

    Returns
    -------
    VehicleIdentification

    Raises
    ------
    IdentificationError
        Too few sections, no usable channel, or unknown roughness that the data cannot
        separate from the vehicle.

    Examples
    --------
    A vehicle whose secondary damper is 30 % softer than its drawing, two speeds of a
    synthetic reference run with the roughness known (the channels with their phases, so
    that their cross-spectrum carries the transmissibility bogie -> car body):

    >>> from ridepsd import monitor_parameters
    >>> from ridepsd.estimation.models import fixed_gains
    >>> from ridepsd.estimation.parametric import apply_factors
    >>> from ridepsd.estimation.spectra import section_spectra
    >>> from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
    >>> base = monitor_parameters()
    >>> car = apply_factors(base, {"secondary_damping": 0.7})
    >>> route = [RouteSection(20.0, 1.0)] * 4 + [RouteSection(40.0, 1.0)] * 4
    >>> channels = ("body_acc", "bogie1_acc")
    >>> record, truth = synthesize_route(route, fixed_gains(car), channels=channels,
    ...                                  noise_psd=DEFAULT_NOISE_PSD, seed=3, phase=(car, None))
    >>> estimator = EstimatorOptions(noise_psd=DEFAULT_NOISE_PSD)
    >>> found = identify_vehicle(section_spectra(record), fixed_gains(base), base,
    ...                          thetas=truth.theta, estimator=estimator)
    >>> damping = found.parameters["secondary_damping"]
    >>> damping.identifiable, bool(damping.low / damping.base < 0.7 < damping.high / damping.base)
    (True, True)
    """
    options = options or IdentifyOptions()
    estimator = dataclasses.replace(
        estimator or EstimatorOptions(), min_bins=1, bands_per_decade=options.bands_per_decade
    )
    sections = list(sections)
    thetas = [None] * len(sections) if thetas is None else list(thetas)
    if len(thetas) != len(sections):
        raise IdentificationError(
            f"{len(thetas)} roughness values for {len(sections)} reference sections"
        )
    for t in thetas:
        if t is not None and not (np.isfinite(t) and t > 0):
            raise IdentificationError(f"reference roughness scale {t!r}: need a finite value > 0")
    kept = [(s, t) for s, t in zip(sections, thetas, strict=True) if s.spectra]
    if len(kept) < options.min_sections:
        raise IdentificationError(
            f"reference run too short: {len(kept)} usable section(s), need at least "
            f"{options.min_sections}"
        )
    sections, thetas = [s for s, _ in kept], [t for _, t in kept]
    channels = sorted({name for s in sections for name in s.spectra})
    vehicle_channels = tuple(c for c in channels if c in CHANNEL_NAMES)
    if not vehicle_channels:
        raise IdentificationError(
            f"no vehicle channel in the reference run (got {channels or 'none'}); "
            f"need some of {', '.join(CHANNEL_NAMES)}"
        )
    keys = tuple(options.parameters or _default_keys(vehicle_channels))
    transfer = TransferGrid(params, vehicle_channels)
    models, known = [], []
    for section, theta in zip(sections, thetas, strict=True):
        model = SectionModel(section, gains, transfer, estimator, params)
        if model.channels:
            models.append(model)
            known.append(theta)
    if len(models) < options.min_sections:
        raise IdentificationError(
            f"reference run too short: {len(models)} section(s) with usable bands, need at "
            f"least {options.min_sections}"
        )
    _warn_thin(models, vehicle_channels)
    unknown = [s for s, t in enumerate(known) if t is None]
    pairs = (
        pair_groups([m.section for m in models], transfer, estimator.track, estimator.noise_psd)
        if options.transmissibility
        else []
    )
    problem = _Problem(models, keys, known, unknown, pairs, transfer)
    x, phi, precision, iterations = _fit(problem, options)
    unexplained = _unexplained_pairs(problem, x)
    if unexplained:
        warnings.warn(
            f"{unexplained}: the transmissibility left out of the identification",
            IdentificationWarning,
            stacklevel=2,
        )
        problem = _Problem(models, keys, known, unknown)
        x, phi, precision, iterations = _fit(problem, options)
    discrepancy, residuals = _discrepancy(problem, x, phi, len(keys) + len(unknown))
    # the parameters' errors with what the model still misses in every band
    mu, long = problem.evaluate(x, phi)
    d = problem.derivatives(x, phi, mu, long)
    covariance, change = _sandwich(problem, x, phi, precision, d, discrepancy)
    n_x = len(keys)
    if unknown:
        se_phi = np.sqrt(np.diag(covariance)[n_x:])
        if np.any(~np.isfinite(se_phi)) or np.max(se_phi) > 1.0:
            raise IdentificationError(
                "the reference roughness is unknown and cannot be told from the vehicle with "
                f"these channels ({', '.join(vehicle_channels)}): give the known A_v of some "
                "sections (--reference SECTION:A_V) or add a channel"
            )
    fit = _Fit(
        x=x,
        phi=phi,
        covariance=covariance,
        change=change,
        iterations=iterations,
        discrepancy=discrepancy,
        residuals=residuals,
        sensitivity=(long / mu, d[:, :n_x]),
    )
    return _result(problem, fit, params, options)


# a transmissibility whose fit leaves more than this chi² per degree of freedom is not
# what the model describes (channels recorded out of step, of opposite sign, or
# synthesised without their phases): 2 n bins of a right model scatter as chi²_2n / 2n,
# 1 +- 0.2 for 50 bins
MAX_PAIR_CHI2 = 3.0


def _unexplained_pairs(problem: _Problem, x: np.ndarray) -> str:
    """A line naming the channel pairs whose fitted transmissibility the model does not
    explain (chi² per degree of freedom above :data:`MAX_PAIR_CHI2`), '' when none."""
    if not problem.pairs:
        return ""
    transfers = problem.transfer.transfers(dict(zip(problem.keys, np.exp(x), strict=True)))
    chi2: dict = {}
    for g in problem.pairs:
        r = g.residual(transfers)
        key = (g.members[0].cross.x, g.members[0].cross.y)
        total, dof = chi2.get(key, (0.0, 0))
        chi2[key] = (total + float(r @ r), dof + r.size)
    bad = [
        f"{CHANNEL_NAMES.get(y, y)} against {CHANNEL_NAMES.get(x, x)} chi² {total / dof:.1f} "
        "per degree of freedom"
        for (x, y), (total, dof) in chi2.items()
        if total / dof > MAX_PAIR_CHI2
    ]
    if not bad:
        return ""
    return (
        "the cross-spectrum of "
        + "; ".join(bad)
        + " after the fit: not the model's (channels out of step or of opposite sign, or "
        "a record synthesised without the channels' phases)"
    )


def _warn_thin(models, channels) -> None:
    speeds = np.array([m.section.speed_mps for m in models])
    if np.ptp(speeds) < 0.1 * speeds.mean():
        warnings.warn(
            f"reference run at one speed only ({speeds.mean() * 3.6:.0f} km/h): the "
            "wheelbase filtering cannot be told from the suspension; more parameters will "
            "read as not identifiable",
            IdentificationWarning,
            stacklevel=3,
        )
    for name in channels:
        present = sum(name in m.channels for m in models)
        if present < 0.5 * len(models):
            warnings.warn(
                f"channel {name} usable in {present} of {len(models)} reference sections "
                "(missing, saturated or stalled elsewhere)",
                IdentificationWarning,
                stacklevel=3,
            )


@dataclass(frozen=True)
class _Fit:
    """What the fit of a reference run found: the log factors ``x`` and log roughness
    scales ``phi`` of the unknown sections, their ``covariance`` (sandwich, the
    discrepancy included), each parameter's ``change`` error (log), the Gauss-Newton
    ``iterations``, the per-channel ``discrepancy`` and the plot's ``residuals``;
    ``sensitivity``: (d ln mu / d ln theta, d ln mu / dx) of every band at the fit."""

    x: np.ndarray
    phi: np.ndarray
    covariance: np.ndarray
    change: np.ndarray
    iterations: int
    discrepancy: dict
    residuals: dict
    sensitivity: tuple


def _result(problem, fit: _Fit, params, options) -> VehicleIdentification:
    """The :class:`VehicleIdentification` of ``fit``."""
    x, phi, covariance, change = fit.x, fit.phi, fit.covariance, fit.change
    discrepancy, residuals, iterations = fit.discrepancy, fit.residuals, fit.iterations
    t, d = fit.sensitivity
    keys = problem.keys
    n_x = len(keys)
    z = scipy.stats.norm.ppf(0.5 + options.level / 2)
    prior_var = options.prior_sd_log**2
    cov_x = covariance[:n_x, :n_x]
    identified = apply_factors(params, dict(zip(keys, np.exp(x), strict=True)))
    estimates, messages = {}, []
    sensors = _sensors(problem.models)
    for i, key in enumerate(keys):
        p = parameter(key)
        se = float(np.sqrt(max(cov_x[i, i], 0.0)))
        ok = cov_x[i, i] < options.identifiable_ratio * prior_var
        base = getattr(getattr(params, p.group), p.attr)
        estimates[key] = _estimate(key, p.label, base * np.exp(x[i]), base, se, z, ok)
    combinations = []
    for i, key in enumerate(keys):
        if estimates[key].identifiable:
            continue
        best = None
        for j in range(len(keys)):
            if j == i:
                continue
            for sign in (+1.0, -1.0):
                variance = cov_x[i, i] + cov_x[j, j] + 2 * sign * cov_x[i, j]
                if best is None or variance < best[0]:
                    best = (variance, j, sign)
        label = parameter(key).label
        if best is None:
            messages.append(f"{label} not identifiable from {sensors}{_hint(key, problem.models)}")
            continue
        variance, j, sign = best
        other = parameter(keys[j]).label
        name = f"{key}*{keys[j]}" if sign > 0 else f"{key}/{keys[j]}"
        text = f"{label} x {other}" if sign > 0 else f"{label} / {other}"
        ok = variance < options.identifiable_ratio * prior_var * 2
        value = float(np.exp(x[i] + sign * x[j]))
        combinations.append(_estimate(name, text, value, 1.0, np.sqrt(max(variance, 0)), z, ok))
        messages.append(
            f"{label} not identifiable from {sensors}"
            + (f"; only {text} is ({value:.3f} x base)" if ok else "")
            + _hint(key, problem.models)
        )
    # modes: delta method in ln space
    base_modes = _mode_values(params)
    fitted_modes = _mode_values(identified)
    jac = np.zeros((base_modes.size, n_x))
    for i in range(n_x):
        up, down = x.copy(), x.copy()
        up[i] += 0.01
        down[i] -= 0.01
        plus = _mode_values(apply_factors(params, dict(zip(keys, np.exp(up), strict=True))))
        minus = _mode_values(apply_factors(params, dict(zip(keys, np.exp(down), strict=True))))
        jac[:, i] = (plus - minus) / 0.02
    mode_cov = jac @ cov_x @ jac.T
    modes = {}
    for k, name in enumerate(SPRUNG_MODES):
        pair = []
        for q, quantity in enumerate(("frequency", "damping ratio")):
            row = 2 * k + q
            var = mode_cov[row, row]
            ok = bool(z * np.sqrt(max(var, 0.0)) <= np.log1p(options.mode_tolerance[q]))
            pair.append(
                _estimate(
                    f"{name}_{quantity.replace(' ', '_')}",
                    f"{name.replace('_', ' ')} {quantity}",
                    np.exp(fitted_modes[row]),
                    np.exp(base_modes[row]),
                    np.sqrt(max(var, 0.0)),
                    z,
                    ok,
                )
            )
        modes[name] = tuple(pair)
        if not (pair[0].identifiable and pair[1].identifiable):
            messages += _excitation_hint(name, pair[0].value, params.vehicle, problem.models)
    thetas = np.array(problem.thetas(phi), dtype=float)
    return VehicleIdentification(
        base=params,
        params=identified,
        parameters=estimates,
        combinations=tuple(combinations),
        modes=modes,
        covariance=cov_x,
        discrepancy=discrepancy,
        thetas=thetas,
        change_se_log=dict(zip(keys, np.nan_to_num(change, nan=np.inf).tolist(), strict=True)),
        messages=tuple(messages),
        sensors=sensors,
        residuals=residuals,
        iterations=iterations,
        parameter_se_log=_parameter_error(problem, cov_x, d, t),
        change_bend_se=_change_bending(problem, x, phi, cov_x, d),
        mode_tolerance=tuple(options.mode_tolerance),
        transmissibility=_pair_reading(problem, x),
    )


def _change_bending(problem: _Problem, x, phi, cov_x, d, step: float = 0.01) -> dict:
    """Per suspension element kappa_e (:attr:`VehicleIdentification.change_bend_se`).

    A window fits the change Delta_b(f) = ln mu_b(x + e ln f) - ln mu_b(x) of its bands
    (the roughness projected out per section). With the reference off by delta in the
    other parameters the measured change is Delta_b computed at x + delta: the fitted
    ln f moves by g' delta, g = sum_b w D_b dDelta_b/dx / sum_b w D_b² (D_b = d ln mu_b /
    d ln f at the changed car), variance g' Sigma g. Evaluated on the reference sections
    at f = 0.5 and 2; kappa_e² the mean of variance / (ln f)². ``d``: d ln mu / dx at the
    reference (:meth:`_Problem.derivatives`, the same ``step``)."""
    keys = list(problem.keys)
    w = 0.5 * problem.dof
    sections = problem.section_of

    def ln_mu(at):
        return np.log(problem.evaluate(at, phi)[0])

    def shifted(k, by):
        out = x.copy()
        out[k] += by
        return out

    def projected(column, t):
        # the roughness direction (d ln mu / d ln theta per section) projected out
        out = column.copy()
        for s in np.unique(sections):
            rows = sections == s
            out[rows] -= (
                t[rows] * np.sum(w[rows] * t[rows] * column[rows]) / np.sum(w[rows] * t[rows] ** 2)
            )
        return out

    out = {}
    for i, key in enumerate(keys):
        if not parameter(key).element:
            continue
        ratios = []
        for ln_f in (np.log(0.5), np.log(2.0)):
            changed = shifted(i, ln_f)
            mu, long = problem.evaluate(changed, phi)
            t = long / mu
            up, down = changed.copy(), changed.copy()
            up[i] += step
            down[i] -= step
            d_f = projected((ln_mu(up) - ln_mu(down)) / (2 * step), t)
            information = np.sum(w * d_f**2)
            if information <= 0:
                continue
            g = np.zeros(len(keys))
            for k in range(len(keys)):
                if k == i:
                    continue  # the element's own error is change_se_log
                plus, minus = shifted(k, step), shifted(k, -step)
                plus[i] += ln_f
                minus[i] += ln_f
                # d Delta / dx_k: the changed car's derivative less the reference's
                bend = (ln_mu(plus) - ln_mu(minus)) / (2 * step) - d[:, k]
                g[k] = np.sum(w * d_f * projected(bend, t)) / information
            ratios.append(float(g @ cov_x @ g) / ln_f**2)
        if ratios:
            out[key] = float(np.sqrt(max(np.mean(ratios), 0.0)))
    return out


# the elements the transmissibility bogie -> car body reads for a fault window: the
# secondary suspension it spans
PAIR_ELEMENTS = ("secondary_stiffness", "secondary_damping")


def _pair_reading(problem: _Problem, x: np.ndarray) -> dict:
    """Per element of :data:`PAIR_ELEMENTS` (ln factor, se) that the reference's
    transmissibility alone reads against the car at ``x``, the rest held
    (:attr:`VehicleIdentification.transmissibility`): one Gauss-Newton step per bin grid
    (about one speed), the grids' readings combined by their inverse variances, the
    error widened by the Birge ratio sqrt(q / (k - 1)) when they scatter more than their
    errors say (q the weighted squares about the mean of k readings). A random-effects
    variance (DerSimonian-Laird) in its place is estimated from k = 3 speeds: one
    reading 2 sigma out gave tau 0.08 in ln factor, a stiffer spring's windows fell
    under their threshold with it (22 of 36), while the same car's healthy 2 km stretches
    at 11 speeds read the spring within their errors of one value."""
    if not problem.pairs:
        return {}
    r, jr = problem.pair_residual(x), problem.pair_jacobian(x)
    out = {}
    for key in PAIR_ELEMENTS:
        if key not in problem.keys:
            continue
        i = problem.keys.index(key)
        reads, start = [], 0
        for g in problem.pairs:
            rows = slice(start, start + 2 * g.t_hat.size)
            start = rows.stop
            information = float(jr[rows, i] @ jr[rows, i])
            if information > 0:
                reads.append((-float(jr[rows, i] @ r[rows]) / information, 1.0 / information))
        if reads:
            out[key] = _combined_reading(*np.array(reads).T)
    return out


def _combined_reading(xs: np.ndarray, variances: np.ndarray) -> tuple[float, float]:
    """(mean, se) of readings ``xs`` (k,) with ``variances`` (k,): the inverse-variance
    mean, its error widened by the Birge ratio sqrt(q / (k - 1)) when q, the weighted
    squares about the mean, exceeds its expectation k - 1."""
    w = 1.0 / variances
    mean = float(np.sum(w * xs) / np.sum(w))
    q = float(np.sum(w * (xs - mean) ** 2))
    birge = max(1.0, q / (xs.size - 1)) if xs.size > 1 else 1.0
    return mean, float(np.sqrt(birge / np.sum(w)))


def _parameter_error(problem: _Problem, cov_x, d, t) -> dict:
    """Per channel the standard error of its own ln theta that the identified
    parameters' error causes: in each reference section, ln theta_c solves the channel's
    score, so d ln theta_c / dx = -sum_b w t_b D_b / sum_b w t_b² (t_b = d ln mu_b / d ln
    theta, D_b = d ln mu_b / dx: ``t`` and ``d`` at the identified car), and its variance
    g' Sigma_x g; the mean over the sections (their speeds)."""
    if d.shape[1] == 0:
        return {}
    w = 0.5 * problem.dof
    out = {}
    for name in dict.fromkeys(problem.channel_of):
        variances = []
        for s in range(len(problem.models)):
            rows = (problem.channel_of == name) & (problem.section_of == s)
            info = np.sum(w[rows] * t[rows] ** 2)
            if not rows.any() or info <= 0:
                continue
            g = -(w[rows] * t[rows]) @ d[rows] / info
            variances.append(float(g @ cov_x @ g))
        if variances:
            out[str(name)] = float(np.sqrt(max(np.mean(variances), 0.0)))
    return out


def carry_identification(options: EstimatorOptions, discrepancy: dict, parameter_se_log: dict):
    """``options`` with what an identified model still misses: the per-band discrepancy
    (``EstimatorOptions.discrepancy``) and, per channel, the error of its roughness scale
    that the parameters' own error causes, the same in every later section, added in
    quadrature to ``EstimatorOptions.calibration_se_log`` (a persistent error like a
    calibration's: it widens every roughness interval by the channels' shares and enters
    the vehicle tests)."""
    persistent = dict(options.calibration_se_log)
    for name, se in parameter_se_log.items():
        persistent[name] = float(np.hypot(persistent.get(name, 0.0), se))
    return dataclasses.replace(
        options,
        discrepancy={**options.discrepancy, **discrepancy},
        calibration_se_log=persistent,
    )


def _discrepancy(problem, x, phi, n_free):
    """Per channel tau (Paule-Mandel on the reference residuals) and the plot data."""
    factors = dict(zip(problem.keys, np.exp(x), strict=True))
    thetas = problem.thetas(phi)
    by_channel: dict[str, list] = {}
    residuals: dict[str, list] = {}
    total = problem.measured.size
    for model, theta in zip(problem.models, thetas, strict=True):
        expected = model.expected(theta, factors)
        base = model.expected(theta, {})
        sigma = section_covariance(model, theta, {n: e[0] for n, e in expected.items()})
        relative = np.diag(sigma) / np.concatenate([e[0] for e in expected.values()]) ** 2
        start = 0
        for name, c in model.channels.items():
            m = expected[name][0]
            v = relative[start : start + m.size]
            start += m.size
            e = np.log(c.measured / m) + 0.5 * v
            by_channel.setdefault(name, []).append((e, v))
            residuals.setdefault(name, []).append((c.centre_hz, c.measured, m, base[name][0]))
    discrepancy = {}
    for name, pieces in by_channel.items():
        e = np.concatenate([p[0] for p in pieces])
        v = np.concatenate([p[1] for p in pieces])
        dof = max(e.size * (1.0 - n_free / total), 1.0)

        def excess(tau2, e=e, v=v, dof=dof):
            return float(np.sum(e**2 / (v + tau2)) - dof)

        tau2 = 0.0 if excess(0.0) <= 0 else scipy.optimize.brentq(excess, 0.0, 10.0)
        discrepancy[name] = float(np.sqrt(tau2))
    return discrepancy, residuals
