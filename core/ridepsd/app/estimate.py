"""``ridepsd synthesize`` and ``ridepsd estimate``: measured records and what they say.

``synthesize`` writes a seeded ground-truth record (statistics tier,
:mod:`ridepsd.estimation.synthesis`, or physics tier, :mod:`ridepsd.estimation.physics`):
``record.csv`` and ``truth.json`` beside it.
``estimate`` reads a record CSV (``time_s,speed_mps,<channel>,...``) and writes
``sections.json``, ``sections.csv``, ``roughness.png`` (along the route, with the truth
when ``--truth`` is given) and ``bands.png`` (measured vs predicted bands of the section
that deviates most).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ridepsd.estimation.models import fixed_gains, moving_gains
from ridepsd.estimation.records import read_csv, write_csv
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, Truth, synthesize_route
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.model.params import load_parameters, monitor_parameters, read_identification
from ridepsd.online.cache import cache_key
from ridepsd.progress import ProgressBar

if TYPE_CHECKING:
    from ridepsd.estimation.roughness import Calibration

__all__ = ["add_commands", "run_estimate", "run_synthesize"]

# The estimator, the spectra and the physics tier are imported when their command runs:
# they bring scipy.signal and scipy.stats (~0.5 s), which every other command would pay.

# the default synthetic route: 4 speeds x 10 sections of 200 m, the roughness stepping
# through classes 6..2 and values between them (A_v multiples of fra4's 0.5376)
DEFAULT_ROUTE_SPEEDS_KMH = (80.0, 120.0, 160.0, 200.0)
DEFAULT_ROUTE_THETAS = (0.4, 0.7, 1.0, 1.5, 1.9)


def _noise(text: str | None) -> dict:
    """``name=psd,name=psd`` -> dict; '' -> {}; None -> the defaults."""
    if text is None:
        return dict(DEFAULT_NOISE_PSD)
    out = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        if name not in MEASURABLE_CHANNELS:
            raise ValueError(f"--noise: unknown channel {name!r}; allowed: {MEASURABLE_CHANNELS}")
        out[name] = float(value)
    return out


def _factors(text: str | None, option: str) -> dict:
    """``key=factor,...`` -> dict (keys of the identifiable parameters); ValueError naming
    the option and the bad item."""
    from ridepsd.estimation.parametric import parameter

    out = {}
    for item in filter(None, (text or "").split(",")):
        key, _, value = item.partition("=")
        try:
            parameter(key.strip())
            factor = float(value)
        except ValueError as error:
            raise ValueError(f"{option} {item!r}: {error}") from None
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"{option} {item!r}: the factor must be a finite number > 0")
        out[key.strip()] = factor
    return out


def _section_index(text: str, n_sections: int) -> int:
    try:
        index = int(text)
    except ValueError:
        raise ValueError(f"--degrade ...@{text}: SECTION must be an integer") from None
    if not 0 <= index < n_sections:
        raise ValueError(f"--degrade ...@{index}: the route has sections 0-{n_sections - 1}")
    return index


def _gains(model: str, params):
    return fixed_gains(params) if model == "fixed" else moving_gains(params)


def add_commands(commands) -> None:
    """The two subcommands on an argparse subparsers object."""
    synth = commands.add_parser("synthesize", help="a seeded ground-truth measured record")
    synth.add_argument("--out", required=True, help="folder for record.csv and truth.json")
    synth.add_argument(
        "--tier",
        choices=["statistics", "physics"],
        default="statistics",
        help="statistics: Gaussian records through the model (fast); physics: the vehicle "
        "simulated in time on a physical track (minutes per km)",
    )
    synth.add_argument(
        "--model", choices=["fixed", "moving"], default="moving", help="statistics tier's model"
    )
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
    synth.add_argument(
        "--vehicle-factors",
        metavar="KEY=FACTOR,...",
        help="simulate a car that is not the model: each named parameter (e.g. "
        "body_mass=1.08,secondary_damping=0.85) times its factor",
    )
    synth.add_argument(
        "--degrade",
        metavar="KEY=FACTOR[@SECTION]",
        help="an element changed by FACTOR from section SECTION on (default 0), e.g. "
        "secondary_damping=0.5@20 (statistics tier; the physics tier from section 0 only)",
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
    est.add_argument(
        "--calibration", help="calibration.json of an earlier --calibrate run (same parameters)"
    )
    est.add_argument(
        "--calibrate",
        metavar="SECTION:A_V",
        help="fit per-channel gains on section SECTION of known A_V (cm^2 rad/m), write "
        "calibration.json in --out and use them",
    )
    est.add_argument("--params", help="parameter file (TOML); default: monitor parameters")


def _params(path):
    return load_parameters(path) if path else monitor_parameters()


def run_synthesize(args: argparse.Namespace) -> int:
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
    from ridepsd.estimation.parametric import apply_factors

    damping = params.vehicle.secondary_damping_ns_per_m * args.degrade_secondary_damping
    vehicle = params.replace(vehicle__secondary_damping_ns_per_m=damping)
    factors = _factors(args.vehicle_factors, "--vehicle-factors")
    vehicle = apply_factors(vehicle, factors)
    degraded, onset = vehicle, 0
    if args.degrade:
        change, _, at = args.degrade.partition("@")
        degraded = apply_factors(vehicle, _factors(change, "--degrade"))
        onset = _section_index(at, len(route)) if at else 0
        if args.tier == "physics" and onset:
            raise ValueError("--degrade ...@SECTION: the physics tier simulates one vehicle")
        if args.tier == "physics":
            vehicle = degraded
    noise = {c: p for c, p in _noise(args.noise).items() if c in channels}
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
            _gains(args.model, vehicle),
            spectrum=args.spectrum,
            channels=channels,
            section_length_m=args.section_length_m,
            sample_rate_hz=args.sample_rate_hz,
            noise_psd=noise,
            seed=args.seed,
            onset=(onset, _gains(args.model, degraded)) if args.degrade else None,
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
        "seed": args.seed,
    }
    (out / "truth.json").write_text(json.dumps(document, indent=1))
    print(
        f"wrote {out / 'record.csv'} ({record.n_samples} samples x {len(channels)} channels, "
        f"{len(route)} sections) and {out / 'truth.json'}"
    )
    return 0


def _parameter_key(params, model: str) -> str:
    return cache_key({"params": dataclasses.asdict(params), "gains": model})


def _load_calibration(path, params, model: str) -> Calibration:
    from ridepsd.estimation.roughness import Calibration

    document = json.loads(Path(path).read_text())
    if document.get("parameter_key") != _parameter_key(params, model):
        raise ValueError(f"{path} was fitted for another parameter set or model; calibrate again")
    return Calibration(
        gains={name: float(g) for name, g in document["gains"].items()},
        se_log={name: float(e) for name, e in document.get("se_log", {}).items()},
    )


def run_estimate(args: argparse.Namespace) -> int:
    from ridepsd.estimation.diagnosis import learned_options
    from ridepsd.estimation.roughness import EstimatorOptions, calibrate
    from ridepsd.estimation.route import estimate_sections
    from ridepsd.estimation.spectra import SectionOptions, section_spectra

    params = _params(args.params)
    gains = _gains(args.model, params)
    options = EstimatorOptions(spectrum=args.spectrum, noise_psd=_noise(args.noise))
    if args.params:
        identification = read_identification(args.params)
        options = learned_options(identification, options)
        print(
            f"parameters: {args.params}"
            + (
                " (an identified vehicle: its discrepancy and fault reference used)"
                if identification
                else ""
            )
        )
    if args.calibration:
        options = _load_calibration(args.calibration, params, args.model).options(options)
    truth = Truth.read(args.truth) if args.truth else None
    record = read_csv(args.record)
    spectra = section_spectra(record, SectionOptions(section_length_m=args.section_length_m))
    out = Path(args.out)
    if args.calibrate:
        index, _, a_v = args.calibrate.partition(":")
        reference = [s for s in spectra if s.index == int(index)]
        if not reference:
            raise ValueError(f"--calibrate: the record has no full section {index}")
        theta = float(a_v) / options.track.roughness
        fitted = calibrate(reference, theta, gains, params, options)
        out.mkdir(parents=True, exist_ok=True)
        (out / "calibration.json").write_text(
            json.dumps(
                {
                    "parameter_key": _parameter_key(params, args.model),
                    "reference": {"section": int(index), "a_v_cm2_rad_per_m": float(a_v)},
                    "gains": fitted.gains,
                    "se_log": fitted.se_log,
                },
                indent=1,
            )
        )
        print(
            "calibration gains (dB): "
            + ", ".join(
                f"{name} {10 * np.log10(g):+.2f} (± {10 / np.log(10) * fitted.se_log[name]:.2f})"
                for name, g in fitted.gains.items()
            )
        )
        options = fitted.options(options)
    if not spectra:
        raise ValueError(f"{args.record}: no full {args.section_length_m:g} m section")
    route = estimate_sections(
        spectra, gains, params, options=options, quality=record.quality, progress=True
    )
    written = route.write(out)
    route.plot(out / "roughness.png", truth=truth)
    route.plot_bands(route.most_deviating(), out / "bands.png")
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
            + (f": {s.diagnosis.text()}" if s.fault and s.diagnosis and s.diagnosis.element else "")
        )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
