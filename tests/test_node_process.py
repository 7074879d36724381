"""The real entry point in its own process, driven over topics from another process."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("rclpy")

DRIVER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from std_msgs.msg import Float64, Float64MultiArray, UInt8
    rclpy.init()
    node = rclpy.create_node("driver")
    got = []
    node.create_subscription(Float64MultiArray, "/ride_monitor/std", got.append, 10)
    speed = node.create_publisher(Float64, "speed", 10)
    track = node.create_publisher(UInt8, "track_class", 10)
    end = time.monotonic() + 180  # a deadline for the answer, generous for a busy machine
    while time.monotonic() < end and not got:
        rclpy.spin_once(node, timeout_sec=0.1)
        if speed.get_subscription_count() and track.get_subscription_count():
            track.publish(UInt8(data=6))
            speed.publish(Float64(data=110 / 3.6))
    print(json.dumps({"label": got[-1].layout.dim[0].label, "data": list(got[-1].data)}
                     if got else {}))
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_entry_point_answers_over_topics_and_exits_cleanly(tmp_path, stop):
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(os.getpid() % 90 + 5),
        PYTHONUNBUFFERED="1",
    )
    node = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ridepsd_ros",
            "--ros-args",
            "-p",
            "speeds_kmh:=100,120",
            "-p",
            "solver:=harmonic",
            "-p",
            f"cache_dir:={tmp_path}",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        driver = subprocess.run(
            [sys.executable, "-c", DRIVER], env=env, capture_output=True, text=True, timeout=240
        )
        result = json.loads(driver.stdout.strip().splitlines()[-1])
    finally:
        node.send_signal(stop)
        output, _ = node.communicate(timeout=30)
    assert result, f"no std message arrived; node said: {output[-2000:]}"
    assert result["label"].startswith("std period mean: body_acc")
    # the same numbers as the core predictor gives for the same inputs
    from ridepsd.model.params import monitor_parameters
    from ridepsd.online.predictor import Predictor, PredictorConfig

    predictor = Predictor(
        monitor_parameters(),  # the node's default (empty params_file)
        PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic"),
        cache_dir=tmp_path,
    ).prepare()
    expected = predictor.query(110 / 3.6, 6)
    assert result["data"][0] == pytest.approx(
        expected.channels["body_acc"].period_std.mean, rel=1e-12
    )
    assert node.returncode == 0, output[-2000:]
