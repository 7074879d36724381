"""What the transmissibility bogie -> car body tells a 1 km fault window, and whether its
stated error holds.

The fault window (:mod:`ridepsd.estimation.diagnosis`) fits each channel's auto-spectrum;
the roughness is a nuisance in every one of them. One irregularity drives every channel,
so the cross-spectrum of the bogie (x) and the car body (y) gives the transmissibility
T = H_y / H_x of the secondary suspension with the roughness cancelled: the H1 estimate
T^ = G_xy / G_xx of a window's Welch sums (Hann segments of ``--segment-m``, half
overlapping, within each 200 m section, pooled over the window's five sections, each
weighted by the inverse of its bogie level, the bogie's noise floor taken out), whose
error is complex Gaussian with variance G_yy (1 - gamma²) / ((n - 1) G_xx), gamma² the
measured coherence and n the segments' effective number (Bendat and Piersol): a bin the
model does not explain (a car-body null, another input, noise) has low coherence and
weighs little, from the data alone. The model's T is that of the fixed-vehicle model
(eq. 30) at each Welch bin, both spectra smoothed by the Hann window's kernel as a Welch
estimate is (the bogies' 17.5 m lag decorrelates a short segment's spectra; the kernel
carries that into the expected T). Per element (one at a time, the rest of the car held)
the window's ln factor is the minimum of sum |T^ - T(x)|² / var over the bins of
0.5 Hz - ``--max-hz`` and its error the inverse square root of that sum's curvature.

Two grounds:

- ``physics``: every route of ``--data`` (the committed physics-tier simulations of the
  mismatched car: the healthy route and each ``route_<element>_<factor>``), the model
  the healthy car's own: per speed and window the factor of each element, its stated
  error and chi² / bins at the minimum (about 1 when the model explains the window);
  and the reference run's sections pooled per speed (``reference``: what its 2.4 km
  would tell a reference of the transmissibility);
- ``synthetic`` (``--synthetic N``): N windows per speed of the statistics tier with the
  phase (the channels driven through the fixed model's complex transfer functions, one
  random irregularity per section, white sensor noise), the model exact: each element's
  z = ln factor / stated error should scatter with mean 0 and standard deviation 1.
  With ``--fault KEY=FACTOR`` the car has the fault and the model not: the element's
  factor, its 95 % intervals' coverage and the share of windows a change test on this
  fit would flag (beyond the fault tolerance by the false-alarm rate's quantile, the
  window's error and ``--reference-se`` in quadrature).

With ``--plot FILE.png``: the first window of each physics route at the slowest speed,
its measured T^ (magnitude and phase, +-1 standard error) against the healthy car's
model and the model with each element of the fault routes changed.

    python scripts/transmissibility_information.py [--data tests/data/physics_mismatched]
        [--segment-m 100] [--max-hz 10] [--synthetic 40] [--out FILE.json]
        [--plot FILE.png] [--fault secondary_stiffness=1.5 --reference-se 0.042]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import scipy.signal

from fault_information import FLAG_Z
from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, MIN_CHANGE
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import EstimatorOptions
from ridepsd.estimation.spectra import KERNEL_BINS, OVERSAMPLE, window_transform
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD
from ridepsd.solvers.fixed import fixed_transfer_functions

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "physics_mismatched"
X, Y = "bogie1_acc", "body_acc"
WINDOW_SECTIONS = 5  # 1 km of 200 m sections
LOW_HZ = 0.5
# ln factors the window's sum is evaluated at; the minimum by a parabola through the
# lowest point and its neighbours (the sum is close to quadratic over one 0.04 step)
GRID = np.linspace(np.log(0.4), np.log(2.5), 47)
# Hann, half overlap: neighbouring segments' periodograms correlate 0.167 (squared
# 0.028); K segments count as K / (1 + 2 * 0.028 (1 - 1 / K))
HANN_OVERLAP_RHO2 = 0.0278


def section_sums(x, y, fs: float, nperseg: int) -> dict:
    """One section's Welch sums (not means) of G_xx, G_yy, G_xy over its segments."""
    step = nperseg // 2
    k = (x.size - nperseg) // step + 1
    if k < 1:
        return {}
    args = {"fs": fs, "window": "hann", "nperseg": nperseg, "noverlap": nperseg - step}
    f, gxx = scipy.signal.welch(x, **args)
    _, gyy = scipy.signal.welch(y, **args)
    _, gxy = scipy.signal.csd(x, y, **args)
    return {"f": f, "gxx": gxx * k, "gyy": gyy * k, "gxy": gxy * k, "segments": k}


