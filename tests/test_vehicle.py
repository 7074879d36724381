"""The 10-dof half vehicle: structure of its matrices and exact hand-solvable cases."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from ridepsd import default_parameters
from ridepsd.model.vehicle import WHEEL_DOFS, vehicle_matrices

FREE = [0, 1, 2, 3, 4, 5]  # body and bogie dofs; the wheels are clamped on a rigid track


@pytest.fixture(scope="module")
def matrices(params):
    return vehicle_matrices(params.vehicle)


def test_matrices_are_symmetric(matrices):
    for matrix in (matrices.mass, matrices.damping, matrices.stiffness):
        np.testing.assert_array_equal(matrix, matrix.T)


def test_mass_is_positive_definite_and_stiffness_only_has_the_rigid_modes(matrices):
    assert np.all(np.linalg.eigvalsh(matrices.mass) > 0)
    eig = np.linalg.eigvalsh(matrices.stiffness)
    # a free vehicle has four zero-energy modes: the whole vehicle bouncing and pitching,
    # and each bogie pitching rigidly with its two wheelsets (the secondary spring sits
    # at the bogie centre)
    scale = eig.max()
    assert np.sum(np.abs(eig) < 1e-9 * scale) == 4
    assert np.all(eig > -1e-9 * scale)
    clamped = matrices.stiffness[np.ix_(FREE, FREE)]
    assert np.all(np.linalg.eigvalsh(clamped) > 0)
    assert np.all(np.linalg.eigvalsh(matrices.damping[np.ix_(FREE, FREE)]) > 0)


def test_static_wheel_loads_under_gravity_equal_p0(params, matrices):
    g = params.contact.gravity_m_per_s2
    weight = -g * np.diag(matrices.mass).copy()
    weight[[1, 3, 5]] = 0.0  # no gravity moment on pitch dofs
    k = matrices.stiffness
    u_free = np.linalg.solve(k[np.ix_(FREE, FREE)], weight[FREE])
    wheels = list(WHEEL_DOFS)
    reactions = k[np.ix_(wheels, FREE)] @ u_free - weight[wheels]
    np.testing.assert_allclose(reactions, params.static_wheel_load_n, rtol=1e-12)


def _two_dof_frequencies_hz(k, m):
    # det(K - w^2 M) = 0 for 2x2 K and diagonal M, solved by the quadratic formula
    a = m[0] * m[1]
    b = -(k[0][0] * m[1] + k[1][1] * m[0])
    c = k[0][0] * k[1][1] - k[0][1] ** 2
    root = np.sqrt(b * b - 4 * a * c)
    return np.sqrt(np.array([(-b - root) / (2 * a), (-b + root) / (2 * a)])) / (2 * np.pi)


def test_rigid_track_bounce_and_pitch_frequencies_match_hand_formulas(params, matrices):
    v = params.vehicle
    kc, kt = v.secondary_stiffness_n_per_m, v.primary_stiffness_n_per_m
    lc, lt = v.bogie_spacing_m / 2, v.wheelset_spacing_m / 2
    # bounce: body on 2 secondary springs, bogies (moving together) on 4 primary springs
    bounce = _two_dof_frequencies_hz(
        [[2 * kc, -2 * kc], [-2 * kc, 2 * kc + 4 * kt]], [v.body_mass_kg, 2 * v.bogie_mass_kg]
    )
    # pitch: body pitch with the bogies bouncing in opposition
    pitch = _two_dof_frequencies_hz(
        [[2 * kc * lc**2, -2 * kc * lc], [-2 * kc * lc, 2 * kc + 4 * kt]],
        [v.body_pitch_inertia_kgm2, 2 * v.bogie_mass_kg],
    )
    bogie_pitch = np.sqrt(2 * kt * lt**2 / v.bogie_pitch_inertia_kgm2) / (2 * np.pi)
    expected = np.sort(np.concatenate([bounce, pitch, [bogie_pitch, bogie_pitch]]))
    omega2 = scipy.linalg.eigh(
        matrices.stiffness[np.ix_(FREE, FREE)],
        matrices.mass[np.ix_(FREE, FREE)],
        eigvals_only=True,
    )
    np.testing.assert_allclose(np.sqrt(omega2) / (2 * np.pi), expected, rtol=1e-10)


def test_sprung_modes_match_the_closed_forms_of_their_limits():
    # independent references: with a bogie a thousand times lighter the body bounces on
    # two series springs k = k_s 2 k_p / (k_s + 2 k_p) per bogie, w² = 2 k / M_c; with a
    # body a thousand times heavier each bogie bounces on k_s + 2 k_p, w² = (k_s + 2 k_p) / M_t;
    # the bogie's pitch is decoupled by symmetry: w² = 2 k_p l_t² / J_t, zeta =
    # 2 c_p l_t² / (2 w J_t). Tolerances: the neglected masses' share, 1e-3.
    from ridepsd.model.vehicle import sprung_modes

    v = default_parameters().vehicle
    k_s, k_p = v.secondary_stiffness_n_per_m, v.primary_stiffness_n_per_m
    l_t = 0.5 * v.wheelset_spacing_m
    light = dataclasses.replace(v, bogie_mass_kg=v.bogie_mass_kg * 1e-3)
    series = k_s * 2 * k_p / (k_s + 2 * k_p)
    f_body = np.sqrt(2 * series / v.body_mass_kg) / (2 * np.pi)
    assert sprung_modes(light)["body_bounce"][0] == pytest.approx(f_body, rel=1e-3)
    heavy = dataclasses.replace(v, body_mass_kg=v.body_mass_kg * 1e3)
    f_bogie = np.sqrt((k_s + 2 * k_p) / v.bogie_mass_kg) / (2 * np.pi)
    assert sprung_modes(heavy)["bogie_bounce"][0] == pytest.approx(f_bogie, rel=1e-3)
    w = np.sqrt(2 * k_p * l_t**2 / v.bogie_pitch_inertia_kgm2)
    f, zeta = sprung_modes(v)["bogie_pitch"]
    assert f == pytest.approx(w / (2 * np.pi), rel=1e-9)
    zeta_exact = 2 * v.primary_damping_ns_per_m * l_t**2 / (2 * w * v.bogie_pitch_inertia_kgm2)
    assert zeta == pytest.approx(zeta_exact, rel=1e-9)


def test_the_body_centre_response_follows_the_wheelbase_filtering_of_mode_excitation(params):
    # another computation: the coupled vehicle-track solver's body-centre acceleration at
    # two speeds. By the vehicle's fore-aft symmetry every wheel reaches the body's bounce
    # alike, so |H(v)|² / |H(v0)|² is the ratio of |sum_i e_i|² / 16 = cos²(pi f 2 l_t / v)
    # cos²(pi f 2 l_c / v), the two bounce shares of mode_excitation (their product);
    # 1e-4: the wheels stand at different places in their sleeper bays, so the track
    # under each differs a little and the symmetry is not exact (measured 4.7e-5)
    from ridepsd.model.vehicle import mode_excitation
    from ridepsd.solvers.fixed import fixed_transfer_functions

    f = np.array([0.7, 0.93, 1.3, 4.0])
    v = params.vehicle

    def share(speed):
        body = mode_excitation(v, "body_bounce", f, speed)
        bogie = mode_excitation(v, "bogie_bounce", f, speed)
        return body * bogie

    speeds = (40 / 3.6, 60 / 3.6, 110 / 3.6)
    h = {s: np.abs(fixed_transfer_functions(params, s, f)["body_acc"]) ** 2 for s in speeds}
    for s in speeds[1:]:
        np.testing.assert_allclose(h[s] / h[speeds[0]], share(s) / share(speeds[0]), rtol=1e-4)
    assert h[60 / 3.6][1] > 100 * h[40 / 3.6][1]  # the bounce at 0.93 Hz: 60 km/h, not 40
