"""Random profiles: exact variance, the target PSD, reproducibility."""

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from ridepsd.model.profiles import profile_sample
from ridepsd.model.spectra import spectrum_by_name

SPEED = 100 / 3.6
BAND = (2 * np.pi * 0.5 / SPEED, 2 * np.pi * 2000 / SPEED)  # wavelengths v/0.5 .. v/2000
FRA6 = spectrum_by_name("fra6")
DX = SPEED / (20 * 2000 * 2)  # finer than the shortest wavelength / 40
N_POINTS = 1 << 19  # L = 364 m, 6.5 times the longest wavelength


def _sample(seed):
    return profile_sample(FRA6, DX, N_POINTS, BAND, np.random.default_rng(seed))


def test_the_band_holds_exactly_the_wavelengths_the_outputs_need():
    sample = _sample(0)
    inside = np.abs(sample.coefficients) > 0
    omega = sample.wavenumbers_rad_per_m[inside]
    assert omega.min() >= BAND[0] and omega.max() <= BAND[1]
    d_omega = sample.wavenumbers_rad_per_m[1]
    assert omega.min() < BAND[0] + d_omega and omega.max() > BAND[1] - d_omega


def test_sample_mean_square_over_a_period_is_its_exact_variance():
    sample = _sample(1)
    # Parseval: the mean square over one period is sum a_k^2 / 2
    assert np.mean(sample.evaluate() ** 2) == pytest.approx(sample.variance_m2(), rel=1e-10)


def test_sample_variance_converges_to_the_integral_of_the_psd_over_the_band():
    switch = 2 * np.pi  # the spectrum jumps at 1 m wavelength: integrate both sides
    exact = sum(
        scipy.integrate.quad(FRA6.spatial_psd, a, b, limit=400)[0]
        for a, b in ((BAND[0], switch), (switch, BAND[1]))
    )
    dx = np.pi / BAND[1] / 2  # Nyquist at twice the band top
    errors = []
    for n_points in (1 << 16, 1 << 18, 1 << 20):
        sample = profile_sample(FRA6, dx, n_points, BAND, np.random.default_rng(0))
        errors.append(abs(sample.variance_m2() / exact - 1))
    # a Riemann sum on dOmega = 2 pi / L of a PSD that falls steeply from the band
    # bottom: the error shrinks about as dOmega
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01


def test_welch_psd_of_samples_matches_the_target():
    f_spatial, psd_cycles = None, []
    for seed in range(6):
        r = _sample(seed).evaluate()
        f_spatial, p = scipy.signal.welch(r, fs=1 / DX, nperseg=1 << 17)
        psd_cycles.append(p)
    omega = 2 * np.pi * f_spatial[1:]
    measured = np.mean(psd_cycles, axis=0)[1:] / (2 * np.pi)  # per cycle/m -> per rad/m
    target = FRA6.spatial_psd(omega)
    # band averages away from the band edges and the 1 m switch; 6 samples x 7 Welch
    # segments of 45 m. Tolerance: statistical scatter of a few %; in the long-wave band
    # the Hann window leaks power from the steeper Omega^-4 part below (about +9 %)
    for lo, hi, tolerance in ((0.5, 3.0, 0.15), (8.0, 80.0, 0.05), (80.0, 400.0, 0.05)):
        sel = (omega > lo) & (omega < hi)
        ratio = np.trapezoid(measured[sel], omega[sel]) / np.trapezoid(target[sel], omega[sel])
        assert ratio == pytest.approx(1.0, abs=tolerance), (lo, hi)


def test_the_same_seed_gives_the_same_profile_and_offsets_are_exact_shifts():
    a, b = _sample(7), _sample(7)
    np.testing.assert_array_equal(a.evaluate(), b.evaluate())
    shifted = a.evaluate(offset_m=5 * DX)
    np.testing.assert_allclose(shifted[:-5], a.evaluate()[5:], atol=1e-14)


def test_bad_bands_and_sizes_are_refused():
    with pytest.raises(ValueError, match="band"):
        profile_sample(FRA6, DX, N_POINTS, (1.0, 10 / DX), np.random.default_rng(0))
    with pytest.raises(ValueError, match="even"):
        profile_sample(FRA6, DX, 1001, BAND, np.random.default_rng(0))
