"""``ridepsd bag`` (also ``ridepsd-bag``): bag tools.

ridepsd-bag generate DIR
ridepsd-bag analyze IN_BAG --out OUT_BAG [--params-file NODE_YAML] [--params TOML]
                    [--speed-topic /speed] [--class-topic /track_class]
                    [--solver period|harmonic] [--speeds SPEEDS] [--cache-dir DIR]
ridepsd-bag analyze-many 'GLOB' --out DIR [--scheduler ADDRESS] [--workers N] [same options]
ridepsd-bag play IN_BAG [--rate R] [--loop]
ridepsd-bag record OUT_BAG TOPIC [TOPIC ...]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ridepsd.errors import route_warnings
from ridepsd.model.params import ParameterError
from ridepsd.online.config import MonitorConfig
from ridepsd.online.predictor import DEFAULT_SPEEDS
from ridepsd.online.session import MonitorSession, build_predictor
from ridepsd.progress import ProgressBar
from ridepsd.solvers.moving import SOLVERS

from .bags import BagError, analyze_bag, plot_analysis, read_inputs, write_demo_bags
from .measured_bags import estimate_summary, with_bag_inputs, write_estimate

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd-bag``; returns the exit code."""
    route_warnings(lambda text: print(f"ridepsd-bag: warning: {text}", file=sys.stderr))
    parser = argparse.ArgumentParser(prog="ridepsd bag", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    generate = commands.add_parser(
        "generate",
        help="write the demo bags run_a, awkward_b, measured_healthy and measured_damper",
    )
    generate.add_argument("directory")
    generate.add_argument(
        "--bags",
        default="run_a,awkward_b,measured_healthy,measured_damper",
        help="which (comma-separated; the measured ones take about 10 s each)",
    )
    analyze = commands.add_parser("analyze", help="run a bag through the node's logic offline")
    analyze.add_argument("in_bag")
    analyze.add_argument("--out", required=True, help="output bag (must not exist)")
    analyze.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    analyze.add_argument(
        "--params",
        help="parameter file (TOML; an identified vehicle from 'ridepsd identify' brings its "
        "discrepancy and fault reference); default: monitor parameters",
    )
    many = commands.add_parser(
        "analyze-many", help="analyse every bag matching a glob on Dask (fleet extra)"
    )
    many.add_argument("pattern", help="glob of bags, quoted: 'recordings/*/run_*'")
    many.add_argument("--out", required=True, help="output folder (reruns skip finished bags)")
    many.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
    many.add_argument("--workers", type=int, help="local cluster workers (default: cores)")
    for sub in (analyze, many):
        sub.add_argument(
            "--params-file",
            help="the node's own parameter YAML (ros__parameters): offline runs as the node "
            "does with it; the options below override it",
        )
        sub.add_argument("--speed-topic", default="/speed")
        sub.add_argument("--class-topic", default="/track_class")
        sub.add_argument("--spectrum", help="'fra', 'fra_only' or a name (default 'fra')")
        sub.add_argument("--solver", choices=SOLVERS, help="default 'harmonic'")
        sub.add_argument("--speeds", help=f"predictor speed grid, km/h (default {DEFAULT_SPEEDS})")
        sub.add_argument("--cache-dir")
    play = commands.add_parser("play", help="publish a bag with its original timing")
    play.add_argument("in_bag")
    play.add_argument("--rate", type=float, default=1.0)
    play.add_argument("--loop", action="store_true")
    record = commands.add_parser("record", help="record topics to an MCAP bag until Ctrl-C")
    record.add_argument("out_bag")
    record.add_argument("topics", nargs="+")
    args, ros_args = parser.parse_known_args(argv)
    try:
        if args.command in ("play", "record"):
            return _live(args, ros_args)
        if args.command == "generate":
            from .measured_bags import DEMO_SEEDS, write_measured_demo_bags

            names = [n.strip() for n in args.bags.split(",") if n.strip()]
            unknown = sorted(set(names) - {"run_a", "awkward_b", *DEMO_SEEDS})
            if unknown:
                raise BagError(f"--bags: no demo bag {unknown}")
            written = []
            if {"run_a", "awkward_b"} & set(names):
                written += [p for p in write_demo_bags(args.directory) if p.name in names]
            measured = [n for n in names if n in DEMO_SEEDS]
            if measured:
                written += write_measured_demo_bags(args.directory, names=measured)
            for path in written:
                print(f"wrote {path}")
            return 0
        values = _values(args)
        if args.command == "analyze-many":
            return _analyze_many(args, MonitorConfig.from_values(values))
        # everything that can be checked is checked before the (long) precompute
        inputs = read_inputs(args.in_bag, args.speed_topic, args.class_topic)
        if inputs.damage:
            print(f"ridepsd-bag: warning: {inputs.damage}", file=sys.stderr)
        if Path(args.out).exists():
            raise BagError(f"{args.out} exists; choose another output path")
        config = with_bag_inputs(values, args.in_bag)
        predictor = build_predictor(config)
        problem = predictor.check_cache()
        if problem:
            raise BagError(f"{problem}; give a writable folder with --cache-dir")
        MonitorSession(config, predictor)  # the measured channels fit the predictor
        with ProgressBar(0, "precompute", "speeds") as bar:
            predictor.prepare(jobs=args.jobs, progress=bar.progress)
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
    except (BagError, ParameterError, ValueError, OSError) as error:
        print(f"ridepsd-bag: error: {error}", file=sys.stderr)
        return 2


# command-line options that set one of the node's settings
_OPTION_SETTINGS = {
    "params": "params_file",
    "spectrum": "spectrum",
    "solver": "solver",
    "speeds": "speeds_kmh",
    "cache_dir": "cache_dir",
}


def _values(args) -> dict:
    """The node's settings of an analysis: the --params-file YAML's, then the options."""
    values = MonitorConfig.from_yaml(args.params_file).changed() if args.params_file else {}
    for option, name in _OPTION_SETTINGS.items():
        if getattr(args, option, None) is not None:
            values[name] = getattr(args, option)
    return values


def _analyze_many(args, config) -> int:
    from .fleet_bags import analyze_many

    bar = ProgressBar(0, "analyze", "bags")
    report = analyze_many(
        args.pattern,
        args.out,
        config,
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


def _live(args, ros_args) -> int:
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .replay import BagPlayer, BagRecorder

    rclpy.init(args=["ridepsd-bag", *ros_args])
    executor = SingleThreadedExecutor()
    node = None
    try:
        if args.command == "play":
            node = BagPlayer(args.in_bag, rate=args.rate, loop=args.loop)
            executor.add_node(node)
            while not node.done:
                node.step()
                executor.spin_once(timeout_sec=min(0.05, node.wait_s()))
            print(f"published {node.published} messages")
        else:
            probe = rclpy.create_node("ridepsd_bag_probe")
            types, end = {}, time.monotonic() + 5.0
            while time.monotonic() < end and len(types) < len(args.topics):
                executor.spin_once(timeout_sec=0.1)
                known = dict(probe.get_topic_names_and_types())
                types = {t: known[t][0] for t in args.topics if t in known}
            probe.destroy_node()
            missing = sorted(set(args.topics) - set(types))
            if missing:
                raise BagError(f"no publisher found for {missing} within 5 s")
            node = BagRecorder(args.out_bag, types)
            executor.add_node(node)
            try:
                while rclpy.ok():
                    executor.spin_once(timeout_sec=0.1)
            finally:
                node.close()
                print(f"recorded {node.count} messages to {args.out_bag}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
