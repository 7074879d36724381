"""Benchmark: the node observing measured accelerations, in process, on simulated time.

A predictor on a small grid around ``--speed-kmh`` serves the node; a seeded
statistics-tier record through that predictor's own gains (so every section is
estimated, as on a healthy vehicle) is sent to it as a sensor stack sends it: ``/clock``
and the speed at 10 Hz, and per channel either batches (``sensor_msgs/LaserScan``,
``--batch-s`` of samples each) or one ``sensor_msgs/Imu`` per sample. Every message is
handled before the next goes out (the node's work is measured, not a queue).

Prints JSON: process CPU per second of data and as a fraction of one core (the sender's
own publishing and the executor included: an upper bound of the node's share), the
latency from the message that completes a section to the arrival of its
``~/track_roughness`` (p50, p99, max), and the resident memory every ``--memory-every-s``
of data (flat when nothing accumulates).

    .venv/bin/python scripts/bench_observer.py --kind batch --channels body_acc,bogie1_acc,wheel1_acc --duration-s 3600
    .venv/bin/python scripts/bench_observer.py --kind imu --rate-hz 500 --channels body_acc,bogie1_acc --duration-s 300
"""  # noqa: E501

import argparse
import json
import os
import resource
import tempfile
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, LaserScan
from std_msgs.msg import Float64, Float64MultiArray, Header

from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route
from ridepsd.model.params import monitor_parameters
from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd_ros.node import RideMonitorNode

GRAVITY = 9.80665


def _rss_mb() -> float:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _stamp(t: float) -> Time:
    sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=["batch", "imu"], default="batch")
    parser.add_argument("--channels", default="body_acc,bogie1_acc,wheel1_acc")
    parser.add_argument("--rate-hz", type=float, default=2000.0)
    parser.add_argument("--batch-s", type=float, default=0.125)
    parser.add_argument("--speed-kmh", type=float, default=120.0)
    parser.add_argument("--duration-s", type=float, default=600.0)
    parser.add_argument("--memory-every-s", type=float, default=300.0)
    parser.add_argument("--cache-dir", default=os.path.join(tempfile.gettempdir(), "bench_obs"))
    args = parser.parse_args()
    channels = tuple(c.strip() for c in args.channels.split(","))
    v = args.speed_kmh
    config = PredictorConfig(
        speeds_kmh=(v - 5, v, v + 5),
        solver="harmonic",
        n_log=300,
        f_max_hz=1000.0,
        channels=channels,
    )
    params = monitor_parameters()
    predictor = Predictor(params, config, cache_dir=args.cache_dir).prepare(jobs=2)
    speed = v / 3.6
    sections = max(int(np.ceil(args.duration_s * speed / 200.0)), 1)
    record, _ = synthesize_route(
        [RouteSection(speed, 1.0)] * sections,
        predictor.unit_gains,
        channels=channels,
        sample_rate_hz=args.rate_hz,
        noise_psd={c: DEFAULT_NOISE_PSD.get(c, 0.0) for c in channels},
        seed=1,
    )
    fs = args.rate_hz
    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [
        Parameter("use_sim_time", value=True),
        Parameter("measured_channels", value=",".join(channels)),
    ]
    for c in channels:
        overrides += [
            Parameter(f"measured.{c}.kind", value=args.kind),
            Parameter(f"measured.{c}.sample_rate_hz", value=fs),
        ]
    node = RideMonitorNode(predictor=predictor, context=context, parameter_overrides=overrides)
    helper = rclpy.create_node("bench_sender", context=context)
    clock_pub = helper.create_publisher(Clock, "/clock", 10)
    speed_pub = helper.create_publisher(Float64, "speed", 10)
    kind = Imu if args.kind == "imu" else LaserScan
    pubs = {c: helper.create_publisher(kind, f"measured/{c}", 1000) for c in channels}
    arrivals = []
    helper.create_subscription(
        Float64MultiArray,
        "/ride_monitor/track_roughness",
        lambda m: arrivals.append(time.perf_counter()),
        100,
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(helper)
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        executor.spin_once(timeout_sec=0.05)

    # the timeline: speed at 10 Hz; samples at the time their (last) sample is taken
    n = record.n_samples
    per = 1 if args.kind == "imu" else round(args.batch_s * fs)
    events = [(k / 10.0, 0, "speed", k) for k in range(int(n / fs * 10) + 30)]
    for order, c in enumerate(channels, start=1):
        events += [((i + per - 1) / fs, order, c, i) for i in range(0, n - per + 1, per)]
    events.sort()

    def spin_until(condition):
        while not condition():
            executor.spin_once(timeout_sec=0.01)

    latencies, memory = [], [(0.0, _rss_mb())]
    next_memory = args.memory_every_s
    imu = Imu()
    imu.orientation_covariance[0] = -1.0
    imu.angular_velocity_covariance[0] = -1.0
    wall, cpu = time.perf_counter(), time.process_time()
    for t, _, what, i in events:
        published = node.sent["/ride_monitor/track_roughness"]
        sent = time.perf_counter()
        if what == "speed":
            clock = Clock()
            clock.clock = _stamp(t)
            clock_pub.publish(clock)
            spin_until(lambda t=t: node.get_clock().now().nanoseconds >= round(t * 1e9))
            taken = node.session.monitor.counts["speed_messages"]
            speed_pub.publish(Float64(data=speed))
            spin_until(lambda taken=taken: node.session.monitor.counts["speed_messages"] > taken)
        else:
            header = Header(stamp=_stamp(i / fs), frame_id=what)
            values = record.channels[what][i : i + per]
            if args.kind == "imu":
                imu.header = header
                imu.linear_acceleration = Vector3(z=float(values[0]) + GRAVITY)
                message = imu
            else:
                message = LaserScan(
                    header=header,
                    time_increment=1.0 / fs,
                    scan_time=per / fs,
                    ranges=values.astype(np.float32).tolist(),
                )
            taken = node.session.measured_taken[what]
            pubs[what].publish(message)
            spin_until(lambda what=what, taken=taken: node.session.measured_taken[what] > taken)
        if node.sent["/ride_monitor/track_roughness"] > published:
            spin_until(lambda: len(arrivals) >= node.sent["/ride_monitor/track_roughness"])
            latencies.append(arrivals[-1] - sent)
        if t >= next_memory:
            memory.append((round(t, 1), round(_rss_mb(), 1)))
            next_memory += args.memory_every_s
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    data_s = n / fs
    print(
        json.dumps(
            {
                "kind": args.kind,
                "channels": list(channels),
                "sample_rate_hz": fs,
                "data_s": round(data_s, 1),
                "messages": len(events),
                "sections_published": node.sent["/ride_monitor/track_roughness"],
                "cpu_s": round(cpu, 2),
                "wall_s": round(wall, 2),
                "cpu_ms_per_data_s": round(1e3 * cpu / data_s, 2),
                "cpu_fraction_of_a_core": round(cpu / data_s, 4),
                "latency_ms_p50": round(1e3 * float(np.percentile(latencies, 50)), 2),
                "latency_ms_p99": round(1e3 * float(np.percentile(latencies, 99)), 2),
                "latency_ms_max": round(1e3 * max(latencies), 2),
                "rss_mb_by_data_s": memory,
                "observer_counts": {
                    k: v
                    for k, v in sorted(node.session.observation.counts.items())
                    if "batches" not in k
                },
            },
            indent=1,
        )
    )
    node.shutdown()
    executor.shutdown()
    rclpy.shutdown(context=context)


if __name__ == "__main__":
    main()
