"""``ridepsd sweep``: the paper's figs. 7-9 and the std against speed per channel, from
the predictor."""

from __future__ import annotations

from ridepsd.app.arguments import add_predictor_arguments, prepared_predictor

__all__ = ["HELP", "add_arguments", "main"]

HELP = "figs. 7-9 and std against speed per channel, from the predictor"


def add_arguments(parser) -> None:
    add_predictor_arguments(parser)
    parser.add_argument("--out-dir", default="out/sweep", help="where the PNGs go")


def main(args) -> int:
    from ridepsd.studies.sweep import sweep_figures

    for path in sweep_figures(prepared_predictor(args), args.out_dir):
        print(f"wrote {path}")
    return 0
