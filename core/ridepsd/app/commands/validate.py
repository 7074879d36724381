"""``ridepsd validate``: the models against the paper's published numbers, and PEM
against a time-domain Monte-Carlo referee."""

from __future__ import annotations

import os
from pathlib import Path

from ridepsd.app.arguments import parameters, positive_float, speed_kmh
from ridepsd.model.spectra import spectrum_by_name

__all__ = ["HELP", "add_arguments", "main"]

HELP = "compare with the paper's published numbers"


def add_arguments(parser) -> None:
    parser.add_argument(
        "case",
        choices=["fixed", "moving", "montecarlo"],
        help="fixed: section 6.2 / Table 4; moving: Table 4 and section 6.2; "
        "montecarlo: PEM against a time-domain Monte-Carlo (Table 4)",
    )
    parser.add_argument("--params", help="parameter file (TOML); default: the paper's")
    parser.add_argument("--samples", type=int, default=200, help="montecarlo: samples")
    parser.add_argument("--seed", type=int, default=1, help="montecarlo: random seed")
    parser.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="montecarlo: parallel processes (default: all cores)",
    )
    parser.add_argument(
        "--speed-kmh", type=speed_kmh, default=100.0, help="montecarlo: speed (default 100)"
    )
    parser.add_argument(
        "--f-max",
        type=positive_float,
        default=2000.0,
        help="montecarlo: top of the band, Hz (default 2000)",
    )
    parser.add_argument(
        "--out-dir", default="out/montecarlo", help="montecarlo: where table4.md and table4.json go"
    )


def main(args) -> int:
    from ridepsd.studies.paper import compare_fixed_model, compare_moving_model, format_rows

    params = parameters(args.params)
    if args.case == "montecarlo":
        return _montecarlo(args, params)
    if args.case == "fixed":
        rows = compare_fixed_model(params)
    else:
        rows = compare_moving_model(params)
    print(f"{args.case}-vehicle model vs the paper (100 km/h, fra6, 0.5-2000 Hz, m = 20)")
    print(format_rows(rows))
    out = [r.quantity for r in rows if not r.within]
    checked = sum(r.tolerance is not None for r in rows)
    if out:
        print(f"FAIL: {len(out)} of {checked} checked values outside their tolerance: {out}")
        return 1
    print(f"PASS: all {checked} checked values within their tolerances")
    return 0


def _montecarlo(args, params) -> int:
    from ridepsd.studies.montecarlo_report import table_4

    table_4(
        params,
        args.speed_kmh / 3.6,
        spectrum_by_name("fra6"),
        band_hz=(0.5, args.f_max),
        n_samples=args.samples,
        seed=args.seed,
        jobs=args.jobs,
        out_dir=args.out_dir,
    )
    print((Path(args.out_dir) / "table4.md").read_text())
    print(f"wrote {args.out_dir}/table4.md and table4.json")
    return 0
