"""How well a window's auto-spectra could size a fault at best: the Cramer-Rao bound.

For one vehicle element, one speed and one window of sections: the Fisher information of
the element's ln factor from each channel's auto-spectrum at the section's full frequency
resolution (bins 1 / T, T a section's duration; Whittle's likelihood: a periodogram bin is
its spectrum times an exponential variate), over the estimator's band limits of each
channel, with each section's roughness scale ln theta unknown (the route's roughness
changes every section, so the window profiles one theta per section, as the estimator
does). The drawing's car with the fault applied (the information where the fault has put
it), its fixed-vehicle model, the statistics tier's roughness and white sensor noise.

The bound is the smallest standard error of the ln factor that an unbiased estimator of
one channel's auto-spectrum could reach, its bands as fine as the record allows, printed
per channel. ``power`` is the share of windows such an estimator of the best channel
would flag at the default false-alarm rate for a change of the stated factor beyond the
fault tolerance (``diagnosis.MIN_CHANGE``), with the reference's own error
(``--reference-se``) added in quadrature.
The estimator's own window errors are in the fault validation's JSON
(``element_se_log_median``). Channels are not added up: one irregularity drives them
all, so their auto-spectra share their randomness (the estimator's sandwich ratio), and
in the statistics tier they are one input through exact transfer functions plus sensor
noise, which would make their ratios known almost exactly; that bounds nothing a real
car would give (on the physics tier the log ratio car body / bogie scatters 0.12-0.24
rms per band, ``channel_coherence.py``). Several channels know a factor at least as well
as the best of them. The bound is that of an estimator of auto-spectra: the
cross-spectrum's phase and coherence tell more (``transmissibility_information.py``).

    python scripts/fault_information.py [--fault secondary_stiffness=1.5]
        [--channels body_acc,bogie1_acc,wheel1_acc] [--window-m 1000] [--section-m 200]
        [--theta 0.28] [--reference-se 0.10] [--speeds-kmh 40,70,110,160,220,300]
        [--min-hz 6]  # every channel's bins from 6 Hz only: where the information lies
        [--monte-carlo 200]  # check: the scatter of a full-resolution fit of that many
                             # synthetic windows (first speed, first channel): on
                             # periodograms drawn by Whittle's law (the bound's own
                             # check), on tapered records, and the estimator's
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.signal
import scipy.stats

from ridepsd import monitor_parameters
from ridepsd.estimation.diagnosis import ELEMENTS, MIN_CHANGE, VehicleReference
from ridepsd.estimation.models import fixed_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import DEFAULT_BAND_LIMITS_HZ, ELEMENT_SHARE, EstimatorOptions
from ridepsd.estimation.route import estimate_sections
from ridepsd.estimation.spectra import OVERSAMPLE, SectionOptions, section_spectra, window_transform
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
from ridepsd.solvers.fixed import fixed_transfer_functions

STEP = 0.01  # ln factor step of the transfer's central difference
FLAG_Z = float(
    scipy.stats.norm.isf(ELEMENT_SHARE * EstimatorOptions().fault_false_alarm / len(ELEMENTS))
)


def gains(params, frequencies_hz, speed_mps, channels) -> np.ndarray:
    """(nf, channels): each channel's |H|² per unit irregularity (the fixed-vehicle model)."""
    h = fixed_transfer_functions(params, speed_mps, frequencies_hz)
    return np.stack([np.abs(h[c]) ** 2 for c in channels], axis=1)


