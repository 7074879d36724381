"""A whole record: every section estimated, written out and plotted.

:func:`estimate_record` cuts a :class:`~ridepsd.estimation.records.MeasuredRecord` into
sections (:mod:`~ridepsd.estimation.spectra`) and estimates each
(:mod:`~ridepsd.estimation.roughness`); the :class:`RouteEstimate` it returns writes a
JSON and a CSV (one row per section) and draws the roughness along the route (with the
truth when known) and one section's measured vs predicted bands.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ridepsd.estimation.models import GainSource
from ridepsd.estimation.records import MeasuredRecord
from ridepsd.estimation.roughness import EstimatorOptions, SectionEstimate, estimate_section
from ridepsd.estimation.spectra import SectionOptions, section_spectra
from ridepsd.estimation.synthesis import Truth
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import FRA_CLASSES, roughness_class_bounds
from ridepsd.progress import ProgressBar
from ridepsd.results import pyplot

__all__ = ["RouteEstimate", "estimate_record", "estimate_sections"]

CSV_COLUMNS = (
    "index",
    "start_m",
    "end_m",
    "speed_kmh",
    "a_v",
    "a_v_low_95",
    "a_v_high_95",
    "db",
    "most_probable_class",
    *[f"p_class_{c}" for c in FRA_CLASSES],
    "fault",
    "fault_p_value",
    "fault_element",
    "fault_factor",
    "fault_factor_low",
    "fault_factor_high",
    "excluded_channels",
    "channels",
)


@dataclass(frozen=True)
class RouteEstimate:
    """Every section's estimate of one record.

    Attributes
    ----------
    sections : tuple of SectionEstimate
    options : EstimatorOptions
    record_quality : dict
        The record's repairs (:attr:`MeasuredRecord.quality`).
    """

    sections: tuple
    options: EstimatorOptions
    record_quality: dict

    def to_dict(self) -> dict:
        return {
            "spectrum": self.options.spectrum,
            "levels": list(self.options.levels),
            "band_false_alarm": self.options.band_false_alarm,
            "fault_false_alarm": self.options.fault_false_alarm,
            "record_quality": dict(self.record_quality),
            "sections": [s.to_dict() for s in self.sections],
        }

    def write(self, out_dir) -> list[Path]:
        """``sections.json`` and ``sections.csv`` in ``out_dir``; returns the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        json_path = out / "sections.json"
        json_path.write_text(json.dumps(self.to_dict(), indent=1))
        csv_path = out / "sections.csv"
        with csv_path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_COLUMNS)
            for estimate in self.sections:
                writer.writerow(_csv_row(estimate))
        return [json_path, csv_path]

    def most_deviating(self) -> int:
        """Position in :attr:`sections` of the section with the most deviating bands."""
        return max(
            range(len(self.sections)),
            key=lambda i: sum(
                b.deviates for f in self.sections[i].channels.values() for b in f.bands
            ),
        )

    def plot(self, path=None, truth: Truth | None = None):
        """Roughness along the route: estimate with its 95 % interval, the truth if
        given, FRA class ranges, the class probabilities and the fault flags."""
        plt = pyplot(headless=path is not None)
        fig, (top, bottom) = plt.subplots(
            2, 1, figsize=(10, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.2]}
        )
        done = [s for s in self.sections if s.roughness is not None]
        middle = np.array([0.5 * (s.section.start_m + s.section.end_m) for s in done]) / 1e3
        a_v = np.array([s.roughness.a_v for s in done])
        low = np.array([s.roughness.intervals[0.95][0] for s in done])
        high = np.array([s.roughness.intervals[0.95][1] for s in done])
        values = [low, high] + ([truth.a_v] if truth is not None else [])
        y_lo = 0.7 * min((np.min(v) for v in values if len(v)), default=0.1)
        y_hi = 1.4 * max((np.max(v) for v in values if len(v)), default=2.0)
        for c, (lower, upper) in roughness_class_bounds().items():
            lower, upper = max(lower, y_lo), min(upper, y_hi)
            if lower >= upper:
                continue
            if c % 2:
                top.axhspan(lower, upper, color="0.93", lw=0)
            top.text(
                1.0,
                np.sqrt(lower * upper),
                f" class {c}",
                va="center",
                fontsize=8,
                transform=top.get_yaxis_transform(),
            )
        top.set_ylim(y_lo, y_hi)
        top.errorbar(
            middle,
            a_v,
            yerr=[a_v - low, high - a_v],
            fmt="o",
            ms=3,
            lw=0.8,
            label="estimate, 95 % interval",
        )
        if truth is not None:
            edges = np.append(truth.start_m, truth.end_m[-1]) / 1e3
            top.stairs(truth.a_v, edges, baseline=None, color="k", lw=1.2, label="truth")
        faults = [s for s in done if s.fault]
        if faults:
            x = [0.5 * (s.section.start_m + s.section.end_m) / 1e3 for s in faults]
            top.plot(x, [s.roughness.a_v for s in faults], "rx", ms=8, label="vehicle fault flag")
            named = [s for s in faults if s.diagnosis is not None and s.diagnosis.element]
            if named:
                top.set_title(
                    f"vehicle fault from {named[0].section.start_m / 1e3:.1f} km: "
                    f"{named[-1].diagnosis.text()} (last section)",
                    fontsize=9,
                    color="C3",
                )
        top.set_yscale("log")
        top.set_ylabel("A_v (cm² rad/m)")
        top.legend(loc="lower left", fontsize=8)
        top.grid(True, which="both", alpha=0.3)
        probabilities = np.array(
            [[s.roughness.class_probabilities[c] for c in FRA_CLASSES] for s in done]
        )
        if done:
            bottom.stackplot(middle, probabilities.T, labels=[f"{c}" for c in FRA_CLASSES])
        bottom.set_ylabel("P(class)")
        bottom.set_xlabel("track distance (km)")
        bottom.set_ylim(0, 1)
        bottom.legend(loc="upper right", ncol=6, fontsize=7, title="FRA class", title_fontsize=7)
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig

    def plot_bands(self, index: int, path=None):
        """Measured vs predicted band PSDs of section ``index`` (its position in
        :attr:`sections`): measured with its interval, predicted at the configured and
        at the estimated roughness."""
        plt = pyplot(headless=path is not None)
        estimate = self.sections[index]
        names = list(estimate.channels)
        fig, axes = plt.subplots(1, max(len(names), 1), figsize=(4.2 * max(len(names), 1), 3.8))
        axes = np.atleast_1d(axes)
        theta = estimate.roughness.theta if estimate.roughness is not None else 1.0
        for ax, name in zip(axes, names, strict=False):
            bands = estimate.channels[name].bands
            f = np.array([b.centre_hz for b in bands])
            measured = np.array([b.measured for b in bands])
            low = np.array([b.ratio_low / b.ratio * b.measured for b in bands])
            high = np.array([b.ratio_high / b.ratio * b.measured for b in bands])
            ax.fill_between(f, low, high, step="mid", alpha=0.3, label="measured, interval")
            ax.step(f, measured, where="mid", label="measured")
            ax.plot(f, [b.expected(1.0) for b in bands], "k--", lw=1, label="predicted, configured")
            ax.plot(f, [b.expected(theta) for b in bands], "r-", lw=1, label="predicted, estimated")
            flagged = [b for b in bands if b.deviates]
            ax.plot(
                [b.centre_hz for b in flagged],
                [b.measured for b in flagged],
                "rv",
                ms=5,
                label="deviates",
            )
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(name, fontsize=9)
            ax.set_xlabel("band centre (Hz)")
            ax.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel("PSD ((m/s²)²/Hz)")
        axes[0].legend(fontsize=7)
        s = estimate.section
        fig.suptitle(
            f"section {s.index}: {s.start_m / 1e3:.1f}-{s.end_m / 1e3:.1f} km, "
            f"{s.speed_mps * 3.6:.0f} km/h",
            fontsize=10,
        )
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig


