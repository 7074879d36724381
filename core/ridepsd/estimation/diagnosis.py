"""Vehicle faults as changes of named parameters against an identified reference.

After identification (:mod:`~ridepsd.estimation.identify`) the vehicle the estimator
inverts is the reference car. In service a damper or a spring degrades: one element's
value moves while the roughness keeps changing section by section. For each element e
of :data:`ELEMENTS` and each factor on a grid of ln factors x (:data:`GRID`), every
section's bands give the Gamma negative log-likelihood with the section's roughness
profiled out (its own best theta; :class:`SectionEvidence`). These bands resolve single
Welch bins where a one-third-octave band would hold fewer
(:attr:`~ridepsd.estimation.roughness.EstimatorOptions.resolved_bands`): a softer
primary spring moves the bogie's response most at 2-6 Hz, where at speed a 25 m
segment's bins (2.1 Hz apart at 190 km/h) are too few for octave bands of two bins.
Over a window of sections
(default 5 of 200 m: 1 km) the profiles add up:

- **estimate**: x_e = the window's minimum (the cubic through the four grid points
  nearest the lowest: a likelihood in a log factor is not quadratic over a grid step,
  and a parabola's vertex errs by the same amount in every window, however long);
- **error**: the likelihood counts the channels' shared randomness several times (one
  irregularity drives them all), so its curvature H is corrected by the sandwich ratio
  J / H at the window's estimate (J the score's variance with the bands' covariance, as
  in identification; the model discrepancy in it persistent between the window's
  sections at one speed, :func:`~ridepsd.estimation.identify.discrepancy_correlation`,
  so that a longer window does not average it away): var x_e = (J / H)(x_e) / h(x_e),
  h the profile's curvature there; plus
  the reference's own error (its identified standard error with the rest of the car held,
  the prior's when it was not identified) and kappa_e |x_e|, what the other parameters'
  errors do to a change that large (``VehicleReference.bend_se``);
- **test**: a change counts when |x_e| exceeds ``min_change`` (default ln 1.05: a 5 %
  change is harmless and flagged at most at the false-alarm rate) by more than z sigma,
  one-sided, z at the false-alarm rate Bonferroni-divided over the elements. The
  window's part of sigma is taken from the likelihood ratio against the tolerance's
  edge, not from the curvature at x_e: an element the window sees better the further
  it moves (the secondary spring: a stiffer one lifts the car body's bounce into the
  bands it sees) would otherwise read its own upward noise as a change;
- **naming**: the element whose factor explains the window best (largest likelihood
  gain, sandwich-corrected) among those whose change test passes (among all diagnosable
  ones when none does); its factor and 95 % interval are reported, and the
  section's roughness is estimated again with that factor (a fault no longer drags it).

An element is *diagnosable* in a window when its error at the reference (the expected
information there, sandwich-corrected) is below ``max_se`` (default 0.25: a halving is
then 2.8 sigma): with the car body and bogie alone the primary stiffness is barely seen.
Taken at the reference, not at the window's estimate, the choice does not depend on
which way this window's noise went; a window whose minimum lies at the grid's edge does
not diagnose that element (it has moved out of the bands that see it, and a few low
bands would decide the test). Windows overlap (one per section), so the
false-alarm rate per window is also about the rate per section; per km of 200 m sections
it is at most 5 times that.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from ridepsd.estimation.identify import (
    CHANNEL_NAMES,
    carry_identification,
    discrepancy_correlation,
    section_covariance,
)
from ridepsd.estimation.parametric import PARAMETERS, SectionModel, TransferGrid, parameter
from ridepsd.estimation.transmissibility import (
    PairModel,
    effective_segments,
    pair_nll,
    pooled_transmissibility,
)

__all__ = [
    "ELEMENTS",
    "GRID",
    "MIN_CHANGE",
    "FaultDiagnosis",
    "SectionEvidence",
    "VehicleReference",
    "learned_options",
]

ELEMENTS = tuple(p.key for p in PARAMETERS if p.element)
# the fault tolerance, ln factor: a change of 5 % or less is harmless
MIN_CHANGE = float(np.log(1.05))
# ln factors: 0.3 to 2.5 in steps of about 0.1, 0 (the reference) on the grid
GRID = np.concatenate([np.linspace(np.log(0.3), 0.0, 13), np.linspace(0.0, np.log(2.5), 10)[1:]])
_ZERO = int(np.flatnonzero(GRID == 0.0)[0])


@dataclass(frozen=True)
class SectionEvidence:
    """What one section says about each element's factor.

    Attributes
    ----------
    profile : ndarray (n_elements, n_grid)
        Negative log-likelihood at each grid factor, the section's roughness profiled.
    thetas : ndarray (n_elements, n_grid)
        That roughness scale at each grid factor.
    information, score_variance : ndarray (n_elements, n_grid)
        H and J of the profiled score at each grid factor, J from the section's own
        randomness (the bands' sampling covariance).
    model : SectionModel
        The section's bands as functions of the factors (for the roughness under a fault).
    discrepancy_scores : ndarray (n_elements, n_grid, n_bands) or None
        Each band's score times its relative model discrepancy tau: what the
        discrepancy, shared with the other sections at this speed, adds to J.
    band_keys : tuple of (str, float)
        (channel, centre Hz) of each band: the discrepancy's identity across sections.
    speed_mps : float
        The section's speed.
    pair : PairModel or None
        The section's transmissibility bins (when the reference has a transmissibility
        reference and the section the pair's cross-spectrum).
    pair_values : ndarray (n_elements, n_grid, n_bins) complex or None
        The model's T at those bins at each grid factor.
    noise_x : float
        The white noise floor of the pair's x channel, (m/s²)²/Hz.
    """

    profile: np.ndarray
    thetas: np.ndarray
    information: np.ndarray
    score_variance: np.ndarray
    model: SectionModel = field(repr=False, compare=False)
    discrepancy_scores: np.ndarray | None = field(default=None, repr=False, compare=False)
    band_keys: tuple = ()
    speed_mps: float = float("nan")
    pair: PairModel | None = field(default=None, repr=False, compare=False)
    pair_values: np.ndarray | None = field(default=None, repr=False, compare=False)
    noise_x: float = 0.0


@dataclass(frozen=True)
class FaultDiagnosis:
    """The window's verdict on the vehicle.

    Attributes
    ----------
    element : str or None
        Key of the element that explains the window best (None: nothing diagnosable).
    label : str
    factor, low, high : float
        Its factor against the reference and the interval at ``level``.
    p_value : float
        Of the change test (Bonferroni over the elements).
    flagged : bool
    sections : int
        Sections in the window.
    diagnosable : tuple of str
        Elements whose error in this window is below ``max_se``.
    level : float
    factors, se_log : dict of str -> float
        Every element's factor in the window and the standard error of its logarithm
        (the window's and the reference's together): what a change of each would have
        to exceed.
    change_z : dict of str -> float
        Every element's change statistic: how many standard errors its factor lies
        beyond the tolerance (negative within it); flagged beyond the Bonferroni
        quantile of the false-alarm rate.
    """

    element: str | None
    label: str
    factor: float
    low: float
    high: float
    p_value: float
    flagged: bool
    sections: int
    diagnosable: tuple
    level: float = 0.95
    factors: dict = field(default_factory=dict)
    se_log: dict = field(default_factory=dict)
    change_z: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "element": self.element,
            "label": self.label,
            "factor": self.factor,
            "interval": [self.low, self.high],
            "level": self.level,
            "p_value": self.p_value,
            "flagged": self.flagged,
            "sections": self.sections,
            "diagnosable": list(self.diagnosable),
            "factors": dict(self.factors),
            "se_log": dict(self.se_log),
            "change_z": dict(self.change_z),
        }

    def text(self) -> str:
        """``secondary damping 0.52 [0.45, 0.60] of reference``."""
        if self.element is None:
            return "no element diagnosable"
        return f"{self.label} {self.factor:.2f} [{self.low:.2f}, {self.high:.2f}] of reference"


@dataclass(frozen=True)
class VehicleReference:
    """The identified vehicle the faults are measured against.

    Attributes
    ----------
    se_log : dict of str -> float
        Per element the standard error of the reference's ln value.
    bend_se : dict of str -> float
        Per element kappa_e: a change of ln factor x carries the further reference error
        kappa_e |x| (the other parameters' errors bending a large change;
        :attr:`~ridepsd.estimation.identify.VehicleIdentification.change_bend_se`).
    elements : tuple of str
    min_change : float
        ln factor below which a change is not a fault (ln 1.05: the largest change taken
        as harmless; a change of exactly that size is flagged at most at the false-alarm
        rate, a larger one the more often the further it lies beyond).
    max_se : float
        An element with a larger window error is not diagnosable there.
    level : float
        Of the reported factor intervals.
    transmissibility : dict of str -> (float, float)
        Per element the ln factor and its standard error that the reference run's
        transmissibility reads (the table's ``transmissibility_log`` and
        ``transmissibility_se_log``;
        :attr:`~ridepsd.estimation.identify.VehicleIdentification.transmissibility`): the
        window's own transmissibility reading of those elements (the secondary
        suspension's) is tested against it in place of the auto-spectra's. Empty:
        auto-spectra only.

    Examples
    --------
    >>> reference = VehicleReference.from_table(
    ...     {"parameters": {"secondary_damping": {"change_se_log": 0.05}}})
    >>> reference.se_log["secondary_damping"], reference.se_log["primary_stiffness"]
    (0.05, 0.25)
    """

    se_log: dict
    bend_se: dict = field(default_factory=dict)
    elements: tuple = ELEMENTS
    min_change: float = MIN_CHANGE
    max_se: float = 0.25
    level: float = 0.95
    transmissibility: dict = field(default_factory=dict)
    _grids: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_table(cls, table: dict | None, *, unknown_se_log: float = 0.25, **kwargs):
        """From a parameter file's ``[identification]`` table: per element its
        ``change_se_log`` (the reference's error of that element with the rest of the
        car held). Without a table (the nominal vehicle) or an entry, every element is
        known to ``unknown_se_log``, the identification prior's spread."""
        entries = (table or {}).get("parameters", {})
        se, bend, pair = {}, {}, {}
        for key in kwargs.get("elements", ELEMENTS):
            value = entries.get(key, {}).get("change_se_log", unknown_se_log)
            se[key] = float(value) if np.isfinite(value) else float(unknown_se_log)
            value = entries.get(key, {}).get("change_bend_se", 0.0)
            bend[key] = float(value) if np.isfinite(value) else 0.0
            read = entries.get(key, {})
            if "transmissibility_log" in read and "transmissibility_se_log" in read:
                pair[key] = (
                    float(read["transmissibility_log"]),
                    float(read["transmissibility_se_log"]),
                )
        return cls(se_log=se, bend_se=bend, transmissibility=pair, **kwargs)

    def _transfer(self, params, channels) -> TransferGrid:
        key = (params, tuple(channels))
        if key not in self._grids:
            if len(self._grids) >= 4:
                self._grids.pop(next(iter(self._grids)))
            self._grids[key] = TransferGrid(params, tuple(channels))
        return self._grids[key]

    def evidence(self, section, gains, params, options) -> SectionEvidence | None:
        """The :class:`SectionEvidence` of ``section`` (None without usable bands), on
        bands that resolve every Welch bin at the low end (``resolved_bands``); with the
        transmissibility when the reference has one."""
        channels = tuple(c for c in section.spectra if c in CHANNEL_NAMES)
        if not channels:
            return None
        transfer = self._transfer(params, channels)
        resolved = dataclasses.replace(options, resolved_bands=True)
        model = SectionModel(section, gains, transfer, resolved, params)
        if not model.channels:
            return None
        measured = np.concatenate([c.measured for c in model.channels.values()])
        dof = np.concatenate([c.dof for c in model.channels.values()])
        n_e, n_g = len(self.elements), GRID.size
        sets = [{key: float(np.exp(x))} for key in self.elements for x in GRID]
        a, c = model.parts_many(sets)  # (n_e n_g, bands): scaled part at theta 1, fixed
        a, c = a.reshape(n_e, n_g, -1), c.reshape(n_e, n_g, -1)
        theta, profile = _profile(measured, dof, a, c)
        sizes = [ch.measured.size for ch in model.channels.values()]
        t0 = theta[0, _ZERO]
        mu0 = t0 * a[0, _ZERO] + c[0, _ZERO]
        mu_dict = dict(zip(model.channels, np.split(mu0, np.cumsum(sizes)[:-1]), strict=True))
        # the bands' relative sampling covariance (a band's spread scales with its mean);
        # the model discrepancy persists between sections and is added per window
        relative = section_covariance(model, t0, mu_dict) / np.outer(mu0, mu0)
        h, j, s = _sandwich(0.5 * dof, theta, a, c, relative)
        tau = model.per_band(options.discrepancy)
        pair, pair_values, noise_x = None, None, 0.0
        if self.transmissibility:
            pair, pair_values = _pair_evidence(section, transfer, sets, options)
            if pair is not None:
                noise_x = float(options.noise_psd.get(pair.cross.x, 0.0))
                pair_values = pair_values.reshape(n_e, n_g, -1)
        return SectionEvidence(
            profile,
            theta,
            h,
            j,
            model,
            discrepancy_scores=s * tau if np.any(tau > 0) else None,
            band_keys=model.band_keys,
            speed_mps=float(section.speed_mps),
            pair=pair,
            pair_values=pair_values,
            noise_x=noise_x,
        )

    def diagnose(self, window: list, false_alarm: float) -> FaultDiagnosis | None:
        """The verdict over the sections' evidence ``window`` (oldest first)."""
        window = [e for e in window if e is not None]
        if not window:
            return None
        total = np.sum([e.profile for e in window], axis=0)  # (n_e, n_g)
        h = np.sum([e.information for e in window], axis=0)
        j = np.sum([e.score_variance for e in window], axis=0) + _persistent_variance(window)
        ratio = np.divide(j, h, out=np.ones_like(h), where=h > 0)  # sandwich J / H
        z_level = scipy.stats.norm.ppf(0.5 + self.level / 2)
        grids = _pair_profiles(window)
        diagnosable = []
        rows = []
        for i, key in enumerate(self.elements):
            # a window whose bin grids (speeds) read the element apart has changed
            # within it: its auto-spectra weigh the sections as they come
            if grids and key in self.transmissibility and _grids_agree([g[i] for g in grids]):
                row = self._pair_row(key, np.sum([g[i] for g in grids], axis=0))
                # where the window's transmissibility does not see the element (few
                # segments at speed), its auto-spectra still may
                if row is not None:
                    diagnosable.append(key)
                    rows.append(row)
                    continue
            x, curvature = _minimum(total[i])
            # the window's error at the reference: the expected information there, with
            # the sandwich ratio (what decides whether the window can see the element,
            # independent of where this window's estimate happens to lie)
            null_variance = ratio[i, _ZERO] / h[i, _ZERO] if h[i, _ZERO] > 0 else np.inf
            r = float(np.interp(x, GRID, ratio[i]))  # at the window's estimate
            variance = r / curvature if curvature > 0 else np.inf
            reference = self.se_log.get(key, 0.0) ** 2 + (self.bend_se.get(key, 0.0) * x) ** 2
            se = float(np.sqrt(variance + reference))
            gain = (total[i, _ZERO] - _value_at(total[i], x)) / max(r, 1e-12)
            # a minimum at the grid's edge (0.3 or 2.5) is beyond what the window sizes: the
            # element has left the bands that see it, and a few low bands decide the
            # likelihood ratio there
            if curvature > 0 and np.sqrt(null_variance) < self.max_se:
                diagnosable.append(key)
            z = self._change_z(total[i], ratio[i], x, se, reference)
            rows.append((key, x, se, gain, z))
        usable = [r for r in rows if r[0] in diagnosable]
        factors = {key: float(np.exp(x)) for key, x, *_ in rows}
        errors = {key: se for key, _, se, *_ in rows}
        change_z = {key: z for key, *_, z in rows}
        if not usable:
            return FaultDiagnosis(
                element=None,
                label="",
                factor=1.0,
                low=0.0,
                high=np.inf,
                p_value=1.0,
                flagged=False,
                sections=len(window),
                diagnosable=(),
                level=self.level,
                factors=factors,
                se_log=errors,
                change_z=change_z,
            )
        # each element's change test, Bonferroni over the elements
        p_values = [
            min(1.0, float(scipy.stats.norm.sf(z)) * len(self.elements)) for *_, z in usable
        ]
        p_value = min(p_values)
        # named: the best-explaining element among those whose change is significant (a
        # flag never names an element within its tolerance), among all when none is
        changed = [r for r, p in zip(usable, p_values, strict=True) if p < false_alarm]
        key, x, se, *_ = max(changed or usable, key=lambda r: r[3])
        return FaultDiagnosis(
            element=key,
            label=parameter(key).label,
            factor=float(np.exp(x)),
            low=float(np.exp(x - z_level * se)),
            high=float(np.exp(x + z_level * se)),
            p_value=p_value,
            flagged=bool(p_value < false_alarm),
            sections=len(window),
            diagnosable=tuple(diagnosable),
            level=self.level,
            factors=factors,
            se_log=errors,
            change_z=change_z,
        )

    def _pair_row(self, key: str, profile: np.ndarray):
        """(key, x, se, gain, z) of element ``key`` from the window's transmissibility
        profile, against the reference run's reading
        (:attr:`~ridepsd.estimation.identify.VehicleIdentification.transmissibility`);
        None when the window's reading is no sharper than ``max_se`` (few segments at
        speed: the auto-spectra decide then)."""
        x_ref, se_ref = self.transmissibility[key]
        x_raw, curvature = _minimum(profile)
        # the window's own error at its minimum: under a change the F law's heavy tails
        # flatten the profile at the reference, which says nothing of what the window sees
        if not (curvature > 0 and np.sqrt(1.0 / curvature) < self.max_se):
            return None
        x = x_raw - x_ref
        se = float(np.sqrt(1.0 / curvature + se_ref**2))
        gain = _value_at(profile, x_ref) - _value_at(profile, x_raw)
        excess = abs(x) - self.min_change
        if excess <= 0:
            z = excess / se
        else:
            edge = x_ref + float(np.copysign(self.min_change, x))
            rise = _value_at(profile, edge) - _value_at(profile, x_raw)
            z = float(excess / np.sqrt(excess**2 / (2.0 * rise) + se_ref**2)) if rise > 0 else 0.0
        return key, x, se, gain, z

    def _change_z(self, profile, ratio, x, se, reference_variance) -> float:
        """How many standard errors the window's ln factor ``x`` lies beyond the
        tolerance ``min_change``: the signed root of the likelihood ratio against the
        tolerance's edge on the side of ``x`` (sandwich-corrected there), which does not
        take its scale from the window's estimate (where an element the window sees
        better the stiffer it is would read its own stiffening as significant), combined
        with the reference's error; within the tolerance (|x| <= min_change) the plain
        distance in ``se``."""
        excess = abs(x) - self.min_change
        if excess <= 0:
            return excess / se
        edge = float(np.copysign(self.min_change, x))
        rise = (_value_at(profile, edge) - _value_at(profile, x)) / float(
            np.interp(edge, GRID, ratio)
        )
        if rise <= 0:
            return 0.0
        window_se = excess / np.sqrt(2.0 * rise)
        return float(excess / np.sqrt(window_se**2 + reference_variance))

    def bands_under(self, evidence: SectionEvidence, diagnosis: FaultDiagnosis) -> dict:
        """{channel: list of BandFit} of the section with the diagnosed factor applied."""
        return evidence.model.bands_at(1.0, {diagnosis.element: diagnosis.factor})


def _profile(measured, dof, a, c, iterations: int = 30):
    """theta and the negative log-likelihood with theta profiled, for each (element,
    grid factor): Fisher scoring in ln theta, vectorised."""
    w = 0.5 * dof
    phi = np.log(
        np.maximum(np.sum(w * (measured - c).clip(min=0), axis=-1) / np.sum(w * a, axis=-1), 1e-6)
    )
    for _ in range(iterations):
        theta = np.exp(phi)[..., None]
        mu = theta * a + c
        d = theta * a / mu
        score = np.sum(w * (measured / mu - 1.0) * d, axis=-1)
        info = np.sum(w * d**2, axis=-1)
        step = np.clip(score / np.maximum(info, 1e-300), -2.0, 2.0)
        phi = phi + step
        if np.max(np.abs(step)) < 1e-9:
            break
    theta = np.exp(phi)
    mu = theta[..., None] * a + c
    return theta, np.sum(w * (np.log(mu) + measured / mu), axis=-1)


def _pair_evidence(section, transfer: TransferGrid, sets: list, options):
    """(PairModel, its values (n_sets, n_bins)) of the section's first cross-spectrum
    whose channels the transfer holds, or (None, None)."""
    for (x, y), cross in section.cross.items():
        if x in transfer.channels and y in transfer.channels:
            pair = PairModel.build(cross, transfer, options.track)
            if pair is not None:
                return pair, np.stack([pair.values(transfer.transfers(f)) for f in sets])
    return None, None


# the relative error of the identified car's transmissibility in one bin, a floor under
# the window's estimated variance: the reference run's reading of the secondary spring
# spreads 0.02-0.08 in ln factor between its speeds, and T moves about as much
PAIR_MODEL_ERROR = 0.05
# a window's transmissibility that no element's change explains better than this many
# times its expected scatter is not the reference's kind (:func:`_pair_profiles`): at the
# best element 0.7-5.0 on windows with the channels' phases, healthy or faulty, 120-210
# on a record synthesised without them
MAX_WINDOW_PAIR_CHI2 = 10.0
# fewest segments of one bin grid a window's transmissibility is read from: one segment
# is coherent by itself (no residual to estimate the variance from); from two on the F
# law of pair_nll weighs what few segments show. A window across a change of speed holds
# two bin grids of two or three sections' segments each: with at least four per grid
# (as the identification, whose likelihood takes the variance as known) such windows
# fell back to the auto-spectra, and half the stiffer spring's missed windows were these
MIN_WINDOW_PAIR_SEGMENTS = 2
# the false-alarm rate of :func:`_grids_agree`: a window whose grids read an element
# apart beyond it reads that element from its auto-spectra
GRID_AGREEMENT_P = 0.001


def _pair_profiles(window: list) -> list:
    """The window's transmissibility -ln L per bin grid (each (n_e, n_g)): the sections
    of one grid pooled (:func:`pooled_transmissibility`, :func:`pair_nll`); their sum is
    the window's. Empty without any, or when no element's change explains the window's
    (at every grid factor of every element the bins' |T^ - T|² / var exceed
    :data:`MAX_WINDOW_PAIR_CHI2` times their mean: a record whose cross-phases are not
    the reference's, a sensor turned over; the auto-spectra decide then, as without the
    pair)."""
    groups: dict = {}
    for e in window:
        if e.pair is not None:
            c = e.pair.cross
            groups.setdefault((c.x, c.y, c.nperseg, c.sample_rate_hz), []).append(e)
    profiles, scatter, bins = [], 0.0, 0
    for members in groups.values():
        # the residual's variance is estimated from the segments themselves
        segments = sum(e.pair.cross.segments for e in members)
        if segments < MIN_WINDOW_PAIR_SEGMENTS:
            continue
        t_hat, variance = pooled_transmissibility(
            [e.pair.cross for e in members], members[0].noise_x
        )
        # a bin where the car body follows the bogie almost exactly (coherence near 1
        # over a window's few long segments) is no sharper than the identified car's
        # own T there
        variance = np.maximum(variance, (PAIR_MODEL_ERROR * np.abs(t_hat)) ** 2)
        model = np.mean([e.pair_values for e in members], axis=0)  # (n_e, n_g, bins)
        profiles.append(pair_nll(t_hat, variance, model, segments))
        m = 2.0 * (effective_segments(segments) - 1.0)  # F(2, m), mean m / (m - 2)
        scatter = scatter + np.sum(np.abs(t_hat - model) ** 2 / variance, axis=-1) * (
            (m - 2.0) / m if m > 2.0 else 1.0
        )
        bins += t_hat.size
    if not profiles or np.min(scatter / bins) > MAX_WINDOW_PAIR_CHI2:
        return []
    return profiles


def _grids_agree(profiles: list) -> bool:
    """Whether one element's profiles of a window's bin grids read it alike: their
    minima's scatter about their inverse-variance mean (q, each error from its
    curvature) within the chi-square quantile 1 - :data:`GRID_AGREEMENT_P` of one fewer
    degrees of freedom than grids read. A fault's onset at a change of speed leaves the
    healthy speed's sections and the faulty one's in one window: at ``make demo``'s,
    the halved damper read -0.69 +- 0.02 from the faulty grid's two sections against
    0.00 +- 0.01 from the healthy grid's three (q about 700), and their sum, the healthy
    grid's heavier, read no change."""
    reads = [(x, 1.0 / c) for x, c in map(_minimum, profiles) if c > 0]
    if len(reads) < 2:
        return True
    x, v = np.array(reads).T
    mean = np.sum(x / v) / np.sum(1.0 / v)
    q = float(np.sum((x - mean) ** 2 / v))
    return q <= scipy.stats.chi2.isf(GRID_AGREEMENT_P, len(reads) - 1)


def _persistent_variance(window: list) -> np.ndarray | float:
    """What the model discrepancy adds to the window's J (n_e, n_g): per band, the
    sections' discrepancy scores r correlated by their speeds, r' rho r."""
    rows: dict[tuple, list] = {}
    for e in window:
        if e.discrepancy_scores is None:
            continue
        for key, r in zip(e.band_keys, np.moveaxis(e.discrepancy_scores, -1, 0), strict=True):
            rows.setdefault(key, []).append((e.speed_mps, r))
    total = 0.0
    for members in rows.values():
        rho = discrepancy_correlation([m[0] for m in members])
        r = np.stack([m[1] for m in members])  # (sections, n_e, n_g)
        total = total + np.einsum("s...,st,t...->...", r, rho, r)
    return total


def _sandwich(w, theta, a, c, relative):
    """H, J (each (n_e, n_g)) and the per-band score s (n_e, n_g, bands) in ln factor
    with the roughness profiled, at every grid factor: ln mu differenced along the grid
    at that point's theta, the theta direction projected out; J = s' R s with s = w d,
    R the bands' relative covariance (the covariance scales as mu_i mu_j when the factor
    moves)."""
    n_g = GRID.size
    up, down = np.minimum(np.arange(n_g) + 1, n_g - 1), np.maximum(np.arange(n_g) - 1, 0)
    th = theta[..., None]
    mu = th * a + c
    d = (np.log(th * a[:, up] + c[:, up]) - np.log(th * a[:, down] + c[:, down])) / (
        GRID[up] - GRID[down]
    )[None, :, None]
    d_theta = th * a / mu
    d = (
        d
        - d_theta * (np.sum(w * d_theta * d, axis=-1) / np.sum(w * d_theta**2, axis=-1))[..., None]
    )
    s = w * d
    return np.sum(w * d**2, axis=-1), np.einsum("ekb,bc,ekc->ek", s, relative, s), s


def _stencil(values: np.ndarray, k: int) -> np.ndarray:
    """Four grid indices around ``k``: its neighbours and the next point on the side of
    the lower neighbour (the cubic through them follows a profile that is not
    quadratic over one grid step)."""
    k = min(max(k, 1), GRID.size - 2)
    if k == 1 or (k < GRID.size - 2 and values[k + 1] < values[k - 1]):
        return np.arange(k - 1, k + 3)
    return np.arange(k - 2, k + 2)


def _minimum(values: np.ndarray) -> tuple[float, float]:
    """The ln factor at the minimum of a grid profile (the cubic through the lowest
    point's four nearest grid points; an edge minimum stays at the edge) and the
    curvature there."""
    k = int(np.argmin(values))
    if k in (0, GRID.size - 1):
        return float(GRID[k]), 0.0
    index = _stencil(values, k)
    # in u = x - x_k the cubic is c3 u³ + c2 u² + c1 u + c0; its minimum solves
    # 3 c3 u² + 2 c2 u + c1 = 0 with 6 c3 u + 2 c2 > 0 (the stable root of the quadratic)
    c3, c2, c1, _ = np.polyfit(GRID[index] - GRID[k], values[index], 3)
    disc = c2**2 - 3 * c3 * c1
    if c2 <= 0 or disc < 0:
        return float(GRID[k]), 0.0
    u = -c1 / (c2 + np.sqrt(disc))
    u = float(np.clip(u, GRID[k - 1] - GRID[k], GRID[k + 1] - GRID[k]))
    return float(GRID[k] + u), float(6 * c3 * u + 2 * c2)


def _value_at(values: np.ndarray, x: float) -> float:
    """The profile at ln factor ``x`` (the local cubic)."""
    k = int(np.argmin(np.abs(GRID - x)))
    index = _stencil(values, k)
    return float(np.polyval(np.polyfit(GRID[index] - GRID[k], values[index], 3), x - GRID[k]))


def learned_options(table: dict | None, options):
    """``options`` (:class:`~ridepsd.estimation.roughness.EstimatorOptions`) for the
    vehicle of a parameter file whose ``[identification]`` table is ``table``
    (:func:`ridepsd.model.params.read_identification`): its model discrepancy, its
    parameters' error per channel
    (:func:`~ridepsd.estimation.identify.carry_identification`) and a
    :class:`VehicleReference` for the fault diagnosis. ``table`` None: ``options``
    unchanged (the drawing's vehicle, today's estimator)."""
    if table is None:
        return options
    discrepancy = {str(k): float(v) for k, v in table.get("discrepancy", {}).items()}
    parameter_se = {str(k): float(v) for k, v in table.get("parameter_se_log", {}).items()}
    return dataclasses.replace(
        carry_identification(options, discrepancy, parameter_se),
        reference=VehicleReference.from_table(table),
    )
