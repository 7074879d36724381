"""``ridepsd synthesize`` and ``ridepsd estimate``: measured records and what they say.

``synthesize`` writes a seeded ground-truth record (statistics tier,
:mod:`ridepsd.estimation.synthesis`): ``record.csv`` and ``truth.json`` beside it.
``estimate`` reads a record CSV (``time_s,speed_mps,<channel>,...``) and writes
``sections.json``, ``sections.csv``, ``roughness.png`` (along the route, with the truth
when ``--truth`` is given) and ``bands.png`` (measured vs predicted bands of the section
that deviates most).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ridepsd.estimation.models import fixed_gains, moving_gains
from ridepsd.estimation.records import read_csv, write_csv
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.route import Truth, estimate_record, read_truth
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.estimation.synthesis import RouteSection, synthesize_route
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import load_parameters, monitor_parameters

__all__ = ["add_commands", "run_estimate", "run_synthesize"]

# the default synthetic route: 4 speeds x 10 sections of 200 m, the roughness stepping
# through classes 6..2 and values between them (A_v multiples of fra4's 0.5376)
DEFAULT_ROUTE_SPEEDS_KMH = (80.0, 120.0, 160.0, 200.0)
DEFAULT_ROUTE_THETAS = (0.4, 0.7, 1.0, 1.5, 1.9)
DEFAULT_NOISE = {"body_acc": 1e-7, "bogie1_acc": 1e-6, "bogie2_acc": 1e-6, "wheel1_acc": 1e-4}


def _noise(text: str | None) -> dict:
    """``name=psd,name=psd`` -> dict; '' -> {}; None -> the defaults."""
    if text is None:
        return dict(DEFAULT_NOISE)
    out = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        if name not in MEASURABLE_CHANNELS:
            raise ValueError(f"--noise: unknown channel {name!r}; allowed: {MEASURABLE_CHANNELS}")
        out[name] = float(value)
    return out


def _gains(model: str, params):
    return fixed_gains(params) if model == "fixed" else moving_gains(params)


def add_commands(commands) -> None:
    """The two subcommands on an argparse subparsers object."""
    synth = commands.add_parser("synthesize", help="a seeded ground-truth measured record")
    synth.add_argument("--out", required=True, help="folder for record.csv and truth.json")
    synth.add_argument("--model", choices=["fixed", "moving"], default="moving")
    synth.add_argument("--spectrum", default="fra4", help="configured spectrum (default fra4)")
    synth.add_argument(
        "--channels", default="body_acc,bogie1_acc,wheel1_acc", help="comma-separated channels"
    )
    synth.add_argument("--speeds-kmh", default=",".join(f"{v:g}" for v in DEFAULT_ROUTE_SPEEDS_KMH))
    synth.add_argument("--sections-per-speed", type=int, default=10)
    synth.add_argument(
        "--thetas",
        default=",".join(f"{t:g}" for t in DEFAULT_ROUTE_THETAS),
        help="A_v / A_v(spectrum), cycled section by section",
    )
    synth.add_argument("--section-length-m", type=float, default=200.0)
    synth.add_argument("--sample-rate-hz", type=float, default=2048.0)
    synth.add_argument("--noise", help="white sensor noise, 'channel=(m/s^2)^2/Hz,...'")
    synth.add_argument(
        "--degrade-secondary-damping",
        type=float,
        default=1.0,
        metavar="FACTOR",
        help="simulate a vehicle whose secondary damping is FACTOR times the model's",
    )
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--params", help="parameter file (TOML); default: monitor parameters")

    est = commands.add_parser("estimate", help="roughness, deviations and faults from a record")
    est.add_argument("record", help="record CSV: time_s,speed_mps,<channel>,...")
    est.add_argument("--out", required=True, help="output folder")
    est.add_argument("--truth", help="truth.json of a synthetic record (plotted beside)")
    est.add_argument("--model", choices=["fixed", "moving"], default="moving")
    est.add_argument("--spectrum", default="fra4", help="configured spectrum (default fra4)")
    est.add_argument("--section-length-m", type=float, default=200.0)
    est.add_argument("--noise", help="sensor noise floors, 'channel=(m/s^2)^2/Hz,...'")
    est.add_argument("--calibration", help="JSON of per-channel gains (from a reference run)")
    est.add_argument("--params", help="parameter file (TOML); default: monitor parameters")


def _params(path):
    return load_parameters(path) if path else monitor_parameters()


def run_synthesize(args: argparse.Namespace) -> int:
    import dataclasses

    params = _params(args.params)
    channels = tuple(filter(None, args.channels.split(",")))
    unknown = set(channels) - set(MEASURABLE_CHANNELS)
    if unknown:
        raise ValueError(f"--channels: unknown {sorted(unknown)}; allowed: {MEASURABLE_CHANNELS}")
    speeds = [float(v) / 3.6 for v in args.speeds_kmh.split(",")]
    thetas = [float(t) for t in args.thetas.split(",")]
    if args.sections_per_speed < 1 or not speeds or not thetas:
        raise ValueError("need speeds, thetas and at least one section per speed")
    route, k = [], 0
    for v in speeds:
        for _ in range(args.sections_per_speed):
            route.append(RouteSection(v, thetas[k % len(thetas)]))
            k += 1
    vehicle = params
    if args.degrade_secondary_damping != 1.0:
        damping = params.vehicle.secondary_damping_ns_per_m * args.degrade_secondary_damping
        vehicle = dataclasses.replace(
            params,
            vehicle=dataclasses.replace(params.vehicle, secondary_damping_ns_per_m=damping),
        )
    record, truth = synthesize_route(
        route,
        _gains(args.model, vehicle),
        spectrum=args.spectrum,
        channels=channels,
        section_length_m=args.section_length_m,
        sample_rate_hz=args.sample_rate_hz,
        noise_psd={c: p for c, p in _noise(args.noise).items() if c in channels},
        seed=args.seed,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(record, out / "record.csv")
    known = Truth(
        start_m=truth.start_m,
        end_m=truth.end_m,
        a_v=truth.a_v,
        true_class=truth.true_class,
        fault=np.full(truth.a_v.size, args.degrade_secondary_damping != 1.0),
    )
    document = {
        **known.to_dict(),
        "spectrum": args.spectrum,
        "model": args.model,
        "speed_mps": truth.speed_mps.tolist(),
        "secondary_damping_factor": args.degrade_secondary_damping,
        "seed": args.seed,
    }
    (out / "truth.json").write_text(json.dumps(document, indent=1))
    print(
        f"wrote {out / 'record.csv'} ({record.n_samples} samples x {len(channels)} channels, "
        f"{len(route)} sections) and {out / 'truth.json'}"
    )
    return 0


def run_estimate(args: argparse.Namespace) -> int:
    params = _params(args.params)
    calibration = json.loads(Path(args.calibration).read_text()) if args.calibration else {}
    options = EstimatorOptions(
        spectrum=args.spectrum, noise_psd=_noise(args.noise), calibration=calibration
    )
    truth = read_truth(args.truth) if args.truth else None
    record = read_csv(args.record)
    route = estimate_record(
        record,
        _gains(args.model, params),
        params,
        sections=SectionOptions(section_length_m=args.section_length_m),
        options=options,
        progress=True,
    )
    out = Path(args.out)
    written = route.write(out)
    if not route.sections:
        raise ValueError(f"{args.record}: no full {args.section_length_m:g} m section")
    route.plot(out / "roughness.png", truth=truth)
    worst = max(
        range(len(route.sections)),
        key=lambda i: sum(b.deviates for f in route.sections[i].channels.values() for b in f.bands),
    )
    route.plot_bands(worst, out / "bands.png")
    written += [out / "roughness.png", out / "bands.png"]
    faults = sum(s.fault for s in route.sections)
    print(f"{len(route.sections)} sections, {faults} with a vehicle-fault flag")
    for s in route.sections[:: max(1, len(route.sections) // 10)]:
        r = s.roughness
        if r is None:
            text = "no estimate"
        else:
            low, high = r.intervals[0.95]
            best = r.most_probable_class
            text = (
                f"A_v {r.a_v:.3f} [{low:.3f}, {high:.3f}] "
                f"class {best} (p {r.class_probabilities[best]:.2f})"
            )
        print(
            f"  {s.section.start_m / 1e3:7.2f} km {s.section.speed_mps * 3.6:6.1f} km/h  {text}"
            + ("  FAULT" if s.fault else "")
        )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
