"""``ridepsd precompute``: fill the predictor cache over a speed grid (parallel,
resumable), or for many parameter sets on Dask."""

from __future__ import annotations

import sys
from pathlib import Path

from ridepsd.app.arguments import add_predictor_arguments, prepared_predictor
from ridepsd.progress import ProgressBar

__all__ = ["HELP", "add_arguments", "main"]

HELP = "fill the predictor cache over a speed grid (parallel, resumable)"


def add_arguments(parser) -> None:
    add_predictor_arguments(parser)
    parser.add_argument(
        "--param-sets",
        metavar="DIR",
        help="every *.toml in DIR x every --speeds grid, as Dask tasks (fleet extra)",
    )
    parser.add_argument(
        "--also-speeds",
        action="append",
        default=[],
        metavar="SPEEDS",
        help="with --param-sets: a further speed grid (repeatable)",
    )
    parser.add_argument("--scheduler", help="Dask scheduler address (default: local cluster)")
    parser.add_argument("--workers", type=int, help="local cluster workers (default: cores)")


def main(args) -> int:
    if args.param_sets:
        return _precompute_param_sets(args)
    if args.also_speeds or args.scheduler:
        raise ValueError("--also-speeds and --scheduler go with --param-sets")
    prepared_predictor(args)
    return 0


def _precompute_param_sets(args) -> int:
    from ridepsd.app.fleet import dask_client, precompute_param_sets
    from ridepsd.online.predictor import PredictorConfig

    files = sorted(Path(args.param_sets).glob("*.toml"))
    if not files:
        raise ValueError(f"--param-sets {args.param_sets}: no *.toml files there")
    grids = [args.speeds, *args.also_speeds]
    config = PredictorConfig(solver=args.solver, m=args.m)
    with dask_client(args.scheduler, args.workers) as client:
        print(f"{len(files)} parameter sets x {len(grids)} speed grids on {client}")
        bar = ProgressBar(0, "precompute", "speeds")
        report = precompute_param_sets(
            client, files, grids, config, args.cache_dir, progress=bar.progress
        )
        bar.close()
    print(f"computed {report['computed']} speeds; {len(report['failed'])} failed")
    for params_file, grid, kmh, error in report["failed"]:
        print(f"ridepsd: failed: {params_file} {grid} at {kmh:g} km/h: {error}", file=sys.stderr)
    return 1 if report["failed"] else 0
