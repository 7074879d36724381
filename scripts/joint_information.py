"""How much more the channels' band means would tell together than the fault window hears.

The fault window (:mod:`ridepsd.estimation.diagnosis`) fits every channel's bands as if
independent and corrects its error by the sandwich: the score's variance J with the
bands' covariance (``identify.section_covariance``). It is right but not efficient: one
irregularity drives every channel, so their bands share most of their randomness, and a
fit weighting the bands by the inverse of that covariance (generalised least squares,
GLS) would learn from the channels' ratios, which the shared part cancels from. This
prints, per speed and element, a 1 km window's error of the ln factor both ways, on
sections of the drawing's car synthesised in the statistics tier (its moving model,
roughness 0.28 x fra4, white sensor noise) with that car as an exact reference:

- ``sandwich``: sqrt(sum J) / sum H at the reference, what the window states;
- ``GLS``: 1 / sqrt(sum I), I = g' R^-1 g - (g' R^-1 t)^2 / (t' R^-1 t) per section, g
  and t the derivatives of the bands' ln means in the element's ln factor and in the
  section's ln roughness (profiled), R the bands' relative covariance.

The GLS figure is only as good as R's cross-channel terms: in this tier the channels are
one input through exact gains, and their ratios are known better than on a real car (on
the physics tier the log ratio car body / bogie scatters 0.12-0.24 rms per band,
``channel_coherence.py``). It bounds what an estimator of the ratios could gain here; it
is not one.

    python scripts/joint_information.py [--speeds-kmh 40,110,190]
        [--channels body_acc,bogie1_acc,wheel1_acc] [--sections 10] [--seed 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, GRID, VehicleReference
from ridepsd.estimation.identify import section_covariance
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.roughness import DEFAULT_BAND_LIMITS_HZ, EstimatorOptions
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route

WINDOW_SECTIONS = 5  # 1 km of 200 m sections
ZERO = int(np.flatnonzero(GRID == 0.0)[0])


def section_information(evidence, key: str) -> tuple[float, float, float]:
    """(H, J, I_gls) of one section's evidence for element ``key`` at the reference."""
    i = ELEMENTS.index(key)
    model, theta = evidence.model, float(evidence.thetas[i, ZERO])
    factors = [{key: float(np.exp(GRID[ZERO + k]))} for k in (-1, 0, 1)]
    a, c = model.parts_many(factors)
    mu = theta * a + c  # (3, bands)
    g = (mu[2] - mu[0]) / (GRID[ZERO + 1] - GRID[ZERO - 1]) / mu[1]
    t = theta * a[1] / mu[1]
    sizes = np.cumsum([ch.measured.size for ch in model.channels.values()])[:-1]
    means = dict(zip(model.channels, np.split(mu[1], sizes), strict=True))
    relative = section_covariance(model, theta, means) / np.outer(mu[1], mu[1])
    inverse = np.linalg.pinv(relative, rcond=1e-8, hermitian=True)
    gls = g @ inverse @ g - (g @ inverse @ t) ** 2 / (t @ inverse @ t)
    return float(evidence.information[i, ZERO]), float(evidence.score_variance[i, ZERO]), gls


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds-kmh", default="40,110,190")
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--sections", type=int, default=10)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    try:
        speeds = [float(x) for x in args.speeds_kmh.split(",")]
    except ValueError:
        parser.error(f"--speeds-kmh {args.speeds_kmh!r}: need numbers, e.g. 40,110,190")
    if not all(v > 0 for v in speeds) or args.sections < 1:
        parser.error("need speeds > 0 and --sections >= 1")
    channels = tuple(args.channels.split(","))
    unknown = [c for c in channels if c not in DEFAULT_BAND_LIMITS_HZ]
    if unknown:
        parser.error(f"--channels: no band limits for {', '.join(unknown)}")
    car = monitor_parameters()
    gains = moving_gains(car)
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    options = EstimatorOptions(
        noise_psd=noise, reference=VehicleReference(se_log=dict.fromkeys(ELEMENTS, 0.0))
    )
    print(f"{'+'.join(channels)}, {args.sections} sections of 200 m per speed, 1 km windows")
    print(" km/h  element               sandwich    GLS")
    for v in speeds:
        record, _ = synthesize_route(
            [RouteSection(v / 3.6, 0.28)] * args.sections,
            gains,
            channels=channels,
            noise_psd=noise,
            section_length_m=200.0,
            seed=args.seed,
        )
        evidence = [
            options.reference.evidence(s, gains, car, options) for s in section_spectra(record)
        ]
        evidence = [e for e in evidence if e is not None]
        for key in ELEMENTS:
            h, j, gls = np.mean([section_information(e, key) for e in evidence], axis=0)
            sandwich = np.sqrt(WINDOW_SECTIONS * j) / (WINDOW_SECTIONS * h)
            print(f"{v:5.0f}  {key:20s}  {sandwich:8.3f} {1 / np.sqrt(WINDOW_SECTIONS * gls):7.3f}")


if __name__ == "__main__":
    main()
