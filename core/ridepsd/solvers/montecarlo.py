"""Monte-Carlo reference in the time domain (the paper's section 6.1).

Built to share none of the moving-vehicle solver's shortcuts: no Floquet basis, no ring,
no periodic state transition. The vehicle (10 dofs) rolls along a **long physical FE
track** (an open chain of Hermite rail cells with their sleepers and ballast blocks, in
physical coordinates) whose two end zones carry a graded extra rail damping that absorbs
outgoing waves. The four contact springs sit at the moving wheel positions with the rail
shape functions of the cell under each wheel (symmetric: one track carries all wheels).

Integration: Newmark's average-acceleration rule with the acceleration carried as state,
time step dt = T / s (T = l / v) so that wheel 1 stands above a sleeper every s steps.
The effective matrix ``A0 + k_h sum_i a_i(t) a_i(t)^T`` is a rank-4 change of the
constant sparse ``A0 = K + a0 M + a1 C``: one sparse LU of A0, its inverse applied to the
contact vectors from precomputed columns, and a 4x4 Woodbury solve per step. The cost
per step is linear in the track length. Because the system is linear and the same for
every sample, all samples of a run are integrated together as columns.

Per sample: the irregularity is a :mod:`ridepsd.model.profiles` sample, ramped in over the
first metres; after a warm-up the window covers wheel 1 passing ``window_periods``
sleepers. Returned per channel and sample: the window mean square, and the mean square
at each of the s phases of the sleeper period (phase 0 = wheel 1 above a sleeper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from ridepsd.model.channels import PREDICTED_CHANNELS, channel
from ridepsd.model.params import ModelParameters
from ridepsd.model.profiles import profile_sample
from ridepsd.model.spectra import TrackSpectrum
from ridepsd.model.track import cell_matrices, hermite_shape_functions
from ridepsd.model.vehicle import (
    N_VEHICLE_DOF,
    WHEEL_DOFS,
    vehicle_channel_weights,
    vehicle_matrices,
)

__all__ = [
    "Contact",
    "ContactNewmark",
    "MonteCarloRun",
    "TrackRun",
    "monte_carlo_samples",
    "track_run",
]


@dataclass(frozen=True)
class TrackRun:
    """Geometry and timing of one Monte-Carlo run (shared by all its samples).

    Attributes
    ----------
    speed_mps : float
    steps_per_period : int
        s: time steps per sleeper period; dt = l / (v s).
    warmup_periods, window_periods : int
        Sleeper periods before and inside the measurement window.
    n_cells : int
        Cells of the finite track.
    wheel1_start_cell : int
        Node under wheel 1 at t = 0.
    absorber_cells : int
        Cells of each damped end zone.
    ramp_m : float
        Length over which the irregularity is ramped in, m.
    """

    speed_mps: float
    steps_per_period: int
    warmup_periods: int
    window_periods: int
    n_cells: int
    wheel1_start_cell: int
    absorber_cells: int
    ramp_m: float

    @property
    def n_steps(self) -> int:
        """Total time steps."""
        return (self.warmup_periods + self.window_periods) * self.steps_per_period


def track_run(
    params: ModelParameters,
    speed_mps: float,
    steps_per_period: int,
    warmup_periods: int = 60,
    window_periods: int = 50,
    clearance_m: float = 12.0,
    absorber_m: float = 15.0,
    ramp_m: float = 5.0,
) -> TrackRun:
    """Lay out a run: the track holds the vehicle over its whole path plus clearances.

    The last wheel starts ``clearance_m`` after the left absorber; wheel 1 ends
    ``clearance_m`` before the right absorber.
    """
    spacing = params.track.sleeper_spacing_m
    absorber = int(np.ceil(absorber_m / spacing))
    clearance = int(np.ceil(clearance_m / spacing))
    vehicle_cells = int(np.ceil(max(params.vehicle.wheel_offsets_m) / spacing))
    travel = warmup_periods + window_periods
    start = absorber + clearance + vehicle_cells
    n_cells = start + travel + clearance + absorber + 1
    return TrackRun(
        speed_mps=float(speed_mps),
        steps_per_period=int(steps_per_period),
        warmup_periods=int(warmup_periods),
        window_periods=int(window_periods),
        n_cells=int(n_cells),
        wheel1_start_cell=int(start),
        absorber_cells=absorber,
        ramp_m=float(ramp_m),
    )


def _track_matrices(params: ModelParameters, run: TrackRun):
    """Sparse M, C, K of the open chain (node k: w, theta, sleeper, ballast at 4k..4k+3).

    The end zones get an extra rail damping growing quadratically to 20x the critical
    scale rho*A*omega at 100 Hz, which absorbs waves within a few metres.
    """
    cell = cell_matrices(params.track)
    n_nodes = run.n_cells + 1
    rows, cols, m_vals, c_vals, k_vals = [], [], [], [], []
    rho_a = params.track.rail_mass_per_length_kg_per_m
    c_max = 20.0 * rho_a * 2.0 * np.pi * 100.0
    for k in range(run.n_cells):
        dofs = np.array([4 * k, 4 * k + 1, 4 * k + 4, 4 * k + 5, 4 * k + 2, 4 * k + 3])
        r, c = np.meshgrid(dofs, dofs, indexing="ij")
        depth = max(run.absorber_cells - k, k - (run.n_cells - 1 - run.absorber_cells), 0)
        extra = c_max * (depth / run.absorber_cells) ** 2
        damping = cell.damping.copy()
        damping[:4, :4] += extra / rho_a * cell.mass[:4, :4]
        rows.append(r.ravel())
        cols.append(c.ravel())
        m_vals.append(cell.mass.ravel())
        c_vals.append(damping.ravel())
        k_vals.append(cell.stiffness.ravel())
    size = 4 * n_nodes
    # the last node has no sleeper: drop its sleeper and ballast dofs
    keep = np.arange(size - 2)
    shape = (size, size)
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    return tuple(
        scipy.sparse.coo_matrix((np.concatenate(v), (rows, cols)), shape=shape).tocsr()[keep][
            :, keep
        ]
        for v in (m_vals, c_vals, k_vals)
    )


@dataclass(frozen=True)
class MonteCarloRun:
    """Results of a batch of samples.

    Attributes
    ----------
    channels : tuple of str
    window_mean_square : ndarray, (n_channels, n_samples)
        Mean square over the window (the processes have zero mean), unit².
    phase_mean_square : ndarray, (n_channels, n_samples, s)
        Mean square at each phase of the sleeper period over the window's periods.
    seconds : float
        Wall-clock time of the batch.
    """

    channels: tuple[str, ...]
    window_mean_square: np.ndarray
    phase_mean_square: np.ndarray
    seconds: float


def monte_carlo_samples(
    params: ModelParameters,
    spectrum: TrackSpectrum,
    run: TrackRun,
    band_hz: tuple[float, float],
    seed: int,
    sample_indices: list[int],
    channels: tuple[str, ...] = PREDICTED_CHANNELS,
    progress=None,
) -> MonteCarloRun:
    """Integrate the samples ``sample_indices`` of the seed's sequence together.

    Sample n uses ``numpy.random.default_rng([seed, n])``, so a sample does not depend on
    how samples are batched. ``progress(fraction)`` is called now and then if given.
    """
    import time

    start_time = time.perf_counter()
    v = run.speed_mps
    spacing = params.track.sleeper_spacing_m
    dt = spacing / (v * run.steps_per_period)
    n_samples = len(sample_indices)

    system = ContactNewmark(params, run, dt, tuple(channels))

    # Irregularity under each wheel at every step: exact samples at x = x_i(0) + n v dt
    offsets = -np.asarray(params.vehicle.wheel_offsets_m)
    n_profile = 1 << int(np.ceil(np.log2(run.n_steps + 2)))
    dx = v * dt
    band = (2 * np.pi * band_hz[0] / v, 2 * np.pi * band_hz[1] / v)
    n_points = max(n_profile, 1 << int(np.ceil(np.log2(8.0 * 2 * np.pi / band[0] / dx))))
    irregularity = np.empty((run.n_steps + 1, 4, n_samples))
    travel = dx * np.arange(run.n_steps + 1)
    for column, index in enumerate(sample_indices):
        sample = profile_sample(spectrum, dx, n_points, band, np.random.default_rng([seed, index]))
        for i in range(4):
            irregularity[:, i, column] = sample.evaluate(offsets[i])[: run.n_steps + 1]
    # switched on smoothly while the vehicle travels the first ramp_m metres
    ramp = np.sin(0.5 * np.pi * np.clip(travel / run.ramp_m, 0.0, 1.0)) ** 2
    irregularity *= ramp[:, None, None]

    u = np.zeros((system.n, n_samples))
    velocity = np.zeros_like(u)
    acceleration = np.zeros_like(u)
    window_start = run.warmup_periods * run.steps_per_period
    s = run.steps_per_period
    window_ms = np.zeros((len(channels), n_samples))
    phase_ms = np.zeros((len(channels), n_samples, s))
    for step in range(1, run.n_steps + 1):
        contact = system.contact(run.wheel1_start_cell + travel[step] / spacing)
        r = irregularity[step]
        u, velocity, acceleration = system.step(contact, r, u, velocity, acceleration)
        if step >= window_start and step < run.n_steps:
            values = system.channel_values(contact, r, u, acceleration)
            phase = (step - window_start) % s
            window_ms += values**2
            phase_ms[:, :, phase] += values**2
        if progress is not None and step % 2000 == 0:
            progress(step / run.n_steps)
    n_window = run.n_steps - window_start
    return MonteCarloRun(
        channels=tuple(channels),
        window_mean_square=window_ms / n_window,
        phase_mean_square=phase_ms / (n_window / s),
        seconds=time.perf_counter() - start_time,
    )


@dataclass(frozen=True)
class Contact:
    """The four contacts at one step: per wheel (rail dofs, shape weights, cell), the
    contact matrix W (n, 4) (rail part N(zeta), wheel part -1) and A0^-1 W."""

    wheels: tuple
    w: np.ndarray
    w_inv: np.ndarray


class ContactNewmark:
    """One time step of the vehicle on the open chain with four moving contact springs:
    Newmark's average-acceleration rule, one sparse LU of the constant A0 = K + a0 M + a1 C,
    and a rank-4 Woodbury solve for the contact springs (the module docstring). Shared by
    :func:`monte_carlo_samples` and :func:`ridepsd.solvers.route_simulation.simulate_route`.
    States are (n,) or (n, samples).

    Parameters
    ----------
    params : ModelParameters
    run : TrackRun
        The chain (its ``n_cells`` and ``absorber_cells``).
    dt : float
        Time step, s.
    channels : tuple of str
    """

    def __init__(self, params: ModelParameters, run: TrackRun, dt: float, channels: tuple):
        mass_t, damping_t, stiffness_t = _track_matrices(params, run)
        vehicle = vehicle_matrices(params.vehicle)
        self.n_t = mass_t.shape[0]
        self.n = self.n_t + N_VEHICLE_DOF
        self.mass = scipy.sparse.block_diag([mass_t, vehicle.mass], format="csr")
        self.damping = scipy.sparse.block_diag([damping_t, vehicle.damping], format="csr")
        stiffness = scipy.sparse.block_diag([stiffness_t, vehicle.stiffness], format="csr")
        self.dt = float(dt)
        self.a0, self.a1, self.a2 = 4.0 / dt**2, 2.0 / dt, 4.0 / dt
        a0_matrix = stiffness + self.a0 * self.mass + self.a1 * self.damping
        self.lu = scipy.sparse.linalg.splu(a0_matrix.tocsc())
        # A0^-1 columns of every rail (w, theta) dof and of the wheel dofs
        rail_dofs = np.concatenate([[4 * k, 4 * k + 1] for k in range(run.n_cells + 1)])
        self.wheel_dofs = self.n_t + np.array(WHEEL_DOFS)
        contact_dofs = np.concatenate([rail_dofs, self.wheel_dofs])
        unit = np.zeros((self.n, contact_dofs.size))
        unit[contact_dofs, np.arange(contact_dofs.size)] = 1.0
        self.inverse_columns = self.lu.solve(unit)
        self.column_of = {int(d): i for i, d in enumerate(contact_dofs)}
        self.k_h = params.contact_stiffness_n_per_m
        self.spacing = params.track.sleeper_spacing_m
        self.offsets_cells = -np.asarray(params.vehicle.wheel_offsets_m) / self.spacing
        self.channels = channels
        self.outputs = {
            name: vehicle_channel_weights(name, params.vehicle)
            for name in channels
            if channel(name).kind == "vehicle"
        }

    def contact(self, wheel1_cells: float) -> Contact:
        """The contacts with wheel 1 at ``wheel1_cells`` (position in cells on the chain)."""
        wheels = []
        w = np.zeros((self.n, 4))
        w_inv = np.zeros((self.n, 4))
        for i in range(4):
            x_cells = wheel1_cells + self.offsets_cells[i]
            cell = int(np.floor(x_cells + 1e-9))
            zeta = min(max(x_cells - cell, 0.0), 1.0)
            dofs = [4 * cell, 4 * cell + 1, 4 * cell + 4, 4 * cell + 5]
            weights = hermite_shape_functions(zeta, self.spacing)
            wheels.append((dofs, weights, cell))
            w[dofs, i] = weights
            w[self.wheel_dofs[i], i] = -1.0
            columns = self.inverse_columns[:, [self.column_of[d] for d in dofs]]
            w_inv[:, i] = (
                columns @ weights - self.inverse_columns[:, self.column_of[self.wheel_dofs[i]]]
            )
        return Contact(tuple(wheels), w, w_inv)

    def step(self, contact: Contact, r, u, velocity, acceleration):
        """(u, velocity, acceleration) one step on, under the irregularity ``r`` (4,...) m."""
        w, w_inv = contact.w, contact.w_inv
        # energy k_h/2 (a.u + r)^2: stiffness k_h a a^T, load -k_h a r
        load = -self.k_h * (w @ r)
        rhs = (
            load
            + self.mass @ (self.a0 * u + self.a2 * velocity + acceleration)
            + self.damping @ (self.a1 * u + velocity)
        )
        x = self.lu.solve(rhs)
        small = np.eye(4) / self.k_h + w.T @ w_inv
        u_next = x - w_inv @ np.linalg.solve(small, w.T @ x)
        acc_next = self.a0 * (u_next - u) - self.a2 * velocity - acceleration
        velocity = velocity + 0.5 * self.dt * (acceleration + acc_next)
        return u_next, velocity, acc_next

    def channel_values(self, contact: Contact, r, u, acceleration) -> np.ndarray:
        """Channel values (n_channels, ...) of the state (u, acceleration)."""
        dofs1, weights1, cell1 = contact.wheels[0]
        forces = self.k_h * (contact.w.T @ u + r)
        out = np.empty((len(self.channels), *acceleration.shape[1:]))
        for row, name in enumerate(self.channels):
            spec = channel(name)
            if spec.kind == "vehicle":
                out[row] = self.outputs[name] @ acceleration[self.n_t : self.n]
            elif spec.kind == "contact_force":
                out[row] = forces[spec.wheel]
            elif spec.kind == "rail":
                out[row] = weights1 @ acceleration[dofs1]
            elif spec.kind == "sleeper":
                out[row] = acceleration[4 * cell1 + 2]
            else:  # ballast
                out[row] = acceleration[4 * cell1 + 3]
        return out
