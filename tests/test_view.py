"""The operator's live view: its state equals the node's messages, it is safe by default
(loopback, tokens, its own assets only, read-only, bounded), and in a real browser the
page shows what the node publishes, live, through a node restart."""

import json
import math
import os
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("aiohttp")
pytest.importorskip("rosbags")

from ridepsd.online.predictor import Predictor, PredictorConfig
from ridepsd_ros.bags import TYPESTORE, analyze_bag, read_messages, write_input_bag
from ridepsd_ros.view.server import ViewServer, make_app, requires_token
from ridepsd_ros.view.sources import BagSource
from ridepsd_ros.view.state import HISTORY, SECTIONS, ViewState

BAGS = Path(__file__).resolve().parent.parent / "bags"
SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)
# the measured bags run at 160 and 120 km/h; their sensors reach 800 Hz
MEASURED = PredictorConfig(
    speeds_kmh=(115.0, 120.0, 125.0, 155.0, 160.0, 165.0),
    n_log=300,
    f_max_hz=1000.0,
    channels=("body_acc", "bogie1_acc", "wheel1_acc"),
)


@pytest.fixture(scope="module")
def drive(params, tmp_path_factory):
    """A 20 s drive at 100-120 km/h analysed offline: its input and output bags."""
    root = tmp_path_factory.mktemp("drive")
    t = np.arange(0.0, 20.0, 0.1)
    write_input_bag(
        root / "in", [(float(a), 100 / 3.6 + 0.25 * a) for a in t], [(0.0, 6), (10.0, 4)]
    )
    predictor = Predictor(params, SMALL, cache_dir=root / "cache").prepare(jobs=2)
    analysis = analyze_bag(root / "in", root / "out", predictor)
    return root / "in", root / "out", analysis, predictor


def _decoded(path, topic):
    return [
        TYPESTORE.deserialize_cdr(raw, msgtype)
        for name, msgtype, _, raw in read_messages(path).messages
        if name == topic
    ]


# ---- the state -------------------------------------------------------------------------
def test_the_state_of_a_recorded_run_is_its_last_messages(drive):
    inputs, outputs, analysis, _ = drive
    snapshot = BagSource([outputs, inputs]).state_at(None).snapshot()
    (std_label,) = [d.label for d in _decoded(outputs, "/ride_monitor/std")[-1].layout.dim]
    last_std = _decoded(outputs, "/ride_monitor/std")[-1].data
    channels = std_label.split(": ")[1].split(",")
    last = snapshot["updates"][-1]
    assert [last[f"std:{c}"] for c in channels] == [float(v) for v in last_std]
    assert len(snapshot["updates"]) == len(analysis.rows)
    assert last["sperling_wz"] == analysis.rows[-1]["sperling_wz"]
    assert snapshot["speed"][1] == _decoded(inputs, "/speed")[-1].data
    assert snapshot["track_class"][1] == 4
    psd = _decoded(outputs, "/ride_monitor/psd/body_acc")[-1].data
    assert snapshot["psd"]["body_acc"] == [float(v) for v in psd]
    assert snapshot["psd_units"]["body_acc"] == "m^2/s^4/Hz"


def test_the_state_at_a_time_holds_only_what_came_before(drive):
    inputs, outputs, analysis, _ = drive
    source = BagSource([outputs, inputs])
    middle = source.start_s + 10.05  # the class changed to 4 at 10 s
    snapshot = source.state_at(middle).snapshot()
    assert snapshot["track_class"][1] == 4
    assert all(u["t"] <= middle for u in snapshot["updates"])
    assert 0 < len(snapshot["updates"]) < len(analysis.rows)


def test_memory_stays_bounded_however_long_it_runs():
    state = ViewState(window_s=1e9)
    std = SimpleNamespace(layout=SimpleNamespace(dim=[SimpleNamespace(label="std: a")]), data=[1.0])
    section = SimpleNamespace(data=[0.0] * 17)
    for k in range(3 * HISTORY):
        state.take("/ride_monitor/std", std, float(k))
        state.take("/ride_monitor/track_roughness", section, float(k))
    assert len(state.updates) == HISTORY and len(state.sections) == SECTIONS
    assert len(state.snapshot()["updates"]) == HISTORY


def _std(value):
    return SimpleNamespace(
        layout=SimpleNamespace(dim=[SimpleNamespace(label="std: a")]), data=[value]
    )


def _psd(value):
    label = SimpleNamespace(label="a psd [N^2/Hz] at t=0")
    return SimpleNamespace(layout=SimpleNamespace(dim=[label]), data=[value, value])


