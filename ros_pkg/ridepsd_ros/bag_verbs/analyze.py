"""``ridepsd bag analyze IN_BAG --out OUT_BAG``: a bag through the node's session offline."""

from __future__ import annotations

import os
from pathlib import Path

from ridepsd.online.workers import single_blas_thread
from ridepsd.progress import ProgressBar

from ..bags import analyze_bag, plot_analysis
from ..measured_bags import estimate_summary, write_estimate
from .common import add_settings_arguments, preflight, settings

__all__ = ["add_arguments", "main"]

HELP = "run a bag through the node's logic offline"


def add_arguments(parser) -> None:
    parser.add_argument("in_bag")
    parser.add_argument("--out", required=True, help="output bag (must not exist)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    add_settings_arguments(parser)


def main(args) -> int:
    topics = (args.speed_topic, args.class_topic)
    inputs, config, predictor = preflight(
        args.in_bag, Path(args.out), settings(args), prog="ridepsd-bag", topics=topics
    )
    with ProgressBar(0, "precompute", "speeds") as bar:
        predictor.prepare(jobs=args.jobs, progress=bar.progress)
    with single_blas_thread():  # as the node runs: the same sums, the same last bits
        analysis = analyze_bag(
            args.in_bag,
            args.out,
            predictor,
            config=config,
            inputs=inputs,
            speed_topic=args.speed_topic,
            class_topic=args.class_topic,
        )
    plot = args.out.rstrip("/") + ".png"
    plot_analysis(analysis, plot)
    print(f"{len(analysis.rows)} publications; counts {analysis.counts}")
    written = [args.out, f"{args.out}.csv", f"{args.out}.json", plot]
    if analysis.estimates:
        estimate = args.out + ".estimate"
        written += write_estimate(analysis, analysis.settings, args.in_bag, estimate)
        print(estimate_summary(analysis, args.in_bag))
    print("wrote " + ", ".join(str(w) for w in written))
    return 0
