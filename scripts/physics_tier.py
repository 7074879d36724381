"""Physics-tier validation of the estimator (a long run; figures for the notes).

The vehicle is simulated in time along a route (ridepsd.estimation.physics: moving track
window, one continuous profile, roughness changing section by section with values
between the FRA classes, speed ramps between stretches, sensor noise, 2048 Hz sampling);
the estimator (moving-model gains, calibrated on the first section of known roughness)
then estimates every other section. Prints JSON: the share of sections whose true A_v
lies in the 95 % interval, the class accuracy, the fault flags, and with ``--fault`` the
detection rate and the roughness shift; writes the route plot.

    python scripts/physics_tier.py --out out/physics [--sections 8]
    python scripts/physics_tier.py --out out/physics_fault --fault 0.5 \
        --calibration out/physics/summary.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.physics import simulate_measured_route
from ridepsd.estimation.roughness import (
    DEFAULT_BAND_LIMITS_HZ,
    Calibration,
    EstimatorOptions,
    calibrate,
)
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import SectionOptions, section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection
from ridepsd.progress import ProgressBar

# the synthetic sensors' noise floors, (m/s^2)^2/Hz
NOISE = {c: DEFAULT_NOISE_PSD[c] for c in ("body_acc", "bogie1_acc", "wheel1_acc")}
# A_v / A_v(fra4): classes 6..2 and values between them
THETAS = (1.0, 0.5, 2.0, 1.3, 0.35, 1.6, 0.7, 1.15, 0.42, 1.85)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="out/physics")
    parser.add_argument("--speeds-kmh", default="80,160,250")
    parser.add_argument("--sections", type=int, default=8, help="sections per speed")
    parser.add_argument("--section-length-m", type=float, default=200.0)
    parser.add_argument("--fault", type=float, default=1.0, help="secondary damping factor")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument(
        "--hold",
        type=int,
        default=1,
        help="sections each roughness value is held for (steps between sections are seen "
        "by the car body for a while after them: the summary splits the flags)",
    )
    parser.add_argument(
        "--calibration",
        help="summary.json of a healthy run: use its gains (a fault run must not calibrate "
        "on its own faulty vehicle)",
    )
    args = parser.parse_args()
    params = monitor_parameters()
    speeds = [float(v) / 3.6 for v in args.speeds_kmh.split(",")]
    route = [
        RouteSection(v, THETAS[((i * args.sections + j) // args.hold) % len(THETAS)])
        for i, v in enumerate(speeds)
        for j in range(args.sections)
    ]
    damping = params.vehicle.secondary_damping_ns_per_m * args.fault
    vehicle = params.replace(vehicle__secondary_damping_ns_per_m=damping)
    start = time.perf_counter()
    with ProgressBar(1000, "simulate", "permille") as bar:
        record, truth = simulate_measured_route(
            params,
            route,
            section_length_m=args.section_length_m,
            noise_psd=NOISE,
            vehicle=vehicle,
            seed=args.seed,
            progress=lambda f: bar.update(int(1000 * f)),
        )
    simulated = time.perf_counter() - start
    gains = moving_gains(params)
    # the simulator's Newmark rule is accurate to ~1 % in frequency up to ~400 Hz
    limits = dict(DEFAULT_BAND_LIMITS_HZ, wheel1_acc=(2.0, 400.0))
    base = EstimatorOptions(noise_psd=NOISE, band_limits_hz=limits)
    sections = section_spectra(record, SectionOptions(section_length_m=args.section_length_m))
    if args.calibration:
        stored = json.loads(Path(args.calibration).read_text())
        calibration = Calibration(
            gains={name: 10 ** (db / 10) for name, db in stored["calibration_db"].items()},
            se_log=stored["calibration_se_log"],
        )
        estimated = sections
    else:
        calibration = calibrate(sections[:1], truth.theta[0], gains, params, base)
        estimated = sections[1:]
    options = calibration.options(base)
    route_estimate = estimate_sections(
        estimated, gains, params, options=options, quality=record.quality
    )
    estimates = route_estimate.sections
    inside, right, shifts = [], [], []
    for e in estimates:
        true = truth.a_v[e.section.index]
        r = e.roughness
        inside.append(bool(r.intervals[0.95][0] <= true <= r.intervals[0.95][1]))
        right.append(r.most_probable_class == truth.true_class[e.section.index])
        shifts.append(float(np.log(r.a_v / true) / r.se_log))
    out = Path(args.out)
    route_estimate.write(out)
    route_estimate.plot(out / "roughness.png", truth=truth)
    summary = {
        "sections_estimated": len(estimates),
        "route_km": len(route) * args.section_length_m / 1e3,
        "section_length_m": args.section_length_m,
        "simulated_s": round(simulated, 1),
        "signal_s": round(record.n_samples / record.sample_rate_hz, 1),
        "calibration_db": {k: float(10 * np.log10(v)) for k, v in calibration.gains.items()},
        "calibration_se_log": calibration.se_log,
        "calibrated_on": args.calibration or "section 0 of this run",
        "inside_95": float(np.mean(inside)),
        "class_right": float(np.mean(right)),
        "fault_flags": float(np.mean([e.fault for e in estimates])),
        # sections whose predecessor had another roughness or speed, and the others
        **_split_flags(estimates, truth),
        "mean_z": float(np.mean(shifts)),
        "secondary_damping_factor": args.fault,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


def _split_flags(estimates, truth) -> dict:
    """Fault flags in sections right after a roughness or speed step, and elsewhere."""
    after, steady = [], []
    for e in estimates:
        k = e.section.index
        step = k == 0 or (truth.theta[k], truth.speed_mps[k]) != (
            truth.theta[k - 1],
            truth.speed_mps[k - 1],
        )
        (after if step else steady).append(e.fault)
    return {
        "fault_flags_after_step": [int(sum(after)), len(after)],
        "fault_flags_steady": [int(sum(steady)), len(steady)],
    }


if __name__ == "__main__":
    main()
