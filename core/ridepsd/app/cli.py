"""Command line: ``ridepsd <command>``, each command a module of
:mod:`ridepsd.app.commands` (``predict``, ``compare``, ``precompute``, ``sweep``,
``validate``, ``synthesize``, ``estimate``, ``identify``), and the commands other
installed packages provide (``bag`` and ``view`` from the ROS package).

Units at this edge: speed in km/h (``--speed-kmh``), everything printed in SI.
"""

from __future__ import annotations

import argparse
import sys

from ridepsd._version import __version__
from ridepsd.app.commands import COMMANDS
from ridepsd.errors import route_warnings
from ridepsd.model.params import ParameterError

__all__ = ["main"]


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ridepsd",
        description="Random vibration of a railway vehicle on an infinite periodic track.",
    )
    parser.add_argument("--version", action="version", version=f"ridepsd {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, command in COMMANDS.items():
        command.add_arguments(commands.add_parser(name, help=command.HELP))
    for entry in _plugins():  # dispatched before argparse (they parse their own options)
        commands.add_parser(
            entry.name, help=f"provided by {entry.module}: see 'ridepsd {entry.name} --help'"
        )
    return parser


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
        return COMMANDS[args.command].main(args)
    except KeyboardInterrupt:
        print("ridepsd: interrupted", file=sys.stderr)
        return 130
    except (ParameterError, ValueError, OSError) as error:
        print(f"ridepsd: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
