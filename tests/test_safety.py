"""Running-safety statistics: exact band-limited cases and a simulated Gaussian record."""

import math

import numpy as np
import pytest

from ridepsd.indicators import safety


def test_spectral_moments_of_band_limited_white_noise_are_exact():
    f = np.linspace(2.0, 20.0, 20001)
    g = np.full_like(f, 3.0)
    m = safety.spectral_moments(f, g)
    # trapezoid error on a 0.9 mHz grid: < 1e-8 relative
    assert m[0] == pytest.approx(3.0 * 18.0, rel=1e-9)
    assert m[2] == pytest.approx(3.0 * (20.0**3 - 2.0**3) / 3, rel=1e-8)
    assert m[4] == pytest.approx(3.0 * (20.0**5 - 2.0**5) / 5, rel=1e-8)


def test_expected_maximum_tends_to_davenports_closed_form():
    # the closed form is the large-nu0 T limit of the same distribution
    mean, _ = safety.expected_maximum(2.0, 1.0e6, 100.0)
    assert mean / 2.0 == pytest.approx(safety.davenport_asymptotic(1.0e8)[0], rel=1e-3)


def test_expected_maximum_needs_enough_crossings():
    with pytest.raises(ValueError, match="up-crossings"):
        safety.expected_maximum(1.0, 0.1, 10.0)


def _sdof_psd(f_hz, damping=0.5):
    r = f_hz / 8.0
    return 1.0 / ((1 - r**2) ** 2 + (2 * damping * r) ** 2) * (f_hz <= 60.0)


@pytest.fixture(scope="module")
def simulated_record():
    """A 5.8 h Gaussian record at 200 Hz with a broad-band PSD (8 Hz, 50 % damping)."""
    rng = np.random.default_rng(5)
    fs, n = 200.0, 2**22
    f = np.fft.rfftfreq(n, 1 / fs)
    g = _sdof_psd(f)
    g[0] = 0.0
    coefficients = (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) * np.sqrt(
        g * f[1] / 4
    )
    return fs, np.fft.irfft(coefficients, n) * n


def _moments():
    grid = np.linspace(0.0, 60.0, 40001)
    return safety.spectral_moments(grid, _sdof_psd(grid))


@pytest.mark.parametrize("level_sigma", [0.0, 1.0, 2.0])
def test_rice_upcrossing_rate_matches_the_record(simulated_record, level_sigma):
    fs, x = simulated_record
    m = _moments()
    level = level_sigma * math.sqrt(m[0])
    counted = np.count_nonzero((x[:-1] < level) & (x[1:] >= level)) / (x.size / fs)
    expected = safety.upcrossing_rate(m[0], m[2], level)
    # ~1.6e5 (at 0) to 2.2e4 (at 2 sigma) crossings: scatter below 1 %; sampling at 200 Hz
    # misses ~1 % of them (double crossings between samples; 0.1 % at 800 Hz)
    assert counted == pytest.approx(expected, rel=0.02)


def test_expected_maximum_matches_the_record_within_its_sampling_error(simulated_record):
    fs, x = simulated_record
    m = _moments()
    sigma, nu0 = math.sqrt(m[0]), math.sqrt(m[2] / m[0])
    window = int(20.0 * fs)  # nu0 T ~ 150
    count = x.size // window
    maxima = x[: count * window].reshape(count, window).max(axis=1)
    mean, spread = safety.expected_maximum(sigma, nu0, 20.0)
    standard_error = maxima.std() / math.sqrt(count)
    # 1048 windows; sampling at 25 points per 8 Hz cycle lowers peaks by < 0.1 %
    assert abs(maxima.mean() - mean) < 3 * standard_error
    assert maxima.std() == pytest.approx(spread, rel=0.1)


def test_wheel_load_statistics_scale_with_the_static_load():
    # 20 Hz is a grid point, so the band's integral is the plain trapezoid rule below it
    f = np.concatenate([np.linspace(0.5, 20.0, 2001), np.linspace(20.0, 40.0, 2001)[1:]])
    psd = 1.0e5 * _sdof_psd(f)
    stats = safety.wheel_load_statistics(f, psd, 50_000.0, 60.0, limit_ratio=0.6, band_hz=(0.5, 20))
    heavier = safety.wheel_load_statistics(
        f, psd, 100_000.0, 60.0, limit_ratio=0.6, band_hz=(0.5, 20)
    )
    # the same force on twice the load: the force statistics are the force's, the ratios
    # halve, and the limit (a ratio) is twice as many newtons away: exceeded as a limit of
    # 1.2 on the first load
    assert heavier.std_n == stats.std_n and heavier.expected_peak_n == stats.expected_peak_n
    assert heavier.ratio_rms == pytest.approx(stats.ratio_rms / 2)
    assert heavier.ratio_expected_peak == pytest.approx(stats.ratio_expected_peak / 2)
    doubled_limit = safety.wheel_load_statistics(
        f, psd, 50_000.0, 60.0, limit_ratio=1.2, band_hz=(0.5, 20)
    )
    assert heavier.limit_time_fraction == pytest.approx(doubled_limit.limit_time_fraction)
    assert stats.ratio_rms == pytest.approx(stats.std_n / 50_000.0)
    assert stats.ratio_expected_peak == pytest.approx(stats.expected_peak_n / 50_000.0)
    inside = f <= 20
    assert stats.std_n == pytest.approx(math.sqrt(np.trapezoid(psd[inside], f[inside])))
    # P(exceed at least once) = 1 - exp(-nu_limit T), a Gaussian tail for the time fraction
    assert stats.limit_exceedance_probability == pytest.approx(
        1 - math.exp(-stats.limit_upcrossing_hz * 60.0)
    )
    assert stats.limit_time_fraction == pytest.approx(
        0.5 * math.erfc(0.6 * 50_000.0 / stats.std_n / math.sqrt(2))
    )
