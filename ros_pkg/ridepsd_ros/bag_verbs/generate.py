"""``ridepsd bag generate DIR``: write the demo bags (deterministic)."""

from __future__ import annotations

from ..bags import BagError, write_demo_bags
from ..measured_bags import DEMO_SEEDS, write_measured_demo_bags

__all__ = ["add_arguments", "main"]

HELP = "write the demo bags run_a, awkward_b, measured_healthy and measured_damper"


def add_arguments(parser) -> None:
    parser.add_argument("directory")
    parser.add_argument(
        "--bags",
        default="run_a,awkward_b,measured_healthy,measured_damper",
        help="which (comma-separated; the measured ones take about 10 s each)",
    )


def main(args) -> int:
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
