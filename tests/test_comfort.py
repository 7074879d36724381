"""Comfort weightings and indices against the standards' tables and closed forms."""

import numpy as np
import pytest
from scipy import signal

from ridepsd.indicators import comfort

# ISO 2631-1:1997 Table 3, Wd (the same filter as EN 12299's Wd), values x 1000 rounded to
# three figures: the 1 % tolerance covers that rounding.
ISO_2631_1_WD = {
    0.5: 0.853,
    1.0: 1.011,
    1.25: 1.008,
    2.0: 0.890,
    4.0: 0.512,
    8.0: 0.253,
    16.0: 0.125,
}


def test_wd_magnitude_equals_the_tabulated_iso_2631_values():
    f = np.array(list(ISO_2631_1_WD))
    expected = np.array(list(ISO_2631_1_WD.values()))
    np.testing.assert_allclose(comfort.EN12299_WD.magnitude(f), expected, rtol=0.01)


def test_weightings_at_the_iso_8041_reference_frequency():
    # ISO 8041 reference values at 100 rad/s (15.915 Hz), given to 4 figures.
    f_ref = 100.0 / (2 * np.pi)
    assert comfort.ISO2631_WB.magnitude(f_ref) == pytest.approx(0.8126, rel=1e-3)
    assert comfort.EN12299_WD.magnitude(f_ref) == pytest.approx(0.1261, rel=1e-3)


def _polynomial_weighting(w: comfort.WeightingFilter, f_hz):
    """The standard's filter as one rational function in s, evaluated by scipy."""
    w1, w2, w3, w4, w5, w6 = (
        2 * np.pi * x for x in (w.f1_hz, w.f2_hz, w.f3_hz, w.f4_hz, w.f5_hz, w.f6_hz)
    )
    num = np.polymul([1, 0, 0], [w2**2])
    den = np.polymul([1, w1 / w.q1, w1**2], [1, w2 / w.q2, w2**2])
    num = np.polymul(num, [1 / w3, 1])
    den = np.polymul(den, [1 / w4**2, 1 / (w.q4 * w4), 1])
    num = np.polymul(num, np.array([1 / w5**2, 1 / (w.q5 * w5), 1]) * w5**2 / w6**2)
    den = np.polymul(den, [1 / w6**2, 1 / (w.q6 * w6), 1])
    _, h = signal.freqs(w.gain * num, den, worN=2 * np.pi * np.asarray(f_hz))
    return np.abs(h)


def test_en12299_wb_equals_the_standards_rational_filter_evaluated_by_scipy():
    f = np.array([0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 31.5, 63.0])
    # two evaluations of the same filter: only rounding differs
    np.testing.assert_allclose(
        comfort.EN12299_WB.magnitude(f), _polynomial_weighting(comfort.EN12299_WB, f), rtol=1e-9
    )


def test_en12299_wb_is_not_the_bs6841_iso_wb():
    # EN 12299 has Q4 = 0.63, Q5 = Q6 = 0.8 against 0.55 / 0.90 / 0.95: the flatter
    # transition lifts EN 12299's curve near f4 = 16 Hz by clearly more than 1 %
    ratio = comfort.EN12299_WB.magnitude(16.0) / comfort.ISO2631_WB.magnitude(16.0)
    assert ratio > 1.05


def _narrow_band_psd(f0_hz, amplitude_mps2, width_hz=0.002):
    """A PSD (m²/s⁴/Hz) whose power b²/2 sits in a band of ``width_hz`` around f0."""
    f = np.linspace(f0_hz - width_hz, f0_hz + width_hz, 201)
    height = amplitude_mps2**2 / 2 / width_hz  # a triangle of area b²/2
    psd = height * np.clip(1 - np.abs(f - f0_hz) / width_hz, 0, None)
    return f, psd


@pytest.mark.parametrize("f0_hz", [0.8, 2.0, 5.0, 8.0, 15.0, 25.0])
def test_sperling_index_of_a_narrow_band_psd_is_the_sinusoid_formula(f0_hz):
    b_cm = 40.0
    f, psd = _narrow_band_psd(f0_hz, b_cm / 100.0)
    expected = 0.896 * (b_cm**3 * comfort.sperling_factor(f0_hz) / f0_hz) ** 0.1
    # the band's +-0.002 Hz spread changes F(f)/f by < 0.1 %, Wz by 0.1 of that
    assert comfort.sperling_index(f, psd, band_hz=(0.0, 100.0)) == pytest.approx(expected, rel=1e-4)


def test_sperling_factor_follows_its_three_pieces():
    assert comfort.sperling_factor(2.0) == pytest.approx(0.325 * 4)
    assert comfort.sperling_factor(10.0) == pytest.approx(4.0)
    assert comfort.sperling_factor(25.0) == 1.0
    assert comfort.sperling_factor(2.0, "horizontal") == pytest.approx(0.8 * 4)


def test_weighted_rms_of_a_narrow_band_psd_is_the_weighted_amplitude_over_root_two():
    f, psd = _narrow_band_psd(4.0, 0.3)
    expected = 0.3 / np.sqrt(2) * comfort.EN12299_WB.magnitude(4.0)
    assert comfort.weighted_rms(f, psd, comfort.EN12299_WB) == pytest.approx(expected, rel=1e-4)


def test_percentile_of_five_second_rms_values_matches_a_simulated_record():
    # a Gaussian record with a body-like PSD (1.2 Hz, 20 % damping), 5.8 h at 200 Hz
    rng = np.random.default_rng(11)
    fs, n = 200.0, 2**22
    f = np.fft.rfftfreq(n, 1 / fs)

    def body_psd(freq):
        r = freq / 1.2
        return 0.01 / ((1 - r**2) ** 2 + (0.4 * r) ** 2) * (freq <= 60.0)

    psd = body_psd(f)
    psd[0] = 0.0
    coefficients = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    coefficients *= np.sqrt(psd * f[1] / 4) * comfort.EN12299_WB.response(f)
    weighted = np.fft.irfft(coefficients, n) * n
    per_interval = int(5 * fs)
    count = n // per_interval
    rms = np.sqrt((weighted[: count * per_interval].reshape(count, -1) ** 2).mean(axis=1))
    grid = np.linspace(0.01, 60.0, 40001)
    a_p95, n_mv = comfort.mean_comfort_vertical(grid, body_psd(grid))
    # 4194 intervals: the sample 95th percentile scatters by ~0.7 %; the Gamma law of the
    # mean square adds < 1 %
    assert np.percentile(rms, 95) == pytest.approx(a_p95, rel=0.02)
    assert n_mv == pytest.approx(6 * a_p95)


def test_comfort_scales():
    assert comfort.comfort_grade(0.5) == "very comfortable"
    assert comfort.comfort_grade(4.5) == "uncomfortable"
    assert comfort.sperling_grade(2.6) == "good"
    assert comfort.sperling_grade(3.2) == "not acceptable"


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="increasing"):
        comfort.weighted_rms(np.array([2.0, 1.0]), np.ones(2), comfort.EN12299_WB)
    with pytest.raises(ValueError, match="band"):
        comfort.sperling_index(np.array([50.0, 60.0]), np.ones(2))
    with pytest.raises(ValueError, match="direction"):
        comfort.sperling_factor(1.0, "sideways")
