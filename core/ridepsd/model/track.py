"""The periodic track: one cell (fig. 3), its transfer matrix and the Floquet reduction.

Cell degrees of freedom (vertical positive up)::

    0 w_a   rail deflection at the left sleeper      1 theta_a  rail rotation there
    2 w_b   rail deflection at the right sleeper     3 theta_b  rail rotation there
    4 z_s   sleeper (under the left node)            5 z_b      ballast block

The rail between two sleepers is one Hermite Euler-Bernoulli element; the railpad joins
w_a and the sleeper, the ballast spring joins sleeper and ballast block, the subgrade
spring joins the ballast block to the ground. Every node of the chain therefore carries
one sleeper. Interface dofs are (w, theta) at either end; sleeper and ballast are
internal (eq. 16).

Floquet reduction (eqs. 19-25): with propagation constants mu_j = exp(i theta_j),
theta_j = 2 pi j / m (j = 0..m-1), cell k of an m-cell ring responds as
``y_k = (1/m) sum_j mu_j^k T_j Psi_j q_j`` (eq. 21), where T_j (6x4) imposes
y_b = mu_j y_a (eq. 19) and Psi_j are the mass-normalised eigenvectors of
eq. 22. Keeping all four Psi_j per theta_j, the reduced model *is* the ring of m cells
in another basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from ridepsd.model.params import TrackParameters

__all__ = [
    "BALLAST_DOF",
    "CELL_DOF",
    "PAPER_RING_CELLS",
    "RAIL_DOFS",
    "SLEEPER_DOF",
    "CellMatrices",
    "FloquetTrack",
    "RealRingBasis",
    "cell_matrices",
    "chain_matrices",
    "floquet_constraint",
    "floquet_track",
    "hermite_shape_functions",
    "infinite_track_receptance",
    "real_ring_basis",
    "symplectic_unit",
    "transfer_matrix",
]

# The paper's discretisation: m propagation constants (Floquet ring cells) per ring.
PAPER_RING_CELLS = 20

CELL_DOF = 6
RAIL_DOFS = (0, 1, 2, 3)
SLEEPER_DOF = 4
BALLAST_DOF = 5
_INTERFACE = 2  # (w, theta) at each end of the cell


@dataclass(frozen=True)
class CellMatrices:
    """Mass, damping and stiffness of one track cell, each (6, 6), SI units."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    length_m: float

    def dynamic_stiffness(self, angular_frequency_rad_s: float) -> np.ndarray:
        """K + i w C - w² M of the cell, (6, 6) complex."""
        w = angular_frequency_rad_s
        return self.stiffness - w**2 * self.mass + 1j * w * self.damping


def hermite_shape_functions(zeta: np.ndarray, length_m: float) -> np.ndarray:
    """Hermite cubic shape functions N(zeta) of the rail element (eq. 28).

    Parameters
    ----------
    zeta : array_like
        Natural coordinate(s) in [0, 1] along the element (0 = left sleeper).
    length_m : float
        Element length l (sleeper spacing), m.

    Returns
    -------
    ndarray, shape zeta.shape + (4,)
        Weights of (w_a, theta_a, w_b, theta_b): w(zeta) = N(zeta) @ rail dofs.
    """
    z = np.asarray(zeta, dtype=float)
    return np.stack(
        [
            1.0 - 3.0 * z**2 + 2.0 * z**3,
            length_m * (z - 2.0 * z**2 + z**3),
            3.0 * z**2 - 2.0 * z**3,
            length_m * (-(z**2) + z**3),
        ],
        axis=-1,
    )


