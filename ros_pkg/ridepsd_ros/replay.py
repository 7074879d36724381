"""Live bag replay and recording without ``ros2 bag`` (rclpy with raw CDR, rosbags).

- :class:`BagPlayer` publishes a bag's messages with their original timing (scaled by
  ``rate``), as stored (raw CDR bytes), and the bag time on ``/clock``.
- :class:`LockStep` makes a player wait, after each ``/clock`` and each message, until
  the nodes it feeds have seen the time and handled the message. A lock-stepped replay
  is deterministic in bag time: when the machine cannot keep up with ``rate`` the replay
  slows down (:attr:`BagPlayer.lag_s` says by how much) instead of dropping or merging
  messages.
- :class:`BagRecorder` subscribes to topics (raw) and writes what arrives to an MCAP
  rosbag2 bag, stamped with its node clock or with a given stamp source.
All are plain rclpy nodes or helpers, so tests and the main job drive them from one
executor.
"""

from __future__ import annotations

import importlib
import signal
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosgraph_msgs.msg import Clock

from .bags import TYPESTORE, BagError, read_messages

# how a late subscriber still receives a latched message (the node's frequency axis)
_LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

__all__ = ["BagPlayer", "BagRecorder", "LockStep", "ReplayStalled", "message_class"]


def message_class(msgtype: str):
    """The rclpy message class of a type name such as ``std_msgs/msg/Float64``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class ReplayStalled(RuntimeError):
    """A lock-stepped replay waited longer than its deadline for a node."""


class LockStep:
    """Lock-step coupling of a :class:`BagPlayer` to the nodes it feeds.

    Parameters
    ----------
    executor : rclpy executor
        Spun (one callback at a time) while waiting; it must hold the fed nodes.
    clocks : sequence of rclpy Clock
        Sim-time clocks that must show a ``/clock`` stamp before the message it
        announces is published.
    settled : callable() -> bool
        True when everything published so far has been handled (inputs taken, outputs
        received by whoever records them); checked after every message.
    before : callable(topic, raw) -> None, optional
        Runs before each message is published (and may wait, through :meth:`wait`, for
        what the message will need, e.g. the grid speeds of a speed message).
    timeout_s : float
        Deadline of one wait. Passing it raises :class:`ReplayStalled` naming what did
        not happen (a node that died or a topic nobody takes), instead of hanging.
    """

    def __init__(
        self,
        executor,
        *,
        clocks: Sequence = (),
        settled: Callable[[], bool] = lambda: True,
        before: Callable[[str, bytes], None] | None = None,
        timeout_s: float = 60.0,
    ):
        self.executor = executor
        self.clocks = tuple(clocks)
        self.settled = settled
        self.before = before
        self.timeout_s = timeout_s

    def wait(self, condition: Callable[[], bool], what: str, timeout_s: float | None = None):
        """Spin until ``condition()`` holds; :class:`ReplayStalled` after the deadline
        (``timeout_s``, default the lock-step's)."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        end = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > end:
                raise ReplayStalled(f"replay stalled: {what} within {timeout_s:g} s")
            self.executor.spin_once(timeout_sec=0.005)

    def clock_shown(self, stamp_ns: int) -> None:
        """Wait until every clock shows ``stamp_ns``."""
        self.wait(
            lambda: all(c.now().nanoseconds >= stamp_ns for c in self.clocks),
            f"the nodes' clocks did not reach {stamp_ns} ns",
        )

    def message_handled(self, topic: str) -> None:
        """Wait until :attr:`settled` holds after a message on ``topic``."""
        self.wait(self.settled, f"the message on {topic} was not handled")


class BagPlayer(Node):
    """Publishes a bag: call :meth:`step` repeatedly (it publishes what is due) until
    :attr:`done`. ``rate`` > 1 plays faster; ``loop`` starts again at the end;
    ``lock_step`` (:class:`LockStep`) waits for the fed nodes after every message.

    ``clock_topics``: publish ``/clock`` (and wait for it) only before messages on these
    topics (default: before every message). Messages that carry their own header stamps
    (measured samples) need no clock, and a per-sample IMU stream would spend most of a
    replay on it.

    :attr:`stamp_ns` is the bag stamp of the message published last, :attr:`sent` the
    count per topic, :attr:`lag_s` the largest delay behind the nominal schedule.
    """

    def __init__(
        self,
        bag: str | Path,
        rate: float = 1.0,
        loop: bool = False,
        *,
        lock_step: LockStep | None = None,
        clock_topics=None,
        **kwargs,
    ):
        super().__init__("bag_player", **kwargs)
        self.lock_step = lock_step
        self.clock_topics = None if clock_topics is None else set(clock_topics)
        if not rate > 0:
            raise ValueError(f"rate = {rate!r}: must be > 0")
        bag_messages = read_messages(bag)
        self.messages = bag_messages.messages
        self.damage = bag_messages.damage  # a truncated bag plays up to its break
        if not self.messages:
            raise BagError(f"{bag}: the bag holds no messages")
        self.rate, self.loop = rate, loop
        types = {topic: msgtype for topic, msgtype, _, _ in self.messages}
        self.publishers_ = {
            t: self.create_publisher(message_class(m), t, 100) for t, m in types.items()
        }
        self.clock = self.create_publisher(Clock, "/clock", 10)
        self.index = 0
        self.start_wall = None
        self.start_stamp = self.messages[0][2]
        self.stamp_ns = self.start_stamp
        self.published = 0
        self.sent: Counter = Counter()
        self.lag_s = 0.0
        self.wall_s = 0.0

    @property
    def effective_rate(self) -> float:
        """Bag seconds played per wall second so far (the asked ``rate`` unless the
        lock-step had to slow the replay down)."""
        played_s = (self.stamp_ns - self.start_stamp) * 1e-9
        return played_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def done(self) -> bool:
        """True when every message has been published (never with ``loop``)."""
        return self.index >= len(self.messages) and not self.loop

    def step(self) -> int:
        """Publish every message that is due now; returns how many."""
        if self.start_wall is None:
            self.start_wall = time.monotonic()
        count = 0
        now = time.monotonic()
        while self.index < len(self.messages):
            topic, _, stamp, raw = self.messages[self.index]
            due = self.start_wall + (stamp - self.start_stamp) * 1e-9 / self.rate
            if due > now:
                break
            self.lag_s = max(self.lag_s, now - due)
            if self.clock_topics is None or topic in self.clock_topics:
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
                self.clock.publish(clock)
                if self.lock_step is not None:
                    self.lock_step.clock_shown(stamp)
            if self.lock_step is not None and self.lock_step.before is not None:
                self.lock_step.before(topic, raw)
            self.stamp_ns = stamp
            self.publishers_[topic].publish(raw)
            self.sent[topic] += 1
            self.index += 1
            self.published += 1
            count += 1
            if self.lock_step is not None:
                self.lock_step.message_handled(topic)
                now = time.monotonic()
        self.wall_s = time.monotonic() - self.start_wall
        if self.loop and self.index >= len(self.messages):
            self.index, self.start_wall = 0, None
        return count

    def wait_s(self) -> float:
        """Seconds until the next message is due (0 if one is due now)."""
        if self.start_wall is None or self.index >= len(self.messages):
            return 0.0
        stamp = self.messages[self.index][2]
        due = self.start_wall + (stamp - self.start_stamp) * 1e-9 / self.rate
        return max(0.0, due - time.monotonic())


class BagRecorder(Node):
    """Records ``topics`` (name -> type name) to an MCAP bag at ``path`` until closed.

    Each message is stamped with ``stamp()`` (ns) when given, else with the node clock.
    The topics in ``latched`` are subscribed reliable and transient local, so a message
    published before the recorder existed (a latched frequency axis) is recorded too.
    :attr:`received` counts the messages per topic.
    """

    def __init__(
        self,
        path: str | Path,
        topics: dict[str, str],
        *,
        stamp: Callable[[], int] | None = None,
        latched=(),
        **kwargs,
    ):
        super().__init__("bag_recorder", **kwargs)
        self.stamp = stamp or (lambda: self.get_clock().now().nanoseconds)
        self.received: Counter = Counter()
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists; choose another output path")
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.count = 0
        for topic, msgtype in topics.items():
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=TYPESTORE
            )
            qos = _LATCHED if topic in latched else 100
            self.create_subscription(
                message_class(msgtype),
                topic,
                lambda raw, t=topic: self._write(t, raw),
                qos,
                raw=True,
            )

    def _write(self, topic: str, raw: bytes) -> None:
        # Ctrl-C waits until the message is written and counted: a KeyboardInterrupt
        # between the two left a bag one message longer than the count it printed
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self.writer.write(self.connections[topic], self.stamp(), raw)
            self.received[topic] += 1
            self.count += 1
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def close(self) -> None:
        """Finish the bag file."""
        self.writer.close()
