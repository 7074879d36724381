"""Where the view's messages come from: a running node's topics, or recorded bags."""

from __future__ import annotations

import threading
from pathlib import Path

from ..bags import TYPESTORE, read_messages
from .state import ViewState

__all__ = ["BagSource", "LiveSource"]

INPUTS = {"/speed": "std_msgs/msg/Float64", "/track_class": "std_msgs/msg/UInt8"}
DIAGNOSTICS = "/diagnostics"
_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float64MultiArray")
DISCOVERY_S = 1.0  # how often new topics of the node are looked for


class LiveSource:
    """Subscribes to the inputs, ``/diagnostics`` and every topic under ``/<node>/``
    (found as they appear: the node may start after the view, restart, or add measured
    topics) and feeds ``state``. Only subscriptions: the view cannot change the node.

    :meth:`start` spins :attr:`node` in a thread of its own; in a given ``context`` (a
    test's) the caller may instead add :attr:`node` to its own executor."""

    def __init__(self, state: ViewState, *, ros_args=(), context=None):
        import rclpy

        self.state = state
        self._own_context = context is None
        self.context = context or rclpy.Context()
        if self._own_context:
            rclpy.init(args=["ridepsd-view", *ros_args], context=self.context)
        self.node = rclpy.create_node("ridepsd_view", context=self.context)
        self.executor = None
        self._subscribed: set[str] = set()
        self._stop = threading.Event()
        for topic, msgtype in INPUTS.items():
            self._subscribe(topic, msgtype)
        self._subscribe(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray")
        self.node.create_timer(DISCOVERY_S, self.discover)
        self.thread = threading.Thread(target=self._spin, name="ridepsd-view-ros", daemon=True)

    def _subscribe(self, topic: str, msgtype: str, *, qos_events: bool = True) -> None:
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from ..replay import message_class

        latched = topic.endswith("/frequencies")  # published once, transient local
        qos = QoSProfile(
            depth=1 if latched else 50,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self.node.create_subscription(
            message_class(msgtype),
            topic,
            lambda m, t=topic: self._take(t, m),
            qos,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=qos_events),
        )
        self._subscribed.add(topic)

    def _take(self, topic: str, message) -> None:
        self.state.take(topic, message, self.node.get_clock().now().nanoseconds * 1e-9)

    def discover(self) -> None:
        """Subscribe to the node's topics not yet subscribed."""
        base = f"/{self.state.node_name}/"
        for topic, types in self.node.get_topic_names_and_types():
            # the per-channel std scalars repeat ~/std: not taken (a third of the messages)
            wanted = topic.startswith(base) and not topic.startswith(base + "std/")
            if wanted and topic not in self._subscribed and types[0] in _TYPES:
                # the node's outputs, found by their type: no QoS/type event handlers
                # (two per subscription, every one walked by each executor wait)
                self._subscribe(topic, types[0], qos_events=False)

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.1)

    def start(self) -> LiveSource:
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.discover()
        self.thread.start()
        return self

    def close(self) -> None:
        import rclpy

        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5.0)
        if self.executor is not None:
            self.executor.shutdown()
        self.node.destroy_node()
        if self._own_context and self.context.ok():
            rclpy.shutdown(context=self.context)


class BagSource:
    """Recorded bags (a node's output bag, with its input bag for the speed and class):
    the state at any time of the recording, for the page's time slider."""

    def __init__(self, paths, node_name: str = "ride_monitor", limits=None):
        messages = []
        for path in paths:
            messages += read_messages(Path(path)).messages
        messages.sort(key=lambda m: m[2])
        self.messages = messages
        self.node_name, self.limits = node_name, limits
        self.start_s = messages[0][2] * 1e-9 if messages else 0.0
        self.end_s = messages[-1][2] * 1e-9 if messages else 0.0
        self._decoded: dict[int, object] = {}

    def state_at(self, time_s: float | None = None) -> ViewState:
        """The view's state with every message up to ``time_s`` (None: all) taken."""
        kwargs = {"limits": self.limits} if self.limits is not None else {}
        state = ViewState(node_name=self.node_name, **kwargs)
        end = self.end_s if time_s is None else time_s
        for k, (topic, msgtype, stamp, raw) in enumerate(self.messages):
            if stamp * 1e-9 > end:
                break
            if k not in self._decoded:
                self._decoded[k] = TYPESTORE.deserialize_cdr(raw, msgtype)
            state.take(topic, self._decoded[k], stamp * 1e-9)
        return state
