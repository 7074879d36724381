"""Monte-Carlo in the time domain against PEM (reduced band, fixed seed)."""

import numpy as np
import pytest

from ridepsd.grids import frequency_grid
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.moving import predict_moving
from ridepsd.studies.montecarlo_report import estimate, run_monte_carlo

SPEED = 100 / 3.6
FRA6 = spectrum_by_name("fra6")
BAND = (0.5, 200.0)  # reduced band: s = 80 steps per period instead of 800
STEPS = 80
CHANNELS = (
    "body_acc",
    "body_front_acc",
    "bogie1_acc",
    "wheel3_acc",
    "wheel1_force",
    "sleeper1_acc",
)
N_SAMPLES = 32


@pytest.fixture(scope="module")
def monte_carlo(params):
    window, phase, _, _ = run_monte_carlo(
        params,
        SPEED,
        FRA6,
        BAND,
        N_SAMPLES,
        seed=2024,
        jobs=1,
        channels=CHANNELS,
        steps=STEPS,
        warmup_periods=40,
        window_periods=50,
        show_progress=False,
    )
    return window, phase


@pytest.fixture(scope="module")
def pem(params):
    grid = frequency_grid(
        *BAND,
        speed_mps=SPEED,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=FRA6.switch_frequencies_hz(SPEED),
    )
    return predict_moving(params, SPEED, FRA6, grid, steps=STEPS, channels=CHANNELS)


@pytest.mark.parametrize("channel", CHANNELS)
def test_monte_carlo_agrees_with_pem_within_3_standard_errors(monte_carlo, pem, channel):
    window, phase = monte_carlo
    c = CHANNELS.index(channel)
    mc = estimate(window[c], phase[c, :, 0])
    # the window average over 50 sleeper periods estimates the period-mean variance
    assert abs(mc.std - pem.channels[channel].period_std.mean) < 3 * mc.std_error
    # the sleeper-over-wheel instants estimate PEM's t = 0
    assert abs(mc.std_t0 - pem.std(channel)) < 3 * mc.std_t0_error


@pytest.mark.parametrize("channel", CHANNELS)
def test_standard_error_shrinks_as_one_over_root_n(monte_carlo, channel):
    window, phase = monte_carlo
    c = CHANNELS.index(channel)
    few = estimate(window[c, :8], phase[c, :8, 0])
    many = estimate(window[c], phase[c, :, 0])
    # 1/sqrt(N): 8 -> 32 samples halves the error; the error estimates themselves
    # scatter by ~25 % at N = 8
    assert few.std_error / many.std_error == pytest.approx(2.0, rel=0.45)


def test_samples_are_reproducible_from_the_seed_whatever_the_batching(params):
    kwargs = dict(
        channels=("wheel1_force",),
        steps=32,
        warmup_periods=4,
        window_periods=4,
        show_progress=False,
    )
    together, _, _, _ = run_monte_carlo(
        params, SPEED, FRA6, (0.5, 80.0), 3, 5, jobs=1, batch_size=3, **kwargs
    )
    apart, _, _, _ = run_monte_carlo(
        params, SPEED, FRA6, (0.5, 80.0), 3, 5, jobs=2, batch_size=1, **kwargs
    )
    np.testing.assert_allclose(together, apart, rtol=1e-12)
