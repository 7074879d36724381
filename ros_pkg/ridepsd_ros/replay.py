"""Live bag replay and recording without ``ros2 bag`` (rclpy with raw CDR, rosbags).

- :class:`BagPlayer` publishes a bag's messages with their original timing (scaled by
  ``rate``), as stored (raw CDR bytes), and the bag time on ``/clock``.
- :class:`BagRecorder` subscribes to topics (raw) and writes what arrives to an MCAP
  rosbag2 bag, stamped with the receive time.
Both are plain rclpy nodes, so tests and the main job drive them from one executor.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path

from rclpy.node import Node
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosgraph_msgs.msg import Clock

from .bags import TYPESTORE, BagError

__all__ = ["BagPlayer", "BagRecorder", "message_class"]


def message_class(msgtype: str):
    """The rclpy message class of a type name such as ``std_msgs/msg/Float64``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class BagPlayer(Node):
    """Publishes a bag: call :meth:`step` repeatedly (it publishes what is due) until
    :attr:`done`. ``rate`` > 1 plays faster; ``loop`` starts again at the end."""

    def __init__(
        self,
        bag: str | Path,
        rate: float = 1.0,
        loop: bool = False,
        after_clock=None,
        after_message=None,
        **kwargs,
    ):
        super().__init__("bag_player", **kwargs)
        # Lock-step hooks for tests and tools: after_clock(stamp_ns) runs after each /clock
        # message, before the message it announces (spin until a sim-time node has seen
        # the time); after_message(count) after each message (spin until it was handled).
        self.after_clock = after_clock
        self.after_message = after_message
        if not rate > 0:
            raise ValueError(f"rate = {rate!r}: must be > 0")
        try:
            with AnyReader([Path(bag)], default_typestore=TYPESTORE) as reader:
                self.messages = [
                    (c.topic, c.msgtype, stamp, bytes(raw)) for c, stamp, raw in reader.messages()
                ]
        except Exception as error:
            raise BagError(
                f"{bag}: cannot read the bag ({type(error).__name__}: {error})"
            ) from None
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
        self.published = 0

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
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
            self.clock.publish(clock)
            if self.after_clock is not None:
                self.after_clock(stamp)
            self.publishers_[topic].publish(raw)
            self.index += 1
            count += 1
            if self.after_message is not None:
                self.after_message(self.published + count)
        if self.loop and self.index >= len(self.messages):
            self.index, self.start_wall = 0, None
        self.published += count
        return count

    def wait_s(self) -> float:
        """Seconds until the next message is due (0 if one is due now)."""
        if self.start_wall is None or self.index >= len(self.messages):
            return 0.0
        stamp = self.messages[self.index][2]
        due = self.start_wall + (stamp - self.start_stamp) * 1e-9 / self.rate
        return max(0.0, due - time.monotonic())


class BagRecorder(Node):
    """Records ``topics`` (name -> type name) to an MCAP bag at ``path`` until closed."""

    def __init__(self, path: str | Path, topics: dict[str, str], **kwargs):
        super().__init__("bag_recorder", **kwargs)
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
            self.create_subscription(
                message_class(msgtype),
                topic,
                lambda raw, t=topic: self._write(t, raw),
                100,
                raw=True,
            )

    def _write(self, topic: str, raw: bytes) -> None:
        stamp = self.get_clock().now().nanoseconds
        self.writer.write(self.connections[topic], stamp, raw)
        self.count += 1

    def close(self) -> None:
        """Finish the bag file."""
        self.writer.close()