def _diagnosis_columns(estimate: SectionEstimate) -> list:
    """Element, factor and its interval when the section's fault names one, else empty."""
    d = estimate.diagnosis
    if not (estimate.fault and d is not None and d.element):
        return ["", "", "", ""]
    return [d.element, f"{d.factor:.4g}", f"{d.low:.4g}", f"{d.high:.4g}"]


def _csv_row(estimate: SectionEstimate) -> list:
    s, r = estimate.section, estimate.roughness
    if r is None:
        values = [""] * 12
    else:
        values = [
            f"{r.a_v:.6g}",
            f"{r.intervals[0.95][0]:.6g}" if 0.95 in r.intervals else "",
            f"{r.intervals[0.95][1]:.6g}" if 0.95 in r.intervals else "",
            f"{r.db:.4f}",
            r.most_probable_class,
            *[f"{r.class_probabilities[c]:.4f}" for c in FRA_CLASSES],
        ]
    return [
        s.index,
        f"{s.start_m:.3f}",
        f"{s.end_m:.3f}",
        f"{s.speed_mps * 3.6:.3f}",
        *values,
        int(estimate.fault),
        f"{estimate.fault_p_value:.4g}",
        *_diagnosis_columns(estimate),
        " ".join(estimate.excluded_channels),
        " ".join(estimate.channels),
    ]


def estimate_record(
    record: MeasuredRecord,
    gains: GainSource,
    params: ModelParameters,
    *,
    sections: SectionOptions | None = None,
    options: EstimatorOptions | None = None,
    progress: bool = False,
) -> RouteEstimate:
    """Estimate every section of ``record``.

    Parameters
    ----------
    record : MeasuredRecord
    gains : callable
        Gain source (:mod:`ridepsd.estimation.models`).
    params : ModelParameters
    sections : SectionOptions, optional
    options : EstimatorOptions, optional
    progress : bool
        Show a progress bar on stderr.

    Examples
    --------
    >>> from ridepsd import monitor_parameters
    >>> from ridepsd.estimation.models import fixed_gains
    >>> from ridepsd.estimation.synthesis import RouteSection, synthesize_route
    >>> params = monitor_parameters()
    >>> gains = fixed_gains(params)
    >>> record, truth = synthesize_route([RouteSection(30.0, 1.27)] * 3, gains, seed=1)
    >>> route = estimate_record(record, gains, params)  # fra4 configured: 1.27 A_v is class 3
    >>> [s.roughness.most_probable_class for s in route.sections]
    [3, 3, 3]
    """
    spectra = section_spectra(record, sections)
    return estimate_sections(
        spectra, gains, params, options=options, quality=record.quality, progress=progress
    )


def estimate_sections(
    spectra: list,
    gains: GainSource,
    params: ModelParameters,
    *,
    options: EstimatorOptions | None = None,
    quality: dict | None = None,
    progress: bool = False,
) -> RouteEstimate:
    """Estimate sections already cut (:func:`ridepsd.estimation.spectra.section_spectra`);
    ``quality``: the record's repairs, for the record."""
    options = options or EstimatorOptions()
    out = []
    with ProgressBar(len(spectra), "estimate", "sections", enabled=progress) as bar:
        for done, section in enumerate(spectra, start=1):
            window = tuple(out[max(len(out) - options.fault_window + 1, 0) :])
            out.append(estimate_section(section, gains, params, options, previous=window))
            bar.update(done)
    return RouteEstimate(tuple(out), options, dict(quality or {}))