def window_se(params, key, speed_mps, channels, *, window_m, section_m, theta, min_hz=0.0) -> float:
    """The bound on the standard error of the ln factor of ``key`` at ``params``, from
    the bins within each channel's band limits and above ``min_hz``."""
    limits = np.array([DEFAULT_BAND_LIMITS_HZ[c] for c in channels])
    limits[:, 0] = np.maximum(limits[:, 0], min_hz)
    duration = section_m / speed_mps
    f = np.arange(np.ceil(limits[:, 0].min() * duration), limits[:, 1].max() * duration)
    f = f / duration  # a section's bins, Hz
    parts = EstimatorOptions().track.temporal_parts_per_hz(f, speed_mps)
    input_psd = theta * parts["long"] + parts["short"]
    h = gains(params, f, speed_mps, channels)
    up = gains(apply_factors(params, {key: np.exp(STEP)}), f, speed_mps, channels)
    down = gains(apply_factors(params, {key: np.exp(-STEP)}), f, speed_mps, channels)
    noise = np.array([DEFAULT_NOISE_PSD[c] for c in channels])
    inside = (f[:, None] >= limits[None, :, 0]) & (f[:, None] <= limits[None, :, 1])
    # each auto-spectrum S = s |h|^2 + n; d ln S per bin in ln theta and ln factor
    spectrum = input_psd[:, None] * h + noise
    d_theta = (theta * parts["long"])[:, None] * h / spectrum
    d_factor = input_psd[:, None] * (up - down) / (2 * STEP) / spectrum
    i_tt, i_tf, i_ff = (
        np.sum(inside * a * b)
        for a, b in ((d_theta, d_theta), (d_theta, d_factor), (d_factor, d_factor))
    )
    if not i_tt > 0:
        return float("inf")  # no bins: the window knows nothing
    per_section = i_ff - i_tf**2 / i_tt  # theta profiled
    return float(1.0 / np.sqrt(per_section * window_m / section_m))


def monte_carlo(params, key, speed_mps, channel, *, windows, window_m, section_m, theta):
    """The ln factor's error of a maximum-likelihood fit at the sections' full
    resolution over ``windows`` synthetic windows (statistics tier, the fixed-vehicle
    model of ``params``). Each section's periodogram is Hann-tapered (untapered, the
    leakage fills the wheelbase's notches: 1.3-2 times the spectrum at 3-100 Hz on the
    bogie at 110 km/h) and fitted, with its own theta, by the spectrum smoothed by the
    taper's kernel, its bins taken as independent; the factor on a grid of ln steps 0.04
    around the truth. A fit that reaches the bound scatters as the bound says. Beside it,
    the estimator's own windows on the same record (its model and reference exact): their
    scatter and their median stated error. Returns a dict of those figures."""
    per_window = round(window_m / section_m)
    noise = {channel: DEFAULT_NOISE_PSD[channel]}
    record, truth = synthesize_route(
        [RouteSection(speed_mps, theta)] * (windows * per_window),
        fixed_gains(params),
        channels=(channel,),
        noise_psd=noise,
        section_length_m=section_m,
        seed=11,
    )
    fs, x = record.sample_rate_hz, record.channels[channel]
    edges = np.round(np.append(truth.start_m, truth.end_m[-1]) / speed_mps * fs).astype(int)
    n = int(np.min(np.diff(edges)))  # every section cut to the shortest's samples
    n -= n % 2
    taper = scipy.signal.get_window("hann", n)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    low, high = DEFAULT_BAND_LIMITS_HZ[channel]
    keep = (f >= low) & (f <= high)
    f = f[keep]
    periodograms = np.stack(
        [
            2.0 * np.abs(np.fft.rfft(taper * x[a : a + n])[keep]) ** 2 / (fs * np.sum(taper**2))
            for a in edges[:-1]
        ]
    )  # (sections, bins), one-sided per Hz
    kernel = np.abs(window_transform(n)) ** 2  # on offsets of fs / (OVERSAMPLE n)
    offsets = np.arange(kernel.size) - kernel.size // 2
    strong = kernel > 1e-5 * kernel.max()
    kernel, offsets = kernel[strong] / kernel[strong].sum(), offsets[strong]
    fine = (f[:, None] + offsets[None, :] * fs / (OVERSAMPLE * n)).ravel()
    parts = EstimatorOptions().track.temporal_parts_per_hz(fine, speed_mps)
    grid = np.arange(-0.4, 0.4001, 0.04)
    a, c = [], []
    for dx in grid:
        h = gains(apply_factors(params, {key: float(np.exp(dx))}), fine, speed_mps, (channel,))
        a.append((parts["long"] * h[:, 0]).reshape(f.size, -1) @ kernel)
        c.append((parts["short"] * h[:, 0]).reshape(f.size, -1) @ kernel + noise[channel])
    error = fit_factor(periodograms, np.array(a), np.array(c), grid, per_window)
    # the bound's own check: the same fit on periodograms drawn by Whittle's law itself
    # (each bin its spectrum times an exponential variate, no leakage), bins untapered
    parts = EstimatorOptions().track.temporal_parts_per_hz(f, speed_mps)
    a, c = [], []
    for dx in grid:
        h = gains(apply_factors(params, {key: float(np.exp(dx))}), f, speed_mps, (channel,))
        a.append(parts["long"] * h[:, 0])
        c.append(parts["short"] * h[:, 0] + noise[channel])
    zero = int(np.argmin(np.abs(grid)))
    drawn = (theta * a[zero] + c[zero]) * np.random.default_rng(12).exponential(
        size=periodograms.shape
    )
    exact = fit_factor(drawn, np.array(a), np.array(c), grid, per_window)
    # the estimator on the same record, its model exact and the reference too: each
    # window's ln factor (one window in every per_window sections: no overlap) and error
    reference = VehicleReference(se_log=dict.fromkeys(ELEMENTS, 0.0))
    options = EstimatorOptions(noise_psd=noise, fault_window=per_window, reference=reference)
    sections = SectionOptions(section_length_m=section_m)
    run = estimate_sections(
        section_spectra(record, sections), fixed_gains(params), params, options=options
    )
    ends = [e for e in run.sections[per_window - 1 :: per_window] if e.diagnosis is not None]
    window_x = [np.log(e.diagnosis.factors[key]) for e in ends]
    window_se = [e.diagnosis.se_log[key] for e in ends]
    return {
        "exact_draws_sd": float(np.std(exact)),
        "fit_mean": float(np.mean(error)),
        "fit_sd": float(np.std(error)),
        "estimator_mean": float(np.mean(window_x)),
        "estimator_sd": float(np.std(window_x)),
        "estimator_se_median": float(np.median(window_se)),
    }