def cell_matrices(track: TrackParameters) -> CellMatrices:
    """Mass, damping and stiffness of the cell of fig. 3 (eq. 15)."""
    l = track.sleeper_spacing_m
    ei = track.rail_bending_stiffness_nm2
    rho_a = track.rail_mass_per_length_kg_per_m
    beam_k = (
        ei
        / l**3
        * np.array(
            [
                [12.0, 6.0 * l, -12.0, 6.0 * l],
                [6.0 * l, 4.0 * l**2, -6.0 * l, 2.0 * l**2],
                [-12.0, -6.0 * l, 12.0, -6.0 * l],
                [6.0 * l, 2.0 * l**2, -6.0 * l, 4.0 * l**2],
            ]
        )
    )
    # Consistent mass of the Hermite element, rho*A*l/420 * [...]
    beam_m = (
        rho_a
        * l
        / 420.0
        * np.array(
            [
                [156.0, 22.0 * l, 54.0, -13.0 * l],
                [22.0 * l, 4.0 * l**2, 13.0 * l, -3.0 * l**2],
                [54.0, 13.0 * l, 156.0, -22.0 * l],
                [-13.0 * l, -3.0 * l**2, -22.0 * l, 4.0 * l**2],
            ]
        )
    )
    mass = np.zeros((CELL_DOF, CELL_DOF))
    stiffness = np.zeros((CELL_DOF, CELL_DOF))
    damping = np.zeros((CELL_DOF, CELL_DOF))
    mass[:4, :4] = beam_m
    stiffness[:4, :4] = beam_k
    # Viscous rail damping per unit length, distributed like the rail mass.
    damping[:4, :4] = track.rail_damping_ns_per_m2 / rho_a * beam_m
    damping[:4, :4] += track.rail_stiffness_damping_s * beam_k
    mass[SLEEPER_DOF, SLEEPER_DOF] = track.sleeper_mass_kg
    mass[BALLAST_DOF, BALLAST_DOF] = track.ballast_mass_kg

    def spring(a: int, b: int | None, k: float, c: float) -> None:
        vector = np.zeros(CELL_DOF)
        vector[a] = 1.0
        if b is not None:
            vector[b] = -1.0
        stiffness[:] += k * np.outer(vector, vector)
        damping[:] += c * np.outer(vector, vector)

    spring(0, SLEEPER_DOF, track.railpad_stiffness_n_per_m, track.railpad_damping_ns_per_m)
    spring(
        SLEEPER_DOF, BALLAST_DOF, track.ballast_stiffness_n_per_m, track.ballast_damping_ns_per_m
    )
    spring(BALLAST_DOF, None, track.subgrade_stiffness_n_per_m, track.subgrade_damping_ns_per_m)
    return CellMatrices(mass=mass, damping=damping, stiffness=stiffness, length_m=l)


def symplectic_unit(n: int) -> np.ndarray:
    """J_n of eq. 18, shape (2n, 2n)."""
    eye = np.eye(n)
    zero = np.zeros((n, n))
    return np.block([[zero, eye], [-eye, zero]])


def _condensed_interface_stiffness(cell: CellMatrices, w: float) -> np.ndarray:
    """Dynamic stiffness of the cell condensed onto (w_a, theta_a, w_b, theta_b)."""
    z = cell.dynamic_stiffness(w)
    outer, inner = list(RAIL_DOFS), [SLEEPER_DOF, BALLAST_DOF]
    z_oo = z[np.ix_(outer, outer)]
    z_oi = z[np.ix_(outer, inner)]
    z_io = z[np.ix_(inner, outer)]
    z_ii = z[np.ix_(inner, inner)]
    return z_oo - z_oi @ np.linalg.solve(z_ii, z_io)


def transfer_matrix(cell: CellMatrices, angular_frequency_rad_s: float) -> np.ndarray:
    """Transfer matrix D(w) of eq. 17: state (y, p) at the left end -> right end, (4, 4).

    ``p_a`` is the force applied to the cell at its left end and ``p_b`` the force the
    cell passes on at its right end (eq. 16: the cell's load is (p_a, -p_b)). Without
    damping and for real w the result is symplectic (eq. 18).
    """
    z = _condensed_interface_stiffness(cell, angular_frequency_rad_s)
    n = _INTERFACE
    z_aa, z_ab, z_ba, z_bb = z[:n, :n], z[:n, n:], z[n:, :n], z[n:, n:]
    z_ab_inv = np.linalg.inv(z_ab)
    return np.block(
        [
            [-z_ab_inv @ z_aa, z_ab_inv],
            [-z_ba + z_bb @ z_ab_inv @ z_aa, -z_bb @ z_ab_inv],
        ]
    )


