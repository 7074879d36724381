"""The 10-dof half vehicle of fig. 1 (eq. 26): mass, damping and stiffness matrices.

Degrees of freedom (vertical displacements positive **up**, pitch in rad, x positive
in the direction of travel, the vertical displacement of a rigid body at x being
``z + x * phi``)::

    0 body bounce      1 body pitch
    2 bogie 1 bounce   3 bogie 1 pitch     (bogie 1 leading, at x = +l_c)
    4 bogie 2 bounce   5 bogie 2 pitch     (bogie 2 at x = -l_c)
    6..9 wheelsets 1..4 bounce             (wheel 1 leading, at x = l_c + l_t)

Each primary spring/damper pair connects a bogie end to a wheelset, each secondary pair
a body point above a bogie centre to that bogie. The wheel-rail forces act on dofs 6..9
(eq. 27).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ridepsd.model.params import VehicleParameters

__all__ = [
    "BODY_BOUNCE",
    "BODY_PITCH",
    "BOGIE_BOUNCE",
    "BOGIE_PITCH",
    "N_VEHICLE_DOF",
    "SPRUNG_MODES",
    "WHEEL_DOFS",
    "VehicleMatrices",
    "exciting_speeds",
    "mode_excitation",
    "sprung_modes",
    "vehicle_channel_weights",
    "vehicle_matrices",
]

N_VEHICLE_DOF = 10
BODY_BOUNCE, BODY_PITCH = 0, 1
BOGIE_BOUNCE = (2, 4)
BOGIE_PITCH = (3, 5)
WHEEL_DOFS = (6, 7, 8, 9)


# vehicle acceleration channels (see ridepsd.model.channels) and the dof each one reads
def vehicle_channel_weights(name: str, vehicle) -> np.ndarray:
    """w (10,) with channel ``name`` = w . (vehicle dof accelerations): a dof, the car
    body at a bogie pivot, z + x phi with x = +-l_c, or the leading bogie's frame above
    wheelset 1, z + l_t phi (``vehicle``: VehicleParameters)."""
    weights = np.zeros(N_VEHICLE_DOF)
    l_c = 0.5 * vehicle.bogie_spacing_m
    single = {
        "body_acc": BODY_BOUNCE,
        "body_pitch_acc": BODY_PITCH,
        "bogie1_acc": BOGIE_BOUNCE[0],
        "bogie2_acc": BOGIE_BOUNCE[1],
        **{f"wheel{i + 1}_acc": WHEEL_DOFS[i] for i in range(4)},
    }
    if name in single:
        weights[single[name]] = 1.0
    elif name in ("body_front_acc", "body_rear_acc"):
        weights[BODY_BOUNCE] = 1.0
        weights[BODY_PITCH] = l_c if name == "body_front_acc" else -l_c
    elif name == "bogie1_front_acc":
        weights[BOGIE_BOUNCE[0]] = 1.0
        weights[BOGIE_PITCH[0]] = 0.5 * vehicle.wheelset_spacing_m
    else:
        raise ValueError(f"{name!r} is not a vehicle acceleration channel")
    return weights


@dataclass(frozen=True)
class VehicleMatrices:
    """Vehicle matrices, each (10, 10): mass (kg, kg m²), damping, stiffness (SI)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray

    def dynamic_stiffness(self, angular_frequency_rad_s: np.ndarray) -> np.ndarray:
        """K + i w C - w² M for each w: shape (n_freq, 10, 10), complex."""
        w = np.asarray(angular_frequency_rad_s, dtype=float)[:, None]
        n = self.mass.shape[0]
        parts = np.empty((w.shape[0], n * n, 2))  # real and imaginary parts, contiguous rows
        np.multiply(-(w**2), self.mass.ravel(), out=parts[..., 0])
        parts[..., 0] += self.stiffness.ravel()
        np.multiply(w, self.damping.ravel(), out=parts[..., 1])
        return parts.view(complex).reshape(w.shape[0], n, n)


