"""The moving-vehicle solver: exactness checks, the paper's numbers, and the speed trend."""

import numpy as np
import pytest
from scipy.signal import find_peaks

from ridepsd.grids import frequency_grid
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.solvers.coupled import coupled_system
from ridepsd.solvers.fixed import fixed_transfer_functions
from ridepsd.solvers.pem import moving_period_matrices, pseudo_responses, unit_spectrum_response
from ridepsd.solvers.period import PeriodMatrices, newmark_stepper, period_matrices

SPEED = 100 / 3.6
FRA6 = spectrum_by_name("fra6")
SMALL_CHANNELS = ("body_acc", "wheel1_force", "wheel2_force", "rail1_acc", "sleeper1_acc")


@pytest.fixture(scope="module")
def paper_matrices(params):
    """The paper's case: m = 20, s = 800 (20 steps per cycle of 2 kHz), all channels."""
    return moving_period_matrices(params, SPEED, f_max_hz=2000.0, m=20)


@pytest.fixture(scope="module")
def paper_result(params, paper_matrices):
    grid = frequency_grid(
        speed_mps=SPEED,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=FRA6.switch_frequencies_hz(SPEED),
    )
    return unit_spectrum_response(paper_matrices, grid).to_result(FRA6)


def _moving_peak(matrices, channel, lo_hz, hi_hz):
    f = np.linspace(lo_hz, hi_hz, 2801)
    gain = unit_spectrum_response(matrices, f).gain[0, matrices.channels.index(channel)]
    psd = gain * FRA6.temporal_psd_per_hz(f, SPEED)
    return f[np.argmax(psd)], psd.max()


def _fixed_peak(params, channel, lo_hz, hi_hz):
    f = np.linspace(lo_hz, hi_hz, 2801)
    psd = np.abs(fixed_transfer_functions(params, SPEED, f)[channel]) ** 2
    psd *= FRA6.temporal_psd_per_hz(f, SPEED)
    return f[np.argmax(psd)], psd.max()


# --- exactness of the period-matrix solution -----------------------------------------


@pytest.fixture(scope="module")
def small_damped(params):
    """A small system (m = 8, s = 64) with a little rail damping so transients decay."""
    damped = params.replace(track__rail_damping_ns_per_m2=15000.0)  # ~1 % at 2 kHz
    system = coupled_system(damped, SPEED, 64, m=8)
    return system, period_matrices(system, SMALL_CHANNELS, n_samples=4)


def test_periodic_solution_equals_brute_force_time_integration_from_rest(small_damped):
    system, matrices = small_damped
    f = np.array([1.0, 51.0, 500.0])
    w = 2 * np.pi * f
    periodic = pseudo_responses(matrices, f)[0]  # at t = 0
    stepper = newmark_stepper(system)
    n, steps, dt = system.n_dof, system.steps, system.time_step_s
    lags = np.exp(-1j * np.outer(system.wheel_lags_s, w))
    out_0, feed_0 = system.output_operator(0, SMALL_CHANNELS)
    u = np.zeros((n, f.size), complex)
    v = np.zeros_like(u)
    # the slowest transient (stiff track modes under the trapezoidal rule) decays by 0.968
    # per period: 900 periods leave < 1e-12 of it
    for period in range(900):
        start = period * system.period_s
        for k in range(steps):
            g_now = lags * np.exp(1j * w * (start + k * dt))
            g_next = lags * np.exp(1j * w * (start + (k + 1) * dt))
            u, v = stepper.forward(u, v, k, g_now, g_next)
        state = system.shift_state(np.vstack([u, v]))
        u, v = state[:n].copy(), state[n:].copy()
    t_end = 900 * system.period_s
    brute = out_0 @ np.vstack([u, v]) + feed_0 @ (lags * np.exp(1j * w * t_end))
    brute *= np.exp(-1j * w * t_end)  # pseudo-response = periodic part x exp(i w t)
    # 1e-6: the 1 Hz sleeper acceleration is a 1e-7-scale remainder of cancelling terms
    np.testing.assert_allclose(periodic, brute, rtol=1e-6)


def test_adjoint_step_is_the_transpose_of_the_forward_step(small_damped):
    system = small_damped[0]
    stepper = newmark_stepper(system)
    rng = np.random.default_rng(1)
    n = system.n_dof
    u, v, lam, mu = (rng.standard_normal((n, 1)) for _ in range(4))
    g_now, g_next = rng.standard_normal((4, 1)), rng.standard_normal((4, 1))
    u1, v1 = stepper.forward(u, v, 5, g_now, g_next)
    lam0, mu0, dg_now, dg_next = stepper.adjoint(lam, mu, 5)
    left = (lam.T @ u1 + mu.T @ v1).item()
    right = (lam0.T @ u + mu0.T @ v + dg_now.T @ g_now + dg_next.T @ g_next).item()
    assert left == pytest.approx(right, rel=1e-10)


def test_one_ring_per_bogie_equals_one_ring_per_wheel(params):
    # eq. 31-32 superposes the partner's ring; one ring loaded by both wheels is the same
    # linear model, only with half the state
    f = np.array([1.3, 51.0, 300.0])
    results = [
        pseudo_responses(
            period_matrices(
                coupled_system(params, SPEED, 32, m=8, ring_layout=layout),
                SMALL_CHANNELS,
                n_samples=4,
            ),
            f,
        )
        for layout in ("per_bogie", "per_wheel")
    ]
    # per channel, relative to its largest value over the frequencies: the 1.3 Hz rail
    # acceleration is a remainder of cancelling stiff-mode terms and carries their
    # round-off; everything else agrees to ~1e-11
    scale = np.abs(results[1]).max(axis=2, keepdims=True)
    difference = np.abs(results[0] - results[1])
    np.testing.assert_array_less(difference, np.broadcast_to(1e-9 * scale, difference.shape))


