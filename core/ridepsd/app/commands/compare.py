"""``ridepsd compare``: fixed vs moving model PSDs (the paper's figs. 4-6)."""

from __future__ import annotations

from ridepsd.app.arguments import add_track_class, parameters, speed_kmh
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.model.track import PAPER_RING_CELLS

__all__ = ["HELP", "add_arguments", "main"]

HELP = "fixed vs moving model PSDs (figs. 4-6)"


def add_arguments(parser) -> None:
    parser.add_argument("--speed-kmh", type=speed_kmh, default=100.0)
    add_track_class(parser, default=6)
    parser.add_argument("--params", help="parameter file (TOML); default: the paper's")
    parser.add_argument(
        "--m", type=int, default=PAPER_RING_CELLS, help=f"ring cells (default {PAPER_RING_CELLS})"
    )
    parser.add_argument("--plot", metavar="FILE", default="parser.png", help="PNG to write")


def main(args) -> int:
    from ridepsd.studies.comparison import compare_models

    params = parameters(args.params)
    comparison = compare_models(
        params, args.speed_kmh / 3.6, spectrum_by_name(f"fra{args.track_class}"), m=args.m
    )
    print(comparison.table())
    comparison.plot(path=args.plot)
    print(f"wrote {args.plot}")
    return 0
