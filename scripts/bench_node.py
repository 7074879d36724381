"""Benchmark: node latency from a speed message to its last PSD/std message, in process.

A warm predictor (full default output grid, all channels; the speed grid of ``--speeds``)
serves the node; a helper node sends ``--messages`` speeds (each different by more than
the hysteresis, no rate limit) and records when the last output of each update arrives.
Prints JSON with p50/p99 latency and the process CPU time per update.

    .venv/bin/python scripts/bench_node.py [--messages 1000] [--solver harmonic]
"""

import argparse
import json
import os
import tempfile
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, UInt8

from ridepsd.model.params import default_parameters
from ridepsd.online.predictor import Predictor, PredictorConfig, speed_grid_kmh
from ridepsd.online.workers import single_blas_thread
from ridepsd_ros.node import RideMonitorNode


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=1000)
    parser.add_argument("--solver", default="harmonic")
    parser.add_argument("--speeds", default="100:140:5")
    parser.add_argument("--cache-dir", default=tempfile.mkdtemp())
    args = parser.parse_args()
    single_blas_thread()  # as the node's entry point does
    config = PredictorConfig(speeds_kmh=speed_grid_kmh(args.speeds), solver=args.solver)
    predictor = Predictor(default_parameters(), config, cache_dir=args.cache_dir).prepare(jobs=2)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = RideMonitorNode(predictor=predictor, context=context)
    node.set_parameters(
        [Parameter("speed_hysteresis_mps", value=0.0), Parameter("max_rate_hz", value=1000.0)]
    )
    helper = rclpy.create_node("bench", context=context)
    arrivals = []
    last_channel = node.session.channels[-1]
    from std_msgs.msg import Float64 as StdFloat

    helper.create_subscription(
        StdFloat,
        f"/ride_monitor/std/{last_channel}",
        lambda m: arrivals.append(time.perf_counter()),
        100,
    )
    speed = helper.create_publisher(Float64, "speed", 10)
    track = helper.create_publisher(UInt8, "track_class", 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(helper)
    while speed.get_subscription_count() == 0:
        executor.spin_once(timeout_sec=0.05)
    track.publish(UInt8(data=6))
    executor.spin_once(timeout_sec=0.1)
    low, high = predictor.speeds_mps[0], predictor.speeds_mps[-1]
    values = np.linspace(low + 0.01, high - 0.01, args.messages)
    latencies = []
    cpu_start = time.process_time()
    for value in values:
        count = len(arrivals)
        sent = time.perf_counter()
        speed.publish(Float64(data=float(value)))
        while len(arrivals) == count:
            executor.spin_once(timeout_sec=0.1)
        latencies.append(arrivals[-1] - sent)
    cpu = (time.process_time() - cpu_start) / args.messages
    print(
        json.dumps(
            {
                "messages": args.messages,
                "output_frequencies": int(predictor.frequencies_hz.size),
                "channels": len(node.session.channels),
                "latency_p50_ms": 1e3 * float(np.percentile(latencies, 50)),
                "latency_p99_ms": 1e3 * float(np.percentile(latencies, 99)),
                "cpu_ms_per_update": 1e3 * cpu,
                "cpu_fraction_at_10_hz": cpu * 10.0,
            },
            indent=1,
        )
    )
    node.shutdown()
    executor.shutdown()
    rclpy.shutdown(context=context)


if __name__ == "__main__":
    main()
