"""Physics-tier ground truth of a vehicle that is not the model, kept as test data.

The time-domain simulator (:mod:`ridepsd.estimation.physics`: the vehicle rolling over a
random profile on an FE track window, 8192 Hz integration) drives a car whose
parameters are the nominal ones times the factors below (within fleet tolerances: none
beyond +-15 %). Written to ``--out`` (default ``tests/data/physics_mismatched``), float32
at 1024 Hz (the axle box's bands reach 410 Hz):

- ``reference.npz`` + ``reference.json``: a 2.4 km reference run at 60, 120 and 200 km/h
  in 400 m sections (identification sections), the roughness known per section;
- ``route.npz`` + ``route.json``: 24 sections of 200 m at 80, 160, 250 km/h, the roughness
  changing every section between FRA classes 6 and 3;
- with ``--fault KEY=FACTOR``: ``route_<KEY>_<FACTOR>.npz`` + ``.json``, the same route
  and profile seed with that element changed.

About 2 CPU minutes per km. The tests read these files; this script is how they were
made (``python scripts/physics_ground_truth.py [--fault secondary_damping=0.5]``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ridepsd import monitor_parameters
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.physics import PhysicsOptions, simulate_measured_route
from ridepsd.estimation.records import save_npz
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection
from ridepsd.progress import ProgressBar

# the simulated car against the drawing (every vehicle parameter off, none beyond 15 %)
VEHICLE = {
    "body_mass": 1.08,
    "body_pitch_inertia": 0.92,
    "bogie_mass": 0.95,
    "bogie_pitch_inertia": 1.06,
    "wheelset_mass": 1.04,
    "secondary_stiffness": 1.10,
    "secondary_damping": 0.85,
    "primary_stiffness": 0.90,
    "primary_damping": 1.15,
}
CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")
REFERENCE_THETAS = (1.2, 0.5, 2.0, 0.8, 1.5, 0.6)
# A_v / A_v(fra4) between class 6 (0.063) and class 3 (1.27)
ROUTE_THETAS = (0.5, 1.2, 0.15, 0.8, 0.3, 1.0, 0.09, 0.6)
OPTIONS = PhysicsOptions(sample_rate_hz=1024.0)


def save(record, truth, path: Path, meta: dict) -> None:
    save_npz(record, path, {"truth": truth.to_dict(), **meta})


def simulate(car, route, length_m, seed, label):
    base = monitor_parameters()
    noise = {c: DEFAULT_NOISE_PSD[c] for c in CHANNELS}
    with ProgressBar(1000, label, "per mille") as bar:
        return simulate_measured_route(
            base,
            route,
            channels=CHANNELS,
            section_length_m=length_m,
            noise_psd=noise,
            vehicle=car,
            options=OPTIONS,
            seed=seed,
            progress=lambda fraction: bar.update(int(1000 * fraction)),
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="tests/data/physics_mismatched")
    parser.add_argument("--part", choices=["reference", "route", "all"], default="all")
    parser.add_argument("--fault", help="KEY=FACTOR: the route with that element changed")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    car = apply_factors(monitor_parameters(), VEHICLE)
    meta = {"vehicle_factors": VEHICLE, "noise_psd": {c: DEFAULT_NOISE_PSD[c] for c in CHANNELS}}
    route = [
        RouteSection(v / 3.6, ROUTE_THETAS[(8 * i + k) % len(ROUTE_THETAS)])
        for i, v in enumerate((80.0, 160.0, 250.0))
        for k in range(8)
    ]
    if args.fault:
        key, _, factor = args.fault.partition("=")
        faulty = apply_factors(car, {key: float(factor)})
        record, truth = simulate(faulty, route, 200.0, 12, f"route, {key} x{factor}")
        save(record, truth, out / f"route_{key}_{factor}", {**meta, "fault": {key: float(factor)}})
        return
    if args.part in ("reference", "all"):
        reference = [
            RouteSection(v / 3.6, REFERENCE_THETAS[2 * i + k])
            for i, v in enumerate((60.0, 120.0, 200.0))
            for k in range(2)
        ]
        record, truth = simulate(car, reference, 400.0, 11, "reference run")
        save(record, truth, out / "reference", meta)
    if args.part in ("route", "all"):
        record, truth = simulate(car, route, 200.0, 12, "route")
        save(record, truth, out / "route", meta)


if __name__ == "__main__":
    main()
