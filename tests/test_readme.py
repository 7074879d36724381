"""The README is a front door: short, and every command and example in it runs (by
`make demo`, or here)."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
# the README's node command, run here verbatim (it starts the node; the test stops it)
NODE_COMMAND = ".venv/bin/ridepsd-node --ros-args --params-file ros_pkg/ride_monitor.params.yaml"
# and the view's (it serves the page; the test loads it, then stops it)
VIEW_COMMAND = ".venv/bin/ridepsd view"


def _blocks(language: str) -> list[str]:
    """The fenced blocks of the README in ``language`` ("" for shell commands)."""
    blocks, current, kind = [], None, None
    for line in README.splitlines():
        if line.startswith("```") and current is None:
            current, kind = [], line[3:].strip()
        elif line.startswith("```"):
            if kind == language:
                blocks.append("\n".join(current) + "\n")
            current = None
        elif current is not None:
            current.append(line)
    return blocks


def _commands() -> list[str]:
    lines = [line.split("  #")[0].strip() for block in _blocks("") for line in block.splitlines()]
    return [line for line in lines if line]


def _demo_commands() -> set[str]:
    """The recipe lines of `make demo`, continuations joined, make variables expanded."""
    makefile = (ROOT / "Makefile").read_text().replace("\\\n", " ")
    recipe = makefile.split("\ndemo:", 1)[1].split("\n\n", 1)[0]
    out = set()
    for line in recipe.splitlines()[1:]:
        line = line.strip().replace("$(BIN)", ".venv/bin").replace("$(OUT)", "out")
        out.add(re.sub(r"\s+", " ", line))
    return out


def test_the_readme_is_at_most_200_lines():
    assert len(README.splitlines()) <= 200


def test_every_readme_command_is_run_by_make_demo_or_by_this_test():
    demo = _demo_commands() | {"make demo", "make test"}
    not_run = [c for c in _commands() if c not in demo | {NODE_COMMAND, VIEW_COMMAND}]
    assert not_run == []
    assert NODE_COMMAND in _commands() and VIEW_COMMAND in _commands()


def test_the_readme_node_command_starts_the_node_and_stops_cleanly(tmp_path):
    pytest.importorskip("rclpy")
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="OFF",
        RIDEPSD_CACHE_DIR=str(tmp_path / "cache"),  # the precompute starts, then is stopped
        ROS_LOG_DIR=str(tmp_path / "log"),
        PYTHONUNBUFFERED="1",
    )
    executable, *args = NODE_COMMAND.split()
    log = tmp_path / "node.out"  # a file, not a pipe: the node's exit is what is awaited
    with log.open("w") as sink:
        node = subprocess.Popen(
            [str(Path(sys.executable).parent / Path(executable).name), *args],
            cwd=ROOT,
            env=env,
            stdout=sink,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 120  # a deadline, generous for a busy machine
        while time.monotonic() < deadline and "started" not in log.read_text():
            time.sleep(0.1)
        assert "started: parameters monitor defaults" in log.read_text()
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=60)
    finally:
        if node.poll() is None:
            node.kill()
    out = log.read_text()
    assert node.returncode == 0, out
    assert "shutting down" in out and "Traceback" not in out


def test_the_readme_python_examples_run(tmp_path, monkeypatch):
    monkeypatch.setenv("RIDEPSD_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    blocks = _blocks("python")
    assert len(blocks) == 2
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_the_readme_view_command_serves_the_page_and_stops_cleanly(tmp_path):
    pytest.importorskip("aiohttp")
    pytest.importorskip("rclpy")
    import urllib.request

    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",  # its own process: its own domain
        ROS_DOMAIN_ID=str(os.getpid() % 90 + 3),
        ROS_LOG_DIR=str(tmp_path / "log"),
        PYTHONUNBUFFERED="1",
    )
    executable, *args = VIEW_COMMAND.split()
    log = tmp_path / "view.out"
    with log.open("w") as sink:
        view = subprocess.Popen(
            [str(Path(sys.executable).parent / Path(executable).name), *args],
            cwd=ROOT,
            env=env,
            stdout=sink,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 120  # a deadline, generous for a busy machine
        while time.monotonic() < deadline and "serving" not in log.read_text():
            time.sleep(0.1)
        assert "serving http://127.0.0.1:8765/" in log.read_text(), log.read_text()
        with urllib.request.urlopen("http://127.0.0.1:8765/", timeout=30) as page:
            assert page.status == 200 and b"ridepsd ride monitor" in page.read()
        view.send_signal(signal.SIGTERM)
        view.wait(timeout=60)
    finally:
        if view.poll() is None:
            view.kill()
    assert view.returncode == 0 and "Traceback" not in log.read_text()
