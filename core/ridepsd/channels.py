"""Response channels: stable snake_case names, units and what each one measures.

The same names are used in the Python API, the CLI, JSON output and ROS topic names.
Track channels ``rail1_*``, ``sleeper1_*``, ``ballast1_*`` are under wheel 1.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CHANNELS", "Channel", "channel"]


@dataclass(frozen=True)
class Channel:
    """A response quantity: ``name``, SI ``unit`` and a one-line ``description``."""

    name: str
    unit: str
    description: str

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
        Channel("wheel1_force", "N", "dynamic wheel-rail contact force, wheel 1"),
        Channel("wheel2_force", "N", "dynamic wheel-rail contact force, wheel 2"),
        Channel("wheel3_force", "N", "dynamic wheel-rail contact force, wheel 3"),
        Channel("wheel4_force", "N", "dynamic wheel-rail contact force, wheel 4"),
        Channel("rail1_acc", "m/s^2", "rail vertical acceleration under wheel 1"),
        Channel("sleeper1_acc", "m/s^2", "vertical acceleration of the sleeper under wheel 1"),
        Channel("ballast1_acc", "m/s^2", "vertical acceleration of the ballast under wheel 1"),
    )
}


def channel(name: str) -> Channel:
    """Channel by name; ValueError lists the valid names."""
    try:
        return CHANNELS[name]
    except KeyError:
        raise ValueError(f"unknown channel {name!r}; allowed: {', '.join(CHANNELS)}") from None
