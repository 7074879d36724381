"""How much more the channels' band means would tell together than the fault window hears,
and whether the covariance model is good enough to use it.

The fault window (:mod:`ridepsd.estimation.diagnosis`) fits every channel's bands as if
independent and corrects its error by the sandwich: the score's variance J with the
bands' covariance (``identify.section_covariance``). It is right but not efficient: one
irregularity drives every channel, so their bands share most of their randomness, and a
fit weighting the bands by the inverse of that covariance (generalised least squares,
GLS) would learn from the channels' ratios, which the shared part cancels from. Per
element this prints:

- ``sandwich``: a 1 km window's error of the ln factor as the window states it,
  sqrt(sum J) / sum H at the reference;
- ``GLS``: the same for a GLS fit, 1 / sqrt(sum I), I = g' R^-1 g - (g' R^-1 t)^2 /
  (t' R^-1 t) per section, g and t the derivatives of the bands' ln means in the
  element's ln factor and in the section's ln roughness (profiled), R the bands'
  relative covariance;
- ``z sd``: whether each is honest. Per section, one linearised step of each fit from
  the reference (independent bands with the sandwich error; GLS with its own) gives a
  ln factor and its stated error; on a healthy car whose model is exact, their ratio z
  should scatter with standard deviation 1.

By default on sections of the drawing's car synthesised in the statistics tier (its
moving model, roughness 0.28 x fra4, white sensor noise); with ``--physics`` on the
committed physics-tier route of the mismatched car (``tests/data/physics_mismatched``,
the time-domain simulator), estimated with that car's own model. A GLS error that is
small but whose z scatters well beyond 1 is a gain the covariance model's
cross-channel terms promise and the data do not keep.

    python scripts/joint_information.py [--speeds-kmh 40,110,190]
        [--channels body_acc,bogie1_acc,wheel1_acc] [--sections 24] [--seed 3]
    python scripts/joint_information.py --physics [--channels ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, GRID, VehicleReference
from ridepsd.estimation.identify import section_covariance
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.records import load_npz
from ridepsd.estimation.roughness import DEFAULT_BAND_LIMITS_HZ, EstimatorOptions
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route

WINDOW_SECTIONS = 5  # 1 km of 200 m sections
ZERO = int(np.flatnonzero(GRID == 0.0)[0])
PHYSICS = Path(__file__).resolve().parents[1] / "tests" / "data" / "physics_mismatched"


def section_fits(evidence, key: str) -> dict:
    """One section's figures for element ``key`` at the reference: H and J of the
    window's fit, the GLS information, and the linearised ln factor and stated error of
    the independent-band fit (sandwich) and of the GLS fit."""
    i = ELEMENTS.index(key)
    model, theta = evidence.model, float(evidence.thetas[i, ZERO])
    a, c = model.parts_many([{key: float(np.exp(GRID[ZERO + k]))} for k in (-1, 0, 1)])
    mu = theta * a + c  # (3, bands)
    x = np.stack(
        [(mu[2] - mu[0]) / (GRID[ZERO + 1] - GRID[ZERO - 1]) / mu[1], theta * a[1] / mu[1]],
        axis=1,
    )  # d ln mu / d (ln factor, ln theta), (bands, 2)
    sizes = np.cumsum([ch.measured.size for ch in model.channels.values()])[:-1]
    means = dict(zip(model.channels, np.split(mu[1], sizes), strict=True))
    relative = section_covariance(model, theta, means) / np.outer(mu[1], mu[1])
    residual = np.concatenate([ch.measured for ch in model.channels.values()]) / mu[1] - 1.0
    inverse = np.linalg.pinv(relative, rcond=1e-8, hermitian=True)
    gls_information = np.linalg.inv(x.T @ inverse @ x)
    gls = gls_information @ x.T @ inverse @ residual
    w = np.diag(1.0 / np.diag(relative))
    bread = np.linalg.inv(x.T @ w @ x)
    independent = bread @ x.T @ w @ residual
    sandwich = bread @ x.T @ w @ relative @ w @ x @ bread
    return {
        "h": float(evidence.information[i, ZERO]),
        "j": float(evidence.score_variance[i, ZERO]),
        "gls_information": 1.0 / gls_information[0, 0],
        "z_independent": independent[0] / np.sqrt(sandwich[0, 0]),
        "z_gls": gls[0] / np.sqrt(gls_information[0, 0]),
    }


def report(label: str, evidence: list) -> None:
    """Print each element's window errors and z scatters over ``evidence``."""
    for key in ELEMENTS:
        rows = [section_fits(e, key) for e in evidence]
        mean = {k: float(np.mean([r[k] for r in rows])) for k in ("h", "j", "gls_information")}
        sandwich = np.sqrt(WINDOW_SECTIONS * mean["j"]) / (WINDOW_SECTIONS * mean["h"])
        gls = 1.0 / np.sqrt(WINDOW_SECTIONS * mean["gls_information"])
        z_ind = np.std([r["z_independent"] for r in rows])
        z_gls = np.std([r["z_gls"] for r in rows])
        print(f"{label:>9s}  {key:20s} {sandwich:8.3f} {gls:7.3f} {z_ind:9.2f} {z_gls:7.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds-kmh", default="40,110,190")
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--sections", type=int, default=24)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--physics", action="store_true")
    args = parser.parse_args()
    try:
        speeds = [float(x) for x in args.speeds_kmh.split(",")]
    except ValueError:
        parser.error(f"--speeds-kmh {args.speeds_kmh!r}: need numbers, e.g. 40,110,190")
    if not all(v > 0 for v in speeds) or args.sections < 2:
        parser.error("need speeds > 0 and --sections >= 2")
    channels = tuple(args.channels.split(","))
    unknown = [c for c in channels if c not in DEFAULT_BAND_LIMITS_HZ]
    if unknown:
        parser.error(f"--channels: no band limits for {', '.join(unknown)}")
    car, noise = monitor_parameters(), {c: DEFAULT_NOISE_PSD[c] for c in channels}
    runs = []
    if args.physics:
        if not (PHYSICS / "route.npz").is_file():
            parser.error(f"no physics-tier route in {PHYSICS}")
        with np.load(PHYSICS / "route.npz") as archive:
            missing = [c for c in channels if c not in archive.files]
        if missing:
            parser.error(f"--channels: {', '.join(missing)} not recorded in the physics tier")
        record, meta = load_npz(PHYSICS / "route", channels)
        car = apply_factors(car, meta["vehicle_factors"])
        noise = {c: meta["noise_psd"][c] for c in channels}
        runs.append(("physics", record))
    gains = moving_gains(car)
    if not args.physics:
        for v in speeds:
            record, _ = synthesize_route(
                [RouteSection(v / 3.6, 0.28)] * args.sections,
                gains,
                channels=channels,
                noise_psd=noise,
                section_length_m=200.0,
                seed=args.seed,
            )
            runs.append((f"{v:g} km/h", record))
    options = EstimatorOptions(
        noise_psd=noise, reference=VehicleReference(se_log=dict.fromkeys(ELEMENTS, 0.0))
    )
    tier = "physics tier, healthy route" if args.physics else "statistics tier"
    print(f"{'+'.join(channels)}, {tier}, the car's own model; 1 km errors, z sd per section")
    print(
        f"{'':>9s}  {'element':20s} {'sandwich':>8s} {'GLS':>7s} {'z sd ind':>9s} {'z sd GLS':>7s}"
    )
    for label, record in runs:
        evidence = [
            options.reference.evidence(s, gains, car, options) for s in section_spectra(record)
        ]
        report(label, [e for e in evidence if e is not None])


if __name__ == "__main__":
    main()
