"""The ride-monitor node: speed and track class in, predicted PSDs and stds out.

Parameters -> :class:`ridepsd.online.session.MonitorSession` -> publishers: every message
becomes a session event, every returned output a message, and the session's health
statuses go to ``/diagnostics`` on a timer. Topics, types and parameters:
``docs/ros_node.md`` (the parameters are declared from :mod:`ridepsd.online.config`).

The predictor's missing grid speeds are computed in a background thread (which starts
worker processes); the node answers as soon as the speeds it needs are ready. Decisions
are made only when a message arrives, exactly as in offline bag analysis, which therefore
reproduces the node's output.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections import Counter

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, LaserScan
from std_msgs.msg import Float64, Float64MultiArray, UInt8

from ridepsd.errors import route_warnings
from ridepsd.model.params import read_identification
from ridepsd.online.config import SETTINGS, MonitorConfig, measured_settings
from ridepsd.online.outputs import FREQUENCIES, prediction_names, section_names
from ridepsd.online.predictor import Predictor
from ridepsd.online.session import MonitorSession
from ridepsd.online.workers import single_blas_thread

from .measured import take
from .messages import output_message, status_message
from .topics import FLOAT64, NODE_NAME, message_type

__all__ = ["RideMonitorNode", "main"]

# deep enough for bursts: inputs queued while a query runs must not be lost
INPUT_DEPTH = 1000
LOG_INTERVAL_S = 5.0  # the same kind of log line at most this often
_LOG_LEVELS = {"precompute": "info", "not_ready": "info", "precompute_failed": "error"}
_INPUT_TYPES = {"imu": Imu, "batch": LaserScan}


class RideMonitorNode(Node):
    """See the module docstring. ``predictor`` may be passed in (tests, the main job);
    else it is built from the parameters."""

    def __init__(self, predictor: Predictor | None = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._lock = threading.Lock()
        self._logged: dict[str, float] = {}
        self.session = MonitorSession(self._declare(), predictor, log=self._log)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.sent: Counter = Counter()  # messages published per topic (diagnostics excluded)
        self._by_output = self._outputs()
        for spec in self.session.config.measured_inputs().values():
            depth = max(INPUT_DEPTH, int(2 * spec.sample_rate_hz))  # >= 2 s of samples
            self.create_subscription(
                _INPUT_TYPES[spec.kind],
                spec.topic,
                lambda message, spec=spec: self._on_measured(spec, message),
                QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE),
            )
        self.create_subscription(Float64, "speed", self._on_speed, INPUT_DEPTH)
        self.create_subscription(UInt8, "track_class", self._on_class, INPUT_DEPTH)
        self._publish([self.session.frequencies()])
        self._diagnostics = self._output(DiagnosticArray, "/diagnostics", 10)
        self.session.start_prepare(self.session.config["precompute_jobs"])
        period = 1.0 / self.session.config["diagnostics_rate_hz"]
        self.create_timer(period, self._publish_diagnostics)

    # ---- set-up -------------------------------------------------------------------
    def _declare(self) -> MonitorConfig:
        """Declare every setting of the schema as a parameter and check the values the
        node was started with (ConfigError: one line naming the problem). Types are
        checked by the schema, which takes an integer for a float as a YAML file has it."""
        values = {s.name: self._declare_setting(s) for s in SETTINGS}
        channels = str(values["measured_channels"])
        for channel in (c.strip() for c in channels.split(",") if c.strip()):
            values.update({s.name: self._declare_setting(s) for s in measured_settings(channel)})
        # an override this node does not declare is a typo: the schema names the closest
        # (rclpy keeps the overrides here; there is no public accessor)
        overrides = self._parameter_overrides.items()
        values.update({n: p.value for n, p in overrides if n not in self._parameters})
        return MonitorConfig.from_values(values)

    def _declare_setting(self, setting):
        limits = f"{setting.low:g} .. {setting.high:g}" if setting.low is not None else ""
        descriptor = ParameterDescriptor(
            description=setting.description + (f" [{setting.unit}]" if setting.unit else ""),
            additional_constraints=limits or ", ".join(setting.choices),
            read_only=not setting.runtime,
            dynamic_typing=True,
        )
        return self.declare_parameter(setting.name, setting.default, descriptor).value

    def _output(self, msg_type, topic: str, qos):
        """An output publisher without rclpy's default QoS-event handlers: each adds a
        waitable that every spin rebuilds, and with the node's ~40 outputs they doubled
        its CPU per input message (scripts/bench_observer.py)."""
        events = PublisherEventCallbacks(use_default_callbacks=False)
        return self.create_publisher(msg_type, topic, qos, event_callbacks=events)

    def _outputs(self) -> dict:
        """A publisher per output name; the frequency axis latched."""
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        names = prediction_names(self.session.channels)
        if self.session.observation is not None:
            names += section_names(self.session.config.measured_inputs())
        return {
            name: self._output(
                Float64 if message_type(name) == FLOAT64 else Float64MultiArray,
                f"~/{name}",
                latched if name == FREQUENCIES else 10,
            )
            for name in names
        }

    def _log(self, kind: str, text: str) -> None:
        """A session's log line, each kind at most every LOG_INTERVAL_S (but progress)."""
        now = time.monotonic()
        if kind != "precompute" and now - self._logged.get(kind, -LOG_INTERVAL_S) < LOG_INTERVAL_S:
            return
        self._logged[kind] = now
        level = _LOG_LEVELS.get(kind, "warning")  # rclpy: one severity per call site
        if level == "info":
            self.get_logger().info(text)
        elif level == "error":
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)

    # ---- parameters -----------------------------------------------------------------
    def _changes(self, parameters) -> dict:
        return {p.name: p.value for p in parameters if p.name in self.session.config.values}

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate a change (nothing is applied here: :meth:`_after_set_parameters`)."""
        reason = self.session.check_changes(self._changes(parameters))
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _after_set_parameters(self, parameters) -> None:
        changes = self._changes(parameters)
        if changes:
            with self._lock:
                self.session.apply_changes(changes)

    # ---- inputs and outputs ---------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish(self, outputs) -> None:
        for output in outputs:
            publisher = self._by_output[output.name]
            publisher.publish(output_message(output))
            self.sent[publisher.topic_name] += 1

    def _on_speed(self, message: Float64) -> None:
        with self._lock:
            self._publish(self.session.on_speed(self._now_s(), message.data))

    def _on_class(self, message: UInt8) -> None:
        with self._lock:
            self._publish(self.session.on_class(self._now_s(), message.data))

    def _on_measured(self, spec, message) -> None:
        with self._lock:
            self._publish(take(self.session, spec, message, self._now_s()))

    def _publish_diagnostics(self) -> None:
        with self._lock:
            statuses = self.session.statuses(self._now_s())
        array = DiagnosticArray(status=[status_message(s) for s in statuses])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def shutdown(self) -> None:
        """Stop background work: the precompute's worker processes end now."""
        self.session.cancel()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd-node`` and ``python -m ridepsd_ros`` (takes --ros-args)."""
    args = list(sys.argv[1:] if argv is None else argv[1:])
    own = args[: args.index("--ros-args")] if "--ros-args" in args else args
    if "-h" in own or "--help" in own:
        print(__doc__.split("\n\n")[0])
        print(
            "\nusage: ridepsd-node [--ros-args --params-file FILE -p NAME:=VALUE -r FROM:=TO]"
            "\n(topics and parameters: docs/ros_node.md; an example: "
            "ros_pkg/ride_monitor.params.yaml)"
        )
        return 0
    single_blas_thread()  # small products: BLAS helper threads would only spin
    rclpy.init(args=argv if argv is not None else sys.argv)
    logger = rclpy.logging.get_logger(NODE_NAME)
    route_warnings(logger.warning)  # the core's warnings (cache, undamped rail) in the log
    # SIGTERM (service managers) ends the node like SIGINT: clean shutdown, exit 0
    signal.signal(signal.SIGTERM, lambda signum, frame: rclpy.try_shutdown())
    node = None
    try:
        node = RideMonitorNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        config = node.session.config
        path = config["params_file"]
        node.get_logger().info(
            f"started: parameters {path or 'monitor defaults'}"
            + (" (an identified vehicle)" if path and read_identification(path) else "")
            + f", measured channels {','.join(config.measured_channels) or 'none'}"
        )
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:  # refused before any work starts
        print(f"ridepsd-node: error: {error}", file=sys.stderr)
        return 2
    except Exception:
        if rclpy.ok():
            raise  # a SIGTERM while starting up shuts the context down under rclpy's feet
    finally:
        if node is not None:
            node.get_logger().info("shutting down")
            node.shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
