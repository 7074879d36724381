"""``ridepsd view``: the operator's live view of a running node, or of a recorded run.

ridepsd view [--node-name ride_monitor] [--host 127.0.0.1] [--port 8765]
             [--token-file FILE] [--params-file NODE_YAML] [--ros-args ...]
ridepsd view --bag OUT_BAG [--bag IN_BAG] [...]          a recorded run, with a time slider
ridepsd view --bag OUT_BAG --screenshot PAGE.png          the page as a PNG, then exit
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path

from ridepsd.online.config import MonitorConfig

from ..bags import BagError
from .server import ViewError, ViewServer, make_app, requires_token

__all__ = ["add_arguments", "main", "screenshot"]

TOKEN_ENV = "RIDEPSD_VIEW_TOKEN"


def add_arguments(parser) -> None:
    parser.add_argument(
        "--bag", action="append", help="a recorded run (repeat: outputs and inputs)"
    )
    parser.add_argument("--node-name", default="ride_monitor")
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback)")
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--token-file", help=f"a file holding the access token (or ${TOKEN_ENV})")
    parser.add_argument("--params-file", help="the node's parameter YAML: its limits are drawn")
    parser.add_argument("--screenshot", help="with --bag: write the page as PNG and exit")


def _token(args) -> str | None:
    if args.token_file:
        try:
            token = Path(args.token_file).read_text().strip()
        except OSError as error:
            raise ViewError(f"--token-file {args.token_file}: {error.strerror}") from None
        if not token:
            raise ViewError(f"--token-file {args.token_file} is empty")
        return token
    return os.environ.get(TOKEN_ENV) or None


def screenshot(url: str, path, *, wait_s: float = 30.0) -> None:
    """Load the page at ``url`` in a headless Chromium and write it as PNG at ``path``,
    once the page says every panel is drawn (``document.body.dataset.drawn``)."""
    from selenium.webdriver.support.ui import WebDriverWait

    from .browser import headless_chromium

    with headless_chromium() as driver:
        driver.get(url)
        WebDriverWait(driver, wait_s).until(
            lambda d: d.execute_script("return document.body.dataset.drawn === 'yes'")
        )
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(path))


def _serve_until_stopped(server: ViewServer, source=None) -> int:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"ridepsd view: serving {server.url} (Ctrl-C to stop)", flush=True)
    try:
        # in short waits: a signal caught on another thread (rclpy's, DDS's) only marks
        # itself pending, and Python runs its handler when the main thread next wakes; an
        # endless wait could sleep through SIGTERM (the view then never stopped)
        while not stop.wait(timeout=0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
        if source is not None:
            source.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ridepsd view``; returns the exit code."""
    parser = argparse.ArgumentParser(prog="ridepsd view", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args, ros_args = parser.parse_known_args(argv)
    try:
        token = _token(args)
        if requires_token(args.host) and token is None:
            raise ViewError(
                f"--host {args.host} is not the loopback: give a token (--token-file FILE "
                f"or ${TOKEN_ENV}); every request must then carry it"
            )
        if args.screenshot and not args.bag:
            raise ViewError("--screenshot needs --bag (a recorded run)")
        limits = MonitorConfig.from_yaml(args.params_file).limits() if args.params_file else None
        if args.bag:
            return _recorded(args, token, limits)
        return _live(args, token, limits, ros_args)
    except KeyboardInterrupt:
        return 130
    except (ViewError, BagError, ValueError, OSError) as error:
        print(f"ridepsd view: error: {error}", file=sys.stderr)
        return 2


def _recorded(args, token, limits) -> int:
    from .sources import BagSource

    source = BagSource(args.bag, node_name=args.node_name, limits=limits)
    bag = {"start_s": source.start_s, "end_s": source.end_s}
    app = make_app(lambda t: source.state_at(t).snapshot(), token=token, bag=bag)
    if args.screenshot:
        from .browser import available

        problem = available()
        if problem:
            print(f"ridepsd view: warning: no screenshot: {problem}", file=sys.stderr)
            return 0
        server = ViewServer(app, "127.0.0.1", 0).start()
        try:
            screenshot(server.url + (f"?token={token}" if token else ""), args.screenshot)
        finally:
            server.close()
        print(f"wrote {args.screenshot}")
        return 0
    return _serve_until_stopped(ViewServer(app, args.host, args.port).start())


def _live(args, token, limits, ros_args) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from .sources import LiveSource
    from .state import ViewState

    state = ViewState(node_name=args.node_name, **({"limits": limits} if limits else {}))
    app = make_app(lambda t: state.snapshot(), token=token, live=state)
    server = ViewServer(app, args.host, args.port)
    server.start()
    source = LiveSource(state, ros_args=ros_args).start()
    return _serve_until_stopped(server, source)


if __name__ == "__main__":
    sys.exit(main())
