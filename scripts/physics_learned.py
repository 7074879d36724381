"""The learned vehicle on the physics tier: the committed simulations of a car that is
not the model (``tests/data/physics_mismatched``, made by
``scripts/physics_ground_truth.py``).

Identifies the car on its reference run against the nominal moving model, then
estimates the healthy route (and every ``route_<element>_<factor>`` fault route present)
with the identified vehicle, and, for comparison, the healthy route with the nominal
model as today. Prints JSON: interval coverage, bias (dB) and flags per speed, and for
the faults the flagged 1 km windows, the element named and its factor's interval.

    python scripts/physics_learned.py [--data tests/data/physics_mismatched]
        [--channels body_acc,bogie1_acc]
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.diagnosis import learned_options
from ridepsd.estimation.identify import IDENTIFICATION_SECTIONS, identify_vehicle
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.records import load_npz
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import section_spectra

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "physics_mismatched"


def scores(route, meta, fault=None) -> dict:
    truth = meta["truth"]
    out = {}
    for v in sorted(set(truth["speed_mps"])):
        rows = [
            (s, a)
            for s, a, speed in zip(
                route.sections, truth["a_v_cm2_rad_per_m"], truth["speed_mps"], strict=True
            )
            if speed == v and s.roughness is not None
        ]
        inside = [
            s.roughness.intervals[0.95][0] <= a <= s.roughness.intervals[0.95][1] for s, a in rows
        ]
        error = [10 * np.log10(s.roughness.a_v / a) for s, a in rows]
        out[f"{v * 3.6:.0f} km/h"] = {
            "sections": len(rows),
            "coverage_95": float(np.mean(inside)),
            "bias_db": float(np.mean(error)),
            "flagged": int(sum(s.fault for s, _ in rows)),
        }
    if fault is not None:
        key, factor = next(iter(fault.items()))
        windows = [s for s in route.sections if s.fault_sections >= 5]
        flagged = [s for s in windows if s.fault]
        named = [s for s in flagged if s.diagnosis is not None and s.diagnosis.element == key]
        out["fault"] = {
            "windows": len(windows),
            "flagged": len(flagged),
            "named_right": len(named),
            "factor_interval_holds": sum(
                s.diagnosis.low <= factor <= s.diagnosis.high for s in named
            ),
            "factor_median": float(np.median([s.diagnosis.factor for s in named]))
            if named
            else None,
        }
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=str(DATA))
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    args = parser.parse_args()
    data = Path(args.data)
    channels = tuple(args.channels.split(","))
    if not all(
        (data / f"{name}.{ext}").is_file()
        for name in ("reference", "route")
        for ext in ("json", "npz")
    ):
        parser.error(
            f"--data {args.data}: no physics-tier simulation there (reference and route "
            ".json / .npz, written by scripts/physics_ground_truth.py)"
        )
    with np.load(data / "reference.npz") as archive:
        missing = [c for c in channels if c not in archive.files]
    if missing:
        parser.error(f"--channels: {', '.join(missing)} not recorded in {data / 'reference.npz'}")
    reference, meta = load_npz(data / "reference", channels)
    noise = {c: meta["noise_psd"][c] for c in channels}
    estimator = EstimatorOptions(noise_psd=noise)
    base = monitor_parameters()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        found = identify_vehicle(
            section_spectra(reference, IDENTIFICATION_SECTIONS),
            moving_gains(base),
            base,
            thetas=meta["truth"]["theta"],
            estimator=estimator,
        )
    result = {
        "channels": channels,
        "identification": {
            k: {
                "true": meta["vehicle_factors"].get(k, 1.0),
                "estimate": e.factor,
                "interval": [e.low / e.base, e.high / e.base],
                "identifiable": e.identifiable,
            }
            for k, e in found.parameters.items()
        },
        "discrepancy_db": {c: 10 / np.log(10) * t for c, t in found.discrepancy.items()},
    }
    options = learned_options(found.identification_table(), estimator)
    gains = moving_gains(found.params)
    route, route_meta = load_npz(data / "route", channels)
    spectra = section_spectra(route)
    result["nominal"] = scores(
        estimate_sections(spectra, moving_gains(base), base, options=estimator), route_meta
    )
    result["learned"] = scores(
        estimate_sections(spectra, gains, found.params, options=options), route_meta
    )
    for path in sorted(data.glob("route_*.npz")):
        record, fault_meta = load_npz(Path(str(path).removesuffix(".npz")), channels)
        run = estimate_sections(section_spectra(record), gains, found.params, options=options)
        result[path.name.removesuffix(".npz")] = scores(run, fault_meta, fault=fault_meta["fault"])
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
