"""The main job: the live node fed by a recorded bag, its outputs recorded.

In one process and one executor (no discovery traffic leaves the process): the
ride-monitor node on the bag's simulated time (its predictor's missing speeds computed
in the background, those the next speed needs first), a lock-stepped :class:`BagPlayer`
of the input bag, a :class:`BagRecorder` of the node's outputs, and a listener that
prints one line per update (bag time of the causing input, speed, class, key stds, the
update's level). At the end the output bag is closed and a plot of the stds over time
with speed and class is written.

    python -m ridepsd_ros.main_job [--bag bags/run_a] [--out out/main_job] [--rate 10]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import Float64, Float64MultiArray

from ridepsd.errors import route_warnings
from ridepsd.online.config import MonitorConfig
from ridepsd.online.health import Level
from ridepsd.online.outputs import UNLOADING
from ridepsd.online.predictor import Predictor
from ridepsd.online.workers import single_blas_thread

from .bag_verbs.common import add_settings_arguments, preflight, settings
from .bags import TYPESTORE, Analysis, plot_analysis
from .measured_bags import estimate_summary, with_bag_inputs, write_estimate
from .node import RideMonitorNode
from .replay import BagPlayer, BagRecorder, LockStep
from .topics import (
    DIAGNOSTICS,
    FLOAT64,
    frequencies_topic,
    measured_output_topics,
    output_topics,
    resolve,
    roughness_topic,
    std_topic,
    topic,
)

__all__ = ["main", "run"]

_SUMMARY = ("body_acc", "bogie1_acc", "wheel1_force", "sleeper1_acc")
SPERLING = "comfort/sperling_wz"


def _parameters(config: MonitorConfig) -> list[Parameter]:
    """Node parameters of the settings ``config`` changes from their defaults."""
    return [Parameter(name, value=value) for name, value in config.changed().items()]


def _section_line(estimate) -> str:
    r, s = estimate.roughness, estimate.section
    low, high = r.intervals[0.95]
    best = r.most_probable_class
    return (
        f"section {s.index:3d} {s.start_m / 1e3:6.2f}-{s.end_m / 1e3:.2f} km "
        f"{3.6 * s.speed_mps:6.1f} km/h  A_v {r.a_v:.3f} [{low:.3f}, {high:.3f}] "
        f"class {best} (p {r.class_probabilities[best]:.2f})"
        + ("  VEHICLE FAULT" if estimate.fault else "")
        + "\n"
    )


class MainJob:
    """One lock-stepped replay through a live node (see :func:`run`): the node, a player
    of the bag, a recorder of the node's outputs and a listener that prints the updates,
    on one executor in a context of their own."""

    INPUTS = ("/speed", "/track_class")

    def __init__(self, context, bag, out_dir: Path, predictor, config: MonitorConfig, rate, stream):
        self.bag, self.out_dir, self.stream = bag, out_dir, stream
        self.analysis = Analysis()
        self.started = time.perf_counter()
        self.first_update_s: float | None = None  # wall time to the first printed update
        self.received = {"std": 0, "sperling": [], "unloading": []}
        self.estimates: list = []
        self._waiting_shown = 0.0
        self.context = context
        overrides = [Parameter("use_sim_time", value=True), *_parameters(config)]
        self.node = RideMonitorNode(
            predictor=predictor, context=self.context, parameter_overrides=overrides
        )
        self.session = self.node.session
        measured = config.measured_inputs()
        self.measured_topics = {resolve(s.topic): name for name, s in measured.items()}
        # what offline analysis writes (the frequency axis, latched, arrives once the
        # recorder subscribes), and the diagnostics
        self.per_update = dict(output_topics(self.session.channels))
        self.per_update.update(measured_output_topics(measured))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.recorder = BagRecorder(
            out_dir / "outputs",
            {**self.per_update, "/diagnostics": DIAGNOSTICS},
            stamp=lambda: self.player.stamp_ns,  # the bag time of the input being handled
            latched={frequencies_topic()},
            context=self.context,
        )
        self.listener = self._listen(bool(measured))
        self.lock_step = LockStep(
            self.executor,
            clocks=[self.node.get_clock()],
            settled=self.settled,
            before=self.speeds_ready,
        )
        self.player = BagPlayer(
            bag,
            rate=rate,
            lock_step=self.lock_step,
            clock_topics=set(self.INPUTS) if measured else None,
            context=self.context,
        )
        stamps = [stamp for topic, _, stamp, _ in self.player.messages if topic in self.INPUTS]
        self.first_input_s = (stamps[0] if stamps else self.player.start_stamp) * 1e-9

    def _listen(self, measured: bool):
        listener = rclpy.create_node("main_job_listener", context=self.context)
        listener.create_subscription(Float64MultiArray, std_topic(), self.on_std, 100)
        if measured:
            listener.create_subscription(
                Float64MultiArray, roughness_topic(), self.on_roughness, 100
            )
        sperling, unloading = self.received["sperling"], self.received["unloading"]
        wz_topic = topic(SPERLING)
        listener.create_subscription(Float64, wz_topic, lambda m: sperling.append(m.data), 100)
        listener.create_subscription(
            Float64MultiArray, topic(UNLOADING), lambda m: unloading.append(max(m.data)), 100
        )
        return listener

    # ---- what the listener hears -------------------------------------------------------
    def on_roughness(self, message: Float64MultiArray) -> None:
        # the estimate this message was built from (one input may complete two sections)
        index = int(message.data[0])
        estimate = next(e for e in self.session.recent_estimates if e.section.index == index)
        self.estimates.append(estimate)
        self.stream.write(_section_line(estimate))

    def on_std(self, message: Float64MultiArray) -> None:
        # lock-step: this std is that of the node's latest update (the next input goes
        # out only when it has been received)
        update = self.session.last_publication
        self.received["std"] += 1
        stds = dict(zip(self.session.channels, message.data, strict=True))
        bag_time = update.time_s - self.first_input_s
        if self.first_update_s is None:
            self.first_update_s = time.perf_counter() - self.started
        level = Level(update.level).name
        self.analysis.rows.append(
            {
                "time_s": bag_time,
                "speed_mps": update.speed_mps,
                "track_class": update.track_class,
                **{f"{c}_std_mean": v for c, v in stds.items()},
                "level": level,
            }
        )
        shown = "  ".join(f"{c} {stds[c]:.4g}" for c in _SUMMARY if c in stds)
        self.stream.write(
            f"t {bag_time:7.1f} s  {3.6 * update.speed_mps:6.1f} km/h  class "
            f"{update.track_class}  {shown}  diag {level}\n"
        )

    # ---- lock-step --------------------------------------------------------------------
    def settled(self) -> bool:
        """Every input sent so far handled, every output of it recorded and heard."""
        sent, taken, player = self.node.sent, self.session.measured_taken, self.player
        received = self.received
        return (
            self.session.inputs_handled >= sum(player.sent[t] for t in self.INPUTS)
            and all(taken[c] >= player.sent[t] for t, c in self.measured_topics.items())
            and len(self.estimates) >= sent[roughness_topic()]
            and all(self.recorder.received[t] >= sent[t] for t in self.per_update)
            and received["std"] >= sent[std_topic()]
            and len(received["sperling"]) >= sent[topic(SPERLING)]
            and len(received["unloading"]) >= sent[topic(UNLOADING)]
        )

    def speeds_ready(self, name: str, raw: bytes) -> None:
        """Before a speed message: its grid speeds computed (the precompute runs in the
        node's background thread, and serves this speed next)."""
        if name != self.INPUTS[0]:
            return
        predictor = self.session.predictor
        speed = TYPESTORE.deserialize_cdr(raw, FLOAT64).data
        speeds = predictor.speeds_mps
        if not (math.isfinite(speed) and speeds[0] <= speed <= speeds[-1]):
            return
        predictor.focus(speed)
        if predictor.ready_for(speed):
            return
        if time.perf_counter() - self._waiting_shown > 10.0:
            self._waiting_shown = time.perf_counter()
            done, total = self.session.progress
            state = f"precompute {done}/{total} speeds" if total else "reading the cache"
            self.stream.write(
                f"waiting for the grid speeds near {3.6 * speed:.1f} km/h ({state})\n"
            )
        self.lock_step.wait(
            lambda: predictor.ready_for(speed) or self.session.progress[0] < 0,
            f"the grid speeds near {3.6 * speed:.1f} km/h were not computed",
            timeout_s=3600.0,
        )
        if self.session.progress[0] < 0:
            raise RuntimeError("the precompute failed (see the node's log)")

    # ---- the run ------------------------------------------------------------------------
    def replay(self) -> None:
        members = (self.node, self.recorder, self.player, self.listener)
        for member in members:
            self.executor.add_node(member)
        publishers = self.player.publishers_
        self.lock_step.wait(
            lambda: all(
                publishers[t].get_subscription_count() for t in self.INPUTS if t in publishers
            ),
            "the node did not subscribe to the bag's inputs",
        )
        while not self.player.done:
            self.player.step()
            self.executor.spin_once(timeout_sec=min(0.02, self.player.wait_s()))
        self.recorder.close()

    def result(self, rate: float) -> Analysis:
        """What was published and how the replay went (:class:`Analysis`)."""
        analysis, received, player = self.analysis, self.received, self.player
        for row, wz, peak in zip(
            analysis.rows, received["sperling"], received["unloading"], strict=False
        ):
            row["sperling_wz"], row["unloading_ratio_peak"] = wz, peak
        analysis.counts = dict(sorted(self.session.monitor.counts.items()))
        if self.session.observation is not None:
            analysis.measured_counts = dict(sorted(self.session.observation.counts.items()))
            analysis.estimates = self.estimates
            analysis.settings = self.session.observation.settings
        analysis.replay = {
            "first_update_s": self.first_update_s,
            "messages": player.published,
            "wall_s": player.wall_s,
            "rate_asked": rate,
            "rate_effective": player.effective_rate,
            "lag_s": player.lag_s,
        }
        return analysis

    def close(self) -> None:
        self.node.shutdown()
        self.executor.shutdown()
        for member in (self.node, self.recorder, self.player, self.listener):
            member.destroy_node()


def run(
    bag, out_dir, predictor: Predictor | None, *, rate: float = 10.0, config=None, stream=None
) -> Analysis:
    """Replay ``bag`` through a live node serving ``predictor``; returns what it published.

    The replay is lock-stepped in bag time (:class:`~ridepsd_ros.replay.LockStep`): the
    node runs on simulated time from the player's ``/clock``, every input is handled and
    every output recorded and printed before the next message goes out, so what the node
    publishes does not depend on ``rate`` or on how busy the machine is. If the machine
    cannot keep up with ``rate`` the replay slows down and says so. Every printed and
    recorded row carries the bag time of the input that caused it.

    The predictor's missing grid speeds are computed in the background by the node,
    those the next speed message needs first: before each speed message the replay waits
    until they are ready, so the first update comes after a few speeds rather than after
    the whole grid, and nothing is published differently from offline analysis.

    A bag with measured accelerations (``/measured/<channel>``) is observed too: the node
    estimates every section, one line per section is printed, and ``out_dir/estimate``
    receives ``sections.json``/``.csv``, ``roughness.png`` (along the route, with the truth
    from the bag's ``truth.json`` when there is one) and ``bands.png``; the estimates are
    in :attr:`Analysis.estimates`.

    ``config`` (:class:`~ridepsd.online.config.MonitorConfig`, default: the node's
    defaults with the bag's measured channels) is what the node is started with; with
    ``predictor`` None the node builds its own from it.

    Writes ``out_dir/outputs`` (MCAP bag of the node's topics) and ``out_dir/std.png``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    config = config or with_bag_inputs({"precompute_jobs": os.cpu_count() or 1}, bag)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        job = MainJob(context, bag, out_dir, predictor, config, rate, stream or sys.stdout)
        with single_blas_thread():  # as the node's own process runs
            job.replay()
        analysis = job.result(rate)
        job.close()
    finally:
        rclpy.shutdown(context=context)
    plot_analysis(analysis, out_dir / "std.png")
    if analysis.estimates:
        write_estimate(analysis, analysis.settings, bag, out_dir / "estimate")
    return analysis


def _report(analysis: Analysis, args, elapsed_s: float) -> None:
    replay = analysis.replay
    print(
        f"replayed {replay['messages']} messages in {replay['wall_s']:.1f} s: "
        f"{replay['rate_effective']:.1f}x bag time (asked {replay['rate_asked']:g}x)"
    )
    if replay["rate_effective"] < 0.95 * replay["rate_asked"]:
        print(
            "the machine could not keep up with the asked rate: the replay slowed down "
            f"(up to {replay['lag_s']:.1f} s behind schedule) instead of dropping or "
            "merging messages"
        )
    print(f"{len(analysis.rows)} updates; counters {analysis.counts}")
    if replay["first_update_s"] is not None:
        print(f"first update {replay['first_update_s']:.1f} s after the start")
    if analysis.estimates:
        print(estimate_summary(analysis, args.bag))
    print(
        f"wrote {args.out}/outputs (MCAP bag) and {args.out}/std.png"
        + (f", {args.out}/estimate/" if analysis.estimates else "")
        + f" in {elapsed_s:.0f} s"
    )


def main(argv: list[str] | None = None) -> int:
    """Command line of the main job; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parents[2]
    parser.add_argument("--bag", default=str(here / "bags" / "run_a"))
    parser.add_argument("--out", default="out/main_job")
    parser.add_argument("--rate", type=float, default=10.0, help="replay speed-up")
    add_settings_arguments(parser, topics=False)
    args = parser.parse_args(argv)
    # in-process only: no discovery traffic leaves this process unless asked for
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    single_blas_thread()  # as the node's entry point: its products are small
    route_warnings(lambda text: print(f"main job: warning: {text}", file=sys.stderr))
    start = time.perf_counter()
    try:  # everything that can be checked is checked before the (long) precompute
        if not args.rate > 0:
            raise ValueError(f"--rate {args.rate:g}: must be > 0")
        values = settings(args, precompute_jobs=os.cpu_count() or 1)
        _, config, predictor = preflight(
            args.bag, Path(args.out) / "outputs", values, prog="main job"
        )
    except (ValueError, OSError) as error:  # BagError and ConfigError included
        print(f"main job: error: {error}", file=sys.stderr)
        return 2
    analysis = run(args.bag, args.out, predictor, rate=args.rate, config=config)
    _report(analysis, args, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
