"""``ridepsd bag analyze-many 'GLOB' --out DIR``: many bags on Dask (the fleet extra)."""

from __future__ import annotations

import sys

from ridepsd.online.config import MonitorConfig
from ridepsd.progress import ProgressBar

from .common import add_settings_arguments, settings

__all__ = ["add_arguments", "main"]

HELP = "analyse every bag matching a glob on Dask (fleet extra)"


def add_arguments(parser) -> None:
    parser.add_argument("pattern", help="glob of bags, quoted: 'recordings/*/run_*'")
    parser.add_argument("--out", required=True, help="output folder (reruns skip finished bags)")
    parser.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
    parser.add_argument("--workers", type=int, help="local cluster workers (default: cores)")
    add_settings_arguments(parser)


def main(args) -> int:
    from ..fleet_bags import analyze_many

    bar = ProgressBar(0, "analyze", "bags")
    report = analyze_many(
        args.pattern,
        args.out,
        MonitorConfig.from_values(settings(args)),
        scheduler=args.scheduler,
        workers=args.workers,
        topics={"speed_topic": args.speed_topic, "class_topic": args.class_topic},
        progress=bar.progress,
    )
    bar.close()
    print(
        f"analysed {len(report.analysed)}, skipped {len(report.skipped)} finished, "
        f"failed {len(report.failed)}"
    )
    for key, error in report.failed.items():
        print(f"ridepsd-bag: failed: {key}: {error}", file=sys.stderr)
    print(f"wrote {args.out}/fleet_summary.json, fleet_summary.csv, fleet_overview.png")
    return 1 if report.failed else 0