def expected_transmissibility(params, speed_mps: float, f: np.ndarray, nperseg: int):
    """The model's expected H1 at the bins ``f`` (complex, (n,)): the Welch expectations
    of G_xy and G_xx, the spectra smoothed by the Hann kernel."""
    df = f[1] - f[0]
    half = KERNEL_BINS * OVERSAMPLE
    fine = np.arange(-half, OVERSAMPLE * (f.size - 1) + half + 1) * df / OVERSAMPLE
    positive = fine > 0
    h = fixed_transfer_functions(params, speed_mps, fine[positive])
    parts = EstimatorOptions().track.temporal_parts_per_hz(fine[positive], speed_mps)
    s = parts["long"] + parts["short"]  # the ratio does not depend on the scale
    sxy = np.zeros(fine.size, complex)
    sxx = np.zeros(fine.size)
    sxy[positive] = np.conj(h[X]) * h[Y] * s
    sxx[positive] = np.abs(h[X]) ** 2 * s
    kernel = np.abs(window_transform(nperseg)) ** 2
    rows = OVERSAMPLE * np.arange(f.size)[:, None] + np.arange(kernel.size)[None, :]
    gxy = sxy[rows] @ kernel
    gxx = sxx[rows] @ kernel
    return gxy / gxx


def window_fit(sums: list, models: np.ndarray, band: np.ndarray, noise_x: float) -> dict:
    """The window's ln factor, stated error and chi² per bin from its sections' sums
    and the model's T at every grid factor (models (n_grid, n_bins)); the bogie's known
    white noise floor ``noise_x`` ((m/s²)²/Hz) taken out of G_xx (H1 would read low by
    it where the bogie is quiet, by a share that changes with the roughness)."""
    k = sum(s["segments"] for s in sums)
    # each section weighted by the inverse of its bogie level: the roughness changes
    # between sections, and a plain sum would let the roughest decide (its residual
    # scales with it), leaving fewer effective segments than the variance counts
    weights = [1.0 / np.mean(s["gxx"][band]) for s in sums]
    gxx = sum(
        w * (s["gxx"][band] - s["segments"] * noise_x) for w, s in zip(weights, sums, strict=True)
    )
    gxx = np.maximum(
        gxx, 0.05 * sum(w * s["gxx"][band] for w, s in zip(weights, sums, strict=True))
    )
    gyy = sum(w * s["gyy"][band] for w, s in zip(weights, sums, strict=True))
    gxy = sum(w * s["gxy"][band] for w, s in zip(weights, sums, strict=True))
    n = k / (1.0 + 2.0 * HANN_OVERLAP_RHO2 * (1.0 - 1.0 / k))
    t_hat = gxy / gxx
    variance = np.maximum(gyy * gxx - np.abs(gxy) ** 2, 1e-12 * gyy * gxx) / ((n - 1.0) * gxx**2)
    chi2 = np.sum(np.abs(t_hat[None, :] - models[:, band]) ** 2 / variance[None, :], axis=1)
    i = int(np.clip(np.argmin(chi2), 1, GRID.size - 2))
    c2, c1, _ = np.polyfit(GRID[i - 1 : i + 2], chi2[i - 1 : i + 2], 2)
    x = float(np.clip(-c1 / (2 * c2), GRID[0], GRID[-1])) if c2 > 0 else float(GRID[i])
    # complex Gaussian: -ln L = chi² + const, so the information is chi²'' = 2 c2
    se = float(1.0 / np.sqrt(2.0 * c2)) if c2 > 0 else float("inf")
    return {
        "factor": float(np.exp(x)),
        "se_log": se,
        "chi2_per_bin": float(chi2.min() / band.sum()),
        "bins": int(band.sum()),
        "measured": (t_hat, np.sqrt(variance)),
    }


