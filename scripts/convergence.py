"""Convergence of the moving model's Table 4 quantities (100 km/h, fra6, t = 0).

Changes of each standard deviation when the time steps per period s double, when the
ring grows from m = 20 to 40 cells, and when the frequency grid doubles (midpoints
added). Prints a Markdown table.

    .venv/bin/python scripts/convergence.py
"""

import numpy as np

from ridepsd.grids import frequency_grid
from ridepsd.model.params import default_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.moving import predict_moving
from ridepsd.solvers.pem import steps_per_period

QUANTITIES = ("body_acc", "bogie1_acc", "sleeper1_acc", "ballast1_acc", "wheel1_force")


def main():
    params = default_parameters()
    speed = 100 / 3.6
    spectrum = spectrum_by_name("fra6")
    grid = frequency_grid(
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )
    doubled = np.unique(np.concatenate([grid, 0.5 * (grid[1:] + grid[:-1])]))
    steps = steps_per_period(speed, params.track.sleeper_spacing_m, grid.max())
    cases = {
        f"base (m=20, s={steps}, {grid.size} freq)": dict(frequencies_hz=grid, steps=steps),
        f"s doubled ({2 * steps})": dict(frequencies_hz=grid, steps=2 * steps),
        "m = 40": dict(frequencies_hz=grid, steps=steps, m=40),
        f"grid doubled ({doubled.size} freq)": dict(frequencies_hz=doubled, steps=steps),
    }
    results = {label: predict_moving(params, speed, spectrum, **kw) for label, kw in cases.items()}
    base = next(iter(results.values()))
    print("| case | " + " | ".join(QUANTITIES) + " |")
    print("|---|" + "---:|" * len(QUANTITIES))
    for label, result in results.items():
        cells = []
        for q in QUANTITIES:
            value = result.std(q)
            if result is base:
                cells.append(f"{value:.5g}")
            else:
                cells.append(f"{value:.5g} ({100 * (value / base.std(q) - 1):+.3f} %)")
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