def infinite_track_receptance(track: TrackParameters, angular_frequency_rad_s: float) -> complex:
    """Rail point receptance at a sleeper of the *infinite* periodic track, m/N.

    Independent of the Floquet ring: the state (y, p) to the right of the loaded node is
    a combination of the two waves that decay to the right (|mu| < 1), to its left of
    the two that decay to the left (|mu| > 1); the load makes the force jump.
    Requires no wave with |mu| = 1 (true with foundation damping or at w = 0).
    """
    cell = cell_matrices(track)
    d = transfer_matrix(cell, angular_frequency_rad_s)
    mu, vectors = np.linalg.eig(d)
    order = np.argsort(np.abs(mu))
    decaying_right = vectors[:, order[:2]]
    decaying_left = vectors[:, order[2:]]
    jump = np.array([0.0, 0.0, 1.0, 0.0])  # unit upward force on w at the node
    coefficients = np.linalg.solve(np.hstack([decaying_right, -decaying_left]), jump)
    state_right = decaying_right @ coefficients[:2]
    return complex(state_right[0])


@dataclass(frozen=True)
class FloquetTrack:
    """Floquet-reduced track of m propagation constants (eqs. 19-25).

    Attributes
    ----------
    theta : ndarray, (m,)
        Propagation angles 2 pi j / m, rad.
    mu : ndarray, (m,)
        Propagation constants exp(i theta).
    cell_basis : ndarray, (m, 6, 4) complex
        T_j Psi_j: cell dofs of the loaded cell per modal coordinate q_j (eqs. 19-20).
    modal_stiffness : ndarray, (m, 4)
        Omega_j² of eq. 22 (mass-normalised modes, so the modal mass is I), 1/s².
    modal_damping : ndarray, (m, 4, 4) complex
        Psi_j^H T_j^H C T_j Psi_j (eq. 24), 1/s. Not diagonal in general.
    length_m : float
        Cell length (sleeper spacing), m.
    """

    theta: np.ndarray
    mu: np.ndarray
    cell_basis: np.ndarray
    modal_stiffness: np.ndarray
    modal_damping: np.ndarray
    length_m: float

    @property
    def m(self) -> int:
        """Number of propagation constants (cells of the equivalent ring)."""
        return self.theta.size

    def load_vector(self, zeta: float) -> np.ndarray:
        """Modal force of a unit upward point force on the rail at zeta of cell 0, (m, 4).

        Psi_j^H T_j^H N(zeta) (eq. 23 with eq. 28's load N(zeta) f).
        """
        nodal = np.zeros(CELL_DOF)
        nodal[:4] = hermite_shape_functions(zeta, self.length_m)
        return np.einsum("jdk,d->jk", self.cell_basis.conj(), nodal)

    def cell_operator(self, cell_offset: int) -> np.ndarray:
        """(1/m) mu_j^n T_j Psi_j: cell-n dofs from modal coordinates, (m, 6, 4) (eq. 21)."""
        phase = self.mu**cell_offset / self.m
        return phase[:, None, None] * self.cell_basis

    def modal_receptance(self, angular_frequency_rad_s: np.ndarray) -> np.ndarray:
        """(Omega² - w² I + i w C_modal)^-1 per frequency and theta: (n_freq, m, 4, 4)."""
        w = np.asarray(angular_frequency_rad_s, dtype=float)[:, None, None, None]
        eye = np.eye(4)
        dynamic = (
            self.modal_stiffness[None, :, :, None] * eye
            - w**2 * eye
            + 1j * w * self.modal_damping[None]
        )
        return np.linalg.inv(dynamic)

    def cell_response(
        self, angular_frequency_rad_s: np.ndarray, load_zeta: float, cell_offset: int
    ) -> np.ndarray:
        """Dofs of cell ``cell_offset`` per unit upward rail force at ``load_zeta`` of cell 0.

        Returns (n_freq, 6) complex, m/N (rad/N for rotations).
        """
        receptance = self.modal_receptance(angular_frequency_rad_s)
        modal = np.einsum("fjkl,jl->fjk", receptance, self.load_vector(load_zeta))
        return np.einsum("jdk,fjk->fd", self.cell_operator(cell_offset), modal)


