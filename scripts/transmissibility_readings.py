"""What a healthy car's transmissibility reads of its secondary elements, speed by speed.

Per vehicle (as in ``learned_vehicle_validation.py``: parameters within +-20 % of
nominal, seeded): the 2.4 km reference run identified, then a healthy route of
``--sections`` 200 m sections (stretches of 10 at 40-300 km/h) synthesised with the
channels' phases. Each stretch's transmissibility bogie -> car body is read the way a
fault window reads it (:meth:`ridepsd.estimation.diagnosis.VehicleReference.diagnose`
over the stretch's sections, against a reference reading of exactly 0), once against the
true car's own model and once against the identified car. Printed per vehicle and
model: the ln factor and its error per speed, their inverse-variance mean and q, the
weighted squares about it (for readings of one value within their errors q follows
chi-square with one fewer degrees of freedom than speeds). This is what decides how a
reference run's readings at a few speeds are combined
(:func:`ridepsd.estimation.identify.identify_vehicle`: inverse variances, widened by
the Birge ratio, no random effect between speeds).

    python scripts/transmissibility_readings.py [--vehicles 4] [--first-seed 0]
        [--element secondary_stiffness] [--sections 120]
"""

from __future__ import annotations

import argparse

import numpy as np

from learned_vehicle_validation import learned_car, route, synthesize
from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, VehicleReference
from ridepsd.estimation.identify import PAIR_ELEMENTS
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD

CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")


def readings(sections, params, element, options) -> dict:
    """{speed km/h: (ln factor, se)} of ``element`` per speed, all sections at a speed
    read as one window against ``params``."""
    reference = VehicleReference(
        se_log=dict.fromkeys(ELEMENTS, 0.0),
        transmissibility={key: (0.0, 0.0) for key in PAIR_ELEMENTS},
    )
    gains = moving_gains(params)
    by_speed: dict = {}
    for section in sections:
        evidence = reference.evidence(section, gains, params, options)
        by_speed.setdefault(round(section.speed_mps * 3.6), []).append(evidence)
    out = {}
    for speed, window in sorted(by_speed.items()):
        found = reference.diagnose(window, options.fault_false_alarm)
        if found is not None and element in found.factors:
            out[speed] = (float(np.log(found.factors[element])), found.se_log[element])
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicles", type=int, default=4)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--element", default="secondary_stiffness", choices=PAIR_ELEMENTS)
    parser.add_argument("--sections", type=int, default=120)
    args = parser.parse_args()
    base = monitor_parameters()
    noise = {c: DEFAULT_NOISE_PSD[c] for c in CHANNELS}
    estimator = EstimatorOptions(noise_psd=noise)
    for seed in range(args.first_seed, args.first_seed + args.vehicles):
        car, found, _ = learned_car(seed, CHANNELS, base, estimator)
        record, _ = synthesize(car, CHANNELS, route(args.sections, seed), seed=100 + seed)
        sections = section_spectra(record)
        options = found.estimator_options(estimator)
        for label, params in (("true car", car), ("identified", found.params)):
            read = readings(sections, params, args.element, options)
            x, se = (np.array(v) for v in zip(*read.values(), strict=True))
            w = 1.0 / se**2
            mean = float(np.sum(w * x) / np.sum(w))
            q = float(np.sum(w * (x - mean) ** 2))
            cells = " ".join(f"{v}:{a:+.3f}({b:.3f})" for v, (a, b) in read.items())
            print(f"vehicle {seed} {label:10s} mean {mean:+.3f} q {q:5.1f} / {x.size - 1} dof")
            print(f"    {cells}", flush=True)


if __name__ == "__main__":
    main()
