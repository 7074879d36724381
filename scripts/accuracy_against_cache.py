"""Accuracy of today's precompute against a cache filled by an earlier version.

For every grid speed of the default predictor grid, computes today's unit-spectrum
responses (in this process, one BLAS thread), reads the same speed from ``--reference``
(a cache filled by ``ridepsd precompute`` of the version ``--reference-version``, whose
cache keys differ from today's only by that version), and prints the largest relative
change of any channel's std (t = 0, period mean, min, max) for the FRA classes 1-6
(combined spectra) and classes 1 and 6 of eq. 60a alone, per speed and over the grid.

    .venv/bin/python scripts/accuracy_against_cache.py --reference ~/.cache/ridepsd \\
        --reference-version 0.1.0 [--every 1] [--json out.json]

The issue's rule: every std within 0.05 % of the reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import ridepsd.online.cache as cache_module
from ridepsd import PredictorConfig, monitor_parameters
from ridepsd.online.cache import ResponseCache
from ridepsd.online.predictor import _key, _speed_grid, _unit_gain
from ridepsd.online.workers import single_blas_thread

sys.path.insert(0, str(Path(__file__).resolve().parent))
from quadrature_thinning import SPECTRA, stds  # the same std summary


def _reference_key(params, config, kmh: float, version: str) -> str:
    """The cache key the version ``version`` gave this speed."""
    today = cache_module.__version__
    cache_module.__version__ = version
    try:
        return _key(params, config, kmh)
    finally:
        cache_module.__version__ = today


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reference", required=True, help="cache folder of the earlier version")
    parser.add_argument("--reference-version", required=True, help="its ridepsd version")
    parser.add_argument("--every", type=int, default=1, help="every n-th grid speed")
    parser.add_argument("--json", help="write the per-speed figures here")
    args = parser.parse_args(argv)
    single_blas_thread()
    params, config = monitor_parameters(), PredictorConfig()
    reference = ResponseCache(Path(args.reference).expanduser())
    rows, worst, cpu = [], (0.0, None), 0.0
    for kmh in config.speeds_kmh[:: args.every]:
        arrays = reference.load(_reference_key(params, config, kmh, args.reference_version))
        if arrays is None:
            raise SystemExit(f"{kmh:g} km/h is not in {reference.directory}")
        f = arrays["frequencies_hz"]
        if not np.array_equal(f, _speed_grid(params, config, kmh / 3.6)):
            raise SystemExit(f"{kmh:g} km/h: the reference has another frequency grid")
        start = time.process_time()
        gain = _unit_gain(params, config, kmh / 3.6, f).astype(float)
        cpu += time.process_time() - start
        change = np.abs(
            stds(f, gain, kmh / 3.6, config)
            / stds(f, arrays["gain"].astype(float), kmh / 3.6, config)
            - 1.0
        )
        spectrum, _, row = np.unravel_index(np.argmax(change), change.shape)
        name = config.channels[row]
        rows.append({"speed_kmh": kmh, "max_std_change": float(change.max()), "channel": name})
        print(f"{kmh:6g} km/h  {change.max():.2e}  ({name}, {SPECTRA[spectrum]})", flush=True)
        if change.max() > worst[0]:
            worst = (float(change.max()), kmh)
    print(f"largest std change {100 * worst[0]:.5f} % at {worst[1]:g} km/h over {len(rows)} speeds")
    print(f"CPU of today's responses: {cpu:.1f} s ({cpu / len(rows):.2f} s per speed)")
    if args.json:
        Path(args.json).write_text(json.dumps({"speeds": rows, "cpu_s": cpu}, indent=1))


if __name__ == "__main__":
    main()
