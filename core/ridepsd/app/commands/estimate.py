"""``ridepsd estimate``: a record CSV (``time_s,speed_mps,<channel>,...``) to
``sections.json``, ``sections.csv``, ``roughness.png`` (along the route, with the truth
when ``--truth`` is given) and ``bands.png`` (measured vs predicted bands of the section
that deviates most)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ridepsd.app import arguments as opts
from ridepsd.estimation.records import read_csv
from ridepsd.estimation.synthesis import Truth
from ridepsd.model.params import monitor_parameters, read_identification
from ridepsd.online.cache import cache_key

if TYPE_CHECKING:
    from ridepsd.estimation.roughness import Calibration

__all__ = ["HELP", "add_arguments", "main"]

HELP = "roughness, deviations and faults from a record"

# The estimator, the spectra and the physics tier are imported when their command runs:
# they bring scipy.signal and scipy.stats (~0.5 s), which every other command would pay.


def add_arguments(parser) -> None:
    parser.add_argument("record", help="record CSV: time_s,speed_mps,<channel>,...")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--truth", help="truth.json of a synthetic record (plotted beside)")
    parser.add_argument("--model", choices=["fixed", "moving"], default="moving")
    parser.add_argument("--spectrum", default="fra4", help="configured spectrum (default fra4)")
    parser.add_argument("--section-length-m", type=float, default=200.0)
    parser.add_argument("--noise", help="sensor noise floors, 'channel=(m/s^2)^2/Hz,...'")
    parser.add_argument(
        "--calibration", help="calibration.json of an earlier --calibrate run (same parameters)"
    )
    parser.add_argument(
        "--calibrate",
        metavar="SECTION:A_V",
        type=opts.section_a_v,
        help="fit per-channel gains on section SECTION of known A_V (cm^2 rad/m), write "
        "calibration.json in --out and use them",
    )
    parser.add_argument("--params", help="parameter file (TOML); default: monitor parameters")
    parser.add_argument(
        "--fault-window",
        type=opts.positive_int,
        metavar="SECTIONS",
        help="sections the vehicle-fault tests accumulate (default: the estimator's, 1 km of "
        "200 m sections; 25 sees a softer primary spring with car body and bogie only)",
    )


def _parameter_key(params, model: str) -> str:
    return cache_key({"params": dataclasses.asdict(params), "gains": model})


def _load_calibration(path, params, model: str) -> Calibration:
    from ridepsd.estimation.roughness import Calibration

    try:
        document = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"--calibration {path}: no such file") from None
    except (IsADirectoryError, json.JSONDecodeError, UnicodeDecodeError):
        raise ValueError(f"--calibration {path}: not a calibration.json") from None
    if not isinstance(document, dict) or "gains" not in document:
        raise ValueError(f"--calibration {path}: not a calibration.json (no gains)")
    if document.get("parameter_key") != _parameter_key(params, model):
        raise ValueError(f"{path} was fitted for another parameter set or model; calibrate again")
    return Calibration(
        gains={name: float(g) for name, g in document["gains"].items()},
        se_log={name: float(e) for name, e in document.get("se_log", {}).items()},
    )


def main(args) -> int:
    from ridepsd.estimation.diagnosis import learned_options
    from ridepsd.estimation.roughness import EstimatorOptions, calibrate
    from ridepsd.estimation.route import estimate_sections
    from ridepsd.estimation.spectra import SectionOptions, section_spectra

    params = opts.parameters(args.params, monitor_parameters)
    gains = opts.gains(args.model, params)
    options = EstimatorOptions(spectrum=args.spectrum, noise_psd=opts.noise(args.noise))
    if args.fault_window:
        options = dataclasses.replace(options, fault_window=args.fault_window)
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
        index, a_v = args.calibrate
        reference = [s for s in spectra if s.index == index]
        if not reference:
            raise ValueError(f"--calibrate: the record has no full section {index}")
        theta = a_v / options.track.roughness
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
