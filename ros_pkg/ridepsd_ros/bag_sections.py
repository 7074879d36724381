"""Reference-run sections from a measured bag: the reader ``ridepsd identify`` finds
through the entry point group ``ridepsd.section_readers``.

The bag's speed and measured messages go through the same
:class:`ridepsd.online.observer.Observer` the node runs (stamps, gaps, mixed rates, the
sample checks), cut into the identification sections asked for.
"""

from __future__ import annotations

from pathlib import Path

from ridepsd.online.observer import Observer
from ridepsd.online.session import observer_settings

from .bags import all_events
from .measured import InputRejected, samples_of
from .measured_bags import read_measured_inputs

__all__ = ["accepts", "sections"]


def accepts(path: Path) -> bool:
    """A rosbag2 folder or a single MCAP file."""
    path = Path(path)
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix == ".mcap"


def sections(path: Path, options, speed_topic: str = "/speed") -> tuple[list, dict]:
    """(closed :class:`~ridepsd.estimation.spectra.SectionSpectra`, the bag's sensor
    noise floors per channel) of the bag at ``path``, cut by ``options``
    (:class:`~ridepsd.estimation.spectra.SectionOptions`). ValueError (BagError) when
    it has no measured channel."""
    measured = read_measured_inputs(path)
    if not measured:
        raise ValueError(f"{path}: the bag has no measured channel (/measured/<channel>)")
    observer = Observer(observer_settings(measured, sections=options))
    closed = []
    for stamp, kind, value in all_events(Path(path), speed_topic, "", measured):
        if kind == "speed":
            closed += observer.on_speed(stamp * 1e-9, float(value))
        elif kind == "measured":
            spec, message = value
            try:
                start, rate, values = samples_of(message, spec)
            except InputRejected:
                continue
            closed += observer.on_samples(spec.channel, start, rate, values)
    noise = {name: spec.noise_psd for name, spec in measured.items() if spec.noise_psd}
    return closed, noise