def _connection(n_dof: int, upper: dict[int, float], lower: dict[int, float]) -> np.ndarray:
    """Relative displacement vector (upper point minus lower point) of one spring."""
    vector = np.zeros(n_dof)
    for dof, weight in upper.items():
        vector[dof] += weight
    for dof, weight in lower.items():
        vector[dof] -= weight
    return vector


def vehicle_matrices(vehicle: VehicleParameters) -> VehicleMatrices:
    """Mass, damping and stiffness of the half vehicle (eq. 26)."""
    l_c = 0.5 * vehicle.bogie_spacing_m
    l_t = 0.5 * vehicle.wheelset_spacing_m
    mass = np.diag(
        [
            vehicle.body_mass_kg,
            vehicle.body_pitch_inertia_kgm2,
            vehicle.bogie_mass_kg,
            vehicle.bogie_pitch_inertia_kgm2,
            vehicle.bogie_mass_kg,
            vehicle.bogie_pitch_inertia_kgm2,
            *[vehicle.wheelset_mass_kg] * 4,
        ]
    )
    stiffness = np.zeros((N_VEHICLE_DOF, N_VEHICLE_DOF))
    damping = np.zeros((N_VEHICLE_DOF, N_VEHICLE_DOF))
    for bogie, x_bogie in enumerate((+l_c, -l_c)):
        z_t, phi_t = BOGIE_BOUNCE[bogie], BOGIE_PITCH[bogie]
        secondary = _connection(N_VEHICLE_DOF, {BODY_BOUNCE: 1.0, BODY_PITCH: x_bogie}, {z_t: 1.0})
        stiffness += vehicle.secondary_stiffness_n_per_m * np.outer(secondary, secondary)
        damping += vehicle.secondary_damping_ns_per_m * np.outer(secondary, secondary)
        for end, x_wheel in enumerate((+l_t, -l_t)):
            wheel = WHEEL_DOFS[2 * bogie + end]
            primary = _connection(N_VEHICLE_DOF, {z_t: 1.0, phi_t: x_wheel}, {wheel: 1.0})
            stiffness += vehicle.primary_stiffness_n_per_m * np.outer(primary, primary)
            damping += vehicle.primary_damping_ns_per_m * np.outer(primary, primary)
    return VehicleMatrices(mass=mass, damping=damping, stiffness=stiffness)


SPRUNG_MODES = ("body_bounce", "body_pitch", "bogie_bounce", "bogie_pitch")
_MODE_DOFS = {
    "body_bounce": (BODY_BOUNCE,),
    "body_pitch": (BODY_PITCH,),
    "bogie_bounce": BOGIE_BOUNCE,
    "bogie_pitch": BOGIE_PITCH,
}


def sprung_modes(vehicle: VehicleParameters) -> dict[str, tuple[float, float]]:
    """Natural frequency (Hz) and modal damping ratio of the car body's and bogies' modes
    with the wheelsets held (the modes that shape the car-body and bogie spectra).

    The undamped modes phi of the six sprung dofs (K phi = w² M phi with M, K of eq. 26
    without the wheelset rows and columns), f = w / 2 pi, and the modal damping ratio
    zeta = phi^T C phi / (2 w phi^T M phi) (defined above critical too: the bogie's
    bounce with the paper's secondary damper is near 1). Each mode is named by the dof
    group holding most of its kinetic energy; of the two bogie modes of a kind (in and
    out of phase) the lower is returned.

    Returns
    -------
    dict of str -> (float, float)
        :data:`SPRUNG_MODES` -> (frequency Hz, damping ratio).

    Examples
    --------
    >>> from ridepsd import default_parameters
    >>> modes = sprung_modes(default_parameters().vehicle)
    >>> f"{modes['body_bounce'][0]:.2f} Hz, zeta {modes['body_bounce'][1]:.2f}"
    '0.93 Hz, zeta 0.43'
    """
    matrices = vehicle_matrices(vehicle)
    keep = np.arange(6)
    m = np.diag(matrices.mass)[keep]
    c = matrices.damping[np.ix_(keep, keep)]
    k = matrices.stiffness[np.ix_(keep, keep)]
    scale = 1.0 / np.sqrt(m)
    values, vectors = np.linalg.eigh(k * np.outer(scale, scale))
    candidates: dict[str, list[tuple[float, float]]] = {name: [] for name in SPRUNG_MODES}
    for value, vector in zip(values, vectors.T, strict=True):
        phi = vector * scale  # mass-normalised: phi^T M phi = 1
        w = float(np.sqrt(max(value, 0.0)))
        energy = phi**2 * m
        shares = {name: energy[list(dofs)].sum() for name, dofs in _MODE_DOFS.items()}
        name = max(shares, key=shares.get)
        zeta = float(phi @ c @ phi) / (2.0 * w) if w > 0 else float("inf")
        candidates[name].append((w / (2 * np.pi), zeta))
    return {name: min(found) for name, found in candidates.items()}


