"""The harmonic-balance solver: kernel against independent computations, and against
the period-matrix solver."""

import numpy as np
import pytest
import scipy.sparse.linalg

from ridepsd.grids import frequency_grid
from ridepsd.model.channels import PREDICTED_CHANNELS
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.model.track import chain_matrices, floquet_track, hermite_shape_functions
from ridepsd.solvers.harmonic import (
    harmonic_model,
    harmonic_pseudo_responses,
    harmonic_unit_spectrum_response,
    moving_point_kernel,
)
from ridepsd.solvers.pem import (
    moving_period_matrices,
    pseudo_responses,
    unit_spectrum_response,
)

FRA6 = spectrum_by_name("fra6")


def _physical_ring_kernel(params, speed, m, w, p_load, p_observe, n_load, n_observe, s_max):
    """A(n', n) for one load/observation pair on the ring in physical coordinates.

    The harmonic load exp(i (w + n Omega) t) at p_load + t/T is periodic over m T up to
    that factor: its nodal loads are expanded in harmonics s Omega / m by quadrature over
    the m cells it crosses, each harmonic is solved directly on the assembled ring, and
    the deflection at p_observe + t/T is projected on exp(i (w + n' Omega) t). No Floquet
    transform and no wavenumber sums.
    """
    mass, damping, stiffness = chain_matrices(params.track, m, periodic=True)
    spacing = params.track.sleeper_spacing_m
    big_omega = 2 * np.pi * speed / spacing
    nodes, weights = np.polynomial.legendre.leggauss(128)  # resolves exp(i 2 pi s tau / m)
    tau = np.concatenate([c + 0.5 * (nodes + 1) for c in range(m)])  # t / T over [0, m)
    quad = np.tile(0.5 * weights, m) / m

    def rail_rows(p):
        """(n_points, 4m) interpolation of the rail deflection at positions p (cells)."""
        cell = np.floor(p).astype(int)
        zeta = p - cell
        shapes = hermite_shape_functions(zeta, spacing)
        rows = np.zeros((p.size, 4 * m))
        for col, (node, dof) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
            np.add.at(rows, (np.arange(p.size), 4 * ((cell + node) % m) + dof), shapes[:, col])
        return rows

    # the load positions are offset by the fractional part only: the ring is periodic
    load_rows = rail_rows(np.mod(p_load, m) + tau)
    observe_rows = rail_rows(np.mod(p_observe, m) + tau)
    total = 0.0
    for s in range(-s_max, s_max + 1):
        harmonic = np.exp(-2j * np.pi * s * tau / m)
        load = (quad * harmonic) @ load_rows  # nodal loads of harmonic s
        freq = w + n_load * big_omega + s * big_omega / m
        z = (stiffness - freq**2 * mass + 1j * freq * damping).tocsc()
        u = scipy.sparse.linalg.spsolve(z, load)
        deflection = observe_rows @ u  # at the moving observation point
        project = np.exp(2j * np.pi * ((n_load - n_observe) * m + s) * tau / m)
        total += np.sum(quad * deflection * project) * 1.0
    return total


@pytest.mark.parametrize("f_hz", (3.0, 51.0, 400.0))
def test_moving_point_kernel_equals_a_physical_ring_computation(params, f_hz):
    speed, m = 100 / 3.6, 8
    model = harmonic_model(params, speed, m=m, harmonics=2, q_max=16 * m)
    kernel = moving_point_kernel(model, np.array([2 * np.pi * f_hz]))[0]
    spacing = params.track.sleeper_spacing_m
    positions = -np.asarray(params.vehicle.wheel_offsets_m) / spacing
    scale = np.abs(kernel).max()
    for i, k in ((0, 0), (0, 1), (1, 0)):
        for n_obs, n_load in ((0, 0), (1, 0), (-1, 1), (2, -1)):
            reference = _physical_ring_kernel(
                params,
                speed,
                m,
                2 * np.pi * f_hz,
                positions[k],
                positions[i],
                n_load,
                n_obs,
                s_max=16 * m,
            )
            ours = kernel[i, n_obs + 2, k, n_load + 2]
            # both truncate the same slowly decaying wavenumber sum at 16 m terms; they
            # then agree to ~1e-11 of the kernel's size
            assert abs(ours - reference) < 1e-8 * scale, (i, k, n_obs, n_load)


