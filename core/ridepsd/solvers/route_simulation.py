"""Time-domain run of the vehicle along a route of any length (a moving track window).

The physics of :mod:`ridepsd.solvers.montecarlo` (10-dof vehicle on an open chain of
Hermite rail cells with sleepers and ballast, absorbing end zones, Newmark's average
acceleration, rank-4 Woodbury contact update), but for one long run with any speed
history: the track is a **window** of ``window_cells`` cells that follows the vehicle.
Whenever wheel 1 passes ``shift_cells`` beyond its start cell, the window moves forward
by ``shift_cells``: the state of every node is handed to the node ``shift_cells`` behind
it, the nodes that enter at the front start at rest, those at the back leave. The chain
is uniform, so its matrices (and the factorisation) are the same after a shift; the
left absorber then damps what was behind the vehicle, and the new front nodes are far
enough ahead (``clearance_m`` plus the absorber) that the track there is at rest.

The caller gives the positions of wheel 1 (from the speed) and the irregularity under
each wheel at every step, so routes, speed ramps and roughness changes are the caller's.
Checked against the fixed-track simulator (tests/test_physics_route.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from ridepsd.model.channels import channel
from ridepsd.model.params import ModelParameters
from ridepsd.model.track import hermite_shape_functions
from ridepsd.model.vehicle import (
    N_VEHICLE_DOF,
    WHEEL_DOFS,
    vehicle_channel_weights,
    vehicle_matrices,
)
from ridepsd.solvers.montecarlo import TrackRun, _track_matrices

__all__ = ["RouteWindow", "route_window", "simulate_route"]


@dataclass(frozen=True)
class RouteWindow:
    """The moving track window.

    Attributes
    ----------
    n_cells : int
        Cells of the window.
    absorber_cells : int
        Cells of each absorbing end zone.
    wheel1_start_cell : int
        Node under wheel 1 at the start (and after every shift, up to the shift).
    shift_cells : int
        How far the window moves at a time.
    """

    n_cells: int
    absorber_cells: int
    wheel1_start_cell: int
    shift_cells: int


def route_window(
    params: ModelParameters,
    clearance_m: float = 12.0,
    absorber_m: float = 15.0,
    shift_m: float = 10.0,
) -> RouteWindow:
    """A window holding the vehicle with ``clearance_m`` behind its last wheel and ahead
    of wheel 1 (plus the shift) inside the absorbers."""
    spacing = params.track.sleeper_spacing_m
    absorber = int(np.ceil(absorber_m / spacing))
    clearance = int(np.ceil(clearance_m / spacing))
    shift = max(int(np.ceil(shift_m / spacing)), 1)
    vehicle_cells = int(np.ceil(max(params.vehicle.wheel_offsets_m) / spacing))
    start = absorber + clearance + vehicle_cells
    n_cells = start + shift + clearance + absorber + 1
    return RouteWindow(int(n_cells), absorber, int(start), shift)


def simulate_route(
    params: ModelParameters,
    travel_m: np.ndarray,
    irregularity_m: np.ndarray,
    dt_s: float,
    channels: tuple[str, ...],
    *,
    window: RouteWindow | None = None,
    progress=None,
) -> np.ndarray:
    """Channel time histories of one run.

    Parameters
    ----------
    params : ModelParameters
    travel_m : ndarray, (n_steps + 1,)
        Distance wheel 1 has travelled at each step, m (non-decreasing; starts at 0 with
        wheel 1 above a node).
    irregularity_m : ndarray, (n_steps + 1, 4)
        Irregularity under each wheel at each step, m (upward positive, eq. 11).
    dt_s : float
        Time step, s.
    channels : tuple of str
        Vehicle, contact-force and wheel-1 track channels.
    window : RouteWindow, optional
    progress : callable, optional
        ``progress(fraction)`` now and then.

    Returns
    -------
    ndarray, (n_channels, n_steps + 1)
        Channel values (step 0: zero state).
    """
    travel = np.asarray(travel_m, dtype=float)
    r_all = np.asarray(irregularity_m, dtype=float)
    if travel.ndim != 1 or r_all.shape != (travel.size, 4):
        raise ValueError("travel_m (n,) and irregularity_m (n, 4) must match")
    if np.any(np.diff(travel) < 0):
        raise ValueError("travel_m must not decrease")
    window = window or route_window(params)
    spacing = params.track.sleeper_spacing_m
    k_h = params.contact_stiffness_n_per_m
    layout = TrackRun(
        0.0, 1, 0, 0, window.n_cells, window.wheel1_start_cell, window.absorber_cells, 0.0
    )
    mass_t, damping_t, stiffness_t = _track_matrices(params, layout)
    vehicle = vehicle_matrices(params.vehicle)
    n_t = mass_t.shape[0]
    n = n_t + N_VEHICLE_DOF
    mass = scipy.sparse.block_diag([mass_t, vehicle.mass], format="csr")
    damping = scipy.sparse.block_diag([damping_t, vehicle.damping], format="csr")
    stiffness = scipy.sparse.block_diag([stiffness_t, vehicle.stiffness], format="csr")
    dt = float(dt_s)
    a0, a1, a2 = 4.0 / dt**2, 2.0 / dt, 4.0 / dt
    lu = scipy.sparse.linalg.splu((stiffness + a0 * mass + a1 * damping).tocsc())
    n_nodes = window.n_cells + 1
    rail_dofs = np.concatenate([[4 * k, 4 * k + 1] for k in range(n_nodes)])
    wheel_dofs = n_t + np.array(WHEEL_DOFS)
    contact_dofs = np.concatenate([rail_dofs, wheel_dofs])
    unit = np.zeros((n, contact_dofs.size))
    unit[contact_dofs, np.arange(contact_dofs.size)] = 1.0
    inverse_columns = lu.solve(unit)
    column_of = {int(d): i for i, d in enumerate(contact_dofs)}
    offsets = -np.asarray(params.vehicle.wheel_offsets_m)
    # the shift as a permutation of the track dofs: dof d of node k <- node k + shift
    shift = window.shift_cells
    source = np.full(n_t, -1)
    for k in range(n_nodes - shift):
        for j in range(4):
            to, frm = 4 * k + j, 4 * (k + shift) + j
            if to < n_t and frm < n_t:
                source[to] = frm
    moved = source >= 0

    outputs = {
        name: vehicle_channel_weights(name, params.vehicle)
        for name in channels
        if channel(name).kind == "vehicle"
    }
    u = np.zeros(n)
    velocity = np.zeros(n)
    acceleration = np.zeros(n)
    origin = 0  # cells the window has moved
    out = np.zeros((len(channels), travel.size))
    for step in range(1, travel.size):
        cells_travelled = travel[step] / spacing
        if cells_travelled - origin >= shift:
            origin += shift
            for state in (u, velocity, acceleration):
                track = state[:n_t].copy()
                state[:n_t] = 0.0
                state[:n_t][moved] = track[source[moved]]
        vectors = []
        w = np.zeros((n, 4))
        w_inv = np.zeros((n, 4))
        for i in range(4):
            x_cells = window.wheel1_start_cell + (offsets[i] + travel[step]) / spacing - origin
            cell = int(np.floor(x_cells + 1e-9))
            zeta = min(max(x_cells - cell, 0.0), 1.0)
            dofs = [4 * cell, 4 * cell + 1, 4 * cell + 4, 4 * cell + 5]
            weights = hermite_shape_functions(zeta, spacing)
            vectors.append((dofs, weights, cell))
            w[dofs, i] = weights
            w[wheel_dofs[i], i] = -1.0
            cols = [column_of[d] for d in dofs]
            w_inv[:, i] = (
                inverse_columns[:, cols] @ weights - inverse_columns[:, column_of[wheel_dofs[i]]]
            )
        r = r_all[step]
        rhs = (
            -k_h * (w @ r)
            + mass @ (a0 * u + a2 * velocity + acceleration)
            + damping @ (a1 * u + velocity)
        )
        x = lu.solve(rhs)
        small = np.eye(4) / k_h + w.T @ w_inv
        u_next = x - w_inv @ np.linalg.solve(small, w.T @ x)
        acc_next = a0 * (u_next - u) - a2 * velocity - acceleration
        velocity = velocity + 0.5 * dt * (acceleration + acc_next)
        u, acceleration = u_next, acc_next
        forces = k_h * (w.T @ u + r)
        dofs1, weights1, cell1 = vectors[0]
        for row, name in enumerate(channels):
            spec = channel(name)
            if spec.kind == "vehicle":
                out[row, step] = outputs[name] @ acceleration[n_t : n_t + N_VEHICLE_DOF]
            elif spec.kind == "contact_force":
                out[row, step] = forces[spec.wheel]
            elif spec.kind == "rail":
                out[row, step] = weights1 @ acceleration[dofs1]
            elif spec.kind == "sleeper":
                out[row, step] = acceleration[4 * cell1 + 2]
            else:
                out[row, step] = acceleration[4 * cell1 + 3]
        if progress is not None and step % 5000 == 0:
            progress(step / (travel.size - 1))
    return out
