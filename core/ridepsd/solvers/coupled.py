"""The time-periodic coupled vehicle-track system of one speed (eqs. 26-38).

Unknowns ``u = (y_v, q_1, ..., q_R)``: the 10 vehicle dofs and the real Floquet
coordinates of R track rings (:class:`ridepsd.model.track.RealRingBasis`, m cells each; mass
I, stiffness diag(Omega²), damping in 8x8 blocks). Each ring has a frame whose node 0
is the sleeper at the start of its anchor wheel's bay at t = 0; during one period
T = l / v every wheel moves one cell forward in every frame,

    p_ir(t) = x_i(0) / l - origin_r + t / T        (zeta_i(t) = zeta_i(0) + v t / l)

and at t = T each frame is moved one cell forward by the exact orthogonal map
``RealRingBasis.shift`` (docs/design.md pitfall 1).

Contact (eq. 30), compression positive, irregularity g_i at wheel i:

    f_i = k_h (alpha_i(t) . u + g_i),  alpha_i = -e_wheel_i + sum_r c_r(p_ir(t))

where the sum runs over the rings that wheel i *observes* (eqs. 31-32: the rings loaded
by wheels within the influence range). The force acts up on the wheel and down on the
rail of the ring the wheel *loads*: ``M u'' + C u' + K0 u = sum_i beta_i f_i`` with
``beta_i = e_wheel_i - c_load(p)``. Hence the periodic stiffness of eq. 35 is
``K(t) = K0 - k_h beta(t) alpha(t)^T``: a rank-4 change of a constant matrix, and the
load is ``k_h beta(t) g(t)``.

Ring layouts (``ring_layout``):

- ``per_wheel``: the paper's eq. 31-32 literally: ring i is loaded by wheel i alone and
  observed by wheel i and its bogie partner (4 rings).
- ``per_bogie``: one ring per bogie loaded by both of its wheels (2 rings). By linearity
  this is the same model (the superposition of eq. 31 done inside one ring); the tests
  show both layouts agree to round-off. It halves the state, so it is the default.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ridepsd.model.channels import channel
from ridepsd.model.geometry import wheel_positions
from ridepsd.model.params import ModelParameters
from ridepsd.model.track import PAPER_RING_CELLS, RealRingBasis, real_ring_basis
from ridepsd.model.vehicle import (
    N_VEHICLE_DOF,
    WHEEL_DOFS,
    vehicle_channel_weights,
    vehicle_matrices,
)

__all__ = ["RING_LAYOUTS", "BlockOperator", "CoupledSystem", "coupled_system"]

RING_LAYOUTS = ("per_bogie", "per_wheel")
_SLEEPER_LOCAL, _BALLAST_LOCAL = 2, 3


@dataclass(frozen=True)
class BlockOperator:
    """Block-diagonal matrix: a dense vehicle block and 8x8 ring blocks.

    ``vehicle`` (10, 10); ``rings`` (n_blocks, 8, 8) for the ring coordinates that follow
    the vehicle dofs in ``u``.
    """

    vehicle: np.ndarray
    rings: np.ndarray

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Matrix times ``x`` of shape (n, n_columns)."""
        out = np.empty_like(x)
        n_v = self.vehicle.shape[0]
        out[:n_v] = self.vehicle @ x[:n_v]
        ring = x[n_v:].reshape(self.rings.shape[0], 8, -1)
        out[n_v:] = np.matmul(self.rings, ring).reshape(-1, x.shape[1])
        return out

    def inverse(self) -> BlockOperator:
        """Block-wise inverse."""
        return BlockOperator(np.linalg.inv(self.vehicle), np.linalg.inv(self.rings))

    def dense(self) -> np.ndarray:
        """The full (n, n) matrix (for tests and small checks)."""
        n_v = self.vehicle.shape[0]
        n = n_v + 8 * self.rings.shape[0]
        out = np.zeros((n, n))
        out[:n_v, :n_v] = self.vehicle
        for b, block in enumerate(self.rings):
            s = n_v + 8 * b
            out[s : s + 8, s : s + 8] = block
        return out

    def combine(self, other: BlockOperator, a: float, b: float) -> BlockOperator:
        """a * self + b * other."""
        return BlockOperator(a * self.vehicle + b * other.vehicle, a * self.rings + b * other.rings)


