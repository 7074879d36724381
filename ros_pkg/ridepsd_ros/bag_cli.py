"""``ridepsd-bag``: write the demo bags, analyse a bag offline.

ridepsd-bag generate DIR
ridepsd-bag analyze IN_BAG --out OUT_BAG [--speed-topic /speed] [--class-topic /track_class]
                    [--solver period|harmonic] [--speeds 20:400:5] [--cache-dir DIR]
"""

from __future__ import annotations

import argparse
import os
import sys

from .bags import BagError, analyze_bag, plot_analysis, write_demo_bags

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd-bag``; returns the exit code."""
    parser = argparse.ArgumentParser(prog="ridepsd-bag", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    generate = commands.add_parser("generate", help="write the demo bags run_a and awkward_b")
    generate.add_argument("directory")
    analyze = commands.add_parser("analyze", help="run a bag through the node's logic offline")
    analyze.add_argument("in_bag")
    analyze.add_argument("--out", required=True, help="output bag (must not exist)")
    analyze.add_argument("--speed-topic", default="/speed")
    analyze.add_argument("--class-topic", default="/track_class")
    analyze.add_argument("--spectrum", default="fra", help="'fra', 'fra_only' or a name")
    analyze.add_argument("--solver", choices=["period", "harmonic"], default="period")
    analyze.add_argument("--speeds", default="20:400:5", help="predictor speed grid, km/h")
    analyze.add_argument("--cache-dir")
    analyze.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    try:
        if args.command == "generate":
            for path in write_demo_bags(args.directory):
                print(f"wrote {path}")
            return 0
        from ridepsd.predictor import Predictor, PredictorConfig, speed_grid_kmh

        config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver)
        predictor = Predictor(
            config=config,
            cache_dir=args.cache_dir,
            warn=lambda m: print(f"ridepsd-bag: warning: {m}", file=sys.stderr),
        )
        predictor.prepare(jobs=args.jobs, show_progress=True)
        analysis = analyze_bag(
            args.in_bag,
            args.out,
            predictor,
            spectrum_family=args.spectrum,
            speed_topic=args.speed_topic,
            class_topic=args.class_topic,
        )
        plot = args.out.rstrip("/") + ".png"
        plot_analysis(analysis, plot)
        print(f"{len(analysis.rows)} publications; counts {analysis.counts}")
        print(f"wrote {args.out}, {args.out}.csv, {args.out}.json, {plot}")
        return 0
    except (BagError, ValueError) as error:
        print(f"ridepsd-bag: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
