"""What several verbs share: the node's settings from the command line, and the checks
made before any long work (a bag readable, an output free, a cache writable)."""

from __future__ import annotations

import sys
from pathlib import Path

from ridepsd.online.config import MonitorConfig, setting
from ridepsd.online.predictor import DEFAULT_SPEEDS
from ridepsd.online.session import MonitorSession, build_predictor

from ..bags import BagError, BagInputs, read_inputs
from ..measured_bags import with_bag_inputs

__all__ = ["add_settings_arguments", "preflight", "settings"]

# command-line options that set one of the node's settings
_OPTION_SETTINGS = {
    "params": "params_file",
    "spectrum": "spectrum",
    "solver": "solver",
    "speeds": "speeds_kmh",
    "cache_dir": "cache_dir",
}


def add_settings_arguments(parser, *, topics: bool = True) -> None:
    """The options that set the node's settings (and, with ``topics``, the input topics)."""
    parser.add_argument(
        "--params-file",
        help="the node's own parameter YAML (ros__parameters): run as the node runs with "
        "it; the options below override it",
    )
    parser.add_argument(
        "--params",
        help="vehicle/track parameter file (TOML; one from 'ridepsd identify' brings its "
        "discrepancy and fault reference); default: monitor parameters",
    )
    if topics:
        parser.add_argument("--speed-topic", default="/speed")
        parser.add_argument("--class-topic", default="/track_class")
        parser.add_argument("--spectrum", help="'fra', 'fra_only' or a name (default 'fra')")
    parser.add_argument("--solver", choices=setting("solver").choices, help="default 'harmonic'")
    parser.add_argument("--speeds", help=f"predictor speed grid, km/h (default {DEFAULT_SPEEDS})")
    parser.add_argument("--cache-dir")


def settings(args, **defaults) -> dict:
    """The node's settings of a run: ``defaults``, the --params-file YAML's, then the
    options given."""
    values = dict(defaults)
    if args.params_file:
        values.update(MonitorConfig.from_yaml(args.params_file).changed())
    for option, name in _OPTION_SETTINGS.items():
        if getattr(args, option, None) is not None:
            values[name] = getattr(args, option)
    return values


def preflight(bag, out: Path, values: dict, *, prog: str, topics=("/speed", "/track_class")):
    """Everything that can be checked before the (long) precompute: the bag's inputs
    (a damaged bag's warning printed), the output path free, the configuration with the
    bag's measured channels, the cache writable, the measured channels predicted.
    Returns (inputs, config, predictor not prepared); BagError or ConfigError else."""
    inputs: BagInputs = read_inputs(bag, *topics)
    if inputs.damage:
        print(f"{prog}: warning: {inputs.damage}", file=sys.stderr)
    if Path(out).exists():
        raise BagError(f"{out} exists; choose another output path")
    config = with_bag_inputs(values, bag)
    predictor = build_predictor(config)
    problem = predictor.check_cache()
    if problem:
        raise BagError(f"{problem}; give a writable folder with --cache-dir")
    MonitorSession(config, predictor)  # the measured channels fit the predictor
    return inputs, config, predictor
