"""Speed and track-class sweeps from a prepared Predictor: the paper's figs. 7-9 and
standard deviation against speed per channel (PNG files; needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .channels import channel
from .predictor import Predictor
from .result import pyplot

__all__ = ["sweep_figures"]

FIG7_SPEEDS_KMH = (80.0, 160.0, 250.0)
FIG9_SPEED_KMH = 200.0
FIG9_CLASSES = (4, 5, 6)


def _psd_panels(plt, path, title, curves, names):
    """One log-log panel per channel; ``curves``: list of (label, SpectralResult)."""
    fig, axes = plt.subplots(1, len(names), figsize=(5.0 * len(names), 3.8), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        for label, result in curves:
            ax.loglog(result.frequencies_hz, result.psd(name), lw=1.0, label=label)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(f"PSD ({channel(name).psd_unit})")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sweep_figures(predictor: Predictor, out_dir: str | Path) -> list[Path]:
    """Write fig7.png, fig8.png, fig9.png and std_<channel>.png; return their paths."""
    plt = pyplot(headless=True)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    by_speed = [(f"{v:g} km/h", predictor.query(v / 3.6, 6)) for v in FIG7_SPEEDS_KMH]
    written.append(
        _psd_panels(
            plt,
            out / "fig7.png",
            "Fig. 7: vehicle responses at different speeds (class 6)",
            by_speed,
            ["body_acc", "bogie1_acc", "wheel1_force"],
        )
    )
    written.append(
        _psd_panels(
            plt,
            out / "fig8.png",
            "Fig. 8: track accelerations under wheel 1 at different speeds",
            by_speed,
            ["rail1_acc", "sleeper1_acc", "ballast1_acc"],
        )
    )
    by_class = [(f"class {c}", predictor.query(FIG9_SPEED_KMH / 3.6, c)) for c in FIG9_CLASSES]
    written.append(
        _psd_panels(
            plt,
            out / "fig9.png",
            f"Fig. 9: classes 4-6 at {FIG9_SPEED_KMH:g} km/h",
            by_class,
            ["body_acc", "rail1_acc", "sleeper1_acc", "ballast1_acc"],
        )
    )
    speeds_kmh = np.asarray(predictor.config.speeds_kmh)
    for name in predictor.config.channels:
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        for track_class in FIG9_CLASSES:
            results = [predictor.query(v / 3.6, track_class) for v in speeds_kmh]
            t0 = [r.std(name) for r in results]
            stats = [r.channels[name].period_std for r in results]
            (line,) = ax.plot(speeds_kmh, t0, lw=1.2, label=f"class {track_class}, t = 0")
            ax.fill_between(
                speeds_kmh,
                [s["min"] for s in stats],
                [s["max"] for s in stats],
                color=line.get_color(),
                alpha=0.2,
                lw=0,
                label=f"class {track_class}, period min-max",
            )
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel(f"std ({channel(name).unit})")
        ax.set_title(f"{name}: standard deviation against speed", fontsize=10)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"std_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
