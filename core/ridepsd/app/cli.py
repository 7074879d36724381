"""Command line: ``ridepsd predict``, ``compare``, ``validate``, ``precompute``, ``sweep``,
``synthesize`` and ``estimate`` (:mod:`ridepsd.app.estimate`).

Units at this edge: speed in km/h (``--speed-kmh``), everything printed in SI.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

from ridepsd._version import __version__
from ridepsd.app.estimate import add_commands as add_estimation_commands
from ridepsd.app.estimate import run_estimate, run_synthesize
from ridepsd.app.identify import add_arguments as add_identify_arguments
from ridepsd.app.identify import main as run_identify
from ridepsd.errors import route_warnings
from ridepsd.grids import frequency_grid
from ridepsd.indicators.ride import format_indicators, ride_indicators
from ridepsd.model.params import (
    ParameterError,
    default_parameters,
    load_parameters,
    monitor_parameters,
)
from ridepsd.model.spectra import FRA_CLASSES, spectrum_by_name, spectrum_names
from ridepsd.model.track import PAPER_RING_CELLS
from ridepsd.online.predictor import DEFAULT_SPEEDS, PREDICTOR_RING_CELLS
from ridepsd.progress import ProgressBar

__all__ = ["main"]


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


MAX_SPEED_KMH = 600.0  # beyond any railway vehicle (the record is 575 km/h)


def _speed_kmh(text: str) -> float:
    value = _positive_float(text)
    if value > MAX_SPEED_KMH:
        raise argparse.ArgumentTypeError(
            f"{text!r} km/h is beyond {MAX_SPEED_KMH:g} km/h, faster than any railway vehicle"
        )
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ridepsd",
        description="Random vibration of a railway vehicle on an infinite periodic track.",
    )
    parser.add_argument("--version", action="version", version=f"ridepsd {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    predict = commands.add_parser("predict", help="PSDs and standard deviations at one speed")
    predict.add_argument("--model", choices=["fixed", "moving"], default="moving")
    predict.add_argument("--speed-kmh", type=_speed_kmh, required=True)
    source = predict.add_mutually_exclusive_group()
    source.add_argument(
        "--track-class",
        type=int,
        choices=FRA_CLASSES,
        metavar=f"{{{FRA_CLASSES[0]}..{FRA_CLASSES[-1]}}}",
        help="FRA class with the paper's short-wave spectrum (default 6)",
    )
    source.add_argument("--spectrum", choices=spectrum_names(), help="named spectrum instead")
    predict.add_argument("--params", help="parameter file (TOML); default: the paper's")
    predict.add_argument(
        "--m", type=int, default=PAPER_RING_CELLS, help=f"ring cells (default {PAPER_RING_CELLS})"
    )
    predict.add_argument("--f-min", type=_positive_float, default=0.5, help="Hz (default 0.5)")
    predict.add_argument("--f-max", type=_positive_float, default=2000.0, help="Hz (default 2000)")
    predict.add_argument("--n-freq", type=int, default=1200, help="log grid points (default 1200)")
    predict.add_argument(
        "--solver",
        choices=["period", "harmonic"],
        default="period",
        help="moving model: the paper's period matrices (default) or harmonic balance",
    )
    predict.add_argument(
        "--steps",
        type=int,
        help="moving model: time steps per period s (default: 20 per cycle of --f-max)",
    )
    predict.add_argument("--json", metavar="FILE", help="write frequencies, PSDs and stds")
    predict.add_argument("--plot", metavar="FILE", help="write a PNG of the PSDs")

    compare = commands.add_parser("compare", help="fixed vs moving model PSDs (figs. 4-6)")
    compare.add_argument("--speed-kmh", type=_speed_kmh, default=100.0)
    compare.add_argument(
        "--track-class",
        type=int,
        choices=FRA_CLASSES,
        metavar=f"{{{FRA_CLASSES[0]}..{FRA_CLASSES[-1]}}}",
        default=6,
    )
    compare.add_argument("--params", help="parameter file (TOML); default: the paper's")
    compare.add_argument(
        "--m", type=int, default=PAPER_RING_CELLS, help=f"ring cells (default {PAPER_RING_CELLS})"
    )
    compare.add_argument("--plot", metavar="FILE", default="compare.png", help="PNG to write")

    for name, text in (
        ("precompute", "fill the predictor cache over a speed grid (parallel, resumable)"),
        ("sweep", "figs. 7-9 and std against speed per channel, from the predictor"),
    ):
        sub = commands.add_parser(name, help=text)
        sub.add_argument(
            "--speeds",
            default=DEFAULT_SPEEDS,
            help=f"km/h, 'start:stop:step' pieces or speeds (default {DEFAULT_SPEEDS})",
        )
        sub.add_argument("--solver", choices=["period", "harmonic"], default="harmonic")
        sub.add_argument(
            "--m",
            type=int,
            default=PREDICTOR_RING_CELLS,
            help=f"Floquet ring cells (default {PREDICTOR_RING_CELLS})",
        )
        sub.add_argument(
            "--jobs",
            type=int,
            default=os.cpu_count() or 1,
            help="parallel processes (default: all cores)",
        )
        sub.add_argument("--cache-dir", help="cache folder (default: the user's cache dir)")
        sub.add_argument(
            "--params", help="parameter file (TOML); default: the paper's with a damped rail"
        )
        if name == "sweep":
            sub.add_argument("--out-dir", default="out/sweep", help="where the PNGs go")
        else:
            sub.add_argument(
                "--param-sets",
                metavar="DIR",
                help="every *.toml in DIR x every --speeds grid, as Dask tasks (fleet extra)",
            )
            sub.add_argument(
                "--also-speeds",
                action="append",
                default=[],
                metavar="SPEEDS",
                help="with --param-sets: a further speed grid (repeatable)",
            )
            sub.add_argument("--scheduler", help="Dask scheduler address (default: local cluster)")
            sub.add_argument("--workers", type=int, help="local cluster workers (default: cores)")

    validate = commands.add_parser("validate", help="compare with the paper's published numbers")
    validate.add_argument(
        "case",
        choices=["fixed", "moving", "montecarlo"],
        help="fixed: section 6.2 / Table 4; moving: Table 4 and section 6.2; "
        "montecarlo: PEM against a time-domain Monte-Carlo (Table 4)",
    )
    validate.add_argument("--params", help="parameter file (TOML); default: the paper's")
    validate.add_argument("--samples", type=int, default=200, help="montecarlo: samples")
    validate.add_argument("--seed", type=int, default=1, help="montecarlo: random seed")
    validate.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="montecarlo: parallel processes (default: all cores)",
    )
    validate.add_argument(
        "--speed-kmh", type=_speed_kmh, default=100.0, help="montecarlo: speed (default 100)"
    )
    validate.add_argument(
        "--f-max",
        type=_positive_float,
        default=2000.0,
        help="montecarlo: top of the band, Hz (default 2000)",
    )
    validate.add_argument(
        "--out-dir", default="out/montecarlo", help="montecarlo: where table4.md and table4.json go"
    )
    add_estimation_commands(commands)
    add_identify_arguments(
        commands.add_parser("identify", help="the vehicle's parameters from a reference run")
    )
    for entry in _plugins():  # dispatched before argparse (they parse their own options)
        commands.add_parser(
            entry.name, help=f"provided by {entry.module}: see 'ridepsd {entry.name} --help'"
        )
    return parser


def _parameters(path: str | None, default=default_parameters):
    return load_parameters(path) if path else default()


def _grid(args, params, spectrum, speed):
    if args.f_min >= args.f_max:
        raise ValueError(f"--f-min {args.f_min} must be below --f-max {args.f_max}")
    return frequency_grid(
        args.f_min,
        args.f_max,
        args.n_freq,
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )


def _predict(args) -> int:
    from ridepsd.solvers.fixed import predict_fixed
    from ridepsd.solvers.moving import predict_moving

    params = _parameters(args.params)
    name = args.spectrum or f"fra{args.track_class or 6}"
    spectrum = spectrum_by_name(name)
    speed = args.speed_kmh / 3.6
    grid = _grid(args, params, spectrum, speed)
    if args.model == "fixed":
        result = predict_fixed(params, speed, spectrum, grid, m=args.m)
    else:
        result = predict_moving(
            params, speed, spectrum, grid, m=args.m, steps=args.steps, solver=args.solver
        )
    result = dataclasses.replace(
        result, indicators=ride_indicators(result, params.static_wheel_load_n)
    )
    settings = ", ".join(f"{k} = {v}" for k, v in result.settings.items() if k != "band_hz")
    print(
        f"model {result.model}, {args.speed_kmh:g} km/h, spectrum {name}, "
        f"{args.f_min:g}-{args.f_max:g} Hz, {settings}, "
        f"parameters {args.params or 'the bundled defaults'}"
    )
    moving = result.model == "moving"
    header = f"{'channel':<16}{'std (t=0)':>12}" + (
        f"{'mean':>12}{'min':>12}{'max':>12}" if moving else ""
    )
    print(header + "  unit    peak at (Hz)")
    for channel_name, c in result.channels.items():
        f_peak, _ = result.peak(channel_name)
        row = f"{channel_name:<16}{c.std:>12.5g}"
        if moving:
            row += "".join(f"{getattr(c.period_std, k):>12.5g}" for k in ("mean", "min", "max"))
        print(f"{row}  {c.unit:<7} {f_peak:9.3f}")
    print(format_indicators(result.indicators))
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    if args.plot:
        result.plot(path=args.plot)
        print(f"wrote {args.plot}")
    return 0


def _compare(args) -> int:
    from ridepsd.studies.comparison import compare_models

    params = _parameters(args.params)
    comparison = compare_models(
        params, args.speed_kmh / 3.6, spectrum_by_name(f"fra{args.track_class}"), m=args.m
    )
    print(comparison.table())
    comparison.plot(path=args.plot)
    print(f"wrote {args.plot}")
    return 0


def _predictor(args):
    from ridepsd.online.predictor import Predictor, PredictorConfig, speed_grid_kmh

    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver, m=args.m)
    predictor = Predictor(
        _parameters(args.params, monitor_parameters),
        config,
        cache_dir=args.cache_dir,
    )
    problem = predictor.check_cache()
    if problem:
        raise ValueError(f"{problem}; give a writable folder with --cache-dir")
    missing = len(predictor.missing_speeds_kmh())
    print(
        f"{len(config.speeds_kmh)} speeds ({args.speeds} km/h), solver {args.solver}, cache "
        f"{predictor.cache.directory}: {len(config.speeds_kmh) - missing} cached, "
        f"{missing} to compute on {args.jobs} processes"
    )
    with ProgressBar(0, "precompute", "speeds") as bar:
        predictor.prepare(jobs=args.jobs, progress=bar.progress)
    print(
        f"ready: load {predictor.timings_s['load_s']:.2f} s, "
        f"compute {predictor.timings_s['compute_s']:.1f} s"
    )
    return predictor


def _precompute(args) -> int:
    if args.param_sets:
        return _precompute_param_sets(args)
    if args.also_speeds or args.scheduler:
        raise ValueError("--also-speeds and --scheduler go with --param-sets")
    _predictor(args)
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


def _sweep(args) -> int:
    from ridepsd.studies.sweep import sweep_figures

    for path in sweep_figures(_predictor(args), args.out_dir):
        print(f"wrote {path}")
    return 0


def _validate(args) -> int:
    from ridepsd.studies.paper import compare_fixed_model, compare_moving_model, format_rows

    params = _parameters(args.params)
    if args.case == "montecarlo":
        return _validate_montecarlo(args, params)
    if args.case == "fixed":
        rows = compare_fixed_model(params)
    else:
        rows = compare_moving_model(params)
    print(f"{args.case}-vehicle model vs the paper (100 km/h, fra6, 0.5-2000 Hz, m = 20)")
    print(format_rows(rows))
    out = [r.quantity for r in rows if not r.within]
    checked = sum(r.tolerance is not None for r in rows)
    if out:
        print(f"FAIL: {len(out)} of {checked} checked values outside their tolerance: {out}")
        return 1
    print(f"PASS: all {checked} checked values within their tolerances")
    return 0


def _validate_montecarlo(args, params) -> int:
    from ridepsd.studies.montecarlo_report import table_4

    table_4(
        params,
        args.speed_kmh / 3.6,
        spectrum_by_name("fra6"),
        band_hz=(0.5, args.f_max),
        n_samples=args.samples,
        seed=args.seed,
        jobs=args.jobs,
        out_dir=args.out_dir,
    )
    print((Path(args.out_dir) / "table4.md").read_text())
    print(f"wrote {args.out_dir}/table4.md and table4.json")
    return 0


def _plugins():
    """Subcommands other installed packages provide (entry point group
    ``ridepsd.commands``); the core knows nothing of them beyond their names."""
    from importlib.metadata import entry_points

    return list(entry_points(group="ridepsd.commands"))


def _plugin(name: str):
    """The entry function of plugin subcommand ``name``, or None."""
    for entry in _plugins():
        if entry.name == name:
            return entry.load()
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ridepsd`` console script; returns the exit code."""
    route_warnings(lambda text: print(f"ridepsd: warning: {text}", file=sys.stderr))
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not argv[0].startswith("-"):
        command = _plugin(argv[0])
        if command is not None:
            return command(argv[1:])
    args = _build_parser().parse_args(argv)
    try:
        handler = {
            "predict": _predict,
            "compare": _compare,
            "validate": _validate,
            "precompute": _precompute,
            "sweep": _sweep,
            "synthesize": run_synthesize,
            "estimate": run_estimate,
            "identify": run_identify,
        }
        return handler[args.command](args)
    except KeyboardInterrupt:
        print("ridepsd: interrupted", file=sys.stderr)
        return 130
    except (ParameterError, ValueError, OSError) as error:
        print(f"ridepsd: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