def test_quasi_static_kernel_holds_the_fourier_coefficients_of_the_static_receptance(params):
    # v -> 0 and w -> 0: a wheel creeping through a bay sees the static point receptance
    # alpha(p); harmonic n' - n of the kernel is its Fourier coefficient along the bay
    speed, m = 1e-4, 20
    model = harmonic_model(params, speed, m=m, harmonics=3, q_max=8 * m)
    kernel = moving_point_kernel(model, np.array([1e-9]))[0]
    track = floquet_track(params.track, m)
    zeta = np.arange(64) / 64
    alpha = np.array(
        [
            track.cell_response(np.array([0.0]), z, 0)[0, :4] @ hermite_shape_functions(z, 0.545)
            for z in zeta
        ]
    ).real
    coefficients = np.fft.fft(alpha) / zeta.size  # c_d of exp(+i 2 pi d zeta)
    for delta in (0, 1, 2, -1):
        # kernel(n', n) multiplies exp(i (n' - n) Omega t) = exp(i 2 pi delta zeta)
        assert kernel[0, 3 + delta, 0, 3] == pytest.approx(coefficients[delta % 64], abs=1e-13)
    # the bay mean against a beam on a continuous (Winkler) foundation of the same stiffness
    # per metre, in closed form: the discrete supports make them differ by 0.6 %
    t = params.track
    seat = 1 / (
        1 / t.railpad_stiffness_n_per_m
        + 1 / t.ballast_stiffness_n_per_m
        + 1 / t.subgrade_stiffness_n_per_m
    )
    foundation = seat / t.sleeper_spacing_m
    beta = (foundation / (4 * t.rail_bending_stiffness_nm2)) ** 0.25
    assert coefficients[0].real == pytest.approx(beta / (2 * foundation), rel=0.01)


def test_period_matrix_solver_converges_to_the_harmonic_one_at_second_order(params):
    speed = 100 / 3.6
    f = np.array([51.0, 300.0])
    reference = harmonic_pseudo_responses(
        harmonic_model(params, speed, harmonics=8, q_max=160), f, n_samples=4
    )
    channels = list(PREDICTED_CHANNELS)
    rows = [channels.index("wheel1_force"), channels.index("sleeper1_acc")]
    errors = []
    for steps in (64, 128, 256):
        y = pseudo_responses(moving_period_matrices(params, speed, steps=steps, n_samples=4), f)
        errors.append(np.abs(y[0, rows] - reference[0, rows]) / np.abs(reference[0, rows]))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    # Newmark's average-acceleration rule: error ~ dt^2, so halving dt divides it by ~4
    for ratio in ratios:
        assert np.all((ratio > 3.0) & (ratio < 5.0)), ratios


@pytest.mark.parametrize("parameter_set", ("params", "monitor"))
@pytest.mark.parametrize(("speed_kmh", "steps_per_cycle"), [(100.0, 40), (250.0, 80)])
def test_standard_deviations_of_the_two_solvers_agree_within_0_1_percent(
    request, parameter_set, speed_kmh, steps_per_cycle
):
    # the paper's undamped rail takes the harmonic solver's exact path; the monitor's
    # damped rail its node grid (interpolated track and vehicle maps)
    params = request.getfixturevalue(parameter_set)
    speed = speed_kmh / 3.6
    grid = frequency_grid(
        n_log=600,
        speed_mps=speed,
        sleeper_spacing_m=0.545,
        discontinuities_hz=FRA6.switch_frequencies_hz(speed),
    )
    model = harmonic_model(params, speed)
    harmonic = harmonic_unit_spectrum_response(model, grid).to_result(FRA6)
    # Newmark's error falls as dt^2; at 250 km/h the period maximum of the wheel force
    # needs 80 steps per 2 kHz cycle to come within 0.04 % (0.13 % at 40)
    period = unit_spectrum_response(
        moving_period_matrices(params, speed, steps_per_cycle=steps_per_cycle), grid
    ).to_result(FRA6)
    for name in (
        "body_acc",
        "bogie1_acc",
        "wheel1_force",
        "wheel2_force",
        "sleeper1_acc",
        "ballast1_acc",
    ):
        a, b = harmonic.channels[name], period.channels[name]
        assert a.std == pytest.approx(b.std, rel=1e-3), name
        for key in ("mean", "min", "max"):
            assert getattr(a.period_std, key) == pytest.approx(
                getattr(b.period_std, key), rel=1e-3
            ), (name, key)


def test_the_two_solvers_agree_on_the_body_above_the_pivots_and_the_rear_axle_boxes(params):
    speed = 160 / 3.6
    grid = frequency_grid(
        0.5,
        300.0,
        300,
        speed_mps=speed,
        sleeper_spacing_m=0.545,
        discontinuities_hz=FRA6.switch_frequencies_hz(speed),
    )
    names = ("body_front_acc", "body_rear_acc", "wheel2_acc", "wheel4_acc")
    model = harmonic_model(params, speed)
    harmonic = harmonic_unit_spectrum_response(model, grid, names).to_result(FRA6)
    period = unit_spectrum_response(
        moving_period_matrices(params, speed, 300.0, channels=names), grid
    ).to_result(FRA6)
    for name in names:
        # the same 0.1 % as the other vehicle channels: Newmark's dt² error at 300 Hz
        assert harmonic.channels[name].std == pytest.approx(period.channels[name].std, rel=1e-3)
    # the body above the leading pivot is not the body's centre: pitch adds to it
    assert harmonic.channels["body_front_acc"].std != pytest.approx(
        harmonic.channels["body_rear_acc"].std, rel=1e-3
    )


