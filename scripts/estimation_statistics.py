"""Statistics-tier figures of the estimator (the runs tests/test_estimation.py checks).

Synthesises stationary Gaussian records through the fixed-vehicle model's gains at
40-300 km/h with log-uniform roughness, estimates every section, and prints JSON: bias of
ln A_v (dB), scatter of error / predicted SE, coverage of the 90 % and 95 % intervals,
class accuracy away from class boundaries, fault flags; for the bogie and axle box on
200 m sections, the car body alone on 1 km sections, all three on 1 km and on 200 m
sections with the healthy vehicle and with the secondary damping halved in the simulated
vehicle only.

    python scripts/estimation_statistics.py [--per-speed 50] [--seed 1] [--runs NAME,...]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.route import estimate_record
from ridepsd.estimation.spectra import SectionOptions
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, random_route, synthesize_route
from ridepsd.model.spectra import roughness_class_bounds

SPEEDS_KMH = (40, 70, 100, 140, 180, 220, 260, 300)
# the synthetic sensors' noise floors, (m/s^2)^2/Hz
NOISE = {c: DEFAULT_NOISE_PSD[c] for c in ("body_acc", "bogie1_acc", "wheel1_acc")}


def _route(per_speed, seed, low=0.2, high=5.0):
    return random_route(SPEEDS_KMH, per_speed, seed, low, high)


def _figures(estimate, truth):
    bounds = roughness_class_bounds()
    err, se, c90, c95, right = [], [], [], [], []
    for s in estimate.sections:
        r, true = s.roughness, truth.a_v[s.section.index]
        err.append(np.log(r.a_v / true))
        se.append(r.se_log)
        c90.append(r.intervals[0.9][0] <= true <= r.intervals[0.9][1])
        c95.append(r.intervals[0.95][0] <= true <= r.intervals[0.95][1])
        lower, upper = bounds[int(truth.true_class[s.section.index])]
        margin = min(
            np.log(true / lower) if lower > 0 else np.inf,
            np.log(upper / true) if np.isfinite(upper) else np.inf,
        )
        if margin > r.se_log:
            right.append(r.most_probable_class == truth.true_class[s.section.index])
    err, se = np.array(err), np.array(se)
    return {
        "sections": len(err),
        "bias_db": round(float(10 * np.log10(np.e) * err.mean()), 4),
        "scatter_over_se": round(float(np.std(err / se)), 4),
        "mean_se_db": round(float(10 * np.log10(np.e) * se.mean()), 3),
        "coverage_90": round(float(np.mean(c90)), 4),
        "coverage_95": round(float(np.mean(c95)), 4),
        "class_right_away_from_boundaries": round(float(np.mean(right)), 4),
        "class_sections_counted": len(right),
        "fault_flags": round(float(np.mean([s.fault for s in estimate.sections])), 4),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-speed", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--runs", help="comma-separated run names (default: all)")
    args = parser.parse_args()
    params = monitor_parameters()
    gains = fixed_gains(params)
    faulty = params.replace(
        vehicle__secondary_damping_ns_per_m=0.5 * params.vehicle.secondary_damping_ns_per_m
    )
    n, s = args.per_speed, args.seed
    # name: channels, section length (m), rate (Hz), the simulated vehicle, route
    runs = {
        "bogie_and_axle_box_200m": (
            ("bogie1_acc", "wheel1_acc"),
            200.0,
            2048.0,
            gains,
            _route(n, s),
            s,
        ),
        "car_body_1km": (("body_acc",), 1000.0, 256.0, gains, _route(n, s + 1), s + 1),
        "three_channels_1km_healthy": (
            tuple(NOISE),
            1000.0,
            2048.0,
            gains,
            _route(15, s + 2, 0.3, 3.0),
            s + 2,
        ),
        "three_channels_1km_damper_halved": (
            tuple(NOISE),
            1000.0,
            2048.0,
            fixed_gains(faulty),
            _route(15, s + 2, 0.3, 3.0),
            s + 2,
        ),
        "three_channels_200m_healthy": (
            tuple(NOISE),
            200.0,
            2048.0,
            gains,
            _route(n, s + 3, 0.3, 3.0),
            s + 3,
        ),
        "three_channels_200m_damper_halved": (
            tuple(NOISE),
            200.0,
            2048.0,
            fixed_gains(faulty),
            _route(n, s + 3, 0.3, 3.0),
            s + 3,
        ),
    }
    chosen = args.runs.split(",") if args.runs else list(runs)
    unknown = sorted(set(chosen) - set(runs))
    if unknown:
        parser.error(f"unknown runs {unknown}; known: {', '.join(runs)}")
    out = {}
    for name in chosen:
        channels, length, fs, vehicle_gains, route, seed = runs[name]
        record, truth = synthesize_route(
            route,
            vehicle_gains,
            channels=channels,
            section_length_m=length,
            sample_rate_hz=fs,
            noise_psd={c: NOISE[c] for c in channels},
            seed=seed,
        )
        estimate = estimate_record(
            record,
            gains,
            params,
            sections=SectionOptions(section_length_m=length),
            options=EstimatorOptions(noise_psd=NOISE),
        )
        out[name] = _figures(estimate, truth)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
