"""Recorded inputs and offline bag analysis (rosbags; no running ROS graph needed).

- :func:`write_demo_bags` writes the repository's ``bags/``: deterministic rosbag2
  MCAP bags of ``speed`` (Float64, m/s, 10 Hz) and ``track_class`` (UInt8, 1 Hz) as a
  train-monitoring stack records them.
- :func:`analyze_bag` feeds a bag's inputs through the node's own session
  (:class:`ridepsd.online.session.MonitorSession`, configured as the node is) and writes an
  output bag with the node's topics and types stamped with the input times, plus a CSV
  and JSON summary and a plot.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ridepsd.indicators.ride import COMFORT_TOPICS
from ridepsd.online.config import MonitorConfig
from ridepsd.online.health import Level
from ridepsd.online.outputs import STD, Output
from ridepsd.online.session import MonitorSession, build_predictor

from .measured import take
from .topics import (
    ARRAY,
    FLOAT64,
    UINT8,
    measured_output_topics,
    output_topics,
    resolve,
)
from .topics import topic as topic_of

__all__ = [
    "BagError",
    "BagInputs",
    "BagMessages",
    "all_events",
    "analyze_bag",
    "read_inputs",
    "read_messages",
    "write_demo_bags",
    "write_input_bag",
]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
START_NS = 1_765_000_000 * 1_000_000_000  # an arbitrary fixed epoch: bags are reproducible


class BagError(ValueError):
    """A bag cannot be analysed (missing topic, wrong type, unreadable file)."""


# ---- recorded inputs --------------------------------------------------------------------
def _speed_profile_a(t: np.ndarray) -> np.ndarray:
    """Standstill 5 s, accelerate at 0.5 m/s² to 83 m/s (≈300 km/h), cruise 60 s, brake
    at 0.8 m/s² to a stop, standstill 5 s (m/s)."""
    top = 83.0
    t_accel = top / 0.5
    t_cruise = 60.0
    t_brake = top / 0.8
    speed = np.zeros_like(t)
    accel = (t >= 5) & (t < 5 + t_accel)
    speed[accel] = 0.5 * (t[accel] - 5)
    cruise = (t >= 5 + t_accel) & (t < 5 + t_accel + t_cruise)
    speed[cruise] = top
    brake_start = 5 + t_accel + t_cruise
    brake = (t >= brake_start) & (t < brake_start + t_brake)
    speed[brake] = top - 0.8 * (t[brake] - brake_start)
    return speed


def write_input_bag(
    path: str | Path, speeds: list[tuple[float, float]], classes: list[tuple[float, int]]
) -> Path:
    """Write an input bag: ``speeds`` as (time s, m/s) on ``/speed`` and ``classes`` as
    (time s, class) on ``/track_class``, times from a fixed epoch (replaced if present)."""
    path = Path(path)
    if path.exists():
        shutil.rmtree(path)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        speed = writer.add_connection("/speed", FLOAT64, typestore=TYPESTORE)
        track = writer.add_connection("/track_class", UINT8, typestore=TYPESTORE)
        Float64 = TYPESTORE.types[FLOAT64]
        UInt8 = TYPESTORE.types[UINT8]
        events = [(t, 0, v) for t, v in speeds] + [(t, 1, c) for t, c in classes]
        for t, kind, value in sorted(events, key=lambda e: (e[0], e[1])):
            stamp = START_NS + round(float(t) * 1e9)
            if kind == 0:
                writer.write(speed, stamp, TYPESTORE.serialize_cdr(Float64(data=value), FLOAT64))
            else:
                writer.write(
                    track, stamp, TYPESTORE.serialize_cdr(UInt8(data=np.uint8(value)), UINT8)
                )
    return path


def write_demo_bags(directory: str | Path) -> list[Path]:
    """Write ``run_a`` (a full run) and ``awkward_b`` (bad inputs) into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, 5 + 166 + 60 + 103.75 + 5, 0.1)
    speed = _speed_profile_a(t)
    duration = t[-1]
    class_changes = [(0.0, 6), (0.3 * duration, 5), (0.55 * duration, 4), (0.8 * duration, 6)]

    def class_at(time_s):
        return [c for start, c in class_changes if start <= time_s][-1]

    class_times = np.arange(0.0, duration, 1.0)
    run_a = directory / "run_a"
    write_input_bag(
        run_a,
        list(zip(t.tolist(), speed.tolist(), strict=True)),
        [(float(s), class_at(s)) for s in class_times],
    )

    # awkward_b: 60 s at about 120 km/h with every kind of bad input
    t_b = np.arange(0.0, 60.0, 0.1)
    speed_b = 33.0 + 2.0 * np.sin(2 * np.pi * t_b / 30.0)
    speeds = [
        (float(a), float(b)) for a, b in zip(t_b, speed_b, strict=True) if not 20.0 <= a < 25.0
    ]  # a 5 s dropout
    speeds += [
        (10.05, math.nan),
        (12.05, math.inf),
        (14.05, -math.inf),
        (16.05, -5.0),
        (18.05, 900.0),
        (30.05, 0.2),
        (45.05, 140.0),
    ]
    speeds += [(40.0 + 0.001 * k, 34.0 + 0.3 * k) for k in range(10)]  # a 10x burst
    classes = [(float(s), 6) for s in np.arange(1.0, 60.0, 1.0)]
    classes += [(5.5, 0), (7.5, 7), (9.5, 255)]  # glitches; no class before t = 1 s
    awkward = directory / "awkward_b"
    write_input_bag(awkward, speeds, classes)
    return [run_a, awkward]


