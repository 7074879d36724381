"""Benchmark: predictor cold start (empty cache), warm start (full cache) and query time.

Prints JSON for the given solver and speed grid (default: the full default grid):
cold-start wall time on ``--jobs`` processes, warm-start time (loading and verifying
every file; median of ``--warm-runs``), the size of the cache on disk and of the loaded
responses in memory, and the median time of ``query`` over many calls (all channels,
the default output grid, indicators included), at random speeds and classes.
``--cache-dir`` reuses a filled cache (the cold start is then only what is missing).

    .venv/bin/python scripts/bench_predictor.py [--solver period] [--speeds 20:400:5]
        [--warm-runs 5] [--cache-dir DIR]
"""

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ridepsd.model.params import monitor_parameters
from ridepsd.model.spectra import FRA_CLASSES
from ridepsd.online.predictor import DEFAULT_SPEEDS, Predictor, PredictorConfig, speed_grid_kmh
from ridepsd.progress import ProgressBar


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="harmonic", choices=["period", "harmonic"])
    parser.add_argument("--speeds", default=DEFAULT_SPEEDS)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--queries", type=int, default=2000)
    parser.add_argument("--warm-runs", type=int, default=5)
    parser.add_argument("--cache-dir")
    args = parser.parse_args()
    params = monitor_parameters()
    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver)
    directory = args.cache_dir or tempfile.mkdtemp(prefix="ridepsd-bench-")
    start = time.perf_counter()
    with ProgressBar(0, "precompute", "speeds") as bar:
        Predictor(params, config, cache_dir=directory).prepare(
            jobs=args.jobs, progress=bar.progress
        )
    cold = time.perf_counter() - start
    warm_times = []
    for _ in range(args.warm_runs):
        start = time.perf_counter()
        warm = Predictor(params, config, cache_dir=directory).prepare()
        warm_times.append(time.perf_counter() - start)
    warm_s = statistics.median(warm_times)
    cache_mb = sum(p.stat().st_size for p in Path(directory).glob("*.npz")) / 1e6
    memory_mb = sum(d.gain.nbytes + d.frequencies_hz.nbytes for d in warm._data.values()) / 1e6
    rng = np.random.default_rng(0)
    low, high = warm.speeds_mps[0], warm.speeds_mps[-1]
    speeds = rng.uniform(low, high, args.queries)
    classes = rng.integers(FRA_CLASSES[0], FRA_CLASSES[-1] + 1, args.queries)
    for c in FRA_CLASSES:  # first use of a spectrum at a speed builds its variance pieces
        for v in warm.speeds_mps:
            warm.query(float(v), c)
    times = []
    for v, c in zip(speeds, classes, strict=True):
        t = time.perf_counter()
        warm.query(float(v), int(c))
        times.append(time.perf_counter() - t)
    print(
        json.dumps(
            {
                "solver": args.solver,
                "speeds": len(config.speeds_kmh),
                "output_frequencies": int(warm.frequencies_hz.size),
                "channels": len(config.channels),
                "jobs": args.jobs,
                "cold_start_s": cold,
                "warm_start_s": warm_s,
                "warm_start_range_s": [min(warm_times), max(warm_times)],
                "cache_mb": cache_mb,
                "responses_in_memory_mb": memory_mb,
                "query_median_ms": 1e3 * statistics.median(times),
                "query_p95_ms": 1e3 * float(np.percentile(times, 95)),
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