class Models:
    """The model's T per (speed, element) over the grid, computed once."""

    def __init__(self, car, max_hz: float):
        self.car, self.max_hz = car, max_hz
        self._store: dict = {}

    def __call__(self, key: str, speed_mps: float, f: np.ndarray, nperseg: int) -> np.ndarray:
        tag = (key, round(speed_mps, 6), f.size, nperseg)
        if tag not in self._store:
            upto = int(np.searchsorted(f, self.max_hz, side="right")) + 1
            rows = np.zeros((GRID.size, f.size), complex)
            for g, x in enumerate(GRID):
                params = apply_factors(self.car, {key: float(np.exp(x))})
                rows[g, :upto] = expected_transmissibility(params, speed_mps, f[:upto], nperseg)
            self._store[tag] = rows
        return self._store[tag]


def windows(sections: list, speeds: np.ndarray, size: int | None):
    """Runs of ``size`` consecutive usable sections at one speed (None: all of them)."""
    for v in sorted(set(speeds)):
        run = [s for s, u in zip(sections, speeds, strict=True) if u == v and s]
        size_here = size or len(run)
        for start in range(len(run) - size_here + 1):
            yield float(v), run[start : start + size_here]


def physics(data: Path, segment_m: float, max_hz: float, figures: dict) -> dict:
    """Each route of ``data``: per speed, each window's fit of every element (and into
    ``figures`` each route's first window at its slowest speed); the reference run's
    sections pooled per speed (what a reference would know)."""
    out = {}
    for path in [data / "reference.npz", *sorted(data.glob("route*.npz"))]:
        if not path.is_file():
            continue
        size = None if path.stem == "reference" else WINDOW_SECTIONS
        meta = json.loads(path.with_suffix(".json").read_text())
        car = apply_factors(monitor_parameters(), meta["vehicle_factors"])
        models = Models(car, max_hz)
        noise_x = float(meta["noise_psd"][X])
        with np.load(path) as archive:
            speed, x, y = (archive[k].astype(float) for k in ("speed_mps", X, Y))
        fs = float(meta["sample_rate_hz"])
        distance = np.cumsum(speed) / fs
        truth = meta["truth"]
        sections = []
        for start, end, v in zip(truth["start_m"], truth["end_m"], truth["speed_mps"], strict=True):
            inside = (distance >= start) & (distance < end)
            steady = np.abs(speed[inside] / v - 1.0).max() <= 0.05
            nperseg = round(segment_m / v * fs)
            sums = section_sums(x[inside], y[inside], fs, nperseg) if steady else {}
            sections.append({**sums, "nperseg": nperseg} if sums else {})
        rows = {}
        for v, window in windows(sections, np.array(truth["speed_mps"]), size):
            f = window[0]["f"]
            band = (f >= LOW_HZ) & (f <= max_hz)
            fits = {
                key: window_fit(window, models(key, v, f, window[0]["nperseg"]), band, noise_x)
                for key in ELEMENTS
            }
            if not rows and size:  # a route's first window at its slowest speed, plotted
                t_hat, error = fits[ELEMENTS[0]]["measured"]
                shown = {"f": f[band], "t": t_hat, "error": error, "speed_mps": v}
                shown["fault"] = next(iter(meta.get("fault", {}).items()), None)
                shown["models"] = {
                    key: models(key, v, f, window[0]["nperseg"])[:, band] for key in ELEMENTS
                }
                figures[path.stem] = shown
            for fit in fits.values():
                fit.pop("measured")
            rows.setdefault(f"{v * 3.6:.0f} km/h", []).append(fits)
        out[path.stem] = rows
    return out