# ---- analysis -----------------------------------------------------------------------
@dataclass
class Analysis:
    """What :func:`analyze_bag` found: one row per publication, and the counters
    (a live replay adds ``replay``: messages, wall time, asked and effective rate)."""

    rows: list[dict] = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    replay: dict = field(default_factory=dict)
    damage: str | None = None  # a truncated input bag: where it ended
    estimates: list = field(default_factory=list)  # measured sections (SectionEstimate)
    measured_counts: dict = field(default_factory=dict)
    settings: object = None  # the measured sections' ObserverSettings


@dataclass(frozen=True)
class BagMessages:
    """Raw messages of a bag: ``messages`` as (topic, type, stamp ns, CDR bytes) in bag
    order, ``types`` (topic -> type) and ``damage``: None for a complete bag, else what
    was wrong with it and how far it could be read (a truncated MCAP file)."""

    messages: list[tuple[str, str, int, bytes]]
    types: dict[str, str]
    damage: str | None = None


def read_messages(path: str | Path, topics=None) -> BagMessages:
    """Every message of a rosbag2 bag (MCAP or sqlite3), or of ``topics`` only.

    A bag whose MCAP file was cut off (a recorder killed, a copy interrupted) is read up
    to the break: every complete record before it is kept and ``damage`` says where it
    ended. Anything else unreadable raises :class:`BagError` with the reason.
    """
    path = Path(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise BagError(
            f"{path}: not a rosbag2 bag (a bag is a folder with metadata.yaml and its .mcap "
            "or .db3 file)"
        )
    try:
        with AnyReader([path], default_typestore=TYPESTORE) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            chosen = [c for c in reader.connections if topics is None or c.topic in topics]
            messages = [
                (c.topic, c.msgtype, stamp, bytes(raw))
                for c, stamp, raw in reader.messages(connections=chosen)
            ]
        return BagMessages(messages, types)
    except Exception as error:
        reason = f"{type(error).__name__}: {error}"
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    if len(files) == 1:
        salvaged = _salvage_mcap(files[0], topics)
        if salvaged is not None:
            return salvaged
    raise BagError(f"{path}: cannot read the bag ({reason})")


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _text(buffer, at):
    """An MCAP string (uint32 length, UTF-8) at ``at``, and where it ends."""
    (n,) = struct.unpack_from("<I", buffer, at)
    return buffer[at + 4 : at + 4 + n].decode(), at + 4 + n


def _records(buffer, at, end):
    """(opcode, body, complete) of every MCAP record in buffer[at:end]."""
    while at + 9 <= end:
        opcode, length = buffer[at], struct.unpack_from("<Q", buffer, at + 1)[0]
        body_end = at + 9 + length
        yield opcode, buffer[at + 9 : min(body_end, end)], body_end <= end
        at = body_end


def _salvage_mcap(path: Path, topics) -> BagMessages | None:
    """The complete records of a truncated, uncompressed MCAP file (None if it is not
    one): schemas, channels and messages up to the break, inside chunks too."""
    data = path.read_bytes()
    if not data.startswith(_MCAP_MAGIC):
        return None
    schemas, channels, messages = {}, {}, []
    text, records = _text, _records

    def take(opcode, body, complete):
        if opcode == 0x06:  # chunk: its records are readable up to the break
            compression, at = text(body, 28)
            if compression:
                raise BagError(f"{path}: truncated inside a {compression!r} chunk")
            inner = at + 8
            for record in records(body, inner, len(body)):
                if record[2]:
                    take(*record)
            return
        if not complete:
            return
        if opcode == 0x03:
            (schema_id,) = struct.unpack_from("<H", body, 0)
            schemas[schema_id], _ = text(body, 2)
        elif opcode == 0x04:
            channel_id, schema_id = struct.unpack_from("<HH", body, 0)
            topic, _ = text(body, 4)
            channels[channel_id] = (topic, schemas.get(schema_id, ""))
        elif opcode == 0x05:
            channel_id, _, log_time = struct.unpack_from("<HIQ", body, 0)
            topic, msgtype = channels[channel_id]
            if topics is None or topic in topics:
                messages.append((topic, msgtype, log_time, bytes(body[22:])))

    try:
        for record in records(data, len(_MCAP_MAGIC), len(data)):
            take(*record)
    except (struct.error, KeyError, UnicodeDecodeError):
        pass  # the break is inside a record header: keep what came before
    if not channels:
        return None
    messages.sort(key=lambda m: m[2])
    last = f"{(messages[-1][2] - messages[0][2]) * 1e-9:.1f} s" if messages else "its start"
    damage = (
        f"{path.name} is truncated ({len(data)} bytes): read {len(messages)} messages up "
        f"to the break, {last} after the first"
    )
    return BagMessages(messages, {t: m for t, m in channels.values()}, damage)


@dataclass(frozen=True)
class BagInputs:
    """The speed and class inputs of a bag: ``events`` (stamp ns, "speed" or "class",
    value) in bag order; ``damage`` as in :class:`BagMessages`."""

    path: Path
    events: list[tuple[int, str, object]]
    damage: str | None = None


def read_inputs(path: str | Path, speed_topic="/speed", class_topic="/track_class") -> BagInputs:
    """Read and check a bag's inputs (fast: call it before any long precompute); the
    class topic may be absent (a bag of measured accelerations).

    Raises :class:`BagError` naming the problem: not a bag, a topic missing or of the
    wrong type, a message that does not decode.
    """
    path = Path(path)
    bag = read_messages(path, topics={speed_topic, class_topic})
    for topic, wanted in ((speed_topic, FLOAT64), (class_topic, UINT8)):
        if topic not in bag.types:
            if topic == class_topic:
                continue  # optional: with measured channels the class is estimated
            raise BagError(f"{path}: topic {topic!r} is missing; the bag has {sorted(bag.types)}")
        if bag.types[topic] != wanted:
            raise BagError(f"{path}: topic {topic!r} is {bag.types[topic]}, expected {wanted}")
    events = []
    try:
        for topic, msgtype, stamp, raw in bag.messages:
            message = TYPESTORE.deserialize_cdr(raw, msgtype)
            events.append((stamp, "speed" if topic == speed_topic else "class", message.data))
    except Exception as error:
        raise BagError(f"{path}: the bag is damaged ({type(error).__name__}: {error})") from None
    return BagInputs(path, events, bag.damage)


def all_events(path: Path, speed_topic: str, class_topic: str, measured: dict) -> list:
    """Speed, class and measured messages of a bag in bag order: (stamp ns, kind, value),
    the measured value being (MeasuredInput, decoded message); the inputs' topics are
    resolved as the node at the root namespace resolves them."""
    by_topic = {resolve(spec.topic): spec for spec in measured.values()}
    events = []
    for topic, msgtype, stamp, raw in read_messages(path).messages:
        if topic == speed_topic:
            events.append((stamp, "speed", TYPESTORE.deserialize_cdr(raw, msgtype).data))
        elif topic == class_topic:
            events.append((stamp, "class", TYPESTORE.deserialize_cdr(raw, msgtype).data))
        elif topic in by_topic:
            message = TYPESTORE.deserialize_cdr(raw, msgtype)
            events.append((stamp, "measured", (by_topic[topic], message)))
    return events


def _cdr(output: Output) -> bytes:
    """An output serialized as the node publishes it (Float64 or Float64MultiArray)."""
    if output.scalar:
        return TYPESTORE.serialize_cdr(TYPESTORE.types[FLOAT64](data=output.values), FLOAT64)
    types = TYPESTORE.types
    sizes = [size for _, size in output.dims]
    layout = types["std_msgs/msg/MultiArrayLayout"](
        dim=[
            types["std_msgs/msg/MultiArrayDimension"](
                label=label, size=size, stride=int(np.prod(sizes[k:]))
            )
            for k, (label, size) in enumerate(output.dims)
        ],
        data_offset=0,
    )
    message = types[ARRAY](layout=layout, data=np.ascontiguousarray(output.values, dtype=float))
    return TYPESTORE.serialize_cdr(message, ARRAY)


def _row(session: MonitorSession, stamp: int, first_stamp: int) -> dict:
    """The CSV row of the session's latest publication."""
    result, publication, channels = session.last_result, session.last_publication, session.channels
    peaks = result.indicators.unloading_peaks()
    return {
        "time_s": stamp * 1e-9 - first_stamp * 1e-9,
        "speed_mps": publication.speed_mps,
        "track_class": publication.track_class,
        **{f"{c}_std_mean": result.channels[c].period_std.mean for c in channels},
        **result.indicators.comfort_values(),
        "unloading_ratio_peak": max(peaks.values(), default=None),
        "level": Level(publication.level).name,
    }


def analyze_bag(
    in_bag: str | Path,
    out_bag: str | Path,
    predictor=None,
    *,
    config: MonitorConfig | None = None,
    speed_topic: str = "/speed",
    class_topic: str = "/track_class",
    inputs: BagInputs | None = None,
) -> Analysis:
    """Analyse a bag's inputs offline and write the node's outputs (see module docstring).

    The bag's messages go through a :class:`ridepsd.online.session.MonitorSession` of
    ``config`` (the node's parameters, :class:`ridepsd.online.config.MonitorConfig`;
    default: the node's defaults) serving ``predictor`` (prepared; default: built from
    ``config`` and prepared, as the node builds it), as the live node's do. With
    measured channels in ``config``, their messages are observed: every section estimate
    is written to the node's per-section topics and its class becomes the predictions'
    class while there is no class input (:attr:`Analysis.estimates`).

    The output bag is written under ``<out_bag>.partial/`` and moved at the end: a
    failed analysis leaves no output bag behind. Also writes ``<out_bag>.csv`` (one row
    per publication: time, speed, class, period-mean std per channel, comfort indices,
    the largest expected wheel-unloading peak, the health level) and ``<out_bag>.json``
    (counters, maxima).
    """
    in_bag, out_bag = Path(in_bag), Path(out_bag)
    inputs = inputs or read_inputs(in_bag, speed_topic, class_topic)
    config = config or MonitorConfig.from_values({})
    if predictor is None:  # as the node builds it: missing speeds computed, cached ones read
        predictor = build_predictor(config).prepare(jobs=config["precompute_jobs"])
    session = MonitorSession(config, predictor, history=None)
    measured = session.config.measured_inputs()
    events = all_events(in_bag, speed_topic, class_topic, measured) if measured else inputs.events
    if out_bag.exists():
        raise BagError(f"{out_bag} exists; choose another output path")
    # written in a scratch folder under the final name (the MCAP file inside is named
    # after its bag), moved into place at the end
    scratch = out_bag.with_name(out_bag.name + ".partial")
    if scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir()
    analysis = _replay(session, events, scratch / out_bag.name)
    analysis.damage = inputs.damage
    (scratch / out_bag.name).rename(out_bag)
    scratch.rmdir()
    _write_summary(out_bag, analysis, session.channels)
    return analysis


def _replay(session: MonitorSession, events: list, path: Path) -> Analysis:
    """The bag's events through the session as the node takes them, every output written
    to the bag at ``path`` with the stamp of the message that caused it."""
    analysis = Analysis()
    first_stamp = events[0][0] if events else START_NS
    measured = session.config.measured_inputs()
    types = {**output_topics(session.channels), **measured_output_topics(measured)}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = {t: writer.add_connection(t, m, typestore=TYPESTORE) for t, m in types.items()}

        def write(outputs, stamp=None):
            for output in outputs:
                when = output.stamp_ns if stamp is None else stamp
                writer.write(connection[topic_of(output.name)], when, _cdr(output))
                if output.name == STD:
                    analysis.rows.append(_row(session, when, first_stamp))

        write([session.frequencies()], first_stamp)
        clock_s = 0.0  # the node's clock: the replay publishes /clock before speed and class
        for stamp, kind, value in events:
            if kind == "speed":
                clock_s = stamp * 1e-9
                write(session.on_speed(clock_s, float(value), stamp))
            elif kind == "class":
                clock_s = stamp * 1e-9
                write(session.on_class(clock_s, int(value), stamp))
            else:
                write(take(session, *value, clock_s, stamp))
    analysis.counts = dict(sorted(session.monitor.counts.items()))
    if session.observation is not None:
        analysis.measured_counts = dict(sorted(session.observation.counts.items()))
        analysis.estimates = list(session.recent_estimates)
        analysis.settings = session.observation.settings
    return analysis


def _write_summary(out_bag: Path, analysis: Analysis, channels) -> None:
    fields = [
        "time_s",
        "speed_mps",
        "track_class",
        *[f"{c}_std_mean" for c in channels],
        *COMFORT_TOPICS,
        "unloading_ratio_peak",
        "level",
    ]
    with Path(f"{out_bag}.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(analysis.rows)
    Path(f"{out_bag}.json").write_text(
        json.dumps(
            {
                "publications": len(analysis.rows),
                "counts": analysis.counts,
                "input_damage": analysis.damage,
                "max_std": {
                    c: max((r[f"{c}_std_mean"] for r in analysis.rows), default=None)
                    for c in channels
                },
                "max_indicators": {
                    k: max((r[k] for r in analysis.rows if r.get(k) is not None), default=None)
                    for k in (*COMFORT_TOPICS, "unloading_ratio_peak")
                },
            },
            indent=1,
        )
    )


def plot_analysis(
    analysis: Analysis, path: str | Path, channels=("body_acc", "sleeper1_acc", "wheel1_force")
) -> None:
    """std over time of a few channels, Sperling's Wz and the expected unloading peak,
    with speed and class (PNG)."""
    from ridepsd.results import pyplot

    plt = pyplot(headless=True)
    present = analysis.rows[0] if analysis.rows else {}
    channels = [c for c in channels if f"{c}_std_mean" in present] or [
        k.removesuffix("_std_mean") for k in present if k.endswith("_std_mean")
    ][:3]
    t = [r["time_s"] for r in analysis.rows]
    indicators = [
        (key, label)
        for key, label in (("sperling_wz", "Sperling Wz"), ("unloading_ratio_peak", "peak dP/P0"))
        if any(r.get(key) is not None for r in analysis.rows)
    ]
    panels = len(channels) + len(indicators) + 1
    fig, grid = plt.subplots(panels, 1, figsize=(9, 2.2 * panels), sharex=True, squeeze=False)
    axes = grid[:, 0]
    axes[0].plot(t, [3.6 * r["speed_mps"] for r in analysis.rows], ".", ms=2)
    axes[0].set_ylabel("speed (km/h)")
    twin = axes[0].twinx()
    twin.step(t, [r["track_class"] for r in analysis.rows], "r-", where="post", lw=0.8)
    twin.set_ylabel("FRA class", color="r")
    for ax, c in zip(axes[1:], channels, strict=False):
        # a published prediction holds until the next update: steps, dots at the updates
        ax.plot(t, [r[f"{c}_std_mean"] for r in analysis.rows], ".-", ms=2, lw=0.6, ds="steps-post")
        ax.set_ylabel(f"{c} std")
        ax.grid(True, lw=0.3)
    for ax, (key, label) in zip(axes[1 + len(channels) :], indicators, strict=True):
        values = [r.get(key) for r in analysis.rows]
        ax.plot(t, values, ".-", ms=2, lw=0.6, ds="steps-post", color="C2")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
