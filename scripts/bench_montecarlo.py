"""Benchmark: Monte-Carlo cost per time step against the length of the finite track.

Prints JSON: for tracks of increasing length (longer clearances), the median wall time
per step of a batch of samples. Near-linear growth is the target.

    .venv/bin/python scripts/bench_montecarlo.py [--samples 10] [--runs 3]
"""

import argparse
import json
import statistics

from ridepsd.model.params import default_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.montecarlo import monte_carlo_samples, track_run


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    params = default_parameters()
    speed = 100 / 3.6
    rows = []
    for clearance_m in (12.0, 60.0, 160.0, 360.0):
        run = track_run(
            params, speed, 80, warmup_periods=10, window_periods=10, clearance_m=clearance_m
        )
        times = []
        for _ in range(args.runs):
            result = monte_carlo_samples(
                params,
                spectrum_by_name("fra6"),
                run,
                (0.5, 200.0),
                seed=1,
                sample_indices=list(range(args.samples)),
            )
            times.append(result.seconds / run.n_steps)
        rows.append(
            {
                "track_cells": run.n_cells,
                "dofs": 4 * run.n_cells + 12,
                "median_s_per_step": statistics.median(times),
            }
        )
    base = rows[0]
    for row in rows:
        row["cost_ratio"] = row["median_s_per_step"] / base["median_s_per_step"]
        row["length_ratio"] = row["track_cells"] / base["track_cells"]
    print(json.dumps({"samples_per_batch": args.samples, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
