"""``ridepsd bag play IN_BAG [--rate R] [--loop]``: publish a bag with its timing and /clock."""

from __future__ import annotations

from .live import ros_graph

__all__ = ["add_arguments", "main"]

HELP = "publish a bag with its original timing"


def add_arguments(parser) -> None:
    parser.add_argument("in_bag")
    parser.add_argument("--rate", type=float, default=1.0)
    parser.add_argument("--loop", action="store_true")


def main(args, ros_args=()) -> int:
    from ..replay import BagPlayer

    with ros_graph(list(ros_args)) as executor:
        player = BagPlayer(args.in_bag, rate=args.rate, loop=args.loop)
        executor.add_node(player)
        try:
            while not player.done:
                player.step()
                executor.spin_once(timeout_sec=min(0.05, player.wait_s()))
        finally:
            print(f"published {player.published} messages")
            player.destroy_node()
    return 0
