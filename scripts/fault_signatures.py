"""What each suspension fault does to each channel's spectrum: the change, in dB, of the
fixed-vehicle model's one-third-octave band means (PSD per unit irregularity) when one
element is scaled, at one speed.

The vehicle's transfer functions do not depend on the speed (the speed moves only the
wheelbase fringes, which a band mean averages), so the table reads the same at any
speed; what the speed decides is which of these bands a 200 m section's Welch estimate
reaches (the car body's from about 3 bins: 0.67 Hz at 40 km/h, 1.8 Hz at 110 km/h with
50 m segments).

    python scripts/fault_signatures.py [--speed-kmh 60] [--faults secondary_stiffness=1.5,...]
"""

from __future__ import annotations

import argparse

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import DEFAULT_BAND_LIMITS_HZ
from ridepsd.estimation.spectra import fractional_octave_bands

FAULTS = ",".join(
    (
        "secondary_damping=0.5",
        "secondary_damping=0.7",
        "primary_damping=0.5",
        "secondary_stiffness=1.5",
        "primary_stiffness=0.7",
    )
)
CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")


def band_means(gains, name, bands) -> np.ndarray:
    """Mean of the channel's gain over each band (200 log-spaced points per band)."""
    out = []
    for lower, _, upper in bands:
        f = np.geomspace(lower, upper, 200)
        out.append(float(np.mean(gains.at(name, f))))
    return np.array(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speed-kmh", type=float, default=60.0)
    parser.add_argument("--faults", default=FAULTS)
    args = parser.parse_args()
    v = args.speed_kmh / 3.6
    base = monitor_parameters()
    healthy = fixed_gains(base)(v)
    for fault in args.faults.split(","):
        key, _, factor = fault.partition("=")
        faulty = fixed_gains(apply_factors(base, {key: float(factor)}))(v)
        print(f"{key} x {factor}")
        for name in CHANNELS:
            low, high = DEFAULT_BAND_LIMITS_HZ[name]
            bands = fractional_octave_bands(low, min(high, 400.0))
            change = 10 * np.log10(
                band_means(faulty, name, bands) / band_means(healthy, name, bands)
            )
            cells = " ".join(
                f"{c:.3g}:{d:+.1f}" for (_, c, _), d in zip(bands, change, strict=True)
            )
            print(f"  {name:11s} (band centre Hz: dB) {cells}")


if __name__ == "__main__":
    main()
