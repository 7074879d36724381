"""Benchmark: the period-matrix and harmonic-balance solvers side by side.

Same speed, same frequency grid (the default 0.5-2000 Hz grid), all channels, period
statistics (16 instants); medians of ``--runs`` runs, measured in one process so the
ratio is meaningful on a shared machine. Prints JSON.

    .venv/bin/python scripts/bench_solvers.py [--speeds 100 250] [--runs 3]
"""

import argparse
import json
import statistics
import time

from ridepsd.grids import frequency_grid
from ridepsd.model.params import default_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.harmonic import harmonic_model, harmonic_unit_spectrum_response
from ridepsd.solvers.pem import moving_period_matrices, unit_spectrum_response


def timed(function):
    start = time.perf_counter()
    result = function()
    return time.perf_counter() - start, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[100.0, 250.0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    params = default_parameters()
    spectrum = spectrum_by_name("fra6")
    report = []
    for kmh in args.speeds:
        speed = kmh / 3.6
        grid = frequency_grid(
            speed_mps=speed,
            sleeper_spacing_m=params.track.sleeper_spacing_m,
            discontinuities_hz=spectrum.switch_frequencies_hz(speed),
        )
        period_times, harmonic_times, precompute = [], [], []
        for _ in range(args.runs):
            t, matrices = timed(lambda: moving_period_matrices(params, speed))  # noqa: B023
            t2, _ = timed(lambda: unit_spectrum_response(matrices, grid))  # noqa: B023
            period_times.append(t + t2)
            t3, model = timed(lambda: harmonic_model(params, speed))  # noqa: B023
            t4, _ = timed(lambda: harmonic_unit_spectrum_response(model, grid))  # noqa: B023
            harmonic_times.append(t3 + t4)
            precompute.append(t3)
        p, h = statistics.median(period_times), statistics.median(harmonic_times)
        report.append(
            {
                "speed_kmh": kmh,
                "n_frequencies": int(grid.size),
                "period_steps": matrices.steps,
                "period_solver_median_s": p,
                "harmonic_solver_median_s": h,
                "harmonic_precompute_median_s": statistics.median(precompute),
                "speedup": p / h,
            }
        )
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
