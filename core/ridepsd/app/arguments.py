"""What several subcommands share: option types (speed in km/h at this edge, everything
else SI), the parameter file, sensor noise, parameter factors, the prepared predictor."""

from __future__ import annotations

import argparse
import os

import numpy as np

from ridepsd.estimation.models import fixed_gains, moving_gains
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import default_parameters, load_parameters, monitor_parameters
from ridepsd.model.spectra import FRA_CLASSES
from ridepsd.online.predictor import DEFAULT_SPEEDS, PREDICTOR_RING_CELLS
from ridepsd.progress import ProgressBar

__all__ = [
    "MAX_SPEED_KMH",
    "add_predictor_arguments",
    "add_track_class",
    "factors",
    "gains",
    "noise",
    "parameters",
    "positive_float",
    "positive_int",
    "prepared_predictor",
    "section_a_v",
    "section_index",
    "speed_kmh",
]

MAX_SPEED_KMH = 600.0  # beyond any railway vehicle (the record is 575 km/h)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be 1 or more")
    return value


def section_a_v(text: str) -> tuple[int, float]:
    """``SECTION:A_V`` (an integer section, A_V > 0 in cm²·rad/m) as (section, A_V)."""
    index, sep, a_v = text.partition(":")
    try:
        section = int(index)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected SECTION:A_V, SECTION an integer"
        ) from None
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected SECTION:A_V")
    try:
        return section, positive_float(a_v)
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(f"{text!r}: A_V {error}") from None


def speed_kmh(text: str) -> float:
    value = positive_float(text)
    if value > MAX_SPEED_KMH:
        raise argparse.ArgumentTypeError(
            f"{text!r} km/h is beyond {MAX_SPEED_KMH:g} km/h, faster than any railway vehicle"
        )
    return value


def add_track_class(parser, **options) -> None:
    """``--track-class`` (an FRA class)."""
    parser.add_argument(
        "--track-class",
        type=int,
        choices=FRA_CLASSES,
        metavar=f"{{{FRA_CLASSES[0]}..{FRA_CLASSES[-1]}}}",
        **options,
    )


def parameters(path: str | None, default=default_parameters):
    """The parameter file at ``path``, or ``default()``."""
    return load_parameters(path) if path else default()


def noise(text: str | None) -> dict:
    """``name=psd,name=psd`` -> dict; '' -> {}; None -> the defaults."""
    if text is None:
        return dict(DEFAULT_NOISE_PSD)
    out = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        if name not in MEASURABLE_CHANNELS:
            raise ValueError(f"--noise: unknown channel {name!r}; allowed: {MEASURABLE_CHANNELS}")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"--noise {item!r}: {value!r} is not a number") from None
    return out


def factors(text: str | None, option: str) -> dict:
    """``key=factor,...`` -> dict (keys of the identifiable parameters); ValueError naming
    the option and the bad item."""
    from ridepsd.estimation.parametric import parameter

    out = {}
    for item in filter(None, (text or "").split(",")):
        key, _, value = item.partition("=")
        try:
            parameter(key.strip())
            factor = float(value)
        except ValueError as error:
            raise ValueError(f"{option} {item!r}: {error}") from None
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"{option} {item!r}: the factor must be a finite number > 0")
        out[key.strip()] = factor
    return out


def section_index(text: str, n_sections: int) -> int:
    try:
        index = int(text)
    except ValueError:
        raise ValueError(f"--degrade ...@{text}: SECTION must be an integer") from None
    if not 0 <= index < n_sections:
        raise ValueError(f"--degrade ...@{index}: the route has sections 0-{n_sections - 1}")
    return index


def gains(model: str, params):
    """The gain source of ``model`` ("fixed" or "moving")."""
    return fixed_gains(params) if model == "fixed" else moving_gains(params)


def add_predictor_arguments(sub) -> None:
    """The predictor's grid, solver, ring, processes, cache and parameters."""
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


def prepared_predictor(args):
    """The predictor of the options, its missing speeds computed (with a progress bar)."""
    from ridepsd.online.predictor import Predictor, PredictorConfig, speed_grid_kmh

    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver, m=args.m)
    predictor = Predictor(
        parameters(args.params, monitor_parameters),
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
