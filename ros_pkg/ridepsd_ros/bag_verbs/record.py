"""``ridepsd bag record OUT_BAG TOPIC [TOPIC ...]``: record topics to MCAP until Ctrl-C."""

from __future__ import annotations

import time

from ridepsd.app.arguments import positive_float

from ..bags import BagError
from .live import ros_graph

__all__ = ["add_arguments", "main"]

HELP = "record topics to an MCAP bag until Ctrl-C"
DISCOVERY_S = 5.0  # default: how long to look for the topics' publishers, s


def add_arguments(parser) -> None:
    parser.add_argument("out_bag")
    parser.add_argument("topics", nargs="+")
    parser.add_argument(
        "--wait-s",
        type=positive_float,
        default=DISCOVERY_S,
        help=f"how long to look for the topics' publishers before giving up, s "
        f"(default {DISCOVERY_S:g})",
    )


def _types(executor, topics, wait_s: float) -> dict:
    """topic -> type of every topic that has a publisher within ``wait_s``."""
    import rclpy

    probe = rclpy.create_node("ridepsd_bag_probe")
    types, end = {}, time.monotonic() + wait_s
    while time.monotonic() < end and len(types) < len(topics):
        executor.spin_once(timeout_sec=0.1)
        known = dict(probe.get_topic_names_and_types())
        types = {t: known[t][0] for t in topics if t in known}
    probe.destroy_node()
    missing = sorted(set(topics) - set(types))
    if missing:
        raise BagError(f"no publisher found for {missing} within {wait_s:g} s (--wait-s)")
    return types


def main(args, ros_args=()) -> int:
    import rclpy

    from ..replay import BagRecorder

    with ros_graph(list(ros_args)) as executor:
        recorder = BagRecorder(args.out_bag, _types(executor, args.topics, args.wait_s))
        executor.add_node(recorder)
        heard = set()
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
                for topic in sorted(set(recorder.received) - heard):
                    # the subscription now matches a publisher: recording has started
                    print(f"first message on {topic}", flush=True)
                    heard.add(topic)
        finally:
            recorder.close()
            print(f"recorded {recorder.count} messages to {args.out_bag}")
            recorder.destroy_node()
    return 0
