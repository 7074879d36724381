"""How much each family of quadrature points of the predictor's per-speed grids carries.

Reads the unit-spectrum responses of a filled cache (no solver runs), drops one family of
frequency points (and only points no other family claims), integrates again with the
same trapezoid weights the queries use, and prints the largest relative change of any
channel's std (t = 0, period mean/min/max) for the FRA classes 1-6 (combined spectra) and
classes 1 and 6 of eq. 60a alone, over every grid speed.

Families (see ridepsd.grids.frequency_grid): ``log`` (the speed grid's log points),
``out`` (the output grid's log points, merged into every speed grid), ``p2`` (the P2
band), ``passoff`` (the offsets around multiples of the sleeper-passing frequency),
``wave_odd`` (every other wavenumber point); ``name:>F`` / ``name:<F`` keep the family
below / above F Hz.

    python scripts/quadrature_thinning.py --cache-dir ~/.cache/ridepsd out:<200 p2

A change far above a target tolerance says the grid's own quadrature error in that
family's band is of the same order: a grid with fewer points cannot stay within that
tolerance of today's values (whatever its accuracy against a converged reference).
"""

from __future__ import annotations

import argparse

import numpy as np

from ridepsd import PredictorConfig, monitor_parameters, spectrum_by_name
from ridepsd.grids import P2_BAND_HZ, P2_BAND_STEP_HZ, WAVENUMBER_GRID_FROM_HZ, band_weights
from ridepsd.model.spectra import FRA_CLASSES
from ridepsd.online.cache import ResponseCache, default_cache_dir
from ridepsd.online.predictor import _key

SPECTRA = [f"fra{k}" for k in FRA_CLASSES] + ["fra1_only", "fra6_only"]
PASSING_OFFSETS = np.array([-0.02, -0.01, -0.004, 0.004, 0.01, 0.02])


def families(f: np.ndarray, speed_mps: float, config: PredictorConfig, spacing: float):
    """Boolean masks (n,) of the grid points of each family."""
    widen = config.widening
    lo, hi = config.f_min_hz / widen, config.f_max_hz * widen

    def near(points):
        points = np.sort(np.asarray(points))
        i = np.clip(np.searchsorted(points, f), 1, points.size - 1)
        gap = np.minimum(np.abs(f - points[i - 1]), np.abs(f - points[i]))
        return gap <= 1e-9 * f

    passing = speed_mps / spacing
    multiples = passing * np.arange(1, int(hi / passing) + 2)
    step = speed_mps / (config.quadrature_points_per_bay * spacing)
    k = np.arange(np.ceil(max(WAVENUMBER_GRID_FROM_HZ, lo) / step), np.floor(hi / step) + 1)
    p2 = np.arange(P2_BAND_HZ[0], P2_BAND_HZ[1] + 0.5 * P2_BAND_STEP_HZ, P2_BAND_STEP_HZ)
    return {
        "log": near(np.geomspace(lo, hi, config.n_log)),
        "out": near(np.geomspace(config.f_min_hz, config.f_max_hz, config.n_log)),
        "p2": near(p2),
        "pass": near(multiples),
        "passoff": near((multiples[:, None] * (1 + PASSING_OFFSETS)).ravel()),
        "wave_odd": near(step * k[k % 2 == 1]),
        "wave_even": near(step * k[k % 2 == 0]),
        "jump": near([speed_mps, np.nextafter(speed_mps, np.inf)]),
    }


def stds(f, gain, speed_mps, config):
    """(spectra, 4, channels) stds: t = 0, period mean, min, max."""
    weights = np.ones(gain.shape[0])
    weights[[0, -1]] = 0.5
    weights /= weights.sum()
    out = []
    for name in SPECTRA:
        psd = spectrum_by_name(name).temporal_psd_per_hz(f, speed_mps)
        var = gain @ (band_weights(f, config.f_min_hz, config.f_max_hz) * psd)
        out.append(np.sqrt(np.stack([var[0], weights @ var, var.min(0), var.max(0)])))
    return np.array(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("drop", nargs="+", help="families to drop (name or name:>F / name:<F)")
    parser.add_argument("--cache-dir", default=None, help="a cache filled for the default grid")
    args = parser.parse_args(argv)
    params, config = monitor_parameters(), PredictorConfig()
    cache = ResponseCache(args.cache_dir or default_cache_dir())
    worst, before, after = (0.0, None, None), 0, 0
    for kmh in config.speeds_kmh:
        arrays = cache.load(_key(params, config, kmh))
        if arrays is None:
            raise SystemExit(f"{kmh:g} km/h is not in {cache.directory}: fill it first")
        f, gain = arrays["frequencies_hz"], arrays["gain"].astype(float)
        masks = families(f, kmh / 3.6, config, params.track.sleeper_spacing_m)
        dropped = np.zeros(f.size, bool)
        for rule in args.drop:
            name, _, limit = rule.partition(":")
            mask = masks[name].copy()
            if limit.startswith(">"):
                mask &= f > float(limit[1:])
            elif limit.startswith("<"):
                mask &= f < float(limit[1:])
            dropped |= mask
        names = {rule.partition(":")[0] for rule in args.drop}
        claimed = np.any([masks[n] for n in masks if n not in names], axis=0)
        keep = ~dropped | claimed
        keep[[0, -1]] = True
        reference = stds(f, gain, kmh / 3.6, config)
        thinned = stds(f[keep], gain[..., keep], kmh / 3.6, config)
        change = np.abs(thinned / reference - 1.0)
        index = np.unravel_index(np.argmax(change), change.shape)
        if change[index] > worst[0]:
            worst = (change[index], kmh, config.channels[index[2]], SPECTRA[index[0]])
        before, after = before + f.size, after + int(keep.sum())
    print(
        f"drop {' '.join(args.drop)}: points {before} -> {after} ({after / before:.3f}); "
        f"largest std change {100 * worst[0]:.4f} % ({worst[2]}, {worst[3]}, {worst[1]:g} km/h)"
    )


if __name__ == "__main__":
    main()
