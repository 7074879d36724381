"""Time-domain run of the vehicle along a route of any length (a moving track window).

The physics of :mod:`ridepsd.solvers.montecarlo` (10-dof vehicle on an open chain of
Hermite rail cells with sleepers and ballast, absorbing end zones, Newmark's average
acceleration, rank-4 Woodbury contact update: the same step,
:class:`ridepsd.solvers.montecarlo.ContactNewmark`), but for one long run with any speed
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

from ridepsd.model.params import ModelParameters
from ridepsd.solvers.montecarlo import ContactNewmark, TrackRun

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
    layout = TrackRun(
        0.0, 1, 0, 0, window.n_cells, window.wheel1_start_cell, window.absorber_cells, 0.0
    )
    system = ContactNewmark(params, layout, dt_s, tuple(channels))
    n_t = system.n_t
    # the shift as a permutation of the track dofs: dof d of node k <- node k + shift
    shift = window.shift_cells
    source = np.arange(n_t) + 4 * shift
    moved = source < n_t
    u = np.zeros(system.n)
    velocity = np.zeros(system.n)
    acceleration = np.zeros(system.n)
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
        contact = system.contact(window.wheel1_start_cell + cells_travelled - origin)
        r = r_all[step]
        u, velocity, acceleration = system.step(contact, r, u, velocity, acceleration)
        out[:, step] = system.channel_values(contact, r, u, acceleration)
        if progress is not None and step % 5000 == 0:
            progress(step / (travel.size - 1))
    return out
