"""How much the channels' coherence would add to the band auto-spectra the identification
fits (physics tier, the committed reference run of ``tests/data/physics_mismatched``).

One irregularity drives every channel, so two channels' band levels share most of their
randomness; the identification (:mod:`ridepsd.estimation.identify`) uses each channel's
bands against the model and its standard errors are those of that composite likelihood.
A log ratio of two channels in one band, ln(P_a / P_b) - ln(mu_a / mu_b), cancels the
shared part: the smaller its scatter against each channel's own, the more an estimator
that used the ratios (transmissibilities) could learn. Per speed and frequency range this
prints the rms of each channel's log residual against the true car's moving model and of
the two log ratios, every channel on 100 m Welch segments (one bin grid) in 400 m
sections, one-sixth-octave bands in 0.5-20 Hz (sections cut by a speed ramp skipped).

    python scripts/channel_coherence.py [--data tests/data/physics_mismatched/reference]
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from ridepsd import monitor_parameters
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.records import load_npz
from ridepsd.estimation.roughness import EstimatorOptions, channel_bands
from ridepsd.estimation.spectra import SectionOptions, section_spectra

CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")
RANGES_HZ = ((0.5, 2.0), (2.0, 6.0), (6.0, 20.0))
PAIRS = (("body_acc", "bogie1_acc"), ("bogie1_acc", "wheel1_acc"))


def rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default="tests/data/physics_mismatched/reference")
    args = parser.parse_args()
    record, meta = load_npz(args.data, list(CHANNELS))
    car = apply_factors(monitor_parameters(), meta["vehicle_factors"])
    gains = moving_gains(car)
    estimator = dataclasses.replace(
        EstimatorOptions(
            noise_psd=meta["noise_psd"], band_limits_hz=dict.fromkeys(CHANNELS, (0.5, 20.0))
        ),
        min_bins=1,
        bands_per_decade=20,
    )
    cut = SectionOptions(section_length_m=400.0, segment_length_m=dict.fromkeys(CHANNELS, 100.0))
    truth = meta["truth"]
    rows = {}
    for section in section_spectra(record, cut):
        planned = truth["speed_mps"][section.index]
        if abs(section.speed_mps / planned - 1) > 0.01 or set(section.spectra) != set(CHANNELS):
            continue  # a speed ramp inside the section
        theta = truth["theta"][section.index]
        bands = {
            c: {
                round(b.centre_hz, 4): b
                for b in channel_bands(section.spectra[c], gains(section.speed_mps), estimator, 0.6)
            }
            for c in CHANNELS
        }
        for f in set.intersection(*(set(b) for b in bands.values())):
            e = {c: np.log(bands[c][f].measured / bands[c][f].expected(theta)) for c in CHANNELS}
            rows.setdefault(round(planned * 3.6), []).append((f, e))
    out = []
    for speed, items in sorted(rows.items()):
        for lo, hi in RANGES_HZ:
            chosen = [e for f, e in items if lo <= f < hi]
            if not chosen:
                continue

            entry = {"speed_kmh": speed, "range_hz": [lo, hi], "bands": len(chosen)}
            for c in CHANNELS:
                entry[c] = rms([e[c] for e in chosen])
            for a, b in PAIRS:
                entry[f"{a}/{b}"] = rms([e[a] - e[b] for e in chosen])
            out.append(entry)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