def _supports(vehicle: VehicleParameters, mode: str) -> tuple[float, bool]:
    """(distance between the two supports that drive ``mode``, m; whether it is a pitch)."""
    if mode not in _MODE_DOFS:
        raise ValueError(f"unknown mode {mode!r}; known: {', '.join(SPRUNG_MODES)}")
    spacing = vehicle.bogie_spacing_m if mode.startswith("body") else vehicle.wheelset_spacing_m
    return spacing, mode.endswith("pitch")


def mode_excitation(vehicle: VehicleParameters, mode: str, frequency_hz, speed_mps) -> np.ndarray:
    """Share of the irregularity's power that reaches a sprung mode through the
    wheelbase filtering, 0..1.

    A bounce mode is driven by the mean of its two supports' inputs, a pitch mode by their
    difference: the car body's by the bogies (``bogie_spacing_m`` = 2 l_c apart), a
    bogie's by its wheelsets (``wheelset_spacing_m`` = 2 l_t), one irregularity reaching
    the second support d / v later (eq. 13). So the share is cos²(pi f d / v) for a
    bounce and sin²(pi f d / v) for a pitch: a speed at which it is near 0 tells the
    data nothing about that mode.

    Parameters
    ----------
    vehicle : VehicleParameters
    mode : str
        One of :data:`SPRUNG_MODES`.
    frequency_hz, speed_mps : float or array_like
        Broadcast against each other.

    Examples
    --------
    >>> from ridepsd import default_parameters
    >>> vehicle = default_parameters().vehicle  # bogies 18 m apart, body bounce 0.93 Hz
    >>> [round(float(mode_excitation(vehicle, "body_bounce", 0.93, v / 3.6)), 2)
    ...  for v in (40, 60, 110)]
    [0.0, 1.0, 0.02]
    """
    spacing, pitch = _supports(vehicle, mode)
    phase = np.pi * np.asarray(frequency_hz, dtype=float) * spacing / np.asarray(speed_mps)
    return np.sin(phase) ** 2 if pitch else np.cos(phase) ** 2


def exciting_speeds(
    vehicle: VehicleParameters, mode: str, frequency_hz: float, max_speed_mps: float
) -> np.ndarray:
    """The three fastest speeds (m/s, up to ``max_speed_mps``) at which a sprung mode at
    ``frequency_hz`` is fully excited (:func:`mode_excitation` = 1): f d / v = k for a
    bounce, k + 1/2 for a pitch (k = 1, 2, ... and 0 for a pitch).

    Examples
    --------
    >>> from ridepsd import default_parameters
    >>> vehicle = default_parameters().vehicle
    >>> [round(float(v) * 3.6) for v in exciting_speeds(vehicle, "body_bounce", 0.93, 40.0)]
    [60, 30, 20]
    """
    spacing, pitch = _supports(vehicle, mode)
    out = []
    k = 0.5 if pitch else 1.0
    while len(out) < 3:
        v = frequency_hz * spacing / k
        if v <= max_speed_mps:
            out.append(v)
        k += 1.0
    return np.array(out)
