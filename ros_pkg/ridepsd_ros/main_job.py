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
from ridepsd.online.predictor import DEFAULT_SPEEDS, Predictor
from ridepsd.online.session import build_predictor
from ridepsd.online.workers import single_blas_thread
from ridepsd.solvers.moving import SOLVERS

from .bags import TYPESTORE, Analysis, BagError, plot_analysis, read_inputs
from .measured_bags import estimate_summary, with_bag_inputs, write_estimate
from .node import RideMonitorNode
from .replay import BagPlayer, BagRecorder, LockStep
from .topics import FLOAT64, measured_output_topics, output_topics, resolve, roughness_topic

__all__ = ["main", "run"]

_SUMMARY = ("body_acc", "bogie1_acc", "wheel1_force", "sleeper1_acc")


def _parameters(config: MonitorConfig) -> list[Parameter]:
    """Node parameters of the settings ``config`` changes from their defaults."""
    return [Parameter(name, value=value) for name, value in config.changed().items()]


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
    stream = stream or sys.stdout
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    analysis = Analysis()
    config = config or with_bag_inputs({"precompute_jobs": os.cpu_count() or 1}, bag)
    measured = config.measured_inputs()
    overrides = [Parameter("use_sim_time", value=True), *_parameters(config)]
    started = time.perf_counter()
    try:
        node = RideMonitorNode(predictor=predictor, context=context, parameter_overrides=overrides)
        predictor = node.session.predictor
        channels = node.session.channels
        # what offline analysis writes (the latched frequency axis is published before
        # the recorder exists and arrives late), and the diagnostics
        per_update = {
            t: m for t, m in output_topics(channels).items() if not t.endswith("/frequencies")
        }
        per_update.update(measured_output_topics(measured))
        outputs = {**per_update, "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
        executor = SingleThreadedExecutor(context=context)
        player = None  # the recorder stamps with the bag time of the input being handled
        recorder = BagRecorder(
            out_dir / "outputs", outputs, stamp=lambda: player.stamp_ns, context=context
        )
        listener = rclpy.create_node("main_job_listener", context=context)
        received = {"std": 0, "sperling": [], "unloading": []}
        first_update_s = []  # wall time from the start to the first printed update
        inputs = ("/speed", "/track_class")
        measured_topics = {resolve(spec.topic): name for name, spec in measured.items()}
        estimates = []

        def on_roughness(message: Float64MultiArray) -> None:
            # the estimate this message was built from (one input may complete two sections)
            index = int(message.data[0])
            estimate = next(e for e in node.session.recent_estimates if e.section.index == index)
            estimates.append(estimate)
            r, s = estimate.roughness, estimate.section
            low, high = r.intervals[0.95]
            best = r.most_probable_class
            stream.write(
                f"section {s.index:3d} {s.start_m / 1e3:6.2f}-{s.end_m / 1e3:.2f} km "
                f"{3.6 * s.speed_mps:6.1f} km/h  A_v {r.a_v:.3f} [{low:.3f}, {high:.3f}] "
                f"class {best} (p {r.class_probabilities[best]:.2f})"
                + ("  VEHICLE FAULT" if estimate.fault else "")
                + "\n"
            )

        first_input = None

        def on_std(message: Float64MultiArray) -> None:
            # lock-step: this std is that of the node's latest update (the next input goes
            # out only when it has been received)
            update = node.session.last_publication
            received["std"] += 1
            stds = dict(zip(channels, message.data, strict=True))
            bag_time = update.time_s - first_input
            if not first_update_s:
                first_update_s.append(time.perf_counter() - started)
            analysis.rows.append(
                {
                    "time_s": bag_time,
                    "speed_mps": update.speed_mps,
                    "track_class": update.track_class,
                    **{f"{c}_std_mean": v for c, v in stds.items()},
                    "level": Level(update.level).name,
                }
            )
            shown = "  ".join(f"{c} {stds[c]:.4g}" for c in _SUMMARY if c in stds)
            stream.write(
                f"t {bag_time:7.1f} s  {3.6 * update.speed_mps:6.1f} km/h  class "
                f"{update.track_class}  {shown}  diag {Level(update.level).name}\n"
            )

        listener.create_subscription(Float64MultiArray, "/ride_monitor/std", on_std, 100)
        if measured:
            listener.create_subscription(
                Float64MultiArray, roughness_topic(node.get_name()), on_roughness, 100
            )
        listener.create_subscription(
            Float64,
            "/ride_monitor/comfort/sperling_wz",
            lambda m: received["sperling"].append(m.data),
            100,
        )
        listener.create_subscription(
            Float64MultiArray,
            "/ride_monitor/comfort/unloading_ratio_peak",
            lambda m: received["unloading"].append(max(m.data)),
            100,
        )
        recorded = list(per_update)  # diagnostics run on a timer: not per input

        def settled() -> bool:
            sent = node.sent
            return (
                node.session.inputs_handled >= sum(player.sent[t] for t in inputs)
                and all(
                    node.session.measured_taken[c] >= player.sent[t]
                    for t, c in measured_topics.items()
                )
                and len(estimates) >= sent[roughness_topic(node.get_name())]
                and all(recorder.received[t] >= sent[t] for t in recorded)
                and received["std"] >= sent["/ride_monitor/std"]
                and len(received["sperling"]) >= sent["/ride_monitor/comfort/sperling_wz"]
                and len(received["unloading"]) >= sent["/ride_monitor/comfort/unloading_ratio_peak"]
            )

        grid = (predictor.speeds_mps[0], predictor.speeds_mps[-1])
        waiting = {"shown": 0.0}

        def speeds_ready(topic: str, raw: bytes) -> None:
            """Before a speed message: its grid speeds computed (the precompute runs in
            the node's background thread, and serves this speed next)."""
            if topic not in speed_topics:
                return
            speed = TYPESTORE.deserialize_cdr(raw, FLOAT64).data
            if not (math.isfinite(speed) and grid[0] <= speed <= grid[1]):
                return
            predictor.focus(speed)
            if predictor.ready_for(speed):
                return
            if time.perf_counter() - waiting["shown"] > 10.0:
                waiting["shown"] = time.perf_counter()
                done, total = node.session.progress
                state = f"precompute {done}/{total} speeds" if total else "reading the cache"
                stream.write(f"waiting for the grid speeds near {3.6 * speed:.1f} km/h ({state})\n")
            lock_step.wait(
                lambda: predictor.ready_for(speed) or node.session.progress[0] < 0,
                f"the grid speeds near {3.6 * speed:.1f} km/h were not computed",
                timeout_s=3600.0,
            )
            if node.session.progress[0] < 0:
                raise RuntimeError("the precompute failed (see the node's log)")

        speed_topics = {"/speed"}
        lock_step = LockStep(
            executor, clocks=[node.get_clock()], settled=settled, before=speeds_ready
        )
        player = BagPlayer(
            bag,
            rate=rate,
            lock_step=lock_step,
            clock_topics=set(inputs) if measured else None,
            context=context,
        )
        stamps = [stamp for topic, _, stamp, _ in player.messages if topic in inputs]
        first_input = (stamps[0] if stamps else player.start_stamp) * 1e-9
        for member in (node, recorder, player, listener):
            executor.add_node(member)
        lock_step.wait(
            lambda: all(
                player.publishers_[t].get_subscription_count()
                for t in inputs
                if t in player.publishers_
            ),
            "the node did not subscribe to the bag's inputs",
        )
        while not player.done:
            player.step()
            executor.spin_once(timeout_sec=min(0.02, player.wait_s()))
        recorder.close()
        for row, wz, peak in zip(
            analysis.rows, received["sperling"], received["unloading"], strict=False
        ):
            row["sperling_wz"], row["unloading_ratio_peak"] = wz, peak
        analysis.counts = dict(sorted(node.session.monitor.counts.items()))
        if node.session.observation is not None:
            analysis.measured_counts = dict(sorted(node.session.observation.counts.items()))
            analysis.estimates = estimates
            settings = node.session.observation.settings
        analysis.replay = {
            "first_update_s": first_update_s[0] if first_update_s else None,
            "messages": player.published,
            "wall_s": player.wall_s,
            "rate_asked": rate,
            "rate_effective": player.effective_rate,
            "lag_s": player.lag_s,
        }
        node.shutdown()
        executor.shutdown()
        for member in (node, recorder, player, listener):
            member.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    plot_analysis(analysis, out_dir / "std.png")
    if analysis.estimates:
        write_estimate(analysis, settings, bag, out_dir / "estimate")
    return analysis


def main(argv: list[str] | None = None) -> int:
    """Command line of the main job; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).resolve().parents[2]
    parser.add_argument("--bag", default=str(here / "bags" / "run_a"))
    parser.add_argument("--out", default="out/main_job")
    parser.add_argument("--rate", type=float, default=10.0, help="replay speed-up")
    parser.add_argument(
        "--params-file", help="the node's parameter YAML (ros__parameters) it is started with"
    )
    parser.add_argument("--solver", choices=SOLVERS, help="default 'harmonic'")
    parser.add_argument("--speeds", help=f"predictor grid, km/h (default {DEFAULT_SPEEDS})")
    parser.add_argument("--cache-dir")
    args = parser.parse_args(argv)
    # in-process only: no discovery traffic leaves this process unless asked for
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    single_blas_thread()  # as the node's entry point: its products are small
    route_warnings(lambda text: print(f"main job: warning: {text}", file=sys.stderr))
    start = time.perf_counter()
    try:  # everything that can be checked is checked before the (long) precompute
        if not args.rate > 0:
            raise ValueError(f"--rate {args.rate:g}: must be > 0")
        inputs = read_inputs(args.bag)
        if inputs.damage:
            print(f"main job: warning: {inputs.damage}", file=sys.stderr)
        if (Path(args.out) / "outputs").exists():
            raise BagError(f"{args.out}/outputs exists; choose another --out")
        values = MonitorConfig.from_yaml(args.params_file).changed() if args.params_file else {}
        values.setdefault("precompute_jobs", os.cpu_count() or 1)
        for option, name in (
            ("solver", "solver"),
            ("speeds", "speeds_kmh"),
            ("cache_dir", "cache_dir"),
        ):
            if getattr(args, option) is not None:
                values[name] = getattr(args, option)
        config = with_bag_inputs(values, args.bag)
        predictor = build_predictor(config)
        problem = predictor.check_cache()
        if problem:
            raise ValueError(f"{problem}; give a writable folder with --cache-dir")
    except (ValueError, OSError) as error:  # BagError and ConfigError included
        print(f"main job: error: {error}", file=sys.stderr)
        return 2
    analysis = run(args.bag, args.out, predictor, rate=args.rate, config=config)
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
        + " in "
        f"{time.perf_counter() - start:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
