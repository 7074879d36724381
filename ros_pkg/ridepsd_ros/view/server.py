"""The view's web server (aiohttp): one page, its own assets, and the state over a
WebSocket. Read-only: GET requests and a WebSocket that only sends.

Safety: it binds to the loopback unless told otherwise; with a token (required for any
other address) every request and the WebSocket must carry it, as ``Authorization:
Bearer <token>``, ``?token=<token>`` (the first page load; it is then kept in a
same-site, HTTP-only cookie) or that cookie. Assets are served from the package's
``static`` folder only (aiohttp's static route resolves every path inside it).

A slow or vanished browser never holds anything up: each WebSocket client gets the
latest snapshot when it is ready for one, and the ones in between are skipped.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import socket
from pathlib import Path

import orjson
from aiohttp import WSMsgType, web

__all__ = ["COOKIE", "STATIC", "ViewError", "ViewServer", "make_app", "requires_token"]

STATIC = Path(__file__).resolve().parent / "static"
COOKIE = "ridepsd_view_token"
PUSH_S = 0.1  # the WebSocket sends at most this often, s
SEND_TIMEOUT_S = 5.0  # a client that takes longer for one message is dropped


class ViewError(ValueError):
    """The view cannot start as asked (an address without a token, a bad token file)."""


def requires_token(host: str) -> bool:
    """True unless ``host`` is a loopback address or ``localhost``."""
    if host == "localhost":
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return not ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
        except OSError:
            return True


def _authorized(request: web.Request, token: str | None) -> bool:
    if token is None:
        return True
    header = request.headers.get("Authorization", "")
    given = [
        header[7:] if header.startswith("Bearer ") else "",
        request.query.get("token", ""),
        request.cookies.get(COOKIE, ""),
    ]
    return any(g and hmac.compare_digest(g.encode(), token.encode()) for g in given)


def make_app(
    snapshot, *, token: str | None = None, bag: dict | None = None, live=None
) -> web.Application:
    """The application: ``snapshot(time_s)`` gives the state's JSON (``time_s`` None:
    now); ``live`` (a :class:`~ridepsd_ros.view.state.ViewState` that changes) sends each
    page what changed since its last message; without it the WebSocket sends one full
    snapshot (a recorded run: ``bag`` {"start_s", "end_s"}, the page shows a slider)."""

    @web.middleware
    async def guard(request, handler):
        if not _authorized(request, token):
            return web.Response(status=401, text="401: a token is required\n")
        if request.method not in ("GET", "HEAD"):
            return web.Response(status=405, text="405: the view is read-only\n")
        response = await handler(request)
        if token is not None and request.query.get("token"):
            response.set_cookie(COOKIE, token, httponly=True, samesite="Strict")
        return response

    async def index(request):
        return web.FileResponse(STATIC / "index.html")

    async def state(request):
        at = request.query.get("t")
        try:
            time_s = float(at) if at else None
        except ValueError:
            return web.Response(status=400, text="400: t must be a number (s)\n")
        return web.json_response({**snapshot(time_s), "bag": bag}, dumps=_dumps)

    app = web.Application(middlewares=[guard])
    app.router.add_get("/", index)
    app.router.add_get("/api/state", state)
    app.router.add_get("/ws", _websocket(snapshot, live, bag))
    app.router.add_static("/static/", STATIC, follow_symlinks=False)
    return app


def _websocket(snapshot, live, bag):
    """The WebSocket handler: one full snapshot of a recorded run, or a live state's
    changes every PUSH_S at most, latest only."""

    async def websocket(request):
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        reader = asyncio.ensure_future(_drain(ws))
        loop = asyncio.get_running_loop()
        try:
            if live is None:
                text = _dumps({**snapshot(None), "bag": bag})
                await asyncio.wait_for(ws.send_str(text), SEND_TIMEOUT_S)
                await reader  # nothing changes: wait for the page to go
            cursor = None
            while live is not None and not ws.closed and not reader.done():
                if cursor is None or cursor["version"] != live.version:
                    message, cursor = live.delta(cursor, loop.time())
                    text = _dumps({**message, "bag": bag})
                    await asyncio.wait_for(ws.send_str(text), SEND_TIMEOUT_S)
                await asyncio.sleep(PUSH_S)
        except (TimeoutError, ConnectionError):
            pass  # a slow or vanished client: dropped, nothing else waits on it
        finally:
            reader.cancel()
            await ws.close()
        return ws

    return websocket


async def _drain(ws: web.WebSocketResponse) -> None:
    """Read and ignore what a client sends (the view takes no commands)."""
    async for message in ws:
        if message.type in (WSMsgType.CLOSE, WSMsgType.ERROR):
            break


def _dumps(value) -> str:
    """JSON text (orjson: the spectra's floats took a quarter of the view's CPU in
    the standard library's encoder; docs/performance.md); anything non-finite or
    unknown as null."""
    return orjson.dumps(value, default=_none, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def _none(value):
    return None


class ViewServer:
    """The application served from a thread of its own (its own event loop), so the
    caller's thread stays free (the ROS source, a test, a screenshot). ``port`` 0 takes a
    free one; :attr:`url` is where the page is."""

    def __init__(self, app: web.Application, host: str = "127.0.0.1", port: int = 0):
        import threading

        self.app, self.host, self.port = app, host, port
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="ridepsd-view-web", daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._runner = web.AppRunner(self.app, access_log=None)
            self._loop.run_until_complete(self._runner.setup())
            site = web.TCPSite(self._runner, self.host, self.port)
            self._loop.run_until_complete(site.start())
            self.port = site._server.sockets[0].getsockname()[1]
        except BaseException as error:  # reported to start()'s caller
            self._error = error
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()
        self._loop.run_until_complete(self._runner.cleanup())

    def start(self) -> ViewServer:
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None:
            raise ViewError(f"cannot serve on {self.host}:{self.port}: {self._error}")
        return self

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def close(self) -> None:
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10.0)
