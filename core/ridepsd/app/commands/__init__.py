"""The subcommands of ``ridepsd``: one module each, with ``HELP``, ``add_arguments(parser)``
and ``main(args) -> int`` (as ros2cli's verbs)."""

from ridepsd.app.commands import (
    compare,
    estimate,
    identify,
    precompute,
    predict,
    sweep,
    synthesize,
    validate,
)

__all__ = ["COMMANDS"]

# in the order ``ridepsd --help`` lists them
COMMANDS = {
    "predict": predict,
    "compare": compare,
    "precompute": precompute,
    "sweep": sweep,
    "validate": validate,
    "synthesize": synthesize,
    "estimate": estimate,
    "identify": identify,
}