def fit_factor(periodograms, a, c, grid, per_window) -> np.ndarray:
    """Each window's maximum-likelihood ln factor (against the grid's zero) from the
    sections' periodograms (sections, bins), the spectrum at grid point j being
    theta a[j] + c[j] (each (bins,)), theta fitted per section; the parabola's vertex
    through the window's three lowest grid points."""
    nll = np.zeros((periodograms.shape[0], grid.size))
    for j in range(grid.size):
        phi = np.log(np.maximum(np.mean(periodograms - c[j], axis=1) / np.mean(a[j]), 1e-6))
        for _ in range(30):  # ln theta per section, Fisher scoring
            mu = np.exp(phi)[:, None] * a[j] + c[j]
            d = np.exp(phi)[:, None] * a[j] / mu
            step = np.sum((periodograms / mu - 1.0) * d, axis=1) / np.sum(d**2, axis=1)
            phi += np.clip(step, -2.0, 2.0)
        mu = np.exp(phi)[:, None] * a[j] + c[j]
        nll[:, j] = np.sum(np.log(mu) + periodograms / mu, axis=1)
    total = nll.reshape(-1, per_window, grid.size).sum(axis=1)
    k = np.clip(np.argmin(total, axis=1), 1, grid.size - 2)
    rows = np.arange(total.shape[0])
    y0, y1, y2 = total[rows, k - 1], total[rows, k], total[rows, k + 1]
    step = grid[1] - grid[0]
    return grid[k] + 0.5 * step * (y0 - y2) / (y0 - 2 * y1 + y2)