def synthesize_section(car, speed_mps, theta, fs, segment_m, rng, pad: int = 8) -> dict:
    """One 200 m section of the statistics tier with the phase: both channels from one
    complex Gaussian irregularity through the fixed model's complex transfer functions
    (below 40 Hz; the window looks below ``--max-hz``), plus white sensor noise; a piece
    of a circular record ``pad`` times longer (a circular record of the section's own
    length would be a sum of a few lines per Welch bin)."""
    n = round(200.0 / speed_mps * fs)
    total = pad * n
    f = np.fft.rfftfreq(total, 1.0 / fs)
    used = (f > 0) & (f < 40.0)
    h = fixed_transfer_functions(car, speed_mps, f[used])
    parts = EstimatorOptions().track.temporal_parts_per_hz(f[used], speed_mps)
    psd = theta * parts["long"] + parts["short"]
    # one-sided per Hz: E|Z_k|² = psd fs total / 2 for irfft's normalisation
    z = (rng.standard_normal(used.sum()) + 1j * rng.standard_normal(used.sum())) / np.sqrt(2)
    z *= np.sqrt(psd * fs * total / 2.0)
    series = {}
    for name in (X, Y):
        spectrum = np.zeros(f.size, complex)
        spectrum[used] = h[name] * z
        signal = np.fft.irfft(spectrum, total)[:n]
        noise = rng.standard_normal(n) * np.sqrt(DEFAULT_NOISE_PSD[name] * fs / 2.0)
        series[name] = signal + noise
    nperseg = round(segment_m / speed_mps * fs)
    return {**section_sums(series[X], series[Y], fs, nperseg), "nperseg": nperseg}


def synthetic(
    count: int,
    segment_m: float,
    max_hz: float,
    speeds_kmh,
    seed: int,
    fault=None,
    reference_se: float = 0.0,
) -> dict:
    """``count`` windows per speed of the drawing's car, its model exact: each element's
    z mean and sd. With ``fault`` (element, factor) the car has it and the model does
    not: that element's factor per window, the share of windows whose change beyond
    the fault tolerance exceeds ``FLAG_Z`` errors (the window's and ``reference_se`` in
    quadrature) and the share whose 95 % interval holds the factor."""
    model_car = monitor_parameters()
    car = apply_factors(model_car, dict([fault])) if fault else model_car
    rng = np.random.default_rng(seed)
    models = Models(model_car, max_hz)
    fs = 1024.0
    out = {}
    for kmh in speeds_kmh:
        v = kmh / 3.6
        fits = {key: [] for key in ([fault[0]] if fault else ELEMENTS)}
        for _ in range(count):
            thetas = np.exp(rng.uniform(np.log(0.2), np.log(5.0), WINDOW_SECTIONS))
            window = [synthesize_section(car, v, t, fs, segment_m, rng) for t in thetas]
            f = window[0]["f"]
            band = (f >= LOW_HZ) & (f <= max_hz)
            for key, rows in fits.items():
                fit = window_fit(
                    window, models(key, v, f, window[0]["nperseg"]), band, DEFAULT_NOISE_PSD[X]
                )
                fit.pop("measured")
                rows.append(fit)
        here = {}
        for key, rows in fits.items():
            x = np.log([r["factor"] for r in rows])
            se = np.array([r["se_log"] for r in rows])
            truth = np.log(fault[1]) if fault else 0.0
            z = (x - truth) / se
            here[key] = {
                "factor_median": float(np.exp(np.median(x))),
                "z_mean": float(np.mean(z)),
                "z_sd": float(np.std(z, ddof=1)),
                "se_log_median": float(np.median(se)),
                "interval_holds": float(np.mean(np.abs(z) <= 1.96)),
                "chi2_per_bin_median": float(np.median([r["chi2_per_bin"] for r in rows])),
            }
            if fault:
                change = (np.abs(x) - MIN_CHANGE) / np.sqrt(se**2 + reference_se**2)
                here[key]["flagged"] = float(np.mean(change > FLAG_Z))
        out[f"{kmh:g} km/h"] = here
    return out


