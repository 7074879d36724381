"""Period matrices of one speed: Phi[T, 0], the periodic load data, the Schur form.

Time stepping (eqs. 39-44) uses Newmark's average-acceleration rule on the coupled
system ``M u'' + C u' + K(t) u = k_h beta(t) g(t)`` with K(t) = K0 - k_h beta alpha^T.
Eliminating the acceleration with the equation of motion at t_k (so the state is
x = (u, u'), and the step uses both load samples g_k and g_{k+1}; docs/design.md pitfall 2)
one step reads

    A_{k+1} u_{k+1} = (a0 M + a1 C - K(t_k)) u_k + a2 M u'_k + k_h (beta_k g_k + beta_{k+1} g_{k+1})
    u'_{k+1}        = (2 / dt) (u_{k+1} - u_k) - u'_k

with a0 = 4/dt², a1 = 2/dt, a2 = 4/dt and A_{k+1} = K(t_{k+1}) + a0 M + a1 C. A_{k+1}
is a rank-4 change of the constant block-diagonal A0, so it is solved with the
Woodbury identity (docs/design.md pitfall 9). After s steps the frame shift P is applied.

- ``Phi = P Phi[T, 0]`` (eq. 44): the homogeneous step applied to the identity.
- The periodic load vector (eq. 46) ``r_T = P sum_k G_k g_k``, k = 0..s, with
  g_k = E(w) exp(i w t_k) (eq. 45): the G_k come from **one backward (adjoint) pass**
  instead of the s forward runs of eq. 47. The adjoint pass also yields, for each of K
  sample instants t_q of the period, the frequency-independent maps from the g_k to
  the outputs at t_q, so the pseudo-responses over the whole period cost only matrix
  products per frequency.
- The complex Schur form ``Phi = U T U^H`` (eq. 54, U unitary; docs/design.md pitfall 3).

Everything here is real and frequency independent; it is computed once per speed and
can be saved (:meth:`PeriodMatrices.save`) and loaded (:meth:`PeriodMatrices.load`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import scipy.linalg

from ridepsd.solvers.coupled import CoupledSystem

__all__ = ["PeriodMatrices", "newmark_stepper", "period_matrices"]


class _Stepper:
    """Newmark steps of one coupled system, forward and adjoint, on column blocks."""

    def __init__(self, system: CoupledSystem):
        dt = system.time_step_s
        self.system = system
        self.dt = dt
        a0, a1, self.a2 = 4.0 / dt**2, 2.0 / dt, 4.0 / dt
        mass, damping, stiffness = system.mass, system.damping, system.stiffness
        self.mass_diag = np.diag(mass.dense()).copy()
        # B0 = a0 M + a1 C - K0 and A0 = K0 + a0 M + a1 C (both symmetric)
        self.b0 = mass.combine(damping, a0, a1).combine(stiffness, 1.0, -1.0)
        self.a0_inverse = mass.combine(damping, a0, a1).combine(stiffness, 1.0, 1.0).inverse()
        self.k_h = system.contact_stiffness_n_per_m
        self.alpha = np.ascontiguousarray(system.alpha.transpose(0, 2, 1))  # (s+1, 4, n)
        self.beta = system.beta
        # Woodbury data of A_k = A0 - k_h beta_k alpha_k^T for every instant
        steps = system.steps
        n = system.n_dof
        self.y = np.empty((steps + 1, n, 4))
        self.z = np.empty((steps + 1, n, 4))
        self.s = np.empty((steps + 1, 4, 4))
        for k in range(steps + 1):
            self.y[k] = self.a0_inverse.apply(self.beta[k])
            self.z[k] = self.a0_inverse.apply(system.alpha[k])
            self.s[k] = self.k_h * np.linalg.inv(np.eye(4) - self.k_h * self.alpha[k] @ self.y[k])

    def forward(self, u, v, k, g_now=None, g_next=None):
        """One step t_k -> t_{k+1} of states (u, v) = (u, u'), each (n, n_columns)."""
        rhs = self.b0.apply(u)
        rhs += (self.k_h * self.beta[k]) @ (self.alpha[k] @ u)
        rhs += (self.a2 * self.mass_diag)[:, None] * v
        if g_now is not None:
            rhs = rhs + (self.k_h * self.beta[k]) @ g_now + (self.k_h * self.beta[k + 1]) @ g_next
        x1 = self.a0_inverse.apply(rhs)
        u_next = x1 + self.y[k + 1] @ (self.s[k + 1] @ (self.alpha[k + 1] @ x1))
        v_next = (2.0 / self.dt) * (u_next - u) - v
        return u_next, v_next

    def adjoint(self, lam, mu, k):
        """Transpose of :meth:`forward`: gradients at t_{k+1} -> gradients at t_k.

        Returns (lam_k, mu_k, dg_k, dg_{k+1}): the gradients with respect to u_k, u'_k
        and to the two load samples the step used (each (4, n_columns)).
        """
        total = lam + (2.0 / self.dt) * mu
        x1 = self.a0_inverse.apply(total)
        nu = x1 + self.z[k + 1] @ (self.s[k + 1].T @ (self.beta[k + 1].T @ x1))
        lam_prev = self.b0.apply(nu)
        beta_nu = self.beta[k].T @ nu
        lam_prev += (self.k_h * self.alpha[k].T) @ beta_nu - (2.0 / self.dt) * mu
        mu_prev = (self.a2 * self.mass_diag)[:, None] * nu - mu
        return lam_prev, mu_prev, self.k_h * beta_nu, self.k_h * (self.beta[k + 1].T @ nu)


def newmark_stepper(system: CoupledSystem) -> _Stepper:
    """The Newmark stepper of ``system`` (exposed for checks by direct time integration)."""
    return _Stepper(system)


@dataclass(frozen=True)
class PeriodMatrices:
    """Frequency-independent period data of one speed.

    Attributes
    ----------
    speed_mps, period_s : float
    steps : int
        s, time steps per period.
    channels : tuple of str
        Output channels, in the order of the output arrays.
    sample_steps : ndarray of int, (K + 1,)
        Steps k of the sample instants t_k = k T / s, from 0 to s inclusive (the last
        one is t = T approached from inside the period, before the frame shift).
    wheel_lags_s : ndarray, (4,)
        t_i of eq. 13, s.
    balance : ndarray, (2n,)
        Diagonal D of the balancing similarity: Phi = D (U T U^H) D^-1.
    schur_t, schur_u : ndarray, (2n, 2n) complex
        Schur form of the balanced D^-1 Phi D = U T U^H (eq. 54).
    load_state : ndarray, (2n, 4, s + 1)
        P G_k: the end-of-period state (after the frame shift) per load sample g_k.
    output_state : ndarray, (K + 1, n_channels, 2n)
        Outputs at t_q per state at t = 0 (O_q Phi[t_q, 0]).
    output_load : ndarray, (K + 1, n_channels, 4, s + 1)
        Outputs at t_q per load sample g_k (including the direct feed-through at k = q).
    timings_s : dict
        Wall-clock seconds of each stage (for benchmarks).
    """

    speed_mps: float
    period_s: float
    steps: int
    channels: tuple[str, ...]
    sample_steps: np.ndarray
    wheel_lags_s: np.ndarray
    balance: np.ndarray
    schur_t: np.ndarray
    schur_u: np.ndarray
    load_state: np.ndarray
    output_state: np.ndarray
    output_load: np.ndarray
    timings_s: dict = field(default_factory=dict, compare=False)

    @property
    def n_state(self) -> int:
        """2n: the size of the state (u, u')."""
        return self.schur_t.shape[0]

    @property
    def nbytes(self) -> int:
        """Memory held by the arrays, bytes."""
        return sum(
            getattr(self, name).nbytes
            for name in ("schur_t", "schur_u", "load_state", "output_state", "output_load")
        )

    def save(self, path: str | Path) -> None:
        """Write to an ``.npz`` file (every field but the timings)."""
        np.savez(path, **{name: getattr(self, name) for name in _STORED})

    @classmethod
    def load(cls, path: str | Path) -> PeriodMatrices:
        """Read what :meth:`save` wrote."""
        with np.load(path, allow_pickle=False) as data:
            values = {name: data[name] for name in _STORED}
        values["speed_mps"] = float(values["speed_mps"])
        values["period_s"] = float(values["period_s"])
        values["steps"] = int(values["steps"])
        values["channels"] = tuple(str(c) for c in values["channels"])
        return cls(**values)


_STORED = tuple(f.name for f in fields(PeriodMatrices) if f.name != "timings_s")


def period_matrices(
    system: CoupledSystem, channels: tuple[str, ...], n_samples: int = 16
) -> PeriodMatrices:
    """Compute the period matrices of ``system`` for the output ``channels``.

    The instants t_q = q T / K, q = 0..K, sample the period for the period statistics
    (K = ``n_samples``); s must be a multiple of K.
    """
    steps = system.steps
    if n_samples < 1 or steps % n_samples:
        raise ValueError(f"steps = {steps} must be a positive multiple of n_samples = {n_samples}")
    timings = {}
    start = time.perf_counter()
    stepper = _Stepper(system)
    n, n2 = system.n_dof, system.n_state
    # K + 1 instants: t = 0 .. T inclusive. The last is the left limit at t = T, before the
    # frame shift: outputs tied to the current bay (sleeper, ballast) jump at t = T.
    stride = steps // n_samples
    sample_steps = np.arange(n_samples + 1) * stride
    operators = [system.output_operator(int(k), channels) for k in sample_steps]
    timings["build_s"] = time.perf_counter() - start

    # Forward pass: Phi[t_k, 0] applied to the identity (eqs. 43-44)
    start = time.perf_counter()
    u, v = np.eye(n2)[:n].copy(), np.eye(n2)[n:].copy()
    for k in range(steps):
        u, v = stepper.forward(u, v, k)
    phi = system.shift_state(np.vstack([u, v]))
    timings["transition_s"] = time.perf_counter() - start

    # Backward (adjoint) pass: G_k for the shifted end state (eq. 46) and the output maps
    start = time.perf_counter()
    shift_t = system.shift_state(np.eye(n2)).T  # columns: gradients of (P x_s)_c
    n_out = len(channels)
    n_points = sample_steps.size
    lam = np.zeros((n, n2 + n_points * n_out))
    mu = np.zeros_like(lam)
    lam[:, :n2], mu[:, :n2] = shift_t[:n], shift_t[n:]
    grads = np.zeros((steps + 1, 4, lam.shape[1]))

    def inject(k: int) -> None:
        """Add the output functionals of sample instant k (if it is one) at step k."""
        if k % stride == 0:
            q = k // stride
            cols = slice(n2 + q * n_out, n2 + (q + 1) * n_out)
            o, d = operators[q]
            lam[:, cols] += o[:, :n].T
            mu[:, cols] += o[:, n:].T
            grads[k, :, cols] += d.T

    inject(steps)  # t = T in the period's frame, before the shift
    for k in range(steps - 1, -1, -1):
        lam, mu, dg_now, dg_next = stepper.adjoint(lam, mu, k)
        grads[k] += dg_now
        grads[k + 1] += dg_next
        inject(k)
    # what is left in the output columns is the gradient with respect to x_0: O_q Phi[t_q, 0]
    output_state = np.concatenate([lam[:, n2:], mu[:, n2:]]).T.reshape(n_points, n_out, n2)
    load_state = np.ascontiguousarray(grads[:, :, :n2].transpose(2, 1, 0))
    output_load = np.ascontiguousarray(
        grads[:, :, n2:].reshape(steps + 1, 4, n_points, n_out).transpose(2, 3, 1, 0)
    )
    timings["load_s"] = time.perf_counter() - start

    start = time.perf_counter()
    # Balance first (a diagonal similarity): displacements and velocities differ by
    # orders of magnitude, and an unbalanced Schur form loses ~5 digits on the rail
    balanced, (balance, _) = scipy.linalg.matrix_balance(phi, permute=False, separate=True)
    t, u_schur = scipy.linalg.schur(balanced, output="real")
    t, u_schur = scipy.linalg.rsf2csf(t, u_schur)
    timings["schur_s"] = time.perf_counter() - start
    return PeriodMatrices(
        speed_mps=system.speed_mps,
        period_s=system.period_s,
        steps=steps,
        channels=tuple(channels),
        sample_steps=sample_steps,
        wheel_lags_s=system.wheel_lags_s,
        balance=balance,
        schur_t=t,
        schur_u=u_schur,
        load_state=load_state,
        output_state=output_state,
        output_load=output_load,
        timings_s=timings,
    )
