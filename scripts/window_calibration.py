"""The fault window's own calibration: its element factors on cars whose model is exact.

Per vehicle (every vehicle parameter uniform within +-20 % of nominal, seeded, as in
``learned_vehicle_validation.py``): the healthy route of that script is synthesised
through the car's own moving model and estimated with that same model as the fault
reference, its error zero. Every window's factor of each element should then be 1 up to
the window's own error: z = ln(factor) / se_log has mean 0 and standard deviation 1 if the
window is unbiased and its error right. So should the change test's statistic, taken here
with no tolerance and signed by the factor's side (``FaultDiagnosis.change_z``, the root
of the likelihood ratio against the reference): what the flag compares with 2.88, the
quantile of the default false-alarm rate. Prints per element the windows counted (those
where the element is diagnosable), the mean and standard deviation of both and the
shares of the change statistic beyond +2.88 and below -2.88 (the rate at which a change
just beyond the tolerance would be flagged on each side, 0.002 if calibrated), and writes
the JSON to ``--out``. A bias that does not shrink with the window's length shows as a mean growing
as sqrt(window): compare ``--fault-window 5`` (1 km) with ``--fault-window 25`` (5 km).

    python scripts/window_calibration.py [--vehicles 4] [--fault-window 5]
        [--channels body_acc,bogie1_acc,wheel1_acc] [--out out/window_calibration.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import scipy.stats

from identification_validation import random_vehicle
from learned_vehicle_validation import route, synthesize
from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, VehicleReference
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import ELEMENT_SHARE, EstimatorOptions
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD

# a factor beyond the tolerance by this many standard errors is flagged at the default rate
# (the elements' share of it, Bonferroni over the elements; one-sided): 2.88
FLAG_Z = float(
    scipy.stats.norm.isf(ELEMENT_SHARE * EstimatorOptions().fault_false_alarm / len(ELEMENTS))
)


def window_z(seed: int, args, channels) -> dict:
    """{element: list of (z, signed change statistic)} over the full windows of one
    car's healthy route."""
    car = apply_factors(monitor_parameters(), random_vehicle(seed))
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    reference = VehicleReference(se_log=dict.fromkeys(ELEMENTS, 0.0), min_change=0.0)
    options = EstimatorOptions(noise_psd=noise, fault_window=args.fault_window, reference=reference)
    record, _ = synthesize(car, channels, route(args.sections, seed), seed=100 + seed)
    run = estimate_sections(section_spectra(record), moving_gains(car), car, options=options)
    z = {key: [] for key in ELEMENTS}
    for e in run.sections:
        if e.fault_sections < args.fault_window or e.diagnosis is None:
            continue
        for key in e.diagnosis.diagnosable:
            x = float(np.log(e.diagnosis.factors[key]))
            z[key].append((x / e.diagnosis.se_log[key], np.sign(x) * e.diagnosis.change_z[key]))
    return z


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=4)
    parser.add_argument("--sections", type=int, default=120)
    parser.add_argument("--fault-window", type=int, default=5)
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--out", default="out/window_calibration.json")
    args = parser.parse_args()
    channels = tuple(args.channels.split(","))
    pooled = {key: [] for key in ELEMENTS}
    for seed in range(args.vehicles):
        for key, values in window_z(seed, args, channels).items():
            pooled[key] += values
        print(f"vehicle {seed + 1} of {args.vehicles} done", flush=True)
    summary = {}
    for key, values in pooled.items():
        z, change = np.array(values).reshape(-1, 2).T
        summary[key] = {
            "windows": int(z.size),
            "z_mean": float(z.mean()) if z.size else None,
            "z_sd": float(z.std()) if z.size else None,
            "change_mean": float(change.mean()) if z.size else None,
            "change_sd": float(change.std()) if z.size else None,
            "change_above_flag_z": float(np.mean(change > FLAG_Z)) if z.size else None,
            "change_below_flag_z": float(np.mean(change < -FLAG_Z)) if z.size else None,
        }
    result = {"settings": vars(args), "summary": summary}
    print(json.dumps(result, indent=1))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
