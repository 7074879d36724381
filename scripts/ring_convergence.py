"""Convergence of the moving-vehicle results in the Floquet ring size m and in the
frequency grid.

For each speed, computes every channel with the harmonic solver at m = 20, 40, 80 and a
reference m (default 160) and prints a Markdown table of the relative differences
against the reference: rail1_acc (t = 0 and period mean/min/max) apart, and the worst of
all other channels and statistics. A second table does the same at the predictor's m
for output grids of 1200, 2400 and 4800 log points against 9600 (``--grids``).

    .venv/bin/python scripts/ring_convergence.py [--speeds-kmh 42 100 302] [--reference 160]
        [--rail-loss-factor 0.02]

``--rail-loss-factor`` sets the rail's loss factor at 2 kHz (stiffness-proportional
damping); the default is the monitor's (``ridepsd.model.params.monitor_parameters``), 0 gives
the paper's undamped rail.
"""

import argparse

from ridepsd.model.params import (
    MONITOR_RAIL_LOSS_FACTOR,
    MONITOR_RAIL_LOSS_FREQUENCY_HZ,
    monitor_parameters,
)
from ridepsd.online.predictor import PredictorConfig, exact_result

STATS = ("mean", "min", "max")


def _relative(result, reference, name):
    got, ref = result.channels[name], reference.channels[name]
    out = {"t0": got.std / ref.std - 1}
    out.update({k: getattr(got.period_std, k) / getattr(ref.period_std, k) - 1 for k in STATS})
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds-kmh", type=float, nargs="+", default=[42.0, 100.0, 118.75, 302.0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 40, 80])
    parser.add_argument("--reference", type=int, default=160)
    parser.add_argument("--grids", type=int, nargs="+", default=[1200, 2400, 4800, 9600])
    parser.add_argument("--rail-loss-factor", type=float, default=MONITOR_RAIL_LOSS_FACTOR)
    args = parser.parse_args()
    params = monitor_parameters(args.rail_loss_factor)
    print(f"rail loss factor {args.rail_loss_factor:g} at {MONITOR_RAIL_LOSS_FREQUENCY_HZ:g} Hz\n")
    _table(params, args.speeds_kmh, "m", args.sizes, args.reference)
    print()
    _table(params, args.speeds_kmh, "n_log", args.grids[:-1], args.grids[-1])


def _table(params, speeds_kmh, field, values, reference_value):
    print(
        f"| speed (km/h) | {field} | rail1 t=0 | rail1 mean | rail1 min | rail1 max "
        f"| worst other ({field} = {reference_value} reference) |"
    )
    print("|---:|---:|---:|---:|---:|---:|---|")
    for kmh in speeds_kmh:
        config = PredictorConfig(**{field: reference_value})
        reference = exact_result(params, config, kmh / 3.6, 6)
        for value in values:
            result = exact_result(params, PredictorConfig(**{field: value}), kmh / 3.6, 6)
            rail = _relative(result, reference, "rail1_acc")
            worst = max(
                (abs(e), f"{name} {k}")
                for name in result.channels
                if name != "rail1_acc"
                for k, e in _relative(result, reference, name).items()
            )
            cells = " | ".join(f"{100 * rail[k]:+.2f} %" for k in ("t0", *STATS))
            row = f"| {kmh:g} | {value} | {cells} | {100 * worst[0]:.3f} % ({worst[1]}) |"
            print(row, flush=True)


if __name__ == "__main__":
    main()
