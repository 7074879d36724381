"""Benchmark: CPU cost of the estimator (numbers for the notes, not a test).

Three channels (car body, bogie, axle box) at 2048 Hz on a synthetic route; the model's
unit gains are computed before the timing (a gain source caches them per speed, as a
monitor does). Prints JSON: CPU ms per second of measured signal for the Welch spectra
of all three channels, and CPU ms per section estimate, medians of ``--runs`` runs.

    python scripts/bench_estimation.py [--runs 5] [--sections 40]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from ridepsd import monitor_parameters
from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.roughness import EstimatorOptions, estimate_section
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
from ridepsd.online.workers import single_blas_thread

# the synthetic sensors' noise floors, (m/s^2)^2/Hz
NOISE = {c: DEFAULT_NOISE_PSD[c] for c in ("body_acc", "bogie1_acc", "wheel1_acc")}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--sections", type=int, default=40)
    args = parser.parse_args()
    # as the node runs the estimator: OpenBLAS's helper thread would spin after each
    # small product and count as this process's CPU (128 ms per section on a busy
    # machine instead of 15)
    single_blas_thread()
    params = monitor_parameters()
    gains = fixed_gains(params)
    speeds = (80, 160, 250, 120)
    route = [RouteSection(speeds[k % 4] / 3.6, 1.0) for k in range(args.sections)]
    record, _ = synthesize_route(
        route, gains, channels=tuple(NOISE), noise_psd=NOISE, sample_rate_hz=2048.0
    )
    seconds = record.n_samples / record.sample_rate_hz
    options = EstimatorOptions(noise_psd=NOISE)
    sections = section_spectra(record)
    for s in sections:  # warm the gain source's cache
        for spectrum in s.spectra.values():
            gains(spectrum.speed_mps)
    welch, estimate = [], []
    for _ in range(args.runs):
        start = time.process_time()
        sections = section_spectra(record)
        welch.append((time.process_time() - start) / seconds * 1e3)
        start = time.process_time()
        for s in sections:
            estimate_section(s, gains, params, options)
        estimate.append((time.process_time() - start) / len(sections) * 1e3)
    print(
        json.dumps(
            {
                "signal_s": round(seconds, 1),
                "sections": len(sections),
                "channels": list(NOISE),
                "sample_rate_hz": record.sample_rate_hz,
                "welch_cpu_ms_per_signal_s": round(statistics.median(welch), 3),
                "estimate_cpu_ms_per_section": round(statistics.median(estimate), 2),
                "runs": args.runs,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