def test_the_kernel_a_whole_passing_period_higher_is_the_kernel_with_harmonics_relabelled(
    params,
):
    # A(n', n) at w + J Omega and A(n' + J, n + J) at w couple the same Doppler-shifted
    # frequencies w + (n m - q) Omega / m: the identity the solver's shared track side
    # rests on. Each frequency computed by itself (no sharing); K = 3 gives the overlap
    speed = 100 / 3.6
    model = harmonic_model(params, speed, harmonics=3)
    big_omega = 2 * np.pi / model.period_s
    w = 2 * np.pi * 37.3
    low = moving_point_kernel(model, np.array([w]))[0]
    for turns in (1, 2):
        high = moving_point_kernel(model, np.array([w + turns * big_omega]))[0]
        overlap = slice(0, 7 - turns)
        shifted = slice(turns, 7)
        # the same sums in the same order: equal to round-off of the kernel's size
        difference = high[:, overlap, :, overlap] - low[:, shifted, :, shifted]
        assert np.abs(difference).max() < 1e-12 * np.abs(low).max(), turns


def _grid_with_every_kind_of_frequency(params, speed):
    """Dense (the P2 band's 0.05 Hz steps), sparse (log points), on a node (multiples of
    the wavenumber step) and frequencies whole passing periods apart."""
    passing_hz = speed / params.track.sleeper_spacing_m
    return np.unique(
        np.concatenate(
            [
                np.arange(55.0, 57.0, 0.05),
                np.geomspace(0.7, 1900.0, 40),
                passing_hz / 24 * np.array([7, 101, 2400]),
                37.3 + passing_hz * np.array([0, 1, 2, 5, 30]),
            ]
        )
    )


def _interpolation_error(params, speed, f):
    """|default - each frequency's own maps| / each channel's largest own response."""
    model = harmonic_model(params, speed)
    interpolated = harmonic_pseudo_responses(model, f)
    exact = harmonic_pseudo_responses(model, f, interpolate=False)
    return np.abs(interpolated - exact) / np.abs(exact).max(axis=(0, 2), keepdims=True)


@pytest.mark.parametrize("speed_kmh", (30.0, 250.0))
def test_interpolated_track_maps_give_each_frequencys_own_responses_within_5e_3(monitor, speed_kmh):
    speed = speed_kmh / 3.6
    error = _interpolation_error(monitor, speed, _grid_with_every_kind_of_frequency(monitor, speed))
    # 8 nodes spaced half the least damped cell pole's decay rate: the error of
    # interpolating that pole is at most 1e-2 of its peak (|omega(x) / omega(z)|), every
    # other pole's far less, and the pole is one of many terms; judged against each
    # channel's largest response (measured 2.5e-3 at 250 km/h, 1.2e-5 at 30)
    assert np.all(error <= 5e-3)


def test_a_frequency_on_a_node_gets_its_own_responses_to_single_precision(monitor):
    speed = 160 / 3.6
    passing_hz = speed / monitor.track.sleeper_spacing_m
    f = passing_hz / 24 * np.array([7.0, 101.0, 2400.0])  # wavenumber points: on nodes
    # no interpolation, only the nodes' single-precision products (6e-8 each, summed
    # over 321 wavenumbers)
    assert np.all(_interpolation_error(monitor, speed, f) <= 1e-5)


def test_a_frequencys_responses_do_not_depend_on_the_others_computed_with_it(monitor):
    speed = 160 / 3.6
    model = harmonic_model(monitor, speed)
    f = _grid_with_every_kind_of_frequency(monitor, speed)
    together = harmonic_pseudo_responses(model, f)
    for i in (0, 17, 45, f.size - 1):
        alone = harmonic_pseudo_responses(model, f[i : i + 1])[..., 0]
        # the same nodes and weights; the node products grouped differently round
        # differently in single precision
        scale = np.abs(alone).max(axis=0, keepdims=True)
        assert np.all(np.abs(together[..., i] - alone) <= 1e-5 * scale), f[i]


def test_an_undamped_track_is_computed_frequency_by_frequency(params):
    # the paper's rail has no damping: cell poles on the axis, nothing to interpolate
    assert params.track.rail_undamped
    model = harmonic_model(params, 100 / 3.6)
    f = np.array([3.0, 55.0, 611.0])
    default = harmonic_pseudo_responses(model, f)
    assert np.array_equal(default, harmonic_pseudo_responses(model, f, interpolate=False))
