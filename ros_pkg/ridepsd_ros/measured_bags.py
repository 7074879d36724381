"""Bags with measured accelerations: writing them from a measured record, reading their
inputs, and analysing them offline (rosbags; no running ROS graph needed).

- :func:`write_measured_bag` turns a :class:`~ridepsd.estimation.records.MeasuredRecord`
  (e.g. from the seeded generator, :mod:`ridepsd.estimation.synthesis`) into a rosbag2
  MCAP bag as a train's data logger records it: ``/speed`` (Float64, 10 Hz) and per channel
  ``/measured/<channel>`` as ``sensor_msgs/Imu`` per sample (car body, decimated to the
  sensor's rate) or as batches (:mod:`ridepsd_ros.measured`), with ``truth.json`` beside.
- :func:`read_measured_inputs` finds a bag's measured topics and their sensors (kind,
  frame, rate from the messages).
Offline analysis of such a bag is :func:`ridepsd_ros.bags.analyze_bag` with an
``observation``: the same estimates the live node publishes.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import scipy.signal
from rosbags.rosbag2 import StoragePlugin, Writer

from ridepsd.estimation.records import MeasuredRecord
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD
from ridepsd.model.channels import MEASURABLE_CHANNELS
from ridepsd.online.config import (
    GRAVITY_MPS2,
    MeasuredInput,
    MonitorConfig,
    measured_input_topic,
)

from .bags import START_NS, TYPESTORE, BagError, read_messages
from .measured import BATCH, IMU, KINDS
from .topics import FLOAT64, UINT8

__all__ = [
    "DEMO_SENSORS",
    "demo_inputs",
    "estimate_summary",
    "read_measured_inputs",
    "with_bag_inputs",
    "write_estimate",
    "write_measured_bag",
    "write_measured_demo_bags",
]

# the bundled bags' sensors: car body IMU at 256 Hz per sample, bogie and axle box batched
# at 2048 Hz (name -> kind, rate Hz, full scale m/s² or None)
DEMO_SENSORS = {
    "body_acc": ("imu", 256.0, None),
    "bogie1_acc": ("batch", 2048.0, 200.0),
    "wheel1_acc": ("batch", 2048.0, 1000.0),
}
BATCH_S = 0.125  # seconds of samples per batch message
SPEED_RATE_HZ = 10.0
SPEED_TAIL_S = 2.5


def _header(time_s: float, frame: str):
    types = TYPESTORE.types
    sec, nanosec = divmod(START_NS + round(time_s * 1e9), 1_000_000_000)
    stamp = types["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(nanosec))
    return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def _imu_events(spec, times, x, order) -> list:
    """One Imu per sample, gravity added as an IMU reports it (bag time: the sample's)."""
    types = TYPESTORE.types
    Quaternion, Vector3 = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Vector3"]
    unknown = np.zeros(9)
    unknown[0] = -1.0  # REP 145: no orientation / angular rate from this sensor
    events = []
    for t, value in zip(times, x, strict=True):
        message = types[IMU](
            header=_header(t, spec.frame_id),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=unknown,
            angular_velocity=Vector3(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=unknown,
            linear_acceleration=Vector3(x=0.0, y=0.0, z=float(value) + spec.gravity_mps2),
            linear_acceleration_covariance=np.zeros(9),
        )
        events.append((t, order, spec.topic, TYPESTORE.serialize_cdr(message, IMU)))
    return events


def _batch_events(spec, times, x, order) -> list:
    """LaserScan batches of BATCH_S (bag time: the batch's last sample's)."""
    n = round(BATCH_S * spec.sample_rate_hz)
    full_scale = spec.full_scale_mps2 or 0.0
    events = []
    for i in range(0, x.size, n):
        chunk = x[i : i + n].astype(np.float32)
        message = TYPESTORE.types[BATCH](
            header=_header(times[i], spec.frame_id),
            angle_min=0.0,
            angle_max=0.0,
            angle_increment=0.0,
            time_increment=1.0 / spec.sample_rate_hz,
            scan_time=chunk.size / spec.sample_rate_hz,
            range_min=-full_scale,
            range_max=full_scale,
            ranges=chunk,
            intensities=np.zeros(0, dtype=np.float32),
        )
        t_last = times[min(i + n, x.size) - 1]
        events.append((t_last, order, spec.topic, TYPESTORE.serialize_cdr(message, BATCH)))
    return events


def _channel_events(record: MeasuredRecord, name: str, spec, order: int) -> list:
    """A channel's messages at its sensor's rate (decimated with a zero-phase FIR)."""
    factor = record.sample_rate_hz / spec.sample_rate_hz
    if abs(factor - round(factor)) > 1e-9:
        raise ValueError(f"{name}: {spec.sample_rate_hz} Hz does not divide the record's rate")
    x = record.channels[name]
    if round(factor) > 1:
        x = scipy.signal.decimate(x, round(factor), ftype="fir", zero_phase=True)
    times = record.start_s + np.arange(x.size) / spec.sample_rate_hz
    events = _imu_events if spec.kind == "imu" else _batch_events
    return events(spec, times, x, order)


def write_measured_bag(
    path,
    record: MeasuredRecord,
    inputs: dict,
    *,
    truth: dict | None = None,
    class_messages: list[tuple[float, int]] = (),
) -> Path:
    """Write ``record`` as a bag at ``path`` (replaced if present).

    ``inputs``: channel -> :class:`~ridepsd.online.config.MeasuredInput` (its rate must
    divide the record's: the channel is decimated with a zero-phase FIR filter). The bag
    time of a sample message is its last sample's time (when a logger has it); stamps
    start at the bags' fixed epoch. ``truth`` is written as ``truth.json`` beside.
    """
    path = Path(path)
    if path.exists():
        shutil.rmtree(path)
    Float64, UInt8 = TYPESTORE.types[FLOAT64], TYPESTORE.types[UINT8]
    events = []  # (bag time s, order, topic, cdr)
    t_end = record.start_s + record.n_samples / record.sample_rate_hz
    # the logger keeps logging the speed SPEED_TAIL_S after the accelerometers stop: the
    # last section closes (the channels stopped) as it would on a train
    for t in np.arange(record.start_s, t_end + SPEED_TAIL_S, 1.0 / SPEED_RATE_HZ):
        speed = float(np.interp(t, record.time_s, record.speed_mps))
        events.append((t, 0, "/speed", TYPESTORE.serialize_cdr(Float64(data=speed), FLOAT64)))
    for t, value in class_messages:
        cdr = TYPESTORE.serialize_cdr(UInt8(data=np.uint8(value)), UINT8)
        events.append((t, 1, "/track_class", cdr))
    for order, (name, spec) in enumerate(inputs.items(), start=2):
        events += _channel_events(record, name, spec, order)
    events.sort(key=lambda e: (e[0], e[1]))
    types = {"/speed": FLOAT64, **({"/track_class": UINT8} if class_messages else {})}
    types.update({spec.topic: KINDS[spec.kind] for spec in inputs.values()})
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {
            t: writer.add_connection(t, m, typestore=TYPESTORE) for t, m in types.items()
        }
        for t, _, topic, cdr in events:
            writer.write(connections[topic], START_NS + round(t * 1e9), cdr)
    if truth is not None:
        (path / "truth.json").write_text(json.dumps(truth, indent=1))
    return path


def read_measured_inputs(path, messages=None) -> dict:
    """The measured channels of a bag: channel -> MeasuredInput, from its topics named
    ``/measured/<channel>`` of type Imu or LaserScan (frame from the first message, rate
    from ``time_increment`` or the Imu stamps, noise floors the generator's defaults).
    An empty dict when the bag has none."""
    bag = messages or read_messages(path)
    kinds = {IMU: "imu", BATCH: "batch"}
    out = {}
    for topic, msgtype in bag.types.items():
        name = topic.rsplit("/", 1)[-1]
        if not topic.startswith("/measured/") or msgtype not in kinds:
            continue
        if name not in MEASURABLE_CHANNELS:
            raise BagError(f"{path}: {topic}: {name!r} is not a measurable channel")
        first = [m for m in bag.messages if m[0] == topic][:200]
        decoded = [TYPESTORE.deserialize_cdr(m[3], msgtype) for m in first]
        if kinds[msgtype] == "batch":
            rate = round(1.0 / float(decoded[0].time_increment), 3)
            full_scale = float(decoded[0].range_max) or None
        else:
            stamps = [d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for d in decoded]
            if len(stamps) < 2:
                raise BagError(f"{path}: {topic} holds too few messages to find its rate")
            rate = round(float((len(stamps) - 1) / (stamps[-1] - stamps[0])), 3)
            full_scale = None
        out[name] = MeasuredInput(
            channel=name,
            topic=topic,
            kind=kinds[msgtype],
            frame_id=decoded[0].header.frame_id,
            sample_rate_hz=rate,
            full_scale_mps2=full_scale,
            noise_psd=DEFAULT_NOISE_PSD.get(name, 0.0),
            gravity_mps2=GRAVITY_MPS2,
        )
    return dict(sorted(out.items(), key=lambda item: MEASURABLE_CHANNELS.index(item[0])))


# the bundled measured bags: 6 sections of 200 m at 160 km/h, then 6 at 120 km/h, the
# roughness changing every 400 m (A_v multiples of fra4's), between and inside classes
DEMO_SPEEDS_KMH = (160.0, 120.0)
DEMO_THETAS = (0.5, 0.5, 1.6, 1.6, 1.0, 1.0, 2.2, 2.2, 0.7, 0.7, 1.2, 1.2)
DEMO_SEEDS = {"measured_healthy": 11, "measured_damper": 12}


def demo_inputs() -> dict:
    """The bundled bags' inputs (:data:`DEMO_SENSORS`): channel -> MeasuredInput."""

    return {
        name: MeasuredInput(
            channel=name,
            topic="/" + measured_input_topic(name),
            kind=kind,
            frame_id=name,
            sample_rate_hz=rate,
            full_scale_mps2=full_scale,
            noise_psd=DEFAULT_NOISE_PSD[name],
        )
        for name, (kind, rate, full_scale) in DEMO_SENSORS.items()
    }


def write_measured_demo_bags(directory, params=None, names=tuple(DEMO_SEEDS)) -> list[Path]:
    """Write ``measured_healthy`` and ``measured_damper`` (secondary damping halved in the
    simulated vehicle only), or those of ``names``, into ``directory``: statistics-tier
    records through the moving model (:func:`ridepsd.estimation.synthesis.synthesize_route`),
    seeded."""
    unknown = sorted(set(names) - set(DEMO_SEEDS))
    if unknown:
        raise ValueError(f"no measured demo bag {unknown}; there are {list(DEMO_SEEDS)}")
    from ridepsd.estimation.models import moving_gains
    from ridepsd.estimation.synthesis import RouteSection, synthesize_route
    from ridepsd.model.params import monitor_parameters

    params = params or monitor_parameters()
    route = [
        RouteSection(v / 3.6, DEMO_THETAS[6 * k + i])
        for k, v in enumerate(DEMO_SPEEDS_KMH)
        for i in range(6)
    ]
    inputs = demo_inputs()
    written = []
    for name in names:
        seed = DEMO_SEEDS[name]
        factor = 0.5 if name == "measured_damper" else 1.0
        damping = params.vehicle.secondary_damping_ns_per_m * factor
        vehicle = params.replace(vehicle__secondary_damping_ns_per_m=damping)
        record, truth = synthesize_route(
            route,
            moving_gains(vehicle),
            channels=tuple(inputs),
            noise_psd={c: i.noise_psd for c, i in inputs.items()},
            seed=seed,
        )
        document = {
            **truth.to_dict(),
            "fault": factor != 1.0,
            "tier": "statistics",
            "model": "moving",
            "secondary_damping_factor": factor,
            "seed": seed,
        }
        written.append(write_measured_bag(Path(directory) / name, record, inputs, truth=document))
    return written


def with_bag_inputs(values: dict, path) -> MonitorConfig:
    """The configuration of ``values`` (setting -> value), with the measured channels of
    the bag at ``path`` (:func:`read_measured_inputs`) when ``values`` names none."""
    values = dict(values)
    if not values.get("measured_channels"):
        measured = read_measured_inputs(path)
        if measured:
            values["measured_channels"] = ",".join(measured)
            for spec in measured.values():
                values.update(spec.settings())
    return MonitorConfig.from_values(values)


def write_estimate(analysis, settings, bag, out_dir) -> list[Path]:
    """``sections.json``/``.csv``, ``roughness.png`` (with the bag's ``truth.json`` when it
    has one) and ``bands.png`` of an analysis's measured sections in ``out_dir``."""
    from ridepsd.estimation.route import RouteEstimate
    from ridepsd.estimation.synthesis import Truth

    out = Path(out_dir)
    route = RouteEstimate(tuple(analysis.estimates), settings.estimator, {})
    written = route.write(out)
    truth_path = Path(bag) / "truth.json"
    truth = Truth.read(truth_path) if truth_path.is_file() else None
    route.plot(out / "roughness.png", truth=truth)
    route.plot_bands(route.most_deviating(), out / "bands.png")
    return [*written, out / "roughness.png", out / "bands.png"]


def estimate_summary(analysis, bag) -> str:
    """One paragraph: sections, faults, and against the bag's truth when it has one."""
    from ridepsd.estimation.synthesis import Truth

    estimates = analysis.estimates
    faults = sum(e.fault for e in estimates)
    text = f"{len(estimates)} sections estimated, {faults} with a vehicle-fault flag"
    truth_path = Path(bag) / "truth.json"
    if truth_path.is_file():
        truth = Truth.read(truth_path)
        inside = classes = 0
        for e in estimates:
            k = e.section.index
            if k >= truth.a_v.size:
                continue
            low, high = e.roughness.intervals[0.95]
            inside += bool(low <= truth.a_v[k] <= high)
            classes += e.roughness.most_probable_class == truth.true_class[k]
        text += (
            f"; against the truth: A_v inside the 95 % interval in {inside} of "
            f"{len(estimates)}, class right in {classes}, the vehicle "
            f"{'faulty' if truth.fault else 'healthy'}"
        )
    return text + f"; counters {analysis.measured_counts}"