@dataclass(frozen=True)
class CoupledSystem:
    """The coupled system of one speed sampled at the s + 1 instants t_k = k T / s.

    Attributes
    ----------
    speed_mps, period_s : float
        Speed v (m/s) and period T = l / v (s).
    steps : int
        s, time steps per period.
    mass, damping, stiffness : BlockOperator
        Constant M, C, K0 (SI units; ring coordinates are mass normalised).
    contact_stiffness_n_per_m : float
        k_h.
    alpha, beta : ndarray, (s + 1, n, 4)
        Contact functionals and load distributions of the 4 wheels at each instant.
    ring_shift : ndarray, (4m, 4m)
        Frame shift of one ring's coordinates at t = T.
    n_rings : int
    basis : RealRingBasis
    observed_rings : tuple of tuple of int
        Rings observed by each wheel.
    sleeper_nodes : tuple of int
        Per observed ring of wheel 1: frame node of the sleeper under wheel 1 at t = 0.
    wheel_lags_s : ndarray, (4,)
        Irregularity time lags t_i of eq. 13, s.
    ring_layout : str
    vehicle_parameters : VehicleParameters
        (for the channels at a position on the car body)
    """

    speed_mps: float
    period_s: float
    steps: int
    mass: BlockOperator
    damping: BlockOperator
    stiffness: BlockOperator
    contact_stiffness_n_per_m: float
    alpha: np.ndarray
    beta: np.ndarray
    ring_shift: np.ndarray
    n_rings: int
    basis: RealRingBasis
    observed_rings: tuple
    wheel_positions_cells: tuple
    wheel_lags_s: np.ndarray
    ring_layout: str
    vehicle_parameters: object

    @property
    def n_dof(self) -> int:
        """Size of u: 10 + R * 4m."""
        return self.alpha.shape[1]

    @property
    def n_state(self) -> int:
        """Size of the state (u, u'): 2 n_dof."""
        return 2 * self.n_dof

    @property
    def time_step_s(self) -> float:
        """Delta t = T / s."""
        return self.period_s / self.steps

    def ring_slice(self, ring: int) -> slice:
        """Rows of ring ``ring``'s coordinates in u."""
        n_ring = self.basis.modes.shape[1]
        start = N_VEHICLE_DOF + ring * n_ring
        return slice(start, start + n_ring)

    def shift_state(self, x: np.ndarray) -> np.ndarray:
        """Apply the frame shift at t = T to states x of shape (2n, n_columns)."""
        out = x.copy()
        n = self.n_dof
        for part in (0, n):
            for r in range(self.n_rings):
                rows = self.ring_slice(r)
                rows = slice(rows.start + part, rows.stop + part)
                out[rows] = self.ring_shift @ x[rows]
        return out

    @cached_property
    def _dense(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """1 / diag(M), K0 and C as dense arrays (for the output operators)."""
        return 1.0 / np.diag(self.mass.dense()), self.stiffness.dense(), self.damping.dense()

    def output_operator(self, k: int, channels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Outputs at instant k: ``y = O @ (u, u') + D @ g`` (accelerations from eq. 35).

        Returns O (n_channels, 2n) and D (n_channels, 4).
        """
        n = self.n_dof
        k_h = self.contact_stiffness_n_per_m
        alpha, beta = self.alpha[k], self.beta[k]
        inverse_mass, stiffness, damping = self._dense
        o = np.zeros((len(channels), 2 * n))
        d = np.zeros((len(channels), 4))
        for row, name in enumerate(channels):
            spec = channel(name)
            if spec.kind == "contact_force":
                i = spec.wheel
                o[row, :n] = k_h * alpha[:, i]
                d[row, i] = k_h
                continue
            rho = self._acceleration_row(name, k)
            weighted = rho * inverse_mass
            # u'' = M^-1 (-K0 u - C u' + k_h beta (alpha^T u + g))
            o[row, :n] = -weighted @ stiffness + k_h * (weighted @ beta) @ alpha.T
            o[row, n:] = -weighted @ damping
            d[row] = k_h * weighted @ beta
        return o, d

    def _acceleration_row(self, name: str, k: int) -> np.ndarray:
        rho = np.zeros(self.n_dof)
        kind = channel(name).kind
        if kind == "vehicle":
            rho[:N_VEHICLE_DOF] = vehicle_channel_weights(name, self.vehicle_parameters)
            return rho
        tau = k / self.steps
        for r in self.observed_rings[0]:
            rows = self.ring_slice(r)
            if kind == "rail":
                rho[rows] += self.basis.rail_row(self.wheel_positions_cells[0][r] + tau)
            else:
                local = _SLEEPER_LOCAL if kind == "sleeper" else _BALLAST_LOCAL
                node = int(np.floor(self.wheel_positions_cells[0][r] + 1e-12))
                rho[rows] += self.basis.node_row(node, local)
        return rho


def coupled_system(
    params: ModelParameters,
    speed_mps: float,
    steps: int,
    m: int = PAPER_RING_CELLS,
    ring_layout: str = "per_bogie",
) -> CoupledSystem:
    """Build the coupled system of one speed (see the module docstring).

    Parameters
    ----------
    params : ModelParameters
    speed_mps : float
        Speed, m/s (> 0).
    steps : int
        Time steps per period s (>= 8).
    m : int
        Cells of each ring (even, >= 4).
    ring_layout : {'per_bogie', 'per_wheel'}
    """
    if not speed_mps > 0.0 or not np.isfinite(speed_mps):
        raise ValueError(f"speed_mps = {speed_mps!r}: must be a finite speed > 0 m/s")
    if not isinstance(steps, int | np.integer) or steps < 8:
        raise ValueError(f"steps = {steps!r}: need an integer >= 8 time steps per period")
    if ring_layout not in RING_LAYOUTS:
        raise ValueError(f"ring_layout = {ring_layout!r}; allowed: {', '.join(RING_LAYOUTS)}")
    basis = real_ring_basis(params.track, m)
    wheels = wheel_positions(params)
    spacing = params.track.sleeper_spacing_m
    if ring_layout == "per_bogie":
        load_ring = (0, 0, 1, 1)
        origins = (int(wheels.bay[0]), int(wheels.bay[2]))
        observed = tuple((load_ring[i],) for i in range(4))
    else:
        load_ring = (0, 1, 2, 3)
        origins = tuple(int(b) for b in wheels.bay)
        observed = tuple(tuple(k for k in range(4) if wheels.coupled[i, k]) for i in range(4))
    n_rings = len(origins)
    n_ring = 4 * m
    n = N_VEHICLE_DOF + n_rings * n_ring
    positions = tuple(
        {r: float(wheels.x_m[i] / spacing - origins[r]) for r in range(n_rings)} for i in range(4)
    )

    vehicle = vehicle_matrices(params.vehicle)
    blocks = n_rings * (m // 2)
    eye_blocks = np.broadcast_to(np.eye(8), (blocks, 8, 8)).copy()
    omega2 = np.tile(basis.modal_stiffness, n_rings).reshape(blocks, 8)
    mass = BlockOperator(vehicle.mass, eye_blocks)
    damping = BlockOperator(vehicle.damping, np.tile(basis.damping_blocks, (n_rings, 1, 1)))
    stiffness = BlockOperator(vehicle.stiffness, omega2[:, :, None] * np.eye(8))

    alpha = np.zeros((steps + 1, n, 4))
    beta = np.zeros((steps + 1, n, 4))
    for k in range(steps + 1):
        tau = k / steps
        for i in range(4):
            alpha[k, WHEEL_DOFS[i], i] = -1.0
            beta[k, WHEEL_DOFS[i], i] = 1.0
            for r in observed[i]:
                rows = slice(N_VEHICLE_DOF + r * n_ring, N_VEHICLE_DOF + (r + 1) * n_ring)
                alpha[k, rows, i] += basis.rail_row(positions[i][r] + tau)
            r = load_ring[i]
            rows = slice(N_VEHICLE_DOF + r * n_ring, N_VEHICLE_DOF + (r + 1) * n_ring)
            beta[k, rows, i] -= basis.rail_row(positions[i][r] + tau)
    return CoupledSystem(
        speed_mps=float(speed_mps),
        period_s=spacing / speed_mps,
        steps=int(steps),
        mass=mass,
        damping=damping,
        stiffness=stiffness,
        contact_stiffness_n_per_m=params.contact_stiffness_n_per_m,
        alpha=alpha,
        beta=beta,
        ring_shift=basis.shift,
        n_rings=n_rings,
        basis=basis,
        observed_rings=observed,
        wheel_positions_cells=positions,
        wheel_lags_s=wheels.time_lags_s(speed_mps),
        ring_layout=ring_layout,
        vehicle_parameters=params.vehicle,
    )
