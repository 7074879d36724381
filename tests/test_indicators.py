"""Indicators of a prediction: the fast quadrature path against the generic functions."""

import json

import numpy as np
import pytest

from ridepsd.grids import frequency_grid
from ridepsd.indicators import comfort, safety
from ridepsd.indicators.ride import IndicatorSettings, ride_indicators
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.fixed import predict_fixed


@pytest.fixture(scope="module")
def result(params):
    spectrum = spectrum_by_name("fra5")
    speed = 160 / 3.6
    grid = frequency_grid(
        0.5, 2000.0, 800, speed_mps=speed, sleeper_spacing_m=params.track.sleeper_spacing_m
    )
    return predict_fixed(params, speed, spectrum, grid)


def test_comfort_indicators_equal_the_comfort_functions(params, result):
    got = ride_indicators(result, params.static_wheel_load_n)
    f, psd = result.frequencies_hz, result.psd("body_acc")
    # the same trapezoid rule on the same grid, summed in another order: rounding only
    assert got.wb_rms_mps2 == pytest.approx(
        comfort.weighted_rms(f, psd, comfort.EN12299_WB), rel=1e-12
    )
    assert got.sperling_wz == pytest.approx(comfort.sperling_index(f, psd), rel=1e-12)
    assert got.n_mv_vertical == pytest.approx(comfort.mean_comfort_vertical(f, psd)[1], rel=1e-12)


def test_safety_indicators_equal_the_wheel_load_statistics(params, result):
    settings = IndicatorSettings(window_s=30.0, unloading_limit=0.5, safety_band_hz=(0.5, 40.0))
    got = ride_indicators(result, params.static_wheel_load_n, settings)
    for name in ("wheel1_force", "wheel2_force", "wheel3_force", "wheel4_force"):
        direct = safety.wheel_load_statistics(
            result.frequencies_hz,
            result.psd(name),
            params.static_wheel_load_n,
            30.0,
            0.5,
            (0.5, 40.0),
        )
        # the four wheels share one peak-integration grid (set by the largest nu0 T), one
        # wheel alone gets its own: the peak quadratures differ by ~1e-8
        for key, value in direct.to_dict().items():
            assert got.wheels[name].to_dict()[key] == pytest.approx(value, rel=1e-6), key


def test_the_unloading_band_keeps_the_p2_force_out(params, result):
    # over the whole band the ~50-70 Hz P2 force dominates the rms; 0.5-20 Hz holds the
    # vehicle modes only, a small part of it
    low = ride_indicators(result, params.static_wheel_load_n).wheels["wheel1_force"]
    full = ride_indicators(
        result, params.static_wheel_load_n, IndicatorSettings(safety_band_hz=(0.0, np.inf))
    ).wheels["wheel1_force"]
    assert full.std_n == pytest.approx(result.std("wheel1_force"), rel=1e-9)
    assert low.std_n < 0.2 * full.std_n
    assert low.zero_upcrossing_hz < 20.0 < full.zero_upcrossing_hz


def test_indicators_are_in_the_json_of_a_result(params, result):
    import dataclasses

    with_indicators = dataclasses.replace(
        result, indicators=ride_indicators(result, params.static_wheel_load_n)
    )
    data = json.loads(json.dumps(with_indicators.to_dict()))
    assert data["indicators"]["sperling_wz"] == with_indicators.indicators.sperling_wz
    assert set(data["indicators"]["wheels"]) == {f"wheel{i}_force" for i in range(1, 5)}


def test_bad_indicator_settings_are_refused():
    with pytest.raises(ValueError, match="window_s"):
        IndicatorSettings(window_s=0.0)
    with pytest.raises(ValueError, match="unloading_limit"):
        IndicatorSettings(unloading_limit=-1.0)