def test_a_live_page_gets_what_changed_since_its_last_message():
    state = ViewState()
    state.take("/ride_monitor/std", _std(1.0), 0.0)
    state.take("/ride_monitor/psd/a", _psd(1.0), 0.0)
    full, cursor = state.delta(None, now_s=0.0)
    assert full["full"] and len(full["updates"]) == 1 and full["psd"]["a"] == [1.0, 1.0]
    state.take("/ride_monitor/std", _std(2.0), 0.1)
    state.take("/ride_monitor/psd/a", _psd(2.0), 0.1)
    delta, cursor = state.delta(cursor, now_s=0.1)
    # only the new update; the spectra wait (at most one per second: they are the bulk)
    assert not delta["full"] and [u["std:a"] for u in delta["updates"]] == [2.0]
    assert "psd" not in delta
    delta, cursor = state.delta(cursor, now_s=1.2)
    assert delta["updates"] == [] and delta["psd"]["a"] == [2.0, 2.0]
    delta, _ = state.delta(cursor, now_s=2.5)
    assert "psd" not in delta  # unchanged spectra are not sent again


def test_a_page_far_behind_gets_what_is_kept_not_more():
    state = ViewState(history=10)
    _, cursor = state.delta(None, now_s=0.0)
    for k in range(50):
        state.take("/ride_monitor/std", _std(float(k)), float(k))
    delta, _ = state.delta(cursor, now_s=1.0)
    assert [u["std:a"] for u in delta["updates"]] == [float(k) for k in range(40, 50)]


def test_non_finite_values_reach_the_page_as_null():
    state = ViewState()
    psd = SimpleNamespace(
        layout=SimpleNamespace(dim=[SimpleNamespace(label="a psd [N^2/Hz] at t=0")]),
        data=[1.0, math.nan, math.inf],
    )
    state.take("/ride_monitor/psd/a", psd, 0.0)
    assert state.snapshot()["psd"]["a"] == [1.0, None, None]
    json.dumps(state.snapshot(), allow_nan=False)  # valid JSON for the browser


# ---- safe by default ---------------------------------------------------------------------
@pytest.fixture()
def served(drive):
    """The recorded drive served on the loopback, with and without a token."""
    inputs, outputs, _, _ = drive
    source = BagSource([outputs, inputs])
    servers = {}

    def start(token=None):
        bag = {"start_s": source.start_s, "end_s": source.end_s}
        app = make_app(lambda t: source.state_at(t).snapshot(), token=token, bag=bag)
        servers[token] = ViewServer(app).start()
        return servers[token].url

    yield start
    for server in servers.values():
        server.close()


