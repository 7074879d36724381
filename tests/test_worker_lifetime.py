"""Worker processes never outlive what started them; a killed precompute resumes.

Real processes, real signals: the node entry point and ``ridepsd precompute`` run in
their own process and are ended the way a supervisor or the OOM killer ends them.
"""

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from ridepsd.errors import CacheWarning
from ridepsd.model.params import monitor_parameters
from ridepsd.online.predictor import Predictor, PredictorConfig

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

# speeds on the full default frequency grid: each takes seconds, so a precompute of
# these is still running when the test ends it
SPEEDS = "100:300:10"


def _state(pid: int) -> str | None:
    """The /proc state letter of ``pid`` (None if gone; a zombie counts as ended)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return None


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            kids.append(int(stat.parent.name))
    return kids


def _running(pids) -> list[int]:
    return [p for p in pids if _state(p) not in (None, "Z")]


def _wait(condition, deadline_s: float, poll_s: float = 0.05):
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(poll_s)
    return condition()


def _env():
    return dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(os.getpid() % 90 + 7),
        PYTHONUNBUFFERED="1",
    )


def _node(cache_dir, *extra):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ridepsd_ros",
            "--ros-args",
            "-p",
            f"speeds_kmh:={SPEEDS}",
            "-p",
            "precompute_jobs:=2",
            "-p",
            f"cache_dir:={cache_dir}",
            *extra,
        ],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


@pytest.mark.ros
@pytest.mark.parametrize("stop", [signal.SIGKILL, signal.SIGTERM])
def test_no_worker_outlives_the_node_whatever_signal_ends_it(tmp_path, stop):
    pytest.importorskip("rclpy")
    node = _node(tmp_path)
    try:
        # generous deadline for the node to start and launch its two precompute workers
        assert _wait(lambda: len(_children(node.pid)) >= 2, 120), "no workers started"
        workers = _children(node.pid)
        node.send_signal(stop)
        node.wait(timeout=60)
        # the kernel ends them with their parent (SIGKILL) or the node does (SIGTERM);
        # 30 s is a deadline for something that must happen, not a speed
        assert _wait(lambda: not _running(workers), 30.0), f"left running: {_running(workers)}"
    finally:
        if node.poll() is None:
            node.kill()
        node.communicate(timeout=30)
    if stop == signal.SIGTERM:
        assert node.returncode == 0


@pytest.mark.ros
def test_a_misspelt_node_parameter_is_refused_at_start(tmp_path):
    pytest.importorskip("rclpy")
    node = _node(tmp_path / "cache", "-p", "speed_grid_kmh:=20:40:10")
    output, _ = node.communicate(timeout=120)
    assert node.returncode == 2
    assert "'speed_grid_kmh' (did you mean 'speeds_kmh'?)" in output
    assert not (tmp_path / "cache").exists()  # refused before any precompute


def test_a_precompute_killed_mid_way_leaves_a_valid_cache_and_resumes(tmp_path):
    command = [
        sys.executable,
        "-m",
        "ridepsd.app.cli",
        "precompute",
        "--speeds",
        "100:160:20",  # 4 speeds: the rerun computes what the killed run left
        "--jobs",
        "2",
        "--cache-dir",
        str(tmp_path),
    ]
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert _wait(lambda: len(list(tmp_path.glob("*.npz"))) >= 1, 300), "nothing written"
        workers = _children(first.pid)
        first.kill()  # SIGKILL: no handler runs, files may be half written
        first.wait(timeout=60)
        assert _wait(lambda: not _running(workers), 30.0), f"left running: {_running(workers)}"
    finally:
        if first.poll() is None:
            first.kill()
        first.communicate(timeout=30)
    config = PredictorConfig(speeds_kmh=(100.0, 120.0, 140.0, 160.0))
    check = Predictor(monitor_parameters(), config, cache_dir=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)  # every finished file verifies
        done_before = len(config.speeds_kmh) - len(check.missing_speeds_kmh())
    assert done_before >= 1
    # a torn temporary file never takes a final name; the rerun computes only the rest
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{done_before} cached, {len(config.speeds_kmh) - done_before} to compute" in (
        rerun.stdout
    )
    assert Predictor(monitor_parameters(), config, cache_dir=tmp_path).missing_speeds_kmh() == []


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]


def test_precompute_workers_run_their_blas_on_one_thread_each():
    # one task per core already: BLAS threads on top would make the workers wait on
    # each other (oversubscription), whatever the machine's default thread count
    from ridepsd.online.workers import worker_pool

    with worker_pool(2) as pool:
        counts = [pool.submit(_blas_threads).result() for _ in range(2)]
    assert all(count and set(count) == {1} for count in counts), counts


def test_ending_workers_with_a_half_written_result_does_not_hang_the_pool():
    # a worker ended while it writes its result leaves part of a message in the result
    # pipe, and the pool's manager thread waits for the rest (this process hung at exit
    # after the test suite once). The half message is written here by hand: a header
    # announcing 100 bytes, then 10 of them. The 60 s join is a guard against a hang,
    # not a timing: the manager returns as soon as it reads end-of-file.
    import struct
    import threading

    from ridepsd.online.workers import terminate_workers, worker_pool

    pool = worker_pool(1)
    assert pool.submit(os.getpid).result() != os.getpid()  # the worker is running
    writer = pool._result_queue._writer
    os.write(writer.fileno(), struct.pack("!i", 100) + b"x" * 10)
    terminate_workers(pool)
    done = threading.Thread(target=pool.shutdown, kwargs={"wait": True}, daemon=True)
    done.start()
    done.join(timeout=60)
    assert not done.is_alive(), "the pool's manager thread waits for the rest of a message"