def floquet_constraint(mu: complex) -> np.ndarray:
    """T_j of eq. 19 for the propagation constant ``mu`` = exp(i theta_j): (6, 4) complex.

    Maps the reduced coordinates (w_a, theta_a, sleeper, ballast) of a cell to its six
    dofs, with the right rail node y_b = mu y_a.
    """
    t_j = np.zeros((CELL_DOF, 4), dtype=complex)
    t_j[0, 0] = t_j[1, 1] = 1.0
    t_j[2, 0] = t_j[3, 1] = mu  # y_b = mu_j y_a (eq. 19)
    t_j[SLEEPER_DOF, 2] = t_j[BALLAST_DOF, 3] = 1.0
    return t_j


def floquet_track(track: TrackParameters, m: int) -> FloquetTrack:
    """Floquet reduction of the periodic track with ``m`` propagation constants."""
    if not isinstance(m, int | np.integer) or m < 2:
        raise ValueError(f"m = {m!r}: the number of propagation constants must be an integer >= 2")
    cell = cell_matrices(track)
    theta = 2.0 * np.pi * np.arange(m) / m
    mu = np.exp(1j * theta)
    basis = np.zeros((m, CELL_DOF, 4), dtype=complex)
    stiffness = np.zeros((m, 4))
    damping = np.zeros((m, 4, 4), dtype=complex)
    for j in range(m):
        t_j = floquet_constraint(mu[j])
        m_j = t_j.conj().T @ cell.mass @ t_j
        k_j = t_j.conj().T @ cell.stiffness @ t_j
        c_j = t_j.conj().T @ cell.damping @ t_j
        omega2, psi = scipy.linalg.eigh(k_j, m_j)  # eq. 22, Psi^H M_j Psi = I
        basis[j] = t_j @ psi
        stiffness[j] = omega2
        damping[j] = psi.conj().T @ c_j @ psi  # eq. 24
    return FloquetTrack(
        theta=theta,
        mu=mu,
        cell_basis=basis,
        modal_stiffness=stiffness,
        modal_damping=damping,
        length_m=cell.length_m,
    )


def chain_matrices(track: TrackParameters, n_cells: int, periodic: bool):
    """Assembled FE matrices of a chain of ``n_cells`` cells (sparse CSR).

    Global dofs: node k has (w, theta) at 4k, 4k+1, its sleeper and ballast at 4k+2,
    4k+3. A ring (``periodic=True``) has n_cells nodes, cell n_cells-1 closing onto
    node 0; an open chain has n_cells + 1 nodes, the last with a rail node only and no
    sleeper (its dofs 4 n_cells + 2, +3 are kept, massless-free, and removed here).

    Returns
    -------
    (mass, damping, stiffness) : tuple of scipy.sparse.csr_matrix
    """
    cell = cell_matrices(track)
    n_nodes = n_cells if periodic else n_cells + 1
    rows, cols, values = ([], [], []), ([], [], []), ([], [], [])
    for k in range(n_cells):
        right = (k + 1) % n_nodes
        dofs = np.array([4 * k, 4 * k + 1, 4 * right, 4 * right + 1, 4 * k + 2, 4 * k + 3])
        r, c = np.meshgrid(dofs, dofs, indexing="ij")
        for index, matrix in enumerate((cell.mass, cell.damping, cell.stiffness)):
            rows[index].append(r.ravel())
            cols[index].append(c.ravel())
            values[index].append(matrix.ravel())
    size = 4 * n_nodes
    keep = np.arange(size) if periodic else np.arange(size - 2)
    result = []
    for index in range(3):
        assembled = scipy.sparse.coo_matrix(
            (
                np.concatenate(values[index]),
                (np.concatenate(rows[index]), np.concatenate(cols[index])),
            ),
            shape=(size, size),
        ).tocsr()
        result.append(assembled[keep][:, keep])
    return tuple(result)