def _get(url, headers=None, method="GET"):
    request = urllib.request.Request(url, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read(), response.headers
    except urllib.error.HTTPError as error:
        return error.code, error.read(), error.headers


def test_an_address_other_than_the_loopback_needs_a_token():
    assert not requires_token("127.0.0.1") and not requires_token("::1")
    assert not requires_token("localhost")
    assert requires_token("0.0.0.0") and requires_token("192.168.1.20")


def test_starting_on_another_address_without_a_token_is_refused_with_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "RIDEPSD_VIEW_TOKEN"}
    done = subprocess.run(
        [sys.executable, "-m", "ridepsd_ros.view.cli", "--host", "0.0.0.0", "--bag", "x"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "not the loopback: give a token" in lines[0]


def test_a_request_without_the_token_is_refused(served):
    url = served(token="s3cret")
    assert _get(url)[0] == 401
    assert _get(url + "api/state")[0] == 401
    assert _get(url + "static/view.js")[0] == 401
    assert _get(url + "?token=wrong")[0] == 401
    assert _get(url, {"Authorization": "Bearer wrong"})[0] == 401


def test_a_request_with_the_token_is_served_and_the_page_keeps_it(served):
    url = served(token="s3cret")
    status, body, headers = _get(url + "?token=s3cret")
    assert status == 200 and b"ridepsd ride monitor" in body
    cookie = headers["Set-Cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    token_cookie = cookie.split(";")[0]
    assert _get(url + "static/view.js", {"Cookie": token_cookie})[0] == 200
    assert _get(url + "api/state", {"Authorization": "Bearer s3cret"})[0] == 200


def test_the_websocket_needs_the_token_too(served):
    import asyncio

    import aiohttp

    url = served(token="s3cret").replace("http", "ws") + "ws"

    async def connect(address):
        async with aiohttp.ClientSession() as session:
            try:
                async with session.ws_connect(address) as ws:
                    return json.loads((await ws.receive(timeout=30)).data)["version"]
            except aiohttp.WSServerHandshakeError as error:
                return error.status

    assert asyncio.run(connect(url)) == 401
    assert asyncio.run(connect(url + "?token=s3cret")) > 0


@pytest.mark.parametrize(
    "path",
    [
        "static/../server.py",
        "static/%2e%2e/server.py",
        "static/..%2fserver.py",
        "static/vendor/../../cli.py",
        "static//etc/passwd",
        "static/%2fetc%2fpasswd",
        "/etc/passwd",
    ],
)
def test_only_its_own_assets_are_served(served, path):
    url = served()
    status, body, _ = _get(url + path)
    assert status in (403, 404)
    assert b"import" not in body and b"root:" not in body


def test_the_view_is_read_only(served):
    url = served()
    for method in ("POST", "PUT", "DELETE"):
        assert _get(url + "api/state", method=method)[0] == 405


def test_a_bad_time_is_refused_with_the_reason(served):
    status, body, _ = _get(served() + "api/state?t=later")
    assert status == 400 and b"t must be a number" in body


# ---- in a real browser -----------------------------------------------------------------
def _browser():
    from ridepsd_ros.view.browser import available

    problem = available()
    if problem:
        pytest.skip(f"no headless browser: {problem}")
    from ridepsd_ros.view.browser import headless_chromium

    return headless_chromium()


def _artifact(driver, name, tmp_path):
    """A screenshot kept with the test (and in $RIDEPSD_TEST_ARTIFACTS when set)."""
    path = tmp_path / name
    driver.save_screenshot(str(path))
    folder = os.environ.get("RIDEPSD_TEST_ARTIFACTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, folder)
    return path


def _wait(condition, what, timeout_s=60.0):
    end = time.monotonic() + timeout_s  # a deadline, generous for a busy machine
    while time.monotonic() < end:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s")


_PLOTS_DRAWN = """
return [...document.querySelectorAll('.plot canvas')].map((c) => {
  const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let ink = 0;
  for (let i = 3; i < data.length; i += 4) if (data[i] > 0) ink++;
  return [c.closest('.plot').id, c.width, ink];
});
"""


def _plots(driver) -> dict:
    return {name: (width, ink) for name, width, ink in driver.execute_script(_PLOTS_DRAWN)}


def test_a_recorded_run_is_drawn_in_a_real_browser(drive, served, tmp_path):
    inputs = drive[0]
    url = served()
    with _browser() as driver:
        driver.get(url)
        _wait(lambda: driver.execute_script("return document.body.dataset.drawn") == "yes", "drawn")
        plots = _plots(driver)
        _artifact(driver, "view_recorded.png", tmp_path)
        for name in ("plot-std", "plot-wz", "plot-unloading", "plot-psd"):
            width, ink = plots[name]
            assert width > 100 and ink > 1000, name  # a chart with lines, not a blank
        shown = driver.find_element("id", "speed").get_attribute("data-value")
        assert float(shown) == _decoded(inputs, "/speed")[-1].data
        assert not driver.find_element("id", "slider-box").get_attribute("hidden")


def _measured_analysis(params, tmp_path, bag):
    from ridepsd_ros.measured_bags import with_bag_inputs

    predictor = Predictor(params, MEASURED, cache_dir=tmp_path / "cache").prepare(jobs=2)
    out = tmp_path / bag
    analyze_bag(BAGS / bag, out, predictor, config=with_bag_inputs({}, BAGS / bag))
    return out


def test_the_damper_fault_turns_the_vehicle_panel_red(params, tmp_path):
    from ridepsd_ros.view.cli import main

    _browser()  # skips without a browser
    out = _measured_analysis(params, tmp_path, "measured_damper")
    png = tmp_path / "damper.png"
    assert (
        main(["--bag", str(out), "--bag", str(BAGS / "measured_damper"), "--screenshot", str(png)])
        == 0
    )
    assert png.read_bytes()[:4] == b"\x89PNG"
    source = BagSource([out])
    snapshot = source.state_at(None).snapshot()
    assert snapshot["fault"]["fault"] and snapshot["sections"]
    app = make_app(lambda t: source.state_at(t).snapshot())
    server = ViewServer(app).start()
    try:
        with _browser() as driver:
            driver.get(server.url)
            _wait(
                lambda: driver.execute_script("return document.body.dataset.drawn") == "yes",
                "drawn",
            )
            box = driver.find_element("id", "vehicle")
            assert "fault" in box.get_attribute("class").split()
            assert box.get_attribute("data-element") == (snapshot["fault"]["element"] or "")
            a_v = driver.find_element("css selector", "#roughness-now [data-key=a_v]")
            assert float(a_v.get_attribute("data-value")) == snapshot["sections"][-1]["a_v"]
            assert _plots(driver)["plot-roughness"][1] > 1000
            _artifact(driver, "view_damper.png", tmp_path)
    finally:
        server.close()


class _LiveRun:
    """The node replaying a bundled bag lock-stepped in bag time (as the main job), the
    view's live source on the same executor, a listener keeping the node's last
    messages (the reference the page is compared with), and the view's web server."""

    INPUTS = ("/speed", "/track_class")

    def __init__(self, predictor, bag):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from std_msgs.msg import Float64, Float64MultiArray

        from ridepsd_ros.main_job import _parameters
        from ridepsd_ros.measured_bags import with_bag_inputs
        from ridepsd_ros.replay import BagPlayer, LockStep
        from ridepsd_ros.view.sources import LiveSource

        self.predictor, self.rclpy = predictor, rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        config = with_bag_inputs({}, bag)
        self.overrides = [Parameter("use_sim_time", value=True), *_parameters(config)]
        self.measured = {s.topic: c for c, s in config.measured_inputs().items()}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = self._start_node()
        self.before_node = {}  # what the player had sent when the current node started
        self.last = {}
        self.listener = rclpy.create_node("reference", context=self.context)
        for topic, kind in (
            ("/speed", Float64),
            ("/ride_monitor/std", Float64MultiArray),
            ("/ride_monitor/track_roughness", Float64MultiArray),
            ("/ride_monitor/vehicle_fault", Float64MultiArray),
        ):
            self.listener.create_subscription(
                kind, topic, lambda m, t=topic: self._heard(t, m), 100
            )
        self.heard = {}
        self.state = ViewState()
        self.source = LiveSource(self.state, context=self.context)
        self.lock_step = LockStep(self.executor, clocks=[], settled=self.settled)
        self.player = BagPlayer(
            bag,
            rate=1000.0,
            lock_step=self.lock_step,
            clock_topics=set(self.INPUTS),
            context=self.context,
        )
        for member in (self.listener, self.source.node, self.player):
            self.executor.add_node(member)
        self.lock_step.clocks = [self.node.get_clock()]
        app = make_app(lambda t: self.state.snapshot(), live=self.state)
        self.server = ViewServer(app).start()
        self.lock_step.wait(self._subscribed, "the view did not find the node's topics")

    def _start_node(self):
        from ridepsd_ros.node import RideMonitorNode

        node = RideMonitorNode(
            predictor=self.predictor, context=self.context, parameter_overrides=self.overrides
        )
        self.executor.add_node(node)
        return node

    def _heard(self, topic, message):
        self.last[topic] = message
        self.heard[topic] = self.heard.get(topic, 0) + 1

    def _subscribed(self) -> bool:
        self.source.discover()
        wanted = ("/ride_monitor/std", "/ride_monitor/track_roughness")
        return all(t in self.source._subscribed for t in wanted) and all(
            self.player.publishers_[t].get_subscription_count() for t in self.player.publishers_
        )

    def settled(self) -> bool:
        """Every input sent handled; every output the node sent heard by the listener
        and by the view."""
        sent, player = self.node.sent, self.player
        session = self.node.session
        new = {t: player.sent[t] - self.before_node.get(t, 0) for t in player.sent}
        return (
            session.inputs_handled >= sum(new.get(t, 0) for t in self.INPUTS)
            and all(session.measured_taken[c] >= new.get(t, 0) for t, c in self.measured.items())
            and self.heard.get("/ride_monitor/std", 0) >= sent["/ride_monitor/std"]
            and self.heard.get("/ride_monitor/track_roughness", 0)
            >= sent["/ride_monitor/track_roughness"]
            and len(self.state.sections) >= min(sent["/ride_monitor/track_roughness"], SECTIONS)
        )

    def play_until(self, condition) -> None:
        while not condition() and not self.player.done:
            self.player.step()
            self.executor.spin_once(timeout_sec=0.0)

    def restart_node(self) -> None:
        """The node stops and a new one starts (the view keeps running)."""
        sent = dict(self.node.sent)
        self.node.shutdown()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.node = self._start_node()
        self.node.sent.update(sent)  # the outputs' counters continue
        self.before_node = dict(self.player.sent)
        self.lock_step.clocks = [self.node.get_clock()]

    def close(self):
        self.server.close()
        self.node.shutdown()
        self.executor.shutdown()
        for member in (self.node, self.listener, self.source.node, self.player):
            member.destroy_node()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture()
def live(params, tmp_path):
    pytest.importorskip("rclpy")
    _browser()  # skips without a browser
    predictor = Predictor(params, MEASURED, cache_dir=tmp_path / "cache").prepare(jobs=2)
    run = _LiveRun(predictor, BAGS / "measured_healthy")
    yield run
    run.close()


def _page_current(driver, run) -> bool:
    version = driver.execute_script("return document.body.dataset.version")
    return version is not None and int(version) >= run.state.version


def _shown(driver, selector) -> float:
    return float(driver.find_element("css selector", selector).get_attribute("data-value"))


def test_the_live_page_shows_what_the_node_publishes_and_survives_its_restart(live, tmp_path):
    with _browser() as driver:
        driver.get(live.server.url)
        live.play_until(lambda: live.node.sent["/ride_monitor/track_roughness"] >= 3)
        live.lock_step.wait(live.settled, "the replay did not settle")
        _wait(lambda: _page_current(driver, live), "the page did not catch up")
        # the values shown are the published ones, to the last bit
        std = live.last["/ride_monitor/std"]
        channels = std.layout.dim[0].label.split(": ")[1].split(",")
        for channel, value in zip(channels, std.data, strict=True):
            assert _shown(driver, f"#std-now [data-channel={channel}]") == value, channel
        assert _shown(driver, "#speed") == live.last["/speed"].data
        roughness = live.last["/ride_monitor/track_roughness"].data
        assert _shown(driver, "#roughness-now [data-key=a_v]") == roughness[4]
        assert _shown(driver, "#roughness-now [data-key=low]") == roughness[5]
        assert _shown(driver, "#roughness-now [data-key=high]") == roughness[6]
        assert _shown(driver, "#class-estimated") == roughness[8]
        fault = live.last["/ride_monitor/vehicle_fault"].data
        vehicle = driver.find_element("id", "vehicle")
        assert vehicle.get_attribute("data-fault") == ("1" if fault[1] else "0")
        plots = _plots(driver)
        assert all(plots[p][1] > 1000 for p in ("plot-std", "plot-psd", "plot-roughness"))
        _artifact(driver, "view_live.png", tmp_path)

        # a new publication reaches the page (the 1 s figure: scripts/bench_view.py)
        before = live.node.sent["/ride_monitor/std"]
        live.play_until(lambda: live.node.sent["/ride_monitor/std"] > before)
        live.lock_step.wait(live.settled, "the replay did not settle")
        published = time.monotonic()
        newest = list(live.last["/ride_monitor/std"].data)
        _wait(
            lambda: _shown(driver, f"#std-now [data-channel={channels[0]}]") == newest[0],
            "the new publication did not appear",
        )
        print(f"publication shown after {time.monotonic() - published:.3f} s")

        # the node restarts: the page keeps its connection and shows the new node's output
        live.restart_node()
        sections = live.node.session.monitor.counts["class_estimates"]
        live.play_until(lambda: live.node.session.monitor.counts["class_estimates"] > sections)
        live.lock_step.wait(live.settled, "the replay did not settle after the restart")
        _wait(lambda: _page_current(driver, live), "the page did not catch up after the restart")
        after = live.last["/ride_monitor/track_roughness"].data
        assert _shown(driver, "#roughness-now [data-key=a_v]") == after[4]
        assert driver.find_element("id", "link").text == "live"


def test_the_foxglove_layout_names_only_topics_the_node_publishes():
    from ridepsd.model.channels import PREDICTED_CHANNELS
    from ridepsd_ros.topics import measured_output_topics, output_topics

    layout = json.loads((BAGS.parent / "ros_pkg" / "foxglove" / "ride_monitor.json").read_text())
    published = {
        *output_topics(PREDICTED_CHANNELS),
        *measured_output_topics(("body_acc", "bogie1_acc", "wheel1_acc")),
        "/speed",
        "/track_class",
        "/diagnostics",
    }
    named = set()
    for config in layout["configById"].values():
        named |= {p["value"].split(".")[0] for p in config.get("paths", [])}
        named |= {config[k] for k in ("topicPath", "topicToRender") if k in config}
    assert named and named <= published, named - published
