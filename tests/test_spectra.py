"""Irregularity spectra: the paper's formulas, the 1 m switch and the unit conventions."""

import numpy as np
import pytest

from ridepsd.model.spectra import (
    american_psd,
    chinese_short_wave_psd,
    german_psd,
    spatial_to_temporal_per_hz,
    spectrum_by_name,
    spectrum_names,
)

SPEED = 100 / 3.6


def test_american_formula_at_one_rad_per_m_class_6():
    # eq. 60a by hand: k A_v Oc^2 / (W^2 (W^2 + Oc^2)) cm^2/(rad/m), W = 1 rad/m
    expected_cm2 = 0.25 * 0.0339 * 0.8245**2 / (1.0 * (1.0 + 0.8245**2))
    assert american_psd(np.array([1.0]), 6)[0] == pytest.approx(expected_cm2 * 1e-4, rel=1e-12)


@pytest.mark.parametrize(
    ("track_class", "a_v"),
    [(1, 1.2107), (2, 1.0181), (3, 0.6816), (4, 0.5376), (5, 0.2095), (6, 0.0339)],
)
def test_american_classes_scale_with_their_roughness(track_class, a_v):
    ratio = american_psd(np.array([0.3]), track_class) / american_psd(np.array([0.3]), 6)
    assert ratio[0] == pytest.approx(a_v / 0.0339, rel=1e-12)


def test_chinese_short_wave_formula_at_two_cycles_per_m():
    # eq. 60b: 0.036 f^-3.15 mm^2/(cycle/m) at f = 2 cycle/m, i.e. W = 4 pi rad/m
    expected = 0.036 * 2.0**-3.15 * 1e-6 / (2 * np.pi)
    assert chinese_short_wave_psd(np.array([4 * np.pi]))[0] == pytest.approx(expected, rel=1e-12)


def test_combined_spectrum_switches_at_one_metre_wavelength_with_a_jump_of_15_8():
    spectrum = spectrum_by_name("fra6")
    switch = 2 * np.pi  # rad/m for a 1 m wavelength
    below, above = spectrum.spatial_psd(np.array([switch, np.nextafter(switch, np.inf)]))
    assert below == pytest.approx(american_psd(np.array([switch]), 6)[0], rel=1e-12)
    assert above == pytest.approx(chinese_short_wave_psd(np.array([switch]))[0], rel=1e-9)
    assert above / below == pytest.approx(15.8, rel=0.01)  # docs/design.md: the jump is real
    assert spectrum.switch_frequencies_hz(SPEED) == pytest.approx((SPEED / 1.0,))


def test_german_formula_low_and_high():
    w = np.array([0.5])
    for name, a_v in (("low", 4.032e-7), ("high", 1.080e-6)):
        expected = a_v * 0.8246**2 / ((0.5**2 + 0.0206**2) * (0.5**2 + 0.8246**2))
        assert german_psd(w, name)[0] == pytest.approx(expected, rel=1e-12)


def test_german_variance_over_hz_equals_its_closed_form_integral():
    # int_0^inf A Oc^2 / ((W^2+Or^2)(W^2+Oc^2)) dW = A pi Oc / (2 Or (Or + Oc))
    a_v, oc, o_r = 4.032e-7, 0.8246, 0.0206
    exact = a_v * np.pi * oc / (2 * o_r * (o_r + oc))
    spectrum = spectrum_by_name("german_low")
    f = np.geomspace(1e-7, 1e5, 400_001)  # Hz; covers W from 2e-8 to 2e4 rad/m at 27.8 m/s
    variance = np.trapezoid(spectrum.temporal_psd_per_hz(f, SPEED), f)
    # the truncated tails hold ~1e-8 of the variance; trapezoid on 4e5 log points ~1e-9
    assert variance == pytest.approx(exact, rel=1e-6)


