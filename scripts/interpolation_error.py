"""Predictor interpolation error at mid-grid speeds against exact computations.

For each speed, the relative error of the interpolated std (t = 0 and period
mean/min/max) of every channel against the solver run directly at that speed. Prints
a Markdown table per speed (the worst channel/statistic, and rail1_acc apart) and, at
the end, the worst error of each channel over all speeds.

    .venv/bin/python scripts/interpolation_error.py [--midpoints | --speeds-kmh 42.5 ...]
        [--jobs 2] [--cache-dir DIR] [--rail-loss-factor 0.02] [--m 40]

``--midpoints`` checks the midpoint of every interval of the speed grid (one exact
computation each, about 2 s per speed on 2 cores); ``--rail-loss-factor 0`` runs the paper's
undamped rail instead of the monitor's parameters.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ridepsd.model.params import (
    MONITOR_RAIL_LOSS_FACTOR,
    monitor_parameters,
)
from ridepsd.online.predictor import (
    DEFAULT_SPEEDS,
    Predictor,
    PredictorConfig,
    exact_result,
    speed_grid_kmh,
)
from ridepsd.progress import ProgressBar

STATS = ("t0", "mean", "min", "max")


def _stds(result):
    """{channel: [t0, mean, min, max]} of a result."""
    return {
        name: [c.std, *(getattr(c.period_std, k) for k in STATS[1:])]
        for name, c in result.channels.items()
    }


def _exact(args):
    params, config, kmh = args
    return kmh, _stds(exact_result(params, config, kmh / 3.6, 6))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="harmonic", choices=["period", "harmonic"])
    parser.add_argument("--cache-dir")
    parser.add_argument("--m", type=int, default=PredictorConfig.m, help="Floquet ring cells")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--speeds", default=DEFAULT_SPEEDS, help="the predictor's grid, km/h")
    parser.add_argument("--rail-loss-factor", type=float, default=MONITOR_RAIL_LOSS_FACTOR)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--midpoints", action="store_true", help="every interval's midpoint")
    group.add_argument(
        "--speeds-kmh",
        type=float,
        nargs="+",
        default=[22.5, 42.5, 77.5, 103.75, 157.5, 202.5, 252.5, 302.5, 397.5],
    )
    args = parser.parse_args()
    params = monitor_parameters(args.rail_loss_factor)
    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver, m=args.m)
    predictor = Predictor(params, config, cache_dir=args.cache_dir)
    with ProgressBar(0, "precompute", "speeds") as bar:
        predictor.prepare(jobs=args.jobs, progress=bar.progress)
    grid = np.asarray(config.speeds_kmh)
    speeds = list(0.5 * (grid[1:] + grid[:-1])) if args.midpoints else args.speeds_kmh
    print(f"rail loss factor {args.rail_loss_factor:g} at 2 kHz, m = {args.m}, {args.solver}\n")
    print("| speed (km/h) | worst (channel stat) | rail1_acc t=0 | rail1_acc worst period stat |")
    print("|---:|---|---:|---:|")
    worst_per_channel: dict[str, tuple[float, str]] = {}
    bar = ProgressBar(len(speeds), "exact", "speeds")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        tasks = [(params, config, float(kmh)) for kmh in speeds]
        for done, (kmh, exact) in enumerate(pool.map(_exact, tasks), start=1):
            got = _stds(predictor.query(kmh / 3.6, 6))
            errors = {
                (name, stat): abs(g / e - 1)
                for name in got
                for stat, g, e in zip(STATS, got[name], exact[name], strict=True)
            }
            (name, stat), worst = max(errors.items(), key=lambda item: item[1])
            rail_period = max(errors["rail1_acc", s] for s in STATS[1:])
            bar.update(done)
            print(
                f"| {kmh:g} | {100 * worst:.3f} % ({name} {stat}) "
                f"| {100 * errors['rail1_acc', 't0']:.3f} % | {100 * rail_period:.3f} % |"
            )
            for (channel, stat), error in errors.items():
                if error > worst_per_channel.get(channel, (-1.0, ""))[0]:
                    worst_per_channel[channel] = (error, f"{stat} at {kmh:g} km/h")
    bar.close()
    print("\n| channel | worst error over these speeds |\n|---|---:|")
    for channel, (error, where) in worst_per_channel.items():
        print(f"| {channel} | {100 * error:.3f} % ({where}) |")


if __name__ == "__main__":
    main()
