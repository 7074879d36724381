"""Fixed-vehicle vs moving-vehicle model on one grid (the paper's figs. 4-6)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ridepsd.grids import frequency_grid
from ridepsd.model.channels import channel
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import TrackSpectrum
from ridepsd.model.track import PAPER_RING_CELLS
from ridepsd.results import SpectralResult, pyplot
from ridepsd.solvers.fixed import predict_fixed
from ridepsd.solvers.moving import predict_moving

__all__ = ["ModelComparison", "compare_models"]

_PANELS = (
    ("body_acc", "Fig. 4: body vertical acceleration", None),
    ("wheel1_force", "Fig. 5(a): 1st wheel-rail force", None),
    ("wheel2_force", "Fig. 5(b): 2nd wheel-rail force", None),
    ("sleeper1_acc", "Fig. 6: sleeper under wheel 1, 48-55 Hz", (48.0, 55.0)),
)


@dataclass(frozen=True)
class ModelComparison:
    """The two models' results on the same frequency grid."""

    fixed: SpectralResult
    moving: SpectralResult

    def table(self) -> str:
        """Markdown table of standard deviations and main peaks, fixed vs moving."""
        lines = [
            "| channel | fixed std | moving std t=0 | moving period mean | fixed peak PSD (at Hz) "
            "| moving peak PSD (at Hz) |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for name, c in self.fixed.channels.items():
            moving = self.moving.channels[name]
            f_fixed, p_fixed = self.fixed.peak(name)
            f_moving, p_moving = self.moving.peak(name)
            lines.append(
                f"| {name} | {c.std:.5g} | {moving.std:.5g} | {moving.period_std.mean:.5g} "
                f"| {p_fixed:.4g} ({f_fixed:.2f}) | {p_moving:.4g} ({f_moving:.2f}) |"
            )
        return "\n".join(lines)

    def plot(self, path: str | Path | None = None):
        """Four panels like the paper's figs. 4-6 (fixed: line, moving: markers)."""
        plt = pyplot(headless=path is not None)
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
        f = self.fixed.frequencies_hz
        for ax, (name, title, band) in zip(axes.ravel(), _PANELS, strict=True):
            if band is None:
                ax.loglog(f, self.fixed.psd(name), "-", lw=1.0, label="fixed vehicle")
                ax.loglog(f, self.moving.psd(name), "*", ms=2.5, label="moving vehicle (t = 0)")
            else:
                inside = (f >= band[0]) & (f <= band[1])
                ax.plot(f[inside], self.fixed.psd(name)[inside], "-", label="fixed vehicle")
                ax.plot(f[inside], self.moving.psd(name)[inside], ":", label="moving vehicle")
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("frequency (Hz)")
            ax.set_ylabel(f"PSD ({channel(name).psd_unit})")
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(
            f"fixed vs moving vehicle, {self.fixed.speed_mps * 3.6:.0f} km/h, "
            f"spectrum {self.fixed.spectrum}",
            fontsize=10,
        )
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


def compare_models(
    params: ModelParameters, speed_mps: float, spectrum: TrackSpectrum, m: int = PAPER_RING_CELLS
) -> ModelComparison:
    """Both models at one speed on the default 0.5-2000 Hz grid plus 48-55 Hz in detail."""
    grid = frequency_grid(
        speed_mps=speed_mps,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed_mps),
    )
    grid = np.unique(np.concatenate([grid, np.linspace(48.0, 55.0, 701)]))
    return ModelComparison(
        fixed=predict_fixed(params, speed_mps, spectrum, grid, m=m),
        moving=predict_moving(params, speed_mps, spectrum, grid, m=m),
    )
