"""``ridepsd bag`` (also ``ridepsd-bag``): bag tools, one verb per module of
:mod:`ridepsd_ros.bag_verbs`.

ridepsd-bag generate DIR
ridepsd-bag analyze IN_BAG --out OUT_BAG [--params-file NODE_YAML] [--params TOML] [...]
ridepsd-bag analyze-many 'GLOB' --out DIR [--scheduler ADDRESS] [--workers N] [...]
ridepsd-bag play IN_BAG [--rate R] [--loop]
ridepsd-bag record OUT_BAG TOPIC [TOPIC ...]
"""

from __future__ import annotations

import argparse
import sys

from ridepsd.errors import route_warnings
from ridepsd.model.params import ParameterError

from .bag_verbs import analyze, analyze_many, generate, play, record
from .bags import BagError

__all__ = ["main"]

VERBS = {
    "generate": generate,
    "analyze": analyze,
    "analyze-many": analyze_many,
    "play": play,
    "record": record,
}
LIVE = ("play", "record")  # on the ROS graph: they take --ros-args


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd-bag``; returns the exit code."""
    route_warnings(lambda text: print(f"ridepsd-bag: warning: {text}", file=sys.stderr))
    parser = argparse.ArgumentParser(prog="ridepsd bag", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, verb in VERBS.items():
        verb.add_arguments(commands.add_parser(name, help=verb.HELP))
    args, ros_args = parser.parse_known_args(argv)
    if ros_args and args.command not in LIVE:
        parser.error(f"unrecognized arguments: {' '.join(ros_args)}")
    try:
        verb = VERBS[args.command]
        return verb.main(args, ros_args) if args.command in LIVE else verb.main(args)
    except KeyboardInterrupt:
        print("ridepsd-bag: interrupted", file=sys.stderr)
        return 130
    except (BagError, ParameterError, ValueError, OSError) as error:
        print(f"ridepsd-bag: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
