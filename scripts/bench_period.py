"""Benchmark: period matrices and all-frequency responses of one speed (moving model).

Prints JSON: state size, time to build the coupled system, the transition pass
(Phi[T, 0]), the adjoint load pass (G_k and output maps), the Schur form, all
frequencies, the total, and the memory held by the period matrices; medians of
``--runs`` runs. The fixed-vehicle model on the same grid is timed in the same run as a
baseline (machines are shared and noisy: compare ratios). ``--scaling`` adds totals
for other m, s and speeds.

    .venv/bin/python scripts/bench_period.py [--speed-kmh 100] [--runs 5] [--scaling]
"""

import argparse
import json
import statistics
import time

from ridepsd.grids import frequency_grid
from ridepsd.model.channels import PREDICTED_CHANNELS as CHANNELS
from ridepsd.model.params import default_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.coupled import coupled_system
from ridepsd.solvers.fixed import predict_fixed
from ridepsd.solvers.pem import steps_per_period, unit_spectrum_response
from ridepsd.solvers.period import period_matrices


def one_run(params, speed, grid, m, steps):
    start = time.perf_counter()
    system = coupled_system(params, speed, steps, m=m)
    built = time.perf_counter()
    matrices = period_matrices(system, tuple(CHANNELS))
    precomputed = time.perf_counter()
    unit_spectrum_response(matrices, grid)
    done = time.perf_counter()
    return {
        "build_s": built - start + matrices.timings_s["build_s"],
        "transition_s": matrices.timings_s["transition_s"],
        "load_s": matrices.timings_s["load_s"],
        "schur_s": matrices.timings_s["schur_s"],
        "frequencies_s": done - precomputed,
        "total_s": done - start,
    }, matrices


def median_runs(params, speed, grid, m, steps, runs):
    samples = [one_run(params, speed, grid, m, steps) for _ in range(runs)]
    matrices = samples[-1][1]
    keys = samples[0][0].keys()
    return {k: statistics.median(s[0][k] for s in samples) for k in keys}, matrices


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-kmh", type=float, default=100.0)
    parser.add_argument("--m", type=int, default=20)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--scaling", action="store_true")
    args = parser.parse_args()
    params = default_parameters()
    speed = args.speed_kmh / 3.6
    spectrum = spectrum_by_name("fra6")
    grid = frequency_grid(
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )
    steps = steps_per_period(speed, params.track.sleeper_spacing_m, grid.max())
    times, matrices = median_runs(params, speed, grid, args.m, steps, args.runs)
    baseline = []
    for _ in range(args.runs):
        start = time.perf_counter()
        predict_fixed(params, speed, spectrum, grid, m=args.m)
        baseline.append(time.perf_counter() - start)
    report = {
        "speed_kmh": args.speed_kmh,
        "m": args.m,
        "steps": steps,
        "n_frequencies": int(grid.size),
        "band_hz": [float(grid[0]), float(grid[-1])],
        "channels": len(CHANNELS),
        "state_size": matrices.n_state,
        "runs": args.runs,
        "median_s": times,
        "memory_per_speed_mb": matrices.nbytes / 1e6,
        "fixed_model_same_grid_median_s": statistics.median(baseline),
        "moving_over_fixed": times["total_s"] / statistics.median(baseline),
    }
    if args.scaling:
        scaling = {}
        for m in (10, 20, 40):
            scaling[f"m={m}"] = median_runs(params, speed, grid, m, steps, 3)[0]["total_s"]
        for factor in (0.5, 1, 2):
            s = int(steps * factor)
            scaling[f"s={s}"] = median_runs(params, speed, grid, args.m, s, 3)[0]["total_s"]
        for kmh in (50, 100, 200, 300):
            v = kmh / 3.6
            g = frequency_grid(
                speed_mps=v,
                sleeper_spacing_m=params.track.sleeper_spacing_m,
                discontinuities_hz=spectrum.switch_frequencies_hz(v),
            )
            s = steps_per_period(v, params.track.sleeper_spacing_m, g.max())
            scaling[f"{kmh} km/h (s={s})"] = median_runs(params, v, g, args.m, s, 3)[0]["total_s"]
        report["scaling_total_s"] = scaling
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
