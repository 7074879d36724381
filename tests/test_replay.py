"""Live replay and recording of bags through rclpy (in process, no discovery traffic)."""

from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from ridepsd_ros.bags import TYPESTORE, BagError  # noqa: E402
from ridepsd_ros.replay import BagPlayer, BagRecorder, LockStep  # noqa: E402

BAGS = Path(__file__).resolve().parent.parent / "bags"


def _decoded(path, topics):
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        chosen = [c for c in reader.connections if c.topic in topics]
        return [
            (c.topic, reader.deserialize(raw, c.msgtype).data)
            for c, _, raw in reader.messages(connections=chosen)
        ]


def test_playing_a_bag_into_a_recorder_keeps_every_message_and_value(tmp_path):
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        topics = {"/speed": "std_msgs/msg/Float64", "/track_class": "std_msgs/msg/UInt8"}
        recorder = BagRecorder(tmp_path / "copy", topics, context=context)
        executor = SingleThreadedExecutor(context=context)
        # lock-step: each message recorded before the next goes out, however busy the
        # machine (a free-running player can outrun a starved subscriber's queue)
        lock_step = LockStep(executor, settled=lambda: recorder.count >= player.published)
        player = BagPlayer(BAGS / "awkward_b", rate=20.0, lock_step=lock_step, context=context)
        executor.add_node(recorder)
        executor.add_node(player)
        lock_step.wait(
            lambda: all(p.get_subscription_count() for p in player.publishers_.values()),
            "the recorder did not subscribe",
        )
        while not player.done:
            player.step()
            executor.spin_once(timeout_sec=min(0.01, player.wait_s()))
        recorder.close()
        original = _decoded(BAGS / "awkward_b", topics)
        copy = _decoded(tmp_path / "copy", topics)
        assert len(copy) == len(original) == player.published
        # per topic, order and values are kept (NaN and inf included)
        for topic in topics:
            a = [v for t, v in original if t == topic]
            b = [v for t, v in copy if t == topic]
            np.testing.assert_array_equal(np.array(a, dtype=float), np.array(b, dtype=float))
        executor.shutdown()
        player.destroy_node()
        recorder.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_an_unreadable_bag_is_refused(tmp_path):
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(BagError, match="cannot read"):
            BagPlayer(tmp_path / "absent", context=context)
    finally:
        rclpy.shutdown(context=context)