def plot(figures: dict, path: str) -> None:
    """|T| and phase of each route's first window, measured against the models."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    zero = int(np.argmin(np.abs(GRID)))
    healthy = next(iter(figures.values()))
    top.plot(healthy["f"], np.abs(healthy["models"][ELEMENTS[0]][zero]), "k-", label="model")
    bottom.plot(healthy["f"], np.angle(healthy["models"][ELEMENTS[0]][zero]), "k-")
    for colour, shown in zip(colours, figures.values(), strict=False):
        fault = shown["fault"]
        label = f"{fault[0].replace('_', ' ')} x {fault[1]:g}" if fault else "healthy"
        top.errorbar(
            shown["f"],
            np.abs(shown["t"]),
            shown["error"],
            fmt="o",
            ms=3,
            color=colour,
            label=f"measured, {label}",
        )
        phase_error = np.minimum(shown["error"] / np.abs(shown["t"]), np.pi)
        bottom.errorbar(shown["f"], np.angle(shown["t"]), phase_error, fmt="o", ms=3, color=colour)
        if fault:
            g = int(np.argmin(np.abs(GRID - np.log(fault[1]))))
            model = shown["models"][fault[0]][g]
            top.plot(shown["f"], np.abs(model), "--", color=colour, label=f"model, {label}")
            bottom.plot(shown["f"], np.angle(model), "--", color=colour)
    top.set_yscale("log")
    top.set_ylim(bottom=0.005)
    top.set_ylabel("|T| car body / bogie")
    bottom.set_ylabel("phase, rad")
    bottom.set_xlabel("frequency, Hz")
    top.set_title(
        f"Transmissibility bogie -> car body, 1 km at {healthy['speed_mps'] * 3.6:.0f} km/h"
        " (physics tier, +-1 standard error)"
    )
    top.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=str(DATA))
    parser.add_argument("--segment-m", type=float, default=100.0)
    parser.add_argument("--max-hz", type=float, default=10.0)
    parser.add_argument("--synthetic", type=int, default=0, metavar="N")
    parser.add_argument("--speeds-kmh", default="40,80,110,160,250")
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--fault", metavar="KEY=FACTOR")
    parser.add_argument("--reference-se", type=float, default=0.0)
    parser.add_argument("--out")
    parser.add_argument("--plot", metavar="FILE.png")
    args = parser.parse_args()
    data = Path(args.data)
    if not (data / "route.npz").is_file():
        parser.error(f"--data {args.data}: no physics-tier route there (route.npz / .json)")
    if not 10.0 <= args.segment_m <= 200.0:
        parser.error(f"--segment-m {args.segment_m:g}: need 10-200 m (a section is 200 m)")
    if not LOW_HZ < args.max_hz <= 30.0:
        parser.error(f"--max-hz {args.max_hz:g}: need {LOW_HZ:g}-30 Hz")
    try:
        speeds = [float(s) for s in args.speeds_kmh.split(",")]
    except ValueError:
        parser.error(f"--speeds-kmh {args.speeds_kmh}: need numbers, e.g. 40,110")
    if args.synthetic < 0 or args.synthetic == 1:
        parser.error(f"--synthetic {args.synthetic}: need 0 (none) or at least 2 windows")
    fault = None
    if args.fault:
        key, _, factor = args.fault.partition("=")
        try:
            fault = (key, float(factor))
        except ValueError:
            fault = (key, float("nan"))
        if key not in ELEMENTS or not fault[1] > 0:
            parser.error(f"--fault {args.fault}: need KEY=FACTOR, KEY one of {', '.join(ELEMENTS)}")
        if args.synthetic < 1:
            parser.error("--fault applies to the synthetic windows: give --synthetic N")
    if not args.reference_se >= 0:
        parser.error(f"--reference-se {args.reference_se:g}: need >= 0")
    figures: dict = {}
    result = {
        "segment_m": args.segment_m,
        "max_hz": args.max_hz,
        "physics": physics(data, args.segment_m, args.max_hz, figures),
    }
    if args.plot:
        plot(figures, args.plot)
    if args.synthetic > 0:
        result["synthetic"] = synthetic(
            args.synthetic,
            args.segment_m,
            args.max_hz,
            speeds,
            args.seed,
            fault=fault,
            reference_se=args.reference_se,
        )
    text = json.dumps(result, indent=1)
    if args.out:
        Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
