"""``ridepsd synthesize``: a seeded ground-truth record (statistics tier,
:mod:`ridepsd.estimation.synthesis`, or physics tier, :mod:`ridepsd.estimation.physics`):
``record.csv`` and ``truth.json`` beside it."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from ridepsd.app import arguments as opts
from ridepsd.estimation.records import write_csv
from ridepsd.estimation.synthesis import RouteSection, synthesize_route
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import monitor_parameters
from ridepsd.progress import ProgressBar

__all__ = ["HELP", "add_arguments", "main"]

HELP = "a seeded ground-truth measured record"

# the default synthetic route: 4 speeds x 10 sections of 200 m, the roughness stepping
# through classes 6..2 and values between them (A_v multiples of fra4's 0.5376)
DEFAULT_ROUTE_SPEEDS_KMH = (80.0, 120.0, 160.0, 200.0)
DEFAULT_ROUTE_THETAS = (0.4, 0.7, 1.0, 1.5, 1.9)


def _numbers(text: str, option: str) -> list[float]:
    """Comma-separated numbers > 0, or ValueError naming the option."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} {text!r}: comma-separated numbers expected") from None
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise ValueError(f"{option} {text!r}: every value must be a finite number > 0")
    return values


def add_arguments(parser) -> None:
    parser.add_argument("--out", required=True, help="folder for record.csv and truth.json")
    parser.add_argument(
        "--tier",
        choices=["statistics", "physics"],
        default="statistics",
        help="statistics: Gaussian records through the model (fast); physics: the vehicle "
        "simulated in time on a physical track (minutes per km)",
    )
    parser.add_argument(
        "--model", choices=["fixed", "moving"], default="moving", help="statistics tier's model"
    )
    parser.add_argument("--spectrum", default="fra4", help="configured spectrum (default fra4)")
    parser.add_argument(
        "--channels", default="body_acc,bogie1_acc,wheel1_acc", help="comma-separated channels"
    )
    parser.add_argument(
        "--speeds-kmh", default=",".join(f"{v:g}" for v in DEFAULT_ROUTE_SPEEDS_KMH)
    )
    parser.add_argument("--sections-per-speed", type=int, default=10)
    parser.add_argument(
        "--thetas",
        default=",".join(f"{t:g}" for t in DEFAULT_ROUTE_THETAS),
        help="A_v / A_v(spectrum), cycled section by section",
    )
    parser.add_argument("--section-length-m", type=float, default=200.0)
    parser.add_argument("--sample-rate-hz", type=float, default=2048.0)
    parser.add_argument("--noise", help="white sensor noise, 'channel=(m/s^2)^2/Hz,...'")
    parser.add_argument(
        "--degrade-secondary-damping",
        type=float,
        default=1.0,
        metavar="FACTOR",
        help="simulate a vehicle whose secondary damping is FACTOR times the model's",
    )
    parser.add_argument(
        "--vehicle-factors",
        metavar="KEY=FACTOR,...",
        help="simulate a car that is not the model: each named parameter (e.g. "
        "body_mass=1.08,secondary_damping=0.85) times its factor",
    )
    parser.add_argument(
        "--degrade",
        metavar="KEY=FACTOR[@SECTION]",
        help="an element changed by FACTOR from section SECTION on (default 0), e.g. "
        "secondary_damping=0.5@20 (statistics tier; the physics tier from section 0 only)",
    )
    parser.add_argument(
        "--phase",
        action="store_true",
        help="statistics tier: give every channel the fixed model's phase, so that the "
        "channels' cross-spectra carry the car's transmissibilities (what `ridepsd identify` "
        "fits besides the spectra); without, the channels are in phase with one another "
        "(the physics tier always has the phases)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--params", help="parameter file (TOML); default: monitor parameters")


def main(args) -> int:
    params = opts.parameters(args.params, monitor_parameters)
    channels = tuple(filter(None, args.channels.split(",")))
    unknown = set(channels) - set(MEASURABLE_CHANNELS)
    if unknown:
        raise ValueError(f"--channels: unknown {sorted(unknown)}; allowed: {MEASURABLE_CHANNELS}")
    speeds = [v / 3.6 for v in _numbers(args.speeds_kmh, "--speeds-kmh")]
    thetas = _numbers(args.thetas, "--thetas")
    if args.sections_per_speed < 1 or not speeds or not thetas:
        raise ValueError("need speeds, thetas and at least one section per speed")
    route, k = [], 0
    for v in speeds:
        for _ in range(args.sections_per_speed):
            route.append(RouteSection(v, thetas[k % len(thetas)]))
            k += 1
    from ridepsd.estimation.parametric import apply_factors

    damping = params.vehicle.secondary_damping_ns_per_m * args.degrade_secondary_damping
    vehicle = params.replace(vehicle__secondary_damping_ns_per_m=damping)
    factors = opts.factors(args.vehicle_factors, "--vehicle-factors")
    vehicle = apply_factors(vehicle, factors)
    degraded, onset = vehicle, 0
    if args.degrade:
        change, _, at = args.degrade.partition("@")
        degraded = apply_factors(vehicle, opts.factors(change, "--degrade"))
        onset = opts.section_index(at, len(route)) if at else 0
        if args.tier == "physics" and onset:
            raise ValueError("--degrade ...@SECTION: the physics tier simulates one vehicle")
        if args.tier == "physics":
            vehicle = degraded
    noise = {c: p for c, p in opts.noise(args.noise).items() if c in channels}
    if args.tier == "physics":
        from ridepsd.estimation.physics import PhysicsOptions, simulate_measured_route

        with ProgressBar(1000, "simulate", "permille") as bar:
            record, truth = simulate_measured_route(
                params,
                route,
                spectrum=args.spectrum,
                channels=channels,
                section_length_m=args.section_length_m,
                noise_psd=noise,
                vehicle=vehicle,
                options=PhysicsOptions(sample_rate_hz=args.sample_rate_hz),
                seed=args.seed,
                progress=lambda fraction: bar.update(int(1000 * fraction)),
            )
    else:
        record, truth = synthesize_route(
            route,
            opts.gains(args.model, vehicle),
            spectrum=args.spectrum,
            channels=channels,
            section_length_m=args.section_length_m,
            sample_rate_hz=args.sample_rate_hz,
            noise_psd=noise,
            seed=args.seed,
            onset=(onset, opts.gains(args.model, degraded)) if args.degrade else None,
            phase=(vehicle, degraded) if args.phase else None,
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(record, out / "record.csv")
    truth = dataclasses.replace(
        truth, fault=args.degrade_secondary_damping != 1.0 or bool(args.degrade)
    )
    document = {
        **truth.to_dict(),
        "tier": args.tier,
        "model": args.model if args.tier == "statistics" else "time-domain simulation",
        "secondary_damping_factor": args.degrade_secondary_damping,
        "vehicle_factors": factors,
        "degrade": args.degrade,
        "degrade_from_section": onset if args.degrade else None,
        "phase": args.tier == "physics" or args.phase,
        "seed": args.seed,
    }
    (out / "truth.json").write_text(json.dumps(document, indent=1))
    print(
        f"wrote {out / 'record.csv'} ({record.n_samples} samples x {len(channels)} channels, "
        f"{len(route)} sections) and {out / 'truth.json'}"
    )
    return 0
