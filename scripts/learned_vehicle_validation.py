"""The learned vehicle on ground truth whose vehicle is not the model (statistics tier).

Per vehicle (every vehicle parameter uniform within +-20 % of nominal, seeded):

1. a reference run (2.4 km at 40, 110, 200 km/h unless ``--reference-speeds-kmh``,
   roughness known) identified against the nominal moving model
   (:func:`ridepsd.estimation.identify.identify_vehicle`);
2. a healthy route (stretches at 40-300 km/h, the roughness changing every 200 m
   between FRA classes 6 and 3) estimated three ways: the nominal model as today, the
   true car's own model (the yardstick: what knowing the car exactly gives), and the
   identified vehicle with its discrepancy and fault reference;
3. with ``--faults``, the same route driven with each fault, estimated with the
   identified vehicle: flags per 1 km window (``--fault-window`` sections of 200 m), the
   element named, its factor's interval, the roughness bias.

Records are synthesised through the moving model (harmonic solver) of the true
vehicle, with the channels' phases (the fixed model's, as in a measured record: the
windows read the transmissibility bogie -> car body); the estimator uses the moving
model of the identified one. Prints a JSON summary (per speed band: interval
coverage, bias in dB, flags) and writes it to --out.

    python scripts/learned_vehicle_validation.py --vehicles 4 --sections 120 \
        [--channels body_acc,bogie1_acc] [--reference-speeds-kmh 40,110,200] [--faults]
        [--fault-window 5] [--fault-sections 40]
        [--out out/learned_vehicle.json]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

from identification_validation import REFERENCE_SPEEDS_KMH, random_vehicle, reference_run
from ridepsd import monitor_parameters
from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.diagnosis import VehicleReference
from ridepsd.estimation.identify import IDENTIFICATION_SECTIONS, identify_vehicle
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
from ridepsd.model.spectra import spectrum_by_name

FAULTS = {
    "secondary_damping x0.5": ("secondary_damping", 0.5),
    "secondary_damping x0.7": ("secondary_damping", 0.7),
    "primary_damping x0.5": ("primary_damping", 0.5),
    "secondary_stiffness x1.5": ("secondary_stiffness", 1.5),
    "primary_stiffness x0.7": ("primary_stiffness", 0.7),
}
HARMLESS = ("secondary_stiffness", 1.05)
SPEED_BANDS = {"<100": (0, 100), "100-200": (100, 200), ">200": (200, 1e9)}
ROUTE_SPEEDS_KMH = (40, 70, 90, 110, 140, 160, 190, 220, 250, 280, 300)


def route(n_sections: int, seed: int) -> list[RouteSection]:
    """Stretches of 10 sections at speeds cycling through ROUTE_SPEEDS_KMH, roughness
    log-uniform between FRA class 6's and class 3's A_v per 200 m."""
    rng = np.random.default_rng(seed)
    reference = spectrum_by_name("fra4").roughness
    low, high = spectrum_by_name("fra6").roughness, spectrum_by_name("fra3").roughness
    out = []
    for k in range(n_sections):
        v = ROUTE_SPEEDS_KMH[(k // 10 + seed) % len(ROUTE_SPEEDS_KMH)]
        a_v = float(np.exp(rng.uniform(np.log(low), np.log(high))))
        out.append(RouteSection(v / 3.6, a_v / reference))
    return out


def scores(estimates, truth, fault_truth=None, window=5) -> dict:
    rows = {}
    for name, (lo, hi) in SPEED_BANDS.items():
        inside, error, flags, n = [], [], [], 0
        for e, a_v, v in zip(estimates, truth.a_v, truth.speed_mps, strict=True):
            if not lo <= v * 3.6 < hi or e.roughness is None:
                continue
            low, high = e.roughness.intervals[0.95]
            inside.append(low <= a_v <= high)
            error.append(10 * np.log10(e.roughness.a_v / a_v))
            flags.append(e.fault)
            n += 1
        rows[name] = {
            "sections": n,
            "coverage_95": float(np.mean(inside)) if n else None,
            "bias_db": float(np.mean(error)) if n else None,
            "flagged": float(np.mean(flags)) if n else None,
        }
    full = [e for e in estimates if e.roughness is not None]
    rows["all"] = {
        "sections": len(full),
        "flagged": float(np.mean([e.fault for e in full])),
    }
    if fault_truth is not None:
        key, factor = fault_truth
        windows = [e for e in estimates if e.fault_sections >= window]
        flagged = [e for e in windows if e.fault]
        named = [e for e in flagged if e.diagnosis is not None and e.diagnosis.element == key]
        holds = [e for e in named if e.diagnosis.low <= factor <= e.diagnosis.high]
        rows["fault"] = {
            "windows": len(windows),
            "counts": {
                "windows": len(windows),
                "flagged": len(flagged),
                "named_right": len(named),
                "factor_interval_holds": len(holds),
            },
            "flagged": len(flagged) / max(len(windows), 1),
            "named_right": len(named) / max(len(flagged), 1),
            "factor_interval_holds": len(holds) / max(len(named), 1),
            "factor_median": float(np.median([e.diagnosis.factor for e in named]))
            if named
            else None,
            # the faulty element's own factor and error in every window, flagged or not
            "element_factor_median": float(
                np.median([e.diagnosis.factors[key] for e in windows if e.diagnosis])
            )
            if windows
            else None,
            "element_se_log_median": float(
                np.median([e.diagnosis.se_log[key] for e in windows if e.diagnosis])
            )
            if windows
            else None,
            "named": sorted(
                {
                    e.diagnosis.element
                    for e in flagged
                    if e.diagnosis is not None and e.diagnosis.element
                }
            ),
            # every window's reading of the faulty element, by the speed of its last section
            "windows_detail": [
                {
                    "speed_kmh": float(v * 3.6),
                    "factor": e.diagnosis.factors[key],
                    "se_log": e.diagnosis.se_log[key],
                    "change_z": e.diagnosis.change_z[key],
                    "diagnosable": key in e.diagnosis.diagnosable,
                    "flagged": bool(e.fault),
                }
                for e, v in zip(estimates, truth.speed_mps, strict=True)
                if e.fault_sections >= window and e.diagnosis is not None
            ],
        }
    return rows


def synthesize(car, channels, sections, seed):
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    return synthesize_route(
        sections,
        moving_gains(car),
        channels=channels,
        noise_psd=noise,
        seed=seed,
        phase=(car, None),
    )


def learned_car(seed, channels, base, estimator, reference_speeds_kmh=REFERENCE_SPEEDS_KMH):
    """(car, identification, CPU s) of vehicle ``seed``: its parameters drawn, its 2.4 km
    reference run (roughness known) identified against the nominal moving model."""
    car = apply_factors(base, random_vehicle(seed))
    record, truth = reference_run(
        car,
        channels,
        length_m=2400.0,
        speeds_kmh=reference_speeds_kmh,
        seed=seed,
        roughness_seed=500 + seed,
    )
    start = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        found = identify_vehicle(
            section_spectra(record, IDENTIFICATION_SECTIONS),
            moving_gains(base),
            base,
            thetas=truth.theta,
            estimator=estimator,
        )
    return car, found, time.process_time() - start


def one_vehicle(seed, args, base, base_gains, channels):
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    estimator = EstimatorOptions(noise_psd=noise, fault_window=args.fault_window)
    car, found, identify_s = learned_car(
        seed, channels, base, estimator, reference_speeds_kmh=args.reference_speeds_kmh
    )
    learned = found.params
    learned_gains = moving_gains(learned)
    reference = VehicleReference.from_table(found.identification_table())
    learned_options = found.estimator_options(estimator)
    learned_options = EstimatorOptions(**{**learned_options.__dict__, "reference": reference})
    sections = route(args.sections, seed)
    record, truth = synthesize(car, channels, sections, seed=100 + seed)
    spectra = section_spectra(record)
    out = {
        "seed": seed,
        "identify_cpu_s": identify_s,
        "discrepancy": found.discrepancy,
        "parameter_se_log": found.parameter_se_log,
        "reference_change_se_log": found.change_se_log,
    }
    nominal = estimate_sections(spectra, base_gains, base, options=estimator)
    out["nominal"] = scores(nominal.sections, truth)
    # the yardstick: the true car's own model, known exactly (no identification)
    true_model = estimate_sections(spectra, moving_gains(car), car, options=estimator)
    out["true_model"] = scores(true_model.sections, truth)
    start = time.process_time()
    learned_run = estimate_sections(spectra, learned_gains, learned, options=learned_options)
    out["estimate_cpu_s_per_section"] = (time.process_time() - start) / max(len(spectra), 1)
    out["learned"] = scores(learned_run.sections, truth)
    cases = dict(FAULTS) if args.faults else {}
    cases["harmless secondary_stiffness x1.05"] = HARMLESS
    for name, (key, factor) in cases.items():
        faulty = apply_factors(car, {key: factor})
        record, truth = synthesize(
            faulty, channels, sections[: args.fault_sections], seed=200 + seed
        )
        run = estimate_sections(
            section_spectra(record), learned_gains, learned, options=learned_options
        )
        out[name] = scores(run.sections, truth, fault_truth=(key, factor), window=args.fault_window)
    return out


def pooled(rows, case, band, key):
    values = [r[case][band][key] for r in rows if r[case][band][key] is not None]
    weights = [r[case][band]["sections"] for r in rows if r[case][band][key] is not None]
    return float(np.average(values, weights=weights)) if values else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=4)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--sections", type=int, default=120)
    parser.add_argument("--fault-sections", type=int, default=40)
    parser.add_argument(
        "--fault-window", type=int, default=EstimatorOptions().fault_window, help="sections"
    )
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--reference-speeds-kmh", default=",".join(map(str, REFERENCE_SPEEDS_KMH)))
    parser.add_argument("--faults", action="store_true")
    parser.add_argument("--out", default="out/learned_vehicle.json")
    args = parser.parse_args()
    channels = tuple(args.channels.split(","))
    args.reference_speeds_kmh = [float(v) for v in args.reference_speeds_kmh.split(",")]
    base = monitor_parameters()
    base_gains = moving_gains(base)
    rows = []
    for k in range(args.vehicles):
        rows.append(one_vehicle(args.first_seed + k, args, base, base_gains, channels))
        print(
            json.dumps({"seed": rows[-1]["seed"], "learned": rows[-1]["learned"]["all"]}),
            flush=True,
        )
    summary = {}
    for case in rows[0]:
        value = rows[0][case]
        if not (isinstance(value, dict) and "all" in value):
            continue  # not an estimated case: the seed, timings, the identification's errors
        summary[case] = {
            band: {
                key: pooled(rows, case, band, key)
                for key in ("coverage_95", "bias_db", "flagged")
                if band != "all" or key == "flagged"
            }
            for band in [*SPEED_BANDS, "all"]
        }
        if "fault" in rows[0][case]:
            # pooled over the cars: flagged of all windows, named of all flagged, holding
            # of all named (a car without a flag adds nothing to the last two)
            counts = {
                key: sum(r[case]["fault"]["counts"][key] for r in rows)
                for key in ("windows", "flagged", "named_right", "factor_interval_holds")
            }
            summary[case]["fault"] = {
                key: counts[key] / counts[of] if counts[of] else None
                for key, of in (
                    ("flagged", "windows"),
                    ("named_right", "flagged"),
                    ("factor_interval_holds", "named_right"),
                )
            }
            summary[case]["fault"]["counts"] = counts
            for key in ("element_factor_median", "element_se_log_median"):
                summary[case]["fault"][key] = float(
                    np.median([r[case]["fault"][key] for r in rows])
                )
            summary[case]["fault"]["named"] = sorted(
                {n for r in rows for n in r[case]["fault"]["named"]}
            )
    summary["reference_change_se_log_median"] = {
        key: float(np.median([r["reference_change_se_log"][key] for r in rows]))
        for key in rows[0]["reference_change_se_log"]
    }
    summary["identify_cpu_s_max"] = max(r["identify_cpu_s"] for r in rows)
    summary["estimate_cpu_s_per_section_max"] = max(r["estimate_cpu_s_per_section"] for r in rows)
    result = {"settings": vars(args), "summary": summary, "vehicles": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