def test_period_matrices_survive_save_and_load(small_damped, tmp_path):
    matrices = small_damped[1]
    path = tmp_path / "speed.npz"
    matrices.save(path)
    loaded = PeriodMatrices.load(path)
    f = np.array([2.0, 60.0])
    np.testing.assert_array_equal(pseudo_responses(loaded, f), pseudo_responses(matrices, f))
    assert loaded.channels == matrices.channels


# --- the paper's numbers ----------------------------------------------------------------


def test_body_peak_a_equals_the_fixed_models_within_0_05_percent(params, paper_matrices):
    # the body barely feels the sleeper passing: the paper finds 0.0021 % between models
    _, moving = _moving_peak(paper_matrices, "body_acc", 0.5, 10.0)
    _, fixed = _fixed_peak(params, "body_acc", 0.5, 10.0)
    assert moving == pytest.approx(fixed, rel=5e-4)


def test_bogie_std_below_40_hz_equals_the_fixed_models(params, paper_matrices):
    # Below the P2 resonance the bogie is driven by the body and the long waves; there
    # the two models agree. (Above 40 Hz the wheel-2 force of the moving model is half
    # the fixed one, which lowers the total bogie std by about 1.1 %.)
    f = np.geomspace(0.5, 40.0, 1500)
    spectrum = FRA6.temporal_psd_per_hz(f, SPEED)
    index = paper_matrices.channels.index("bogie1_acc")
    moving = np.trapezoid(unit_spectrum_response(paper_matrices, f).gain[0, index] * spectrum, f)
    fixed = np.trapezoid(
        np.abs(fixed_transfer_functions(params, SPEED, f)["bogie1_acc"]) ** 2 * spectrum, f
    )
    assert np.sqrt(moving) == pytest.approx(np.sqrt(fixed), rel=0.005)


@pytest.mark.parametrize(
    ("channel", "table_4"),
    [
        ("body_acc", 0.1126),
        ("bogie1_acc", 0.4388),
        ("sleeper1_acc", 38.738),
        ("ballast1_acc", 20.315),
    ],
)
def test_table_4_standard_deviations_at_t0(paper_result, channel, table_4):
    assert paper_result.std(channel) == pytest.approx(table_4, rel=0.03)


def test_wheel_force_std_is_about_21_kn(paper_result):
    # Table 4 prints 26 189 N; two independent computations of this model give
    # 20.5-21.3 kN (docs/design.md) and nothing is tuned towards 26 189 N
    assert 20.0e3 < paper_result.std("wheel1_force") < 21.5e3


def test_peak_b_first_wheel_force(paper_matrices):
    _, value = _moving_peak(paper_matrices, "wheel1_force", 20.0, 200.0)
    assert value == pytest.approx(4.1143e7, rel=0.06)


def test_peak_c_second_wheel_force_is_about_half_the_fixed_models(params, paper_matrices):
    _, moving = _moving_peak(paper_matrices, "wheel2_force", 20.0, 200.0)
    _, fixed = _fixed_peak(params, "wheel2_force", 20.0, 200.0)
    assert moving == pytest.approx(1.5451e7, rel=0.10)
    assert 0.4 < moving / fixed < 0.6  # the paper's point: "a difference in excess of 100 %"


def test_peak_e_sleeper_acceleration_at_another_frequency_than_d(params, paper_matrices):
    f_moving, value = _moving_peak(paper_matrices, "sleeper1_acc", 48.0, 55.0)
    f_fixed, _ = _fixed_peak(params, "sleeper1_acc", 48.0, 55.0)
    assert value == pytest.approx(52.4057, rel=0.05)
    # fig. 6: "the peaks correspond to different frequencies" (grid step 2.5 mHz)
    assert abs(f_moving - f_fixed) > 0.1


def test_sleeper_varies_over_the_period_and_the_body_does_not(paper_result):
    # docs/design.md: the sleeper std changes by ~25 % over a sleeper period, body < 0.1 %
    sleeper = paper_result.channels["sleeper1_acc"].period_std
    body = paper_result.channels["body_acc"].period_std
    assert 0.15 < 1 - sleeper.min / sleeper.max < 0.35
    assert body.max / body.min - 1 < 1e-3
    # wheel 1 above the sleeper (t = 0) is when that sleeper shakes most
    assert paper_result.std("sleeper1_acc") == pytest.approx(sleeper.max, rel=0.01)


# --- section 6.3: the influence of speed (fig. 7a) --------------------------------------


def _body_peaks(params, speed_kmh):
    speed = speed_kmh / 3.6
    # the body spectrum below 10 Hz only needs a short time step for 20 Hz
    matrices = moving_period_matrices(params, speed, f_max_hz=20.0, channels=("body_acc",))
    f = np.linspace(0.3, 10.0, 3000)
    psd = unit_spectrum_response(matrices, f).gain[0, 0] * FRA6.temporal_psd_per_hz(f, speed)
    peaks, _ = find_peaks(psd)
    ranked = peaks[np.argsort(-psd[peaks])]
    return f[ranked]


def test_body_peak_moves_from_1_2_hz_at_80_to_2_1_hz_at_160_kmh(params):
    assert _body_peaks(params, 80.0)[0] == pytest.approx(1.2, abs=0.1)
    assert _body_peaks(params, 160.0)[0] == pytest.approx(2.1, abs=0.15)


def test_at_250_kmh_the_1_hz_peak_leads_and_the_3_2_hz_peak_follows(params):
    first, second = _body_peaks(params, 250.0)[:2]
    assert first == pytest.approx(1.0, abs=0.15)
    assert second == pytest.approx(3.2, abs=0.2)
