"""Monte-Carlo estimates against PEM, in the form of the paper's Table 4.

Runs :func:`ridepsd.solvers.montecarlo.monte_carlo_samples` in parallel batches (processes),
reduces the per-sample mean squares to estimates with standard errors, and writes a
Markdown and a JSON table.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ridepsd.grids import frequency_grid
from ridepsd.model.params import ModelParameters
from ridepsd.model.spectra import TrackSpectrum
from ridepsd.progress import ProgressBar
from ridepsd.solvers.montecarlo import monte_carlo_samples, track_run
from ridepsd.solvers.moving import predict_moving
from ridepsd.solvers.pem import steps_per_period

__all__ = ["MonteCarloEstimate", "estimate", "run_monte_carlo", "table_4"]

# Table 4 of the paper: proposed method, and Monte-Carlo with 100 samples (mean, range).
PAPER_TABLE_4 = {
    "body_acc": (0.1126, 0.1092, 0.0139),
    "bogie1_acc": (0.4388, 0.4387, 0.0826),
    "sleeper1_acc": (38.7380, 38.7229, 5.6498),
    "ballast1_acc": (20.315, 20.3633, 2.7547),
    "wheel1_force": (26189.0, 26502.0, 3427.0),
}
PAPER_CPU_S = {"pem_wheel_force": 21.20, "mc_100_samples_wheel_force": 15596.0}


@dataclass(frozen=True)
class MonteCarloEstimate:
    """Estimates of one channel from N samples.

    ``std`` is the root of the mean window variance (unbiased for the variance), with
    its standard error ``std_error``; ``sample_std_min/max`` the range of the per-sample
    window stds (the paper's fluctuation); ``std_t0`` the root of the mean square at the
    sleeper-over-wheel instants; ``std_t0_error`` its standard error.
    """

    std: float
    std_error: float
    sample_std_min: float
    sample_std_max: float
    std_t0: float
    std_t0_error: float


def _root_with_error(mean_squares: np.ndarray) -> tuple[float, float]:
    n = mean_squares.size
    mean = float(mean_squares.mean())
    error_of_mean = float(mean_squares.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    root = np.sqrt(mean)
    return float(root), error_of_mean / (2.0 * root)  # delta method for the square root


def estimate(window_mean_square: np.ndarray, phase0_mean_square: np.ndarray) -> MonteCarloEstimate:
    """Estimate from per-sample window and phase-0 mean squares, each (n_samples,)."""
    std, std_error = _root_with_error(window_mean_square)
    std_t0, std_t0_error = _root_with_error(phase0_mean_square)
    per_sample = np.sqrt(window_mean_square)
    return MonteCarloEstimate(
        std=std,
        std_error=std_error,
        sample_std_min=float(per_sample.min()),
        sample_std_max=float(per_sample.max()),
        std_t0=std_t0,
        std_t0_error=std_t0_error,
    )


def _batch(args):
    params, spectrum, run, band, seed, indices, channels = args
    result = monte_carlo_samples(params, spectrum, run, band, seed, indices, channels)
    return indices, result


def run_monte_carlo(
    params: ModelParameters,
    speed_mps: float,
    spectrum: TrackSpectrum,
    band_hz: tuple[float, float],
    n_samples: int,
    seed: int,
    jobs: int = 1,
    channels: tuple[str, ...] = tuple(PAPER_TABLE_4),
    steps: int | None = None,
    warmup_periods: int = 60,
    window_periods: int = 50,
    show_progress: bool = True,
    batch_size: int | None = None,
):
    """Run ``n_samples`` samples in batches over ``jobs`` processes.

    A batch integrates its samples together (as columns); ``batch_size`` defaults to a
    quarter of the samples per job.

    Returns (window_mean_square (n_channels, N), phase_mean_square (n_channels, N, s),
    cpu_seconds, run).
    """
    if n_samples < 2:
        raise ValueError(f"n_samples = {n_samples}: need at least 2 for a standard error")
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: need at least 1")
    if steps is None:
        steps = steps_per_period(speed_mps, params.track.sleeper_spacing_m, band_hz[1])
    run = track_run(params, speed_mps, steps, warmup_periods, window_periods)
    per_batch = batch_size or max(1, -(-n_samples // (4 * jobs)))
    batches = [
        list(range(i, min(i + per_batch, n_samples))) for i in range(0, n_samples, per_batch)
    ]
    window = np.empty((len(channels), n_samples))
    phase = np.empty((len(channels), n_samples, steps))
    cpu = 0.0
    done = 0
    bar = ProgressBar(n_samples, "Monte-Carlo", "samples", enabled=show_progress)
    tasks = [(params, spectrum, run, band_hz, seed, b, channels) for b in batches]
    if jobs == 1:
        results = map(_batch, tasks)
    else:
        pool = ProcessPoolExecutor(max_workers=jobs)
        results = (f.result() for f in as_completed([pool.submit(_batch, t) for t in tasks]))
    try:
        for indices, result in results:
            window[:, indices] = result.window_mean_square
            phase[:, indices] = result.phase_mean_square
            cpu += result.seconds
            done += len(indices)
            bar.update(done)
    finally:
        if jobs > 1:
            pool.shutdown(cancel_futures=True)
    bar.close()
    return window, phase, cpu, run


def table_4(
    params: ModelParameters,
    speed_mps: float,
    spectrum: TrackSpectrum,
    *,
    band_hz: tuple[float, float],
    n_samples: int,
    seed: int,
    jobs: int,
    out_dir: str | Path,
    show_progress: bool = True,
) -> dict:
    """PEM and Monte-Carlo side by side; writes ``table4.md`` and ``table4.json``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    channels = tuple(PAPER_TABLE_4)
    start = time.process_time()
    grid = frequency_grid(
        band_hz[0],
        band_hz[1],
        speed_mps=speed_mps,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed_mps),
    )
    pem = predict_moving(params, speed_mps, spectrum, grid, channels=channels)
    pem_cpu = time.process_time() - start
    window, phase, mc_cpu, run = run_monte_carlo(
        params,
        speed_mps,
        spectrum,
        band_hz,
        n_samples,
        seed,
        jobs,
        channels,
        steps=pem.settings["steps"],
        show_progress=show_progress,
    )
    rows = {}
    for c, name in enumerate(channels):
        est = estimate(window[c], phase[c, :, 0])
        pem_mean = pem.channels[name].period_std.mean
        rows[name] = {
            "paper_proposed": PAPER_TABLE_4[name][0],
            "paper_mc_100": PAPER_TABLE_4[name][1],
            "paper_mc_100_range": PAPER_TABLE_4[name][2],
            "pem_t0": pem.std(name),
            "pem_period_mean": pem_mean,
            "mc_std": est.std,
            "mc_std_error": est.std_error,
            "mc_sample_std_range": [est.sample_std_min, est.sample_std_max],
            "mc_t0": est.std_t0,
            "mc_t0_error": est.std_t0_error,
            "z_period_mean": (est.std - pem_mean) / est.std_error,
            "z_t0": (est.std_t0 - pem.std(name)) / est.std_t0_error,
        }
    mc_per_sample = mc_cpu / n_samples
    worst_relative_error = max(r["mc_std_error"] / r["mc_std"] for r in rows.values())
    samples_for_1_percent = n_samples * (worst_relative_error / 0.01) ** 2
    report = {
        "speed_kmh": speed_mps * 3.6,
        "spectrum": spectrum.name,
        "band_hz": list(band_hz),
        "samples": n_samples,
        "seed": seed,
        "steps_per_period": run.steps_per_period,
        "window_periods": run.window_periods,
        "track_cells": run.n_cells,
        "channels": rows,
        "cpu_s": {
            "pem": pem_cpu,
            "mc_total": mc_cpu,
            "mc_per_sample": mc_per_sample,
            "mc_samples_for_1_percent": samples_for_1_percent,
            "mc_for_1_percent": mc_per_sample * samples_for_1_percent,
            "mc_over_pem_at_1_percent": mc_per_sample * samples_for_1_percent / pem_cpu,
            "paper": PAPER_CPU_S,
        },
        "cores": os.cpu_count(),
    }
    (out_dir / "table4.json").write_text(json.dumps(report, indent=1))
    (out_dir / "table4.md").write_text(_markdown(report))
    return report


