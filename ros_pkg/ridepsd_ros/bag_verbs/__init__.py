"""The verbs of ``ridepsd bag``: one module each, with ``add_arguments(parser)`` and
``main(args) -> int`` (as ros2cli's verbs)."""