@dataclass(frozen=True)
class RealRingBasis:
    """Real Floquet basis of an m-cell ring, for time-domain work (docs/design.md pitfall 3).

    The complex Floquet modes of theta_j and theta_{m-j} are conjugate; their real and
    imaginary parts (times sqrt 2) span the same space with real coefficients. Together
    with the real modes of theta = 0 and theta = pi they form a real basis of the ring
    in which the mass is the identity, the stiffness is diagonal (Omega² of eq. 22) and
    the damping is block diagonal with 8x8 blocks. Block 0 holds the theta = 0 and
    theta = pi modes, block b (1 <= b < m/2) the real and imaginary parts of theta_b.

    Attributes
    ----------
    modes : ndarray, (4m, 4m)
        Physical ring dofs (node k: w, theta, z_s, z_b at 4k..4k+3) per modal coordinate.
    modal_stiffness : ndarray, (4m,)
        Omega², 1/s².
    damping_blocks : ndarray, (m/2, 8, 8)
        Modal damping, 1/s.
    shift : ndarray, (4m, 4m)
        Orthogonal map of modal coordinates when the frame moves one cell forward
        (new node k = old node k + 1); exact re-referencing (docs/design.md pitfall 1).
    length_m : float
        Cell length, m.
    """

    modes: np.ndarray
    modal_stiffness: np.ndarray
    damping_blocks: np.ndarray
    shift: np.ndarray
    length_m: float

    @property
    def m(self) -> int:
        """Number of cells of the ring."""
        return self.modes.shape[0] // 4

    def rail_row(self, position_cells: float) -> np.ndarray:
        """Rail deflection at a frame position (in cells from node 0) per modal coordinate.

        Uses the Hermite shape functions of the cell holding the position; continuous
        across nodes. Returns (4m,).
        """
        cell = int(np.floor(position_cells + 1e-12))
        zeta = min(max(position_cells - cell, 0.0), 1.0)
        left, right = cell % self.m, (cell + 1) % self.m
        rows = [4 * left, 4 * left + 1, 4 * right, 4 * right + 1]
        return hermite_shape_functions(zeta, self.length_m) @ self.modes[rows]

    def node_row(self, node: int, local_dof: int) -> np.ndarray:
        """Physical dof ``local_dof`` (0 w, 1 theta, 2 sleeper, 3 ballast) of a node, (4m,)."""
        return self.modes[4 * (node % self.m) + local_dof]


def real_ring_basis(track: TrackParameters, m: int) -> RealRingBasis:
    """Real Floquet basis of an ``m``-cell ring (m even, >= 4); see :class:`RealRingBasis`."""
    if not isinstance(m, int | np.integer) or m < 4 or m % 2:
        raise ValueError(f"m = {m!r}: the moving model needs an even m >= 4")
    cell = cell_matrices(track)
    nodes = np.arange(m)
    left = [0, 1, SLEEPER_DOF, BALLAST_DOF]  # cell dofs that belong to its left node
    columns = []

    def modes_of(j: int, real: bool) -> list[np.ndarray]:
        mu = np.exp(2j * np.pi * j / m)
        t_j = floquet_constraint(mu)
        if real:
            t_j = t_j.real
        m_j = t_j.conj().T @ cell.mass @ t_j
        k_j = t_j.conj().T @ cell.stiffness @ t_j
        _, psi = scipy.linalg.eigh(k_j, m_j)  # eq. 22
        shapes = (t_j @ psi)[left]  # (4 node dofs, 4 modes)
        wave = mu**nodes / np.sqrt(m)  # eq. 21 with a unitary 1/sqrt(m)
        full = (wave[:, None, None] * shapes[None]).reshape(4 * m, 4)
        if real:
            return [full.real[:, r] for r in range(4)]
        return [np.sqrt(2) * full.real[:, r] for r in range(4)] + [
            np.sqrt(2) * full.imag[:, r] for r in range(4)
        ]

    columns += modes_of(0, real=True) + modes_of(m // 2, real=True)
    for j in range(1, m // 2):
        columns += modes_of(j, real=False)
    modes = np.column_stack(columns)
    mass, damping, stiffness = (a.toarray() for a in chain_matrices(track, m, periodic=True))
    modal_stiffness = np.diag(modes.T @ stiffness @ modes).copy()
    modal_damping = modes.T @ damping @ modes
    blocks = np.stack([modal_damping[8 * b : 8 * b + 8, 8 * b : 8 * b + 8] for b in range(m // 2)])
    forward = np.roll(np.eye(4 * m), 4, axis=1)  # (S y)_k = y_{k+1}
    shift = modes.T @ mass @ forward @ modes
    return RealRingBasis(
        modes=modes,
        modal_stiffness=modal_stiffness,
        damping_blocks=blocks,
        shift=shift,
        length_m=cell.length_m,
    )
