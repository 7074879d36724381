"""The periodic track: symplectic transfer matrix, Floquet ring, infinite-track limit."""

import itertools

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse.linalg

from ridepsd.model.track import (
    cell_matrices,
    chain_matrices,
    floquet_track,
    infinite_track_receptance,
    symplectic_unit,
    transfer_matrix,
)

FREQUENCIES_HZ = (1.0, 51.0, 500.0, 1900.0)


@pytest.fixture(scope="module")
def undamped_track(params):
    return params.replace(
        track__railpad_damping_ns_per_m=0.0,
        track__ballast_damping_ns_per_m=0.0,
        track__subgrade_damping_ns_per_m=0.0,
    ).track


def _dimensionless(d, track):
    # Symplectic similarity S = diag(s, 1/s): lengths in l, forces in EI/l^2, so that
    # the entries are O(1) and a round-off test is meaningful.
    l, ei = track.sleeper_spacing_m, track.rail_bending_stiffness_nm2
    s = np.array([np.sqrt(l**3 / ei), np.sqrt(l / ei)])
    scale = np.diag(np.concatenate([s, 1 / s]))
    return np.linalg.solve(scale, d @ scale)


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_undamped_transfer_matrix_is_symplectic(undamped_track, f_hz):
    d = _dimensionless(
        transfer_matrix(cell_matrices(undamped_track), 2 * np.pi * f_hz), undamped_track
    )
    j = symplectic_unit(2)
    # eq. 18; entries of D are O(1)-O(100) here, so round-off stays far below 1e-10
    np.testing.assert_allclose(d.T @ j @ d, j, atol=1e-10)


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_propagation_constants_come_in_reciprocal_pairs(undamped_track, f_hz):
    mu = np.linalg.eigvals(transfer_matrix(cell_matrices(undamped_track), 2 * np.pi * f_hz))
    # if mu is an eigenvalue of a symplectic D, so is 1/mu (section 3)
    for value in mu:
        assert np.min(np.abs(mu - 1 / value)) < 1e-8 * max(1.0, abs(1 / value))


def _direct_ring_response(track, m, f_hz, load_cell, offsets):
    # The same m cells assembled as a ring in physical coordinates, unit upward force
    # on the rail at the left node of load_cell, solved directly.
    mass, damping, stiffness = chain_matrices(track, m, periodic=True)
    w = 2 * np.pi * f_hz
    z = (stiffness - w**2 * mass + 1j * w * damping).tocsc()
    load = np.zeros(4 * m)
    load[4 * load_cell] = 1.0
    u = scipy.sparse.linalg.spsolve(z, load)
    rows = []
    for n in offsets:
        k = (load_cell + n) % m
        right = (k + 1) % m
        rows.append(u[[4 * k, 4 * k + 1, 4 * right, 4 * right + 1, 4 * k + 2, 4 * k + 3]])
    return np.array(rows)


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_floquet_reduction_reproduces_the_direct_ring_exactly(params, f_hz):
    m, offsets = 20, (0, 3, -5, 9)
    reduced = floquet_track(params.track, m)
    direct = _direct_ring_response(params.track, m, f_hz, load_cell=7, offsets=offsets)
    ours = np.array(
        [reduced.cell_response(np.array([2 * np.pi * f_hz]), 0.0, n)[0] for n in offsets]
    )
    # the same model in another basis: equal to round-off
    np.testing.assert_allclose(ours, direct, rtol=0, atol=1e-10 * np.abs(direct).max())


def test_floquet_modes_are_the_eigenfrequencies_of_the_ring(params):
    m = 12
    reduced = floquet_track(params.track, m)
    mass, _, stiffness = chain_matrices(params.track, m, periodic=True)
    ring = scipy.linalg.eigh(stiffness.toarray(), mass.toarray(), eigvals_only=True)
    np.testing.assert_allclose(np.sort(reduced.modal_stiffness.ravel()), ring, rtol=1e-9)