def power(change: float, se: float, reference_se: float) -> float:
    """Share of windows flagged for a change of ln factor ``change``."""
    excess = abs(change) - MIN_CHANGE
    return float(scipy.stats.norm.cdf(excess / np.hypot(se, reference_se) - FLAG_Z))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fault", default="secondary_stiffness=1.5")
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--window-m", type=float, default=1000.0)
    parser.add_argument("--section-m", type=float, default=200.0)
    parser.add_argument("--theta", type=float, default=0.28)
    parser.add_argument("--reference-se", type=float, default=0.0)
    parser.add_argument("--speeds-kmh", default="40,70,110,160,220,300")
    parser.add_argument("--min-hz", type=float, default=0.0)
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="WINDOWS")
    args = parser.parse_args()
    key, _, factor = args.fault.partition("=")
    if key not in ELEMENTS:
        parser.error(f"--fault {args.fault!r}: the element must be one of {', '.join(ELEMENTS)}")
    try:
        factor = float(factor)
    except ValueError:
        parser.error(f"--fault {args.fault!r}: need element=factor, e.g. secondary_stiffness=1.5")
    try:
        speeds = [float(x) for x in args.speeds_kmh.split(",")]
    except ValueError:
        parser.error(f"--speeds-kmh {args.speeds_kmh!r}: need numbers, e.g. 40,110,190")
    if (
        not all(v > 0 for v in speeds)
        or not args.theta > 0
        or not args.window_m >= args.section_m > 0
    ):
        parser.error("need speeds and --theta > 0, and --window-m >= --section-m > 0")
    if not args.min_hz >= 0:
        parser.error(f"--min-hz {args.min_hz!r}: need >= 0")
    channels = tuple(args.channels.split(","))
    unknown = [c for c in channels if c not in DEFAULT_BAND_LIMITS_HZ]
    if unknown:
        parser.error(f"--channels: no band limits for {', '.join(unknown)}")
    # the information where the fault has put the car: what a window of it holds
    faulty = apply_factors(monitor_parameters(), {key: factor})
    print(
        f"{key} x {factor:g}, {'+'.join(channels)}, {args.window_m:g} m windows of "
        f"{args.section_m:g} m sections{f', bins from {args.min_hz:g} Hz' if args.min_hz else ''}, "
        f"theta {args.theta:g} x fra4, reference error {args.reference_se:g}"
    )
    print(" km/h  " + "".join(f"{c:>12s}" for c in channels) + "  power")
    for v in speeds:
        se = [
            window_se(
                faulty,
                key,
                v / 3.6,
                (c,),
                window_m=args.window_m,
                section_m=args.section_m,
                theta=args.theta,
                min_hz=args.min_hz,
            )
            for c in channels
        ]
        best = power(np.log(factor), min(se), args.reference_se)
        print(f"{v:5.0f}  " + "".join(f"{x:12.3f}" for x in se) + f"  {best:5.2f}")
    if args.monte_carlo:
        v, channel = speeds[0], channels[0]
        check = monte_carlo(
            faulty,
            key,
            v / 3.6,
            channel,
            windows=args.monte_carlo,
            window_m=args.window_m,
            section_m=args.section_m,
            theta=args.theta,
        )
        print(
            f"check at {v:g} km/h, {channel}, {args.monte_carlo} synthetic windows: "
            f"periodograms drawn by Whittle's law fit with a scatter of "
            f"{check['exact_draws_sd']:.3f} (the bound's own check); "
            f"a Hann-tapered fit of the records at full resolution errs by "
            f"{check['fit_mean']:+.3f} on "
            f"average, scatter {check['fit_sd']:.3f}; the estimator's windows "
            f"{check['estimator_mean']:+.3f}, scatter {check['estimator_sd']:.3f}, "
            f"stated error {check['estimator_se_median']:.3f} (median)"
        )


if __name__ == "__main__":
    main()
