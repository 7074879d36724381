"""The real Floquet basis of a ring: the same ring in another (real) basis."""

import numpy as np
import pytest

from ridepsd.model.track import chain_matrices, real_ring_basis

M_CELLS = 12


@pytest.fixture(scope="module")
def ring(params):
    basis = real_ring_basis(params.track, M_CELLS)
    mass, damping, stiffness = (a.toarray() for a in chain_matrices(params.track, M_CELLS, True))
    return basis, mass, damping, stiffness


def test_modes_are_mass_orthonormal_and_diagonalise_the_stiffness(ring):
    basis, mass, _, stiffness = ring
    modes = basis.modes
    np.testing.assert_allclose(modes.T @ mass @ modes, np.eye(4 * M_CELLS), atol=1e-12)
    projected = modes.T @ stiffness @ modes
    np.testing.assert_allclose(
        projected, np.diag(basis.modal_stiffness), atol=1e-12 * np.abs(projected).max()
    )


def test_damping_lives_in_the_8x8_blocks(ring):
    basis, _, damping, _ = ring
    projected = basis.modes.T @ damping @ basis.modes
    # different propagation constants are orthogonal for any periodic matrix
    mask = np.kron(np.eye(M_CELLS // 2), np.ones((8, 8)))
    assert np.abs(projected * (1 - mask)).max() < 1e-12 * np.abs(projected).max()
    for b, block in enumerate(basis.damping_blocks):
        np.testing.assert_allclose(block, projected[8 * b : 8 * b + 8, 8 * b : 8 * b + 8])


def test_frame_shift_is_orthogonal_and_moves_every_point_one_cell(ring):
    basis = ring[0]
    np.testing.assert_allclose(basis.shift.T @ basis.shift, np.eye(4 * M_CELLS), atol=1e-12)
    # the rail at frame position p + 1 before the shift is the rail at p after it
    for p in (0.0, 0.3, 4.596, 11.9):
        np.testing.assert_allclose(
            basis.rail_row(p + 1.0), basis.rail_row(p) @ basis.shift, atol=1e-12
        )


def test_rail_row_is_continuous_across_a_node(ring):
    basis = ring[0]
    np.testing.assert_allclose(basis.rail_row(3.0 - 1e-13), basis.rail_row(3.0), atol=1e-11)


def test_odd_or_small_m_is_refused(params):
    with pytest.raises(ValueError, match="even m"):
        real_ring_basis(params.track, 7)
