"""Soak: a long generated bag through offline analysis and the live node, and the node
under a steady 100 Hz speed input. Prints JSON (memory, drift, queues, latency).

``bag``: writes a route bag of ``--hours`` (speed 10 Hz, class 1 Hz; runs between
stations, class changes, bad inputs), analyses it offline in a child process (peak RSS),
replays it through the main job (live node, lock-step, ``--rate``) in another (RSS
sampled along the way), and compares the two outputs message by message.

``node``: starts the node entry point as its own process on the full default output
grid, sends it speeds at ``--hz`` for ``--minutes`` (hysteresis 0 and no rate limit, so
every input is an update) and measures, per update, the time from sending the speed to
the arrival of its last output, the node's CPU and RSS (from /proc), and the backlog
(inputs sent minus inputs the node reports in its diagnostics).

    .venv/bin/python scripts/soak.py bag [--hours 1] [--rate 1000]
    .venv/bin/python scripts/soak.py node [--hz 100] [--minutes 10] [--cache-dir DIR]
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def route(hours: float, seed: int = 7):
    """(speeds, classes): runs of 8-25 min between stations at 60-300 km/h, 1-3 min
    stops, a class change every 5-15 min, a few bad readings."""
    rng = np.random.default_rng(seed)
    duration = hours * 3600.0
    t = np.arange(0.0, duration, 0.1)
    speed = np.zeros_like(t)
    start = 30.0
    while start < duration:
        run = rng.uniform(480, 1500)
        top = rng.uniform(60, 300) / 3.6
        ramp = top / 0.5
        rel = t - start
        inside = (rel >= 0) & (rel < run)
        profile = np.minimum.reduce([top * np.ones_like(rel), 0.5 * rel, 0.8 * (run - rel)])
        speed[inside] = np.maximum(profile[inside], 0.0)
        speed[inside] += 0.3 * np.sin(2 * np.pi * rel[inside] / 37.0) * (rel[inside] > ramp)
        start += run + rng.uniform(60, 180)
    speeds = list(zip(t.tolist(), np.maximum(speed, 0.0).tolist(), strict=True))
    bad = rng.choice(len(speeds), size=int(20 * hours), replace=False)
    for k in sorted(bad.tolist()):
        speeds[k] = (speeds[k][0], float(rng.choice([np.nan, np.inf, -3.0, 900.0])))
    classes, current = [], 6
    changes = np.cumsum(rng.uniform(300, 900, size=int(hours * 12) + 2))
    for second in np.arange(0.0, duration, 1.0):
        while changes.size and second >= changes[0]:
            current = int(rng.integers(1, 7))
            changes = changes[1:]
        classes.append((float(second), current))
    return speeds, classes


def _rss_mb(pid="self") -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _child_offline(bag, out, cache):
    from ridepsd.model.params import monitor_parameters
    from ridepsd.online.predictor import Predictor, PredictorConfig
    from ridepsd_ros.bags import analyze_bag

    predictor = Predictor(monitor_parameters(), PredictorConfig(), cache_dir=cache).prepare(jobs=2)
    start = time.perf_counter()
    analysis = analyze_bag(bag, out, predictor)
    return {
        "publications": len(analysis.rows),
        "counts": analysis.counts,
        "s": round(time.perf_counter() - start, 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


def _child_live(bag, out, cache, rate):
    import threading

    from ridepsd.model.params import monitor_parameters
    from ridepsd.online.predictor import Predictor, PredictorConfig
    from ridepsd_ros.main_job import run

    predictor = Predictor(monitor_parameters(), PredictorConfig(), cache_dir=cache).prepare(jobs=2)
    samples, stop = [], threading.Event()

    def sample():
        t0 = time.perf_counter()
        while not stop.wait(5.0):
            samples.append((round(time.perf_counter() - t0, 1), round(_rss_mb(), 1)))

    threading.Thread(target=sample, daemon=True).start()
    start = time.perf_counter()
    with open(os.devnull, "w") as sink:
        analysis = run(bag, out, predictor, rate=rate, stream=sink)
    stop.set()
    return {
        "publications": len(analysis.rows),
        "counts": analysis.counts,
        "replay": analysis.replay,
        "s": round(time.perf_counter() - start, 1),
        "rss_mb_samples": samples[:: max(1, len(samples) // 12)],
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }


def _in_child(function, *args):
    here = str(Path(__file__).parent)
    code = (
        f"import json, sys; sys.path.insert(0, {here!r}); import soak; "
        f"print(json.dumps(soak.{function}(*{args!r})))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    return json.loads(done.stdout.strip().splitlines()[-1])


def soak_bag(args) -> dict:
    from rosbags.highlevel import AnyReader

    from ridepsd_ros.bags import TYPESTORE, write_input_bag
    from ridepsd_ros.topics import output_topics

    work = Path(tempfile.mkdtemp(prefix="ridepsd-soak-"))
    bag = write_input_bag(work / "route", *route(args.hours))
    size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
    offline = _in_child("_child_offline", str(bag), str(work / "offline"), args.cache_dir)
    live = _in_child("_child_live", str(bag), str(work / "live"), args.cache_dir, args.rate)

    def decoded(path):
        from ridepsd.model.channels import PREDICTED_CHANNELS as CHANNELS

        topics = {t for t in output_topics(CHANNELS) if "frequencies" not in t}
        with AnyReader([path], default_typestore=TYPESTORE) as reader:
            chosen = [c for c in reader.connections if c.topic in topics]
            for c, stamp, raw in reader.messages(connections=chosen):
                yield c.topic, stamp, np.asarray(reader.deserialize(raw, c.msgtype).data)

    compared = mismatched = 0
    ours = sorted(decoded(work / "live" / "outputs"), key=lambda m: (m[1], m[0]))
    theirs = sorted(decoded(work / "offline"), key=lambda m: (m[1], m[0]))
    for a, b in zip(ours, theirs, strict=False):
        compared += 1
        if a[0] != b[0] or a[1] != b[1] or not np.array_equal(a[2], b[2]):
            mismatched += 1
    return {
        "bag_hours": args.hours,
        "bag_mb": round(size_mb, 1),
        "offline": offline,
        "live": live,
        "messages_live": len(ours),
        "messages_offline": len(theirs),
        "compared": compared,
        "mismatched": mismatched,
    }


def soak_node(args) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64, UInt8

    from ridepsd.model.channels import PREDICTED_CHANNELS as CHANNELS

    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID="61",
        PYTHONUNBUFFERED="1",
    )
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="61")
    command = [
        sys.executable,
        "-m",
        "ridepsd_ros",
        "--ros-args",
        "-p",
        "speed_hysteresis_mps:=0.0",
        "-p",
        "max_rate_hz:=1000.0",
    ]
    if args.cache_dir:
        command += ["-p", f"cache_dir:={args.cache_dir}"]
    rclpy.init()
    driver = rclpy.create_node("soak_driver")
    arrivals, diagnostics = [], []
    driver.create_subscription(
        Float64,
        f"/ride_monitor/std/{list(CHANNELS)[-1]}",
        lambda m: arrivals.append(time.perf_counter()),
        1000,
    )
    driver.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
    speed = driver.create_publisher(Float64, "speed", 1000)
    track = driver.create_publisher(UInt8, "track_class", 10)
    executor = SingleThreadedExecutor()
    executor.add_node(driver)
    node = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:

        def ready():
            values = {kv.key: kv.value for d in diagnostics[-1:] for kv in d.status[0].values}
            done, _, total = values.get("precompute", "").partition(" ")[0].partition("/")
            return speed.get_subscription_count() and done and done == total

        end = time.monotonic() + 1200
        while time.monotonic() < end and not ready():
            executor.spin_once(timeout_sec=0.1)
        track.publish(UInt8(data=6))
        for _ in range(20):
            executor.spin_once(timeout_sec=0.05)
        n = int(args.hz * args.minutes * 60)
        sent = []
        backlog, rss = [], []
        ticks = os.sysconf("SC_CLK_TCK")

        def cpu_s():
            fields = Path(f"/proc/{node.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / ticks

        cpu0, t0 = cpu_s(), time.perf_counter()
        for k in range(n):
            due = t0 + k / args.hz
            while (now := time.perf_counter()) < due:
                executor.spin_once(timeout_sec=max(0.0, due - now))
            value = 30.0 + 10.0 * np.sin(2 * np.pi * k / (args.hz * 60)) + 1e-6 * (k % 2)
            sent.append(time.perf_counter())
            speed.publish(Float64(data=float(value)))
            if k % int(args.hz * 10) == 0:
                rss.append((round(time.perf_counter() - t0), round(_rss_mb(node.pid), 1)))
                if diagnostics:
                    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
                    backlog.append(k - int(values.get("speed_messages", 0)))
        end = time.monotonic() + 30
        while len(arrivals) < n and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        cpu = cpu_s() - cpu0
        latency = (np.array(arrivals[:n]) - np.array(sent[: len(arrivals[:n])])) * 1e3
        return {
            "hz": args.hz,
            "minutes": args.minutes,
            "sent": n,
            "updates_received": len(arrivals),
            "latency_ms": {
                q: round(float(np.percentile(latency, p)), 2)
                for q, p in (("p50", 50), ("p99", 99), ("max", 100))
            },
            "node_cpu_fraction_of_a_core": round(cpu / (time.perf_counter() - t0), 3),
            "node_rss_mb": rss[:: max(1, len(rss) // 12)],
            "backlog_at_diagnostics": {"max": max(backlog, default=0), "last": backlog[-1:]},
        }
    finally:
        node.terminate()
        node.wait(timeout=60)
        driver.destroy_node()
        rclpy.shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    bag = commands.add_parser("bag")
    bag.add_argument("--hours", type=float, default=1.0)
    bag.add_argument("--rate", type=float, default=1000.0)
    node = commands.add_parser("node")
    node.add_argument("--hz", type=float, default=100.0)
    node.add_argument("--minutes", type=float, default=10.0)
    for sub in (bag, node):
        sub.add_argument("--cache-dir", default=None)
    args = parser.parse_args()
    report = soak_bag(args) if args.command == "bag" else soak_node(args)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