def test_static_point_receptance_converges_to_the_infinite_track(params):
    infinite = infinite_track_receptance(params.track, 0.0).real
    errors = [
        abs(
            floquet_track(params.track, m).cell_response(np.array([0.0]), 0.0, 0)[0, 0].real
            - infinite
        )
        / infinite
        for m in (4, 6, 10, 20)
    ]
    assert all(a > b for a, b in itertools.pairwise(errors))
    # statically the deflection decays like exp(-beta x), beta ~ 1.35/m: the ring images
    # of m = 20 cells (10.9 m away) add ~1e-6
    assert errors[-1] < 1e-5


def test_static_point_receptance_is_close_to_the_beam_on_elastic_foundation(params):
    t = params.track
    k_seat = 1 / (
        1 / t.railpad_stiffness_n_per_m
        + 1 / t.ballast_stiffness_n_per_m
        + 1 / t.subgrade_stiffness_n_per_m
    )
    k_foundation = k_seat / t.sleeper_spacing_m  # N/m per m of rail
    beta = (k_foundation / (4 * t.rail_bending_stiffness_nm2)) ** 0.25
    boef = beta / (2 * k_foundation)
    # discrete supports vs a continuous foundation: about 0.2 % apart at a sleeper
    assert infinite_track_receptance(t, 0.0).real == pytest.approx(boef, rel=0.01)


@pytest.mark.parametrize("f_hz", (50.0, 100.0, 500.0))
def test_damped_ring_receptance_tends_to_the_infinite_track(params, f_hz):
    # two different methods: Floquet sum over a ring vs decaying waves of D(w)
    w = 2 * np.pi * f_hz
    infinite = infinite_track_receptance(params.track, w)
    ring = floquet_track(params.track, 200).cell_response(np.array([w]), 0.0, 0)[0, 0]
    # 200 cells = 109 m: damped waves have decayed by many orders of magnitude
    assert abs(ring - infinite) < 1e-9 * abs(infinite)


def test_too_few_propagation_constants_are_refused(params):
    with pytest.raises(ValueError, match="m = 1"):
        floquet_track(params.track, 1)


def _pinned_pinned_eigenvalue(track):
    # Two cells closed into a ring hold the wave of Bloch phase pi: rail bending between
    # sleepers with nodes on the rail seats. With one Hermite element per bay its
    # frequency is exactly sqrt(120 EI / (rho A l^4)) (w = 0 at the nodes, theta_b = -theta_a).
    mass, damping, stiffness = (a.toarray() for a in chain_matrices(track, 2, periodic=True))
    n = mass.shape[0]
    state = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, damping)],
        ]
    )
    w_pp = np.sqrt(
        120.0
        * track.rail_bending_stiffness_nm2
        / (track.rail_mass_per_length_kg_per_m * track.sleeper_spacing_m**4)
    )
    eigenvalues = np.linalg.eigvals(state)
    return eigenvalues[np.argmin(np.abs(eigenvalues - 1j * w_pp))], w_pp


def test_pinned_pinned_mode_of_the_papers_track_has_no_damping_at_all(params):
    eigenvalue, w_pp = _pinned_pinned_eigenvalue(params.track)
    assert abs(eigenvalue) == pytest.approx(w_pp, rel=1e-12)
    # its nodes sit on the damped railpads, so nothing damps it (docs/design.md pitfall 4):
    # the real part is round-off of a 16x16 eigenproblem with entries up to ~1e8
    assert abs(eigenvalue.real) < 1e-9 * w_pp


def test_rail_stiffness_damping_gives_the_pinned_pinned_mode_its_loss_factor():
    from ridepsd.model.params import MONITOR_RAIL_LOSS_FACTOR, monitor_parameters

    track = monitor_parameters().track
    eigenvalue, w_pp = _pinned_pinned_eigenvalue(track)
    loss_factor = 2.0 * -eigenvalue.real / abs(eigenvalue)  # eta = 2 zeta
    # C = beta K on the rail: eta = omega beta exactly for a rail-only mode, i.e.
    # 0.02 scaled from 2 kHz to the mode's 1939 Hz
    assert loss_factor == pytest.approx(track.rail_stiffness_damping_s * abs(eigenvalue), rel=1e-9)
    assert loss_factor == pytest.approx(
        MONITOR_RAIL_LOSS_FACTOR * w_pp / (2 * np.pi * 2000.0), rel=1e-4
    )
