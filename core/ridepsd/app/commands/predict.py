"""``ridepsd predict``: PSDs and standard deviations at one speed (fixed or moving model)."""

from __future__ import annotations

import dataclasses

from ridepsd.app.arguments import add_track_class, parameters, positive_float, speed_kmh
from ridepsd.grids import frequency_grid
from ridepsd.indicators.ride import format_indicators, ride_indicators
from ridepsd.model.spectra import spectrum_by_name, spectrum_names
from ridepsd.model.track import PAPER_RING_CELLS

__all__ = ["HELP", "add_arguments", "main"]

HELP = "PSDs and standard deviations at one speed"


def add_arguments(parser) -> None:
    parser.add_argument("--model", choices=["fixed", "moving"], default="moving")
    parser.add_argument("--speed-kmh", type=speed_kmh, required=True)
    source = parser.add_mutually_exclusive_group()
    add_track_class(source, help="FRA class with the paper's short-wave spectrum (default 6)")
    source.add_argument("--spectrum", choices=spectrum_names(), help="named spectrum instead")
    parser.add_argument("--params", help="parameter file (TOML); default: the paper's")
    parser.add_argument(
        "--m", type=int, default=PAPER_RING_CELLS, help=f"ring cells (default {PAPER_RING_CELLS})"
    )
    parser.add_argument("--f-min", type=positive_float, default=0.5, help="Hz (default 0.5)")
    parser.add_argument("--f-max", type=positive_float, default=2000.0, help="Hz (default 2000)")
    parser.add_argument("--n-freq", type=int, default=1200, help="log grid points (default 1200)")
    parser.add_argument(
        "--solver",
        choices=["period", "harmonic"],
        default="period",
        help="moving model: the paper's period matrices (default) or harmonic balance",
    )
    parser.add_argument(
        "--steps",
        type=int,
        help="moving model: time steps per period s (default: 20 per cycle of --f-max)",
    )
    parser.add_argument("--json", metavar="FILE", help="write frequencies, PSDs and stds")
    parser.add_argument("--plot", metavar="FILE", help="write a PNG of the PSDs")


def _grid(args, params, spectrum, speed):
    if args.f_min >= args.f_max:
        raise ValueError(f"--f-min {args.f_min} must be below --f-max {args.f_max}")
    return frequency_grid(
        args.f_min,
        args.f_max,
        args.n_freq,
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )


def main(args) -> int:
    from ridepsd.solvers.fixed import predict_fixed
    from ridepsd.solvers.moving import predict_moving

    params = parameters(args.params)
    name = args.spectrum or f"fra{args.track_class or 6}"
    spectrum = spectrum_by_name(name)
    speed = args.speed_kmh / 3.6
    grid = _grid(args, params, spectrum, speed)
    if args.model == "fixed":
        result = predict_fixed(params, speed, spectrum, grid, m=args.m)
    else:
        result = predict_moving(
            params, speed, spectrum, grid, m=args.m, steps=args.steps, solver=args.solver
        )
    result = dataclasses.replace(
        result, indicators=ride_indicators(result, params.static_wheel_load_n)
    )
    settings = ", ".join(f"{k} = {v}" for k, v in result.settings.items() if k != "band_hz")
    print(
        f"model {result.model}, {args.speed_kmh:g} km/h, spectrum {name}, "
        f"{args.f_min:g}-{args.f_max:g} Hz, {settings}, "
        f"parameters {args.params or 'the bundled defaults'}"
    )
    moving = result.model == "moving"
    header = f"{'channel':<16}{'std (t=0)':>12}" + (
        f"{'mean':>12}{'min':>12}{'max':>12}" if moving else ""
    )
    print(header + "  unit    peak at (Hz)")
    for channel_name, c in result.channels.items():
        f_peak, _ = result.peak(channel_name)
        row = f"{channel_name:<16}{c.std:>12.5g}"
        if moving:
            row += "".join(f"{getattr(c.period_std, k):>12.5g}" for k in ("mean", "min", "max"))
        print(f"{row}  {c.unit:<7} {f_peak:9.3f}")
    print(format_indicators(result.indicators))
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    if args.plot:
        result.plot(path=args.plot)
        print(f"wrote {args.plot}")
    return 0