def _markdown(report: dict) -> str:
    lines = [
        f"# Table 4: PEM vs Monte-Carlo ({report['speed_kmh']:.0f} km/h, {report['spectrum']}, "
        f"{report['band_hz'][0]}-{report['band_hz'][1]} Hz, {report['samples']} samples, "
        f"seed {report['seed']})",
        "",
        "| quantity | paper proposed | paper MC (100) | ridepsd PEM t=0 | ridepsd PEM period mean "
        "| ridepsd MC (mean ± s.e.) | MC sample range | MC at t=0 | z (mean) | z (t=0) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in report["channels"].items():
        lo, hi = r["mc_sample_std_range"]
        lines.append(
            f"| {name} | {r['paper_proposed']:.5g} | {r['paper_mc_100']:.5g} ± "
            f"{r['paper_mc_100_range']:.3g} | {r['pem_t0']:.5g} | {r['pem_period_mean']:.5g} | "
            f"{r['mc_std']:.5g} ± {r['mc_std_error']:.3g} | {lo:.4g}-{hi:.4g} | "
            f"{r['mc_t0']:.5g} ± {r['mc_t0_error']:.3g} | {r['z_period_mean']:+.2f} | "
            f"{r['z_t0']:+.2f} |"
        )
    cpu = report["cpu_s"]
    lines += [
        "",
        f"CPU time: PEM {cpu['pem']:.2f} s (all five quantities); Monte-Carlo "
        f"{cpu['mc_total']:.0f} s ({cpu['mc_per_sample']:.2f} s per sample). For a 1 % "
        f"standard error Monte-Carlo needs about {cpu['mc_samples_for_1_percent']:.0f} samples, "
        f"{cpu['mc_for_1_percent']:.3g} s: {cpu['mc_over_pem_at_1_percent']:.3g} x PEM. "
        f"(Paper: 21.2 s PEM vs 15 596 s for 100 samples at about ±13 %.)",
        "",
    ]
    return "\n".join(lines)
