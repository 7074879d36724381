"""The live view under load: CPU, latency and memory of the `ridepsd view` process.

A driver in this process publishes what the node publishes, at its rate: 10 updates per
second (a PSD of every channel on the default 1200-point grid, the stds, the comfort
scalars, the unloading peaks), a measured section every 5 s (3 measured channels' band
arrays, roughness, fault; 200 m at 144 km/h) and diagnostics at 1 Hz, all built by the
core's own session and outputs. The view runs as its own process (the real command, on
LOCALHOST with a domain of its own). A WebSocket client here, as the page, notes when
each update arrives; the first std value carries the update's sequence number, so the
latency is from publication to the page's receipt.

    .venv/bin/python scripts/bench_view.py [--minutes 60] [--out out/bench_view.json]

Prints JSON: the view process's CPU share (of one core) per minute and overall, RSS per
minute, and latency percentiles.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
UPDATE_HZ = 10.0
SECTION_S = 5.0


def _proc(pid: int) -> tuple[float, float]:
    """(CPU seconds, RSS MB) of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    cpu = (int(fields[11]) + int(fields[12])) / ticks
    rss = int(fields[21]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    return cpu, rss


class Driver:
    """Publishes the node's topics from a session of the core (module docstring)."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64, Float64MultiArray

        from ridepsd.online.config import MonitorConfig
        from ridepsd.online.outputs import section_outputs
        from ridepsd.online.session import MonitorSession, build_predictor
        from ridepsd_ros.bags import analyze_bag
        from ridepsd_ros.measured_bags import with_bag_inputs
        from ridepsd_ros.messages import output_message, status_message
        from ridepsd_ros.topics import FLOAT64, message_type

        self.output_message, self.status_message = output_message, status_message
        cache = tempfile.mkdtemp(prefix="bench-view-cache-")
        config = MonitorConfig.from_values({"speeds_kmh": "115:165:5", "cache_dir": cache})
        predictor = build_predictor(config).prepare(jobs=2)
        self.session = MonitorSession(config, predictor)
        self.session.on_class(0.0, 4)
        bag = ROOT / "bags" / "measured_healthy"
        scratch = Path(tempfile.mkdtemp(prefix="bench-view-")) / "out"
        analysis = analyze_bag(bag, scratch, predictor, config=with_bag_inputs({}, bag))
        self.sections = [section_outputs(e) for e in analysis.estimates]
        self.node = rclpy.create_node("ride_monitor", context=context)
        names = [o.name for o in self.session.on_speed(0.1, 40.0)]
        names += [o.name for o in self.sections[0]]
        self.publishers = {
            n: self.node.create_publisher(
                Float64 if message_type(n) == FLOAT64 else Float64MultiArray, f"~/{n}", 10
            )
            for n in dict.fromkeys(names)
        }
        self.diagnostics = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.published: dict[int, float] = {}
        self.seq = 0

    def update(self, now_s: float) -> None:
        """One update: a new speed (the hysteresis passed) and its outputs."""
        self.seq += 1
        speed = 40.0 + 3.0 * np.sin(0.1 * self.seq) + 1e-3 * (self.seq % 2)
        self.session.monitor.published = None  # every tick publishes (10 Hz)
        outputs = self.session.on_speed(now_s, speed)
        for output in outputs:
            message = self.output_message(output)
            if output.name == "std":
                message.data[0] = float(self.seq)  # the sequence number, for the latency
                self.published[self.seq] = time.monotonic()
            self.publishers[output.name].publish(message)

    def section(self, k: int) -> None:
        for output in self.sections[k % len(self.sections)]:
            self.publishers[output.name].publish(self.output_message(output))

    def diagnose(self, now_s: float) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        array = DiagnosticArray(
            status=[self.status_message(s) for s in self.session.statuses(now_s)]
        )
        self.diagnostics.publish(array)


async def _listen(url: str, driver: Driver, latencies: list, stop: threading.Event) -> None:
    import aiohttp

    async with aiohttp.ClientSession() as session:
        while not stop.is_set():
            try:
                async with session.ws_connect(url, max_msg_size=0) as ws:
                    async for message in ws:
                        received = time.monotonic()
                        state = json.loads(message.data)
                        if not state["updates"]:
                            continue
                        last = state["updates"][-1]
                        seq = int(next(v for k, v in last.items() if k.startswith("std:")))
                        sent = driver.published.pop(seq, None)
                        if sent is not None:
                            latencies.append(received - sent)
                        for old in [s for s in driver.published if s < seq]:
                            driver.published.pop(old)  # skipped: a newer one was shown
                        if stop.is_set():
                            return
            except aiohttp.ClientError:
                await asyncio.sleep(0.5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--port", type=int, default=8799)
    parser.add_argument("--out")
    args = parser.parse_args()
    domain = str(os.getpid() % 80 + 10)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=domain)
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=domain)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    driver = Driver(context)
    view = subprocess.Popen(
        [sys.executable, "-m", "ridepsd_ros.view.cli", "--port", str(args.port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    latencies: list[float] = []
    stop = threading.Event()
    url = f"ws://127.0.0.1:{args.port}/ws"
    listener = threading.Thread(
        target=lambda: asyncio.run(_listen(url, driver, latencies, stop)), daemon=True
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(driver.node)
    minutes = []
    try:
        time.sleep(3.0)  # the view starts and discovers the topics
        listener.start()
        start = time.monotonic()
        cpu0, _ = _proc(view.pid)
        last_cpu, last_mark = cpu0, start
        tick = 0
        while time.monotonic() - start < 60.0 * args.minutes:
            now = time.monotonic()
            driver.update(now)
            if tick % int(SECTION_S * UPDATE_HZ) == 0:
                driver.section(tick // int(SECTION_S * UPDATE_HZ))
            if tick % int(UPDATE_HZ) == 0:
                driver.diagnose(now)
            executor.spin_once(timeout_sec=0.0)
            tick += 1
            if now - last_mark >= 60.0:
                cpu, rss = _proc(view.pid)
                minutes.append(
                    {
                        "minute": len(minutes) + 1,
                        "cpu_share": (cpu - last_cpu) / (now - last_mark),
                        "rss_mb": round(rss, 1),
                        "latencies": len(latencies),
                    }
                )
                print(json.dumps(minutes[-1]), flush=True)
                last_cpu, last_mark = cpu, now
            time.sleep(max(0.0, start + tick / UPDATE_HZ - time.monotonic()))
        cpu, rss = _proc(view.pid)
        elapsed = time.monotonic() - start
    finally:
        stop.set()
        view.send_signal(signal.SIGTERM)
        view.wait(timeout=30)
        executor.shutdown()
        driver.node.destroy_node()
        rclpy.shutdown(context=context)
    lat = np.array(latencies) * 1e3
    result = {
        "minutes": args.minutes,
        "updates_published": driver.seq,
        "updates_received": len(latencies),
        "cpu_share_overall": (cpu - cpu0) / elapsed,
        "rss_mb_first_minute": minutes[0]["rss_mb"] if minutes else None,
        "rss_mb_end": round(rss, 1),
        "latency_ms": {
            "p50": float(np.percentile(lat, 50)),
            "p99": float(np.percentile(lat, 99)),
            "max": float(lat.max()),
            "mean": statistics.fmean(lat),
        }
        if lat.size
        else None,
        "per_minute": minutes,
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
