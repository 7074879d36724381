"""Benchmark: ``analyze-many`` throughput (bags per minute) with 1 and 2 Dask workers.

Writes ``--bags`` copies of the demo bags, fills (or reuses) the predictor cache of the
given speed grid, then analyses the folder on a fresh local cluster of each size, in
the same run, and prints JSON: wall time (cluster start included) and bags per minute.

    .venv/bin/python scripts/bench_fleet.py [--bags 12] [--cache-dir DIR] [--runs 3]
"""

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from ridepsd.online.config import MonitorConfig
from ridepsd.online.predictor import DEFAULT_SPEEDS, Predictor, PredictorConfig, speed_grid_kmh
from ridepsd.progress import ProgressBar
from ridepsd_ros.bags import write_demo_bags
from ridepsd_ros.fleet_bags import analyze_many


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bags", type=int, default=12)
    parser.add_argument("--speeds", default=DEFAULT_SPEEDS)
    parser.add_argument("--cache-dir")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds))
    with ProgressBar(0, "precompute", "speeds") as bar:
        Predictor(config=config, cache_dir=args.cache_dir).prepare(jobs=2, progress=bar.progress)
    work = Path(tempfile.mkdtemp(prefix="ridepsd-fleet-bench-"))
    demo = work / "demo"
    write_demo_bags(demo)
    bags = work / "bags"
    for i in range(args.bags):
        source = demo / ("run_a" if i % 2 == 0 else "awkward_b")
        shutil.copytree(source, bags / f"bag_{i:03d}")
    times = {w: [] for w in args.workers}
    for run in range(args.runs):
        for workers in args.workers:
            out = work / f"out_{workers}_{run}"
            start = time.perf_counter()
            settings = {"speeds_kmh": args.speeds, "cache_dir": args.cache_dir or ""}
            report = analyze_many(
                str(bags / "*"), out, MonitorConfig.from_values(settings), workers=workers
            )
            times[workers].append(time.perf_counter() - start)
            assert len(report.analysed) == args.bags and not report.failed
    result = {
        "bags": args.bags,
        "speeds": len(config.speeds_kmh),
        "runs": args.runs,
        **{
            f"workers_{w}": {
                "median_s": statistics.median(t),
                "bags_per_minute": 60.0 * args.bags / statistics.median(t),
                "all_s": t,
            }
            for w, t in times.items()
        },
    }
    print(json.dumps(result, indent=1))
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
