"""The physics tier's ground truth: the moving track window against the fixed-track
time-domain simulator, and the estimator on a simulated route."""

import numpy as np
import pytest

from ridepsd import monitor_parameters, spectrum_by_name
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.physics import PhysicsOptions, simulate_measured_route
from ridepsd.estimation.roughness import (
    DEFAULT_BAND_LIMITS_HZ,
    EstimatorOptions,
    calibrate,
    estimate_section,
)
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import RouteSection
from ridepsd.model.profiles import profile_sample
from ridepsd.solvers.montecarlo import monte_carlo_samples, track_run
from ridepsd.solvers.route_simulation import route_window, simulate_route

CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc", "wheel1_force", "rail1_acc")


def test_moving_window_run_equals_the_fixed_track_run():
    params = monitor_parameters()
    spectrum = spectrum_by_name("fra4")
    speed, steps = 100 / 3.6, 40
    run = track_run(params, speed, steps, warmup_periods=100, window_periods=120)
    band_hz = (0.5, 400.0)
    fixed = monte_carlo_samples(params, spectrum, run, band_hz, 7, [0], channels=CHANNELS)
    # the same irregularity as the fixed-track run (its sample 0 of seed 7)
    dt = params.track.sleeper_spacing_m / (speed * steps)
    dx = speed * dt
    n = max(
        1 << int(np.ceil(np.log2(run.n_steps + 2))),
        1 << int(np.ceil(np.log2(8.0 * speed / band_hz[0] / dx))),
    )
    band = (2 * np.pi * band_hz[0] / speed, 2 * np.pi * band_hz[1] / speed)
    sample = profile_sample(spectrum, dx, n, band, np.random.default_rng([7, 0]))
    offsets = -np.asarray(params.vehicle.wheel_offsets_m)
    irregularity = np.stack([sample.evaluate(o)[: run.n_steps + 1] for o in offsets], axis=1)
    travel = dx * np.arange(run.n_steps + 1)
    irregularity *= (np.sin(0.5 * np.pi * np.clip(travel / run.ramp_m, 0, 1)) ** 2)[:, None]
    window = route_window(params, shift_m=5.0)  # 120 m of travel: 22 shifts
    out = simulate_route(params, travel, irregularity, dt, CHANNELS, window=window)
    start = run.warmup_periods * steps
    mean_square = (out[:, start : run.n_steps] ** 2).mean(axis=1)
    # the window's track is the fixed track's, shifted: equal up to rounding (and the
    # waves reflected from absorbers at other places, below 1e-8 here)
    np.testing.assert_allclose(mean_square, fixed.window_mean_square[:, 0], rtol=1e-7)


@pytest.mark.slow
def test_estimate_on_a_simulated_route_holds_the_true_roughness():
    params = monitor_parameters()
    noise = {"body_acc": 1e-7, "bogie1_acc": 1e-6, "wheel1_acc": 1e-4}
    route = [RouteSection(120 / 3.6, t) for t in (1.0, 0.5, 2.0, 1.3)]
    record, truth = simulate_measured_route(params, route, noise_psd=noise, seed=11)
    gains = moving_gains(params)
    limits = dict(DEFAULT_BAND_LIMITS_HZ, wheel1_acc=(2.0, 400.0))
    base = EstimatorOptions(noise_psd=noise, band_limits_hz=limits)
    sections = section_spectra(record)
    options = calibrate(sections[:1], truth.theta[0], gains, params, base).options(base)
    for section in sections[1:]:
        estimate = estimate_section(section, gains, params, options)
        z = np.log(estimate.roughness.a_v / truth.a_v[section.index]) / estimate.roughness.se_log
        assert abs(z) < 3.0  # three standard errors: a miss here is a 0.3 % event
        assert not estimate.fault


def test_physics_options_need_an_integer_decimation():
    with pytest.raises(ValueError, match="integer multiple"):
        PhysicsOptions(simulation_rate_hz=5000.0, sample_rate_hz=2048.0)