def test_variance_is_the_same_in_space_and_time_per_rad_and_per_hz():
    spectrum = spectrum_by_name("fra6")
    w_space = np.geomspace(0.05, 400.0, 200_001)  # rad/m
    spatial = np.trapezoid(spectrum.spatial_psd(w_space), w_space)
    f = w_space * SPEED / (2 * np.pi)  # the same band in Hz
    per_hz = np.trapezoid(spectrum.temporal_psd_per_hz(f, SPEED), f)
    w_time = 2 * np.pi * f
    per_rad_s = np.trapezoid(spectrum.spatial_psd(w_time / SPEED) / SPEED, w_time)
    # the same integrand sampled on the same points: equal to rounding
    assert per_hz == pytest.approx(spatial, rel=1e-12)
    assert per_rad_s == pytest.approx(spatial, rel=1e-12)


def test_temporal_psd_at_a_point_follows_s_over_v():
    spectrum = spectrum_by_name("fra4")
    f = np.array([10.0])
    wavenumber = 2 * np.pi * 10.0 / SPEED
    expected = 2 * np.pi * spectrum.spatial_psd(np.array([wavenumber]))[0] / SPEED
    assert spectrum.temporal_psd_per_hz(f, SPEED)[0] == pytest.approx(expected, rel=1e-14)


def test_every_listed_name_builds_and_unknown_names_are_refused():
    for name in spectrum_names():
        assert spectrum_by_name(name).name == name
    with pytest.raises(ValueError, match="fra7"):
        spectrum_by_name("fra7")


def test_bad_speed_and_wavenumber_are_refused():
    with pytest.raises(ValueError, match="speed_mps"):
        spatial_to_temporal_per_hz(spectrum_by_name("fra6").spatial_psd, np.array([1.0]), 0.0)
    with pytest.raises(ValueError, match="positive"):
        spectrum_by_name("fra6").spatial_psd(np.array([0.0]))


def test_fractional_octave_bands_halve_the_one_third_octave_bands():
    # IEC 61260 base-10 bands: 10 per decade are the one-third-octave bands (centres
    # 10^(k/10): 1.2589, 1.5849, 1.9953 ... Hz; the 1 Hz band reaches below 1 Hz, so it is
    # not inside [1, 100]); at 20 per decade every other centre is one of them, the bands
    # tile the range edge to edge and each spans 10^(1/20)
    from ridepsd.estimation.spectra import fractional_octave_bands

    thirds = fractional_octave_bands(1.0, 100.0)
    sixths = fractional_octave_bands(1.0, 100.0, 20)
    np.testing.assert_allclose(thirds[:3, 1], [1.2589254, 1.5848932, 1.9952623], rtol=1e-7)
    np.testing.assert_allclose(sixths[1::2, 1], thirds[:, 1], rtol=1e-12)
    np.testing.assert_allclose(sixths[1:, 0], sixths[:-1, 2], rtol=1e-12)
    np.testing.assert_allclose(sixths[:, 2] / sixths[:, 0], 10 ** (1 / 20), rtol=1e-12)


def test_bin_resolved_bands_give_each_low_bin_its_own_band_and_lose_none():
    # below 4.3 bins from zero a one-third-octave band is narrower than a bin; there each
    # bin gets its own band, the octave bands take over edge to edge, and every bin from
    # the lower limit up lies in exactly one band
    from ridepsd.estimation.spectra import bin_resolved_bands, fractional_octave_bands

    df = 1.3
    bands = bin_resolved_bands(2.0 * df, 60.0, df)
    np.testing.assert_allclose(bands[1:, 0], bands[:-1, 2], rtol=1e-12)
    bins = np.arange(2, int(bands[-1, 2] / df)) * df
    members = (bins[:, None] >= bands[None, :, 0]) & (bins[:, None] < bands[None, :, 2])
    assert np.all(members.sum(axis=1) == 1)
    np.testing.assert_allclose(bands[:3, 1], [2 * df, 3 * df, 4 * df], rtol=1e-12)
    octave = bands[np.abs(bands[:, 1] / df - np.round(bands[:, 1] / df)) > 1e-9]
    assert octave.shape[0] >= 10 and np.all(octave[:, 2] - octave[:, 0] >= df)
    # from an octave band's lower edge, with bins finer than every band: the octave bands
    fine = bin_resolved_bands(2.238, 60.0, 0.01)  # the 2.51 Hz band starts at 2.2387
    np.testing.assert_array_equal(fine, fractional_octave_bands(2.238, 60.0))
