"""Speed and track-class sweeps from a prepared Predictor: the paper's figs. 7-9,
standard deviation against speed per channel, and comfort/unloading indicators against
speed for FRA classes 1-6 (PNG files; needs matplotlib)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ridepsd.indicators.limits import UNLOADING_RATIO
from ridepsd.model.channels import channel
from ridepsd.model.spectra import FRA_CLASSES
from ridepsd.online.predictor import Predictor
from ridepsd.results import pyplot

__all__ = ["comfort_figure", "comfort_sweep", "sweep_figures"]

FIG7_SPEEDS_KMH = (80.0, 160.0, 250.0)
FIG9_SPEED_KMH = 200.0
FIG9_CLASSES = (4, 5, 6)
COMFORT_CLASSES = FRA_CLASSES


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
                [s.min for s in stats],
                [s.max for s in stats],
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
    sweep = comfort_sweep(predictor)
    (out / "comfort.json").write_text(json.dumps(sweep, indent=1))
    written.append(out / "comfort.json")
    limit = predictor.indicator_settings.unloading_limit
    written.append(comfort_figure(sweep, out / "comfort.png", limit))
    return written


def comfort_sweep(predictor: Predictor, classes=COMFORT_CLASSES) -> dict:
    """Comfort and safety indicators against speed: ``{"speeds_kmh": [...], class:
    {"sperling_wz": [...], "wb_rms_mps2": [...], "n_mv_vertical": [...],
    "unloading_ratio_peak": [...]}}`` over the predictor's grid speeds."""
    speeds_kmh = [float(v) for v in predictor.config.speeds_kmh]
    out = {"speeds_kmh": speeds_kmh}
    for track_class in classes:
        rows = [predictor.query(v / 3.6, track_class).indicators for v in speeds_kmh]
        out[track_class] = {
            "sperling_wz": [r.sperling_wz for r in rows],
            "wb_rms_mps2": [r.wb_rms_mps2 for r in rows],
            "n_mv_vertical": [r.n_mv_vertical for r in rows],
            "unloading_ratio_peak": [max(r.unloading_peaks().values(), default=None) for r in rows],
        }
    return out


def comfort_figure(sweep: dict, path: str | Path, unloading_limit: float = UNLOADING_RATIO) -> Path:
    """Sperling's Wz, the EN 12299 Wb-weighted rms of the body acceleration and the
    expected unloading peak against speed, one line per FRA class of ``sweep``
    (:func:`comfort_sweep`) (PNG)."""
    plt = pyplot(headless=True)
    classes = [k for k in sweep if k != "speeds_kmh"]
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.2))
    panels = (
        ("sperling_wz", "Sperling Wz (vertical)"),
        ("wb_rms_mps2", "EN 12299 Wb-weighted rms (m/s²)"),
        ("unloading_ratio_peak", "expected peak dP/P0 (0.5-20 Hz, 60 s)"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        for track_class in classes:
            ax.plot(
                sweep["speeds_kmh"], sweep[track_class][key], lw=1.2, label=f"class {track_class}"
            )
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    for bound, text in ((2.5, "GB 5599 excellent / good"), (3.0, "acceptable limit")):
        axes[0].axhline(bound, color="k", lw=0.6, ls="--")
        axes[0].annotate(text, (sweep["speeds_kmh"][0], bound), fontsize=7, va="bottom")
    axes[2].axhline(unloading_limit, color="k", lw=0.6, ls="--")
    fig.suptitle("Ride comfort and wheel unloading against speed (half vehicle, body centre)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
