"""Response channels: stable snake_case names, units and what each one measures.

The same names are used in the Python API, the CLI, JSON output and ROS topic names.
Track channels ``rail1_*``, ``sleeper1_*``, ``ballast1_*`` are under wheel 1.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AXLE_BOX_CHANNELS",
    "BOGIE_CHANNELS",
    "CAR_BODY_CHANNELS",
    "CHANNELS",
    "KINDS",
    "MEASURABLE_CHANNELS",
    "PREDICTED_CHANNELS",
    "Channel",
    "channel",
]


KINDS = ("vehicle", "contact_force", "rail", "sleeper", "ballast")


@dataclass(frozen=True)
class Channel:
    """A response quantity: ``name``, SI ``unit``, a one-line ``description``, and what
    it is: ``kind`` (one of :data:`KINDS`: a vehicle degree of freedom's acceleration, a
    wheel-rail contact force, or the rail, sleeper or ballast acceleration under wheel 1)
    and, for a contact force, its ``wheel`` (0-based, 0 = leading)."""

    name: str
    unit: str
    description: str
    kind: str = "vehicle"
    wheel: int | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}; allowed: {', '.join(KINDS)}")
        if (self.kind == "contact_force") != (self.wheel is not None):
            raise ValueError(f"{self.name}: a wheel index goes with contact forces only")

    @property
    def psd_unit(self) -> str:
        """Unit of the one-sided per-Hz PSD of this channel."""
        squared = {"m/s^2": "m^2/s^4", "rad/s^2": "rad^2/s^4", "N": "N^2"}[self.unit]
        return f"{squared}/Hz"


CHANNELS: dict[str, Channel] = {
    c.name: c
    for c in (
        Channel("body_acc", "m/s^2", "car-body vertical (bounce) acceleration"),
        Channel("body_pitch_acc", "rad/s^2", "car-body pitch acceleration"),
        Channel("bogie1_acc", "m/s^2", "leading bogie vertical acceleration"),
        Channel("bogie2_acc", "m/s^2", "trailing bogie vertical acceleration"),
        Channel("wheel1_acc", "m/s^2", "leading wheelset vertical acceleration"),
        *(
            Channel(
                f"wheel{i + 1}_force",
                "N",
                f"dynamic wheel-rail contact force, wheel {i + 1}",
                kind="contact_force",
                wheel=i,
            )
            for i in range(4)
        ),
        Channel("rail1_acc", "m/s^2", "rail vertical acceleration under wheel 1", kind="rail"),
        Channel(
            "sleeper1_acc",
            "m/s^2",
            "vertical acceleration of the sleeper under wheel 1",
            kind="sleeper",
        ),
        Channel(
            "ballast1_acc",
            "m/s^2",
            "vertical acceleration of the ballast under wheel 1",
            kind="ballast",
        ),
        Channel("body_front_acc", "m/s^2", "car-body vertical acceleration above bogie 1's pivot"),
        Channel("body_rear_acc", "m/s^2", "car-body vertical acceleration above bogie 2's pivot"),
        *(
            Channel(f"wheel{i}_acc", "m/s^2", f"wheelset {i} (axle box) vertical acceleration")
            for i in (2, 3, 4)
        ),
        Channel(
            "bogie1_front_acc",
            "m/s^2",
            "leading bogie frame vertical acceleration above wheelset 1 (sees its pitch)",
        ),
    )
}

# What the predictor, the node and the solvers compute unless told otherwise: the
# paper's outputs (the first twelve channels).
PREDICTED_CHANNELS = tuple(CHANNELS)[:12]


def channel(name: str) -> Channel:
    """Channel by name; ValueError lists the valid names."""
    try:
        return CHANNELS[name]
    except KeyError:
        raise ValueError(f"unknown channel {name!r}; allowed: {', '.join(CHANNELS)}") from None


# The channels an on-board monitor measures with accelerometers (vertical, m/s²), by
# sensor family (their Welch segments, bands and noise floors go by family): car body
# (above its centre and above the bogie pivots), bogie frames (above their centre, and
# the leading one's end above wheelset 1), axle boxes.
CAR_BODY_CHANNELS = ("body_acc", "body_front_acc", "body_rear_acc")
BOGIE_CHANNELS = ("bogie1_acc", "bogie2_acc", "bogie1_front_acc")
AXLE_BOX_CHANNELS = ("wheel1_acc", "wheel2_acc", "wheel3_acc", "wheel4_acc")
MEASURABLE_CHANNELS = CAR_BODY_CHANNELS + BOGIE_CHANNELS + AXLE_BOX_CHANNELS
