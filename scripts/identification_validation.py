"""Vehicle identification on vehicles that are not the model (statistics tier).

Each vehicle draws every vehicle parameter uniformly within +-20 % of the nominal one
(seeded); a reference run (default 2.4 km: 40, 110 and 200 km/h, the roughness drawn per
section) is synthesised through the *moving* model of that vehicle (harmonic solver), the
channels with the fixed model's phases (their cross-spectra carry the car's
transmissibilities, as a measured run's do), and identified against the nominal moving
model (:func:`ridepsd.estimation.identify.
identify_vehicle`: fixed-model parameter ratios on the nominal moving gains). Prints
JSON: per vehicle the true and identified factors with their intervals, the modes'
errors, the time; and over all vehicles the coverage of the 95 % intervals of what was
reported identifiable and the share of modes within +-5 % (frequency) / +-10 % (damping
ratio), and the same among the modes reported identified (interval within the
tolerance); per mode also the share an unbiased estimator with the intervals' own
standard errors would reach (what the data allow) and the reference length at which
that share would be 90 %.

    python scripts/identification_validation.py --vehicles 10 [--channels body_acc,bogie1_acc]
        [--unknown-roughness] [--bands-per-decade 40] [--no-transmissibility]
        [--out out/identification_validation.json]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.identify import IDENTIFICATION_SECTIONS, IdentifyOptions, identify_vehicle
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import PARAMETERS, apply_factors
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
from ridepsd.model.vehicle import SPRUNG_MODES, sprung_modes

VEHICLE_KEYS = [p.key for p in PARAMETERS if p.group == "vehicle"]
# the reference run: 2.4 km, two 400 m sections at each speed; 40 km/h brings the car
# body's bounce (near 1 Hz) into its bands (from 0.33 Hz with 100 m segments)
REFERENCE_SPEEDS_KMH = (40, 110, 200)


def random_vehicle(seed: int, spread: float = 0.2) -> dict:
    """Factors of every vehicle parameter, uniform in 1 +- spread (seeded)."""
    rng = np.random.default_rng(seed)
    return {k: float(rng.uniform(1 - spread, 1 + spread)) for k in VEHICLE_KEYS}


def reference_run(car, channels, *, length_m, speeds_kmh, seed, roughness_seed=None):
    """A reference record of ``car`` (ModelParameters) and its per-section truth, the
    roughness drawn log-uniform in 0.3-3 x fra4 with ``roughness_seed`` (1000 + seed)."""
    rng = np.random.default_rng(1000 + seed if roughness_seed is None else roughness_seed)
    per_speed = max(round(length_m / len(speeds_kmh) / IDENTIFICATION_SECTIONS.section_length_m), 1)
    route = [
        RouteSection(v / 3.6, float(np.exp(rng.uniform(np.log(0.3), np.log(3.0)))))
        for v in speeds_kmh
        for _ in range(per_speed)
    ]
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    return synthesize_route(
        route,
        moving_gains(car),
        channels=channels,
        noise_psd=noise,
        section_length_m=IDENTIFICATION_SECTIONS.section_length_m,
        seed=seed,
        phase=(car, None),
    )


def one_vehicle(seed, channels, args, base, base_gains):
    factors = random_vehicle(seed)
    car = apply_factors(base, factors)
    record, truth = reference_run(
        car,
        channels,
        length_m=args.length_m,
        speeds_kmh=args.speeds_kmh,
        seed=seed,
    )
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    estimator = EstimatorOptions(noise_psd=noise)
    start = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        found = identify_vehicle(
            section_spectra(record, IDENTIFICATION_SECTIONS),
            base_gains,
            base,
            thetas=None if args.unknown_roughness else truth.theta,
            estimator=estimator,
            options=IdentifyOptions(
                bands_per_decade=args.bands_per_decade,
                transmissibility=not args.no_transmissibility,
            ),
        )
    cpu = time.process_time() - start
    params = {}
    for key, e in found.parameters.items():
        true = factors.get(key, 1.0)
        params[key] = {
            "true": true,
            "estimate": e.factor,
            "interval": [e.low / e.base, e.high / e.base],
            "identifiable": e.identifiable,
            "inside": bool(e.low / e.base <= true <= e.high / e.base),
        }
    combos = []
    for e in found.combinations:
        a, op, b = e.name.partition("*") if "*" in e.name else e.name.partition("/")
        true = factors.get(a, 1.0) * (factors.get(b, 1.0) if op == "*" else 1 / factors.get(b, 1.0))
        combos.append(
            {
                "name": e.name,
                "true": true,
                "estimate": e.factor,
                "identifiable": e.identifiable,
                "inside": bool(e.low <= true <= e.high),
            }
        )
    true_modes = sprung_modes(car.vehicle)
    modes = {}
    for name in SPRUNG_MODES:
        f, z = found.modes[name]
        tf, tz = true_modes[name]
        modes[name] = {
            "frequency_error": f.value / tf - 1,
            "damping_error": z.value / tz - 1,
            "frequency_inside": bool(f.low <= tf <= f.high),
            "damping_inside": bool(z.low <= tz <= z.high),
            "frequency_identifiable": f.identifiable,
            "damping_identifiable": z.identifiable,
            # the interval's own standard error (log scale): what the data allow
            "frequency_se": _log_se(f),
            "damping_se": _log_se(z),
        }
    return {
        "seed": seed,
        "cpu_s": cpu,
        "sections": len(found.thetas),
        "parameters": params,
        "combinations": combos,
        "modes": modes,
        "discrepancy": found.discrepancy,
        "not_identifiable": list(found.messages),
    }


def _log_se(estimate) -> float:
    """The standard error (log scale) a 95 % interval [low, high] stands for."""
    return float(np.log(estimate.high / estimate.low) / (2 * 1.96))


def _share_within(se: np.ndarray, tolerance: float) -> float:
    """The share of cars an unbiased estimator with these standard errors (log scale)
    would put within +-tolerance: what the data allow, whatever the estimator."""
    from scipy.special import erf

    return float(np.mean(erf(np.log1p(tolerance) / (np.sqrt(2) * se))))


def _length_for(se: np.ndarray, tolerance: float, length_m: float) -> float:
    """The reference length (m) at which these standard errors, shrinking as
    1/sqrt(length), would put 90 % of the cars within +-tolerance."""
    from scipy.optimize import brentq

    scale = brentq(lambda c: _share_within(se * c, tolerance) - 0.9, 1e-3, 1e3)
    return float(length_m * scale**-2)


def summary(rows, length_m) -> dict:
    inside = [p["inside"] for r in rows for p in r["parameters"].values() if p["identifiable"]]
    inside += [c["inside"] for r in rows for c in r["combinations"] if c["identifiable"]]
    modes = {}
    for name in SPRUNG_MODES:
        m = [r["modes"][name] for r in rows]
        f = [abs(r["frequency_error"]) <= 0.05 for r in m]
        z = [abs(r["damping_error"]) <= 0.10 for r in m]
        f_id = [ok for ok, r in zip(f, m, strict=True) if r["frequency_identifiable"]]
        z_id = [ok for ok, r in zip(z, m, strict=True) if r["damping_identifiable"]]
        modes[name] = {
            "frequency_within_5pct": float(np.mean(f)),
            "damping_within_10pct": float(np.mean(z)),
            "frequency_identified": len(f_id),
            "damping_identified": len(z_id),
            "identified_frequency_within_5pct": float(np.mean(f_id)) if f_id else None,
            "identified_damping_within_10pct": float(np.mean(z_id)) if z_id else None,
            "frequency_interval_holds": float(np.mean([r["frequency_inside"] for r in m])),
            "damping_interval_holds": float(np.mean([r["damping_inside"] for r in m])),
        }
        for kind, tolerance in (("frequency", 0.05), ("damping", 0.10)):
            se = np.array([r[f"{kind}_se"] for r in m])
            modes[name][f"{kind}_se_median"] = float(np.median(se))
            modes[name][f"{kind}_within_allowed_by_data"] = _share_within(se, tolerance)
            modes[name][f"{kind}_length_needed_m"] = _length_for(se, tolerance, length_m)
    per_key = {}
    for key in rows[0]["parameters"]:
        flags = [r["parameters"][key] for r in rows]
        ident = [p for p in flags if p["identifiable"]]
        per_key[key] = {
            "identifiable_in": len(ident),
            "interval_holds": float(np.mean([p["inside"] for p in ident])) if ident else None,
            "median_abs_error": float(
                np.median([abs(p["estimate"] / p["true"] - 1) for p in ident])
            )
            if ident
            else None,
        }
    return {
        "vehicles": len(rows),
        "identified_intervals": len(inside),
        "coverage_95": float(np.mean(inside)) if inside else None,
        "per_parameter": per_key,
        "modes": modes,
        "cpu_s_median": float(np.median([r["cpu_s"] for r in rows])),
        "cpu_s_max": float(np.max([r["cpu_s"] for r in rows])),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--length-m", type=float, default=2400.0)
    parser.add_argument("--speeds-kmh", default=",".join(map(str, REFERENCE_SPEEDS_KMH)))
    parser.add_argument("--unknown-roughness", action="store_true")
    parser.add_argument("--bands-per-decade", type=int, default=IdentifyOptions().bands_per_decade)
    parser.add_argument("--no-transmissibility", action="store_true")
    parser.add_argument("--out", default="out/identification_validation.json")
    args = parser.parse_args()
    args.speeds_kmh = [float(v) for v in args.speeds_kmh.split(",")]
    channels = tuple(args.channels.split(","))
    base = monitor_parameters()
    base_gains = moving_gains(base)
    rows = []
    for k in range(args.vehicles):
        rows.append(one_vehicle(args.first_seed + k, channels, args, base, base_gains))
        print(
            json.dumps({"seed": rows[-1]["seed"], "cpu_s": round(rows[-1]["cpu_s"], 1)}), flush=True
        )
    result = {"settings": vars(args), "summary": summary(rows, args.length_m), "vehicles": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
