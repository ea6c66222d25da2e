"""The phone server: the page over HTTPS and its secure WebSocket on one port (aiohttp, in its own thread).

aiohttp rather than websockets: one asyncio server gives the page (GET), the socket (GET + upgrade) and
Sensor Logger's push (POST with a JSON body) on one TLS port with per-request checks before the upgrade;
websockets serves only upgrade requests.

Safety: every request needs the token (``?token=``, compared in constant time; 403 otherwise), so nothing
unauthenticated reaches the session. The first authenticated socket is the operator; later ones are
read-only viewers (their rows and commands are dropped and counted) until the operator leaves.

Several arms: one server, one port, one token, one operator *slot* per arm (``&arm=left`` / ``&arm=right``
on the page's URL, its socket and ``/push``; a request naming no arm or an unknown one gets 400). Each slot
has its own link (samples, deadman, counts, recording), its own operator (one writer per arm; a second
client of a taken arm is a read-only viewer) and each client its own clock sync and rate cap. Session
commands from any slot's operator act on the session, except ``calibrate``, which aligns that arm only
(``calibration left``): each phone is aligned with its own gripper. Messages are
capped in size (64 KiB, the socket is closed with 1009 above it) and rate (token bucket); malformed, mistyped,
non-finite and time-going-back input is dropped and counted. No network error reaches the control loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources

from aiohttp import WSCloseCode, WSMsgType, web

from taskctl.teleop.phone.link import PhoneLink
from taskctl.teleop.phone.protocol import (
    MAX_MESSAGE_BYTES,
    NOT_OPERATOR,
    RATE_LIMITED,
    TIME_BACKWARDS,
    TOO_LARGE,
    WRONG_TYPE,
    ClockSync,
    Drops,
    ProtocolError,
    RateCap,
    imu_sample,
    parse,
    pose_sample,
)

SOCKET_ERROR = "socket_error"
PAGE_HEADERS = {
    "Cache-Control": "no-store",
    "Content-Security-Policy": "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
    "connect-src 'self' wss:; img-src 'self'",  # (older Safari: 'self' alone does not cover wss:)
    "Permissions-Policy": "accelerometer=(self), gyroscope=(self), magnetometer=(self), "
    "xr-spatial-tracking=(self)",
    "Referrer-Policy": "no-referrer",
}


def page_html() -> str:
    """The page (package data ``page.html``)."""
    return resources.files("taskctl.teleop.phone").joinpath("page.html").read_text(encoding="utf-8")


@dataclass(eq=False)
class Slot:
    """One arm's seat: its name (``""`` for a one-arm session), link, Sensor Logger decoder, operator."""

    name: str
    link: PhoneLink
    push: Callable[[bytes, float], int] | None = None
    operator: Client | None = None


@dataclass(eq=False)
class Client:
    """One socket: its slot, role, clock mapping, rate cap, its rows' last page and server times, its
    drops."""

    ws: web.WebSocketResponse
    slot: Slot
    operator: bool
    clock: ClockSync = field(default_factory=ClockSync)
    cap: RateCap = field(default_factory=RateCap)
    last_tp: float = float("-inf")
    last_t: float = float("-inf")
    drops: Drops = field(default_factory=Drops)
    arrivals: deque = field(default_factory=lambda: deque(maxlen=2048))


class PhoneServer:
    """Serves the page, the socket and (with ``push``) Sensor Logger's endpoint ``POST /push``.

    Args:
        link: where accepted samples go (and what the page is shown); a mapping arm name → link for one
            operator slot per arm.
        token: the shared secret required by every request.
        command: runs a session command line (``Session.command``).
        state: the session state's name.
        host, port: where to listen (port 0: any free port, see ``port`` after ``start``).
        ssl_context: the TLS context (TLS only; there is no plain-HTTP mode).
        push: handles a Sensor Logger JSON document (returns how many samples it accepted); None: no endpoint;
            with several arms a mapping arm name → handler (the arms that take pushes).
        status_period: how often each client gets a status and a ping [s].
    """

    def __init__(
        self,
        link: PhoneLink | Mapping[str, PhoneLink],
        token: str,
        *,
        command: Callable[[str], str],
        state: Callable[[], str],
        ssl_context: object,
        host: str = "127.0.0.1",
        port: int = 8443,
        push: Callable[[bytes, float], int] | Mapping[str, Callable[[bytes, float], int]] | None = None,
        status_period: float = 0.1,
    ) -> None:
        if not token:
            raise ValueError("the phone server needs a token")
        links = {"": link} if isinstance(link, PhoneLink) else dict(link)
        pushes = {} if push is None else {"": push} if callable(push) else dict(push)
        if not links or ("" in links and len(links) > 1) or not set(pushes) <= set(links):
            raise ValueError("one link, or one per named arm (with pushes for some of those arms)")
        self.slots = {name: Slot(name, lnk, pushes.get(name)) for name, lnk in links.items()}
        self.token = token.encode()
        self.command, self.state = command, state
        self.host, self.port, self.ssl_context = host, port, ssl_context
        self.status_period = status_period
        self.clients: list[Client] = []
        self.forbidden = 0
        self.bad_arm = 0
        self._page = page_html()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._runner: web.AppRunner | None = None

    # -- lifecycle ------------------------------------------------------------------------------------------

    def start(self) -> None:
        """Listen (returns once bound; raises OSError if the port cannot be bound)."""
        ready = threading.Event()
        failure: list[BaseException] = []

        def serve() -> None:
            loop = self._loop = asyncio.new_event_loop()
            try:
                loop.run_until_complete(self._listen())
            except BaseException as exc:  # noqa: BLE001 - handed to start()'s caller
                failure.append(exc)
                ready.set()
                loop.close()
                return
            ready.set()
            status = loop.create_task(self._status_loop())
            loop.run_forever()
            status.cancel()
            with contextlib.suppress(BaseException):
                loop.run_until_complete(status)
            if self._runner is not None:
                loop.run_until_complete(self._runner.cleanup())
            loop.close()

        self._thread = threading.Thread(target=serve, name="phone-server", daemon=True)
        self._thread.start()
        ready.wait()
        if failure:
            raise failure[0]

    def stop(self) -> None:
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5)

    async def _listen(self) -> None:
        app = web.Application(client_max_size=MAX_MESSAGE_BYTES)
        app.router.add_get("/", self._page_handler)
        app.router.add_get("/ws", self._socket_handler)
        if any(slot.push is not None for slot in self.slots.values()):
            app.router.add_post("/push", self._push_handler)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port, ssl_context=self.ssl_context, backlog=16)
        await site.start()
        self.port = self._runner.addresses[0][1]

    # -- requests -------------------------------------------------------------------------------------------

    def _authorized(self, request: web.Request) -> bool:
        given = request.query.get("token", "").encode()
        if hmac.compare_digest(given, self.token):
            return True
        self.forbidden += 1
        return False

    def _slot(self, request: web.Request) -> Slot | None:
        """The slot named by ``?arm=`` (a one-arm session's slot, ``""``, whatever it says), or None (counted
        in ``bad_arm``)."""
        slot = self.slots.get("") or self.slots.get(request.query.get("arm", ""))
        if slot is None:
            self.bad_arm += 1
        return slot

    def _no_arm(self) -> web.Response:
        arms = " or ".join(f"&arm={name}" for name in self.slots)
        return web.Response(status=400, text=f"this session drives several arms: add {arms} to the URL")

    async def _page_handler(self, request: web.Request) -> web.StreamResponse:
        if not self._authorized(request):
            return web.Response(status=403, text="forbidden: open the URL with its token")
        if self._slot(request) is None:
            return self._no_arm()
        return web.Response(text=self._page, content_type="text/html", headers=PAGE_HEADERS)

    async def _push_handler(self, request: web.Request) -> web.StreamResponse:
        if not self._authorized(request):
            return web.Response(status=403, text="forbidden")
        slot = self._slot(request)
        if slot is None or slot.push is None:
            return self._no_arm() if slot is None else web.Response(status=404, text="no push for this arm")
        try:
            body = await request.read()
        except web.HTTPRequestEntityTooLarge:
            slot.link.drops[TOO_LARGE] += 1
            return web.Response(status=413, text="too large")
        try:
            accepted = slot.push(body, time.monotonic())
        except ProtocolError as exc:
            slot.link.drops[exc.reason] += 1
            return web.Response(status=400, text=str(exc))
        return web.json_response({"accepted": accepted})

    async def _socket_handler(self, request: web.Request) -> web.StreamResponse:
        if not self._authorized(request):
            return web.Response(status=403, text="forbidden")
        slot = self._slot(request)
        if slot is None:
            return self._no_arm()
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE_BYTES, heartbeat=None)
        await ws.prepare(request)
        client = Client(ws, slot, operator=slot.operator is None)
        if client.operator:
            slot.operator = client
            slot.link.set_connected(True)
        self.clients.append(client)
        try:
            async for message in ws:
                if message.type is WSMsgType.TEXT:
                    self._receive(client, message.data)
                elif message.type is WSMsgType.BINARY:
                    self._drop(client, WRONG_TYPE)
                elif message.type is WSMsgType.ERROR:
                    too_large = getattr(message.data, "code", None) == WSCloseCode.MESSAGE_TOO_BIG
                    self._drop(client, TOO_LARGE if too_large else SOCKET_ERROR)
        except Exception:  # noqa: BLE001 - a broken connection ends that client only
            self._drop(client, SOCKET_ERROR)
        finally:
            self.clients.remove(client)
            if client is slot.operator:
                slot.operator = None
                slot.link.set_connected(False)
        return ws

    def _drop(self, client: Client, reason: str) -> None:
        client.drops[reason] += 1
        client.slot.link.drops[reason] += 1

    def _receive(self, client: Client, text: str) -> None:
        now = time.monotonic()
        if not client.cap.allow(now):
            self._drop(client, RATE_LIMITED)
            return
        try:
            parsed = parse(text)
        except ProtocolError as exc:
            self._drop(client, exc.reason)
            return
        if parsed.kind == "pong":
            client.clock.pong(parsed.ts, parsed.tp, now)
            return
        if not client.operator:
            self._drop(client, NOT_OPERATOR)
            return
        if parsed.kind == "cmd":
            arm, line = client.slot.name, parsed.command
            self.command(f"{line} {arm}" if arm and line == "calibration" else line)
            return
        link = client.slot.link
        make = imu_sample if parsed.kind == "imu" else pose_sample
        for tp, values, hold in parsed.rows:
            if tp <= client.last_tp:
                self._drop(client, TIME_BACKWARDS)
                continue
            client.last_tp = tp
            # strictly increasing on the server clock too (a refined offset may step back by a few ms)
            client.last_t = max(client.clock.to_server(tp, now), client.last_t + 1e-6)
            link.push(make(client.last_t, values), hold, now)  # type: ignore[operator]
            client.arrivals.append(now)

    async def _status_loop(self) -> None:
        while True:
            await asyncio.sleep(self.status_period)
            now = time.monotonic()
            for client in list(self.clients):
                rate = sum(1 for a in client.arrivals if a > now - 1.0)
                rtt, link = client.clock.rtt, client.slot.link
                status = {
                    "type": "status",
                    "state": self.state(),
                    "arm": client.slot.name,
                    "message": link.message,
                    "stalled": link.stalled,
                    "role": "operator" if client.operator else "viewer (read-only)",
                    "rate": rate,
                    "rtt_ms": None if rtt is None else round(rtt * 1e3, 1),
                    "received": link.received,
                    "dropped": sum(client.drops.values()),
                    "drops": dict(client.drops),
                }
                try:
                    await client.ws.send_json(status)
                    await client.ws.send_json({"type": "ping", "ts": time.monotonic()})
                except Exception:  # noqa: BLE001,S110 - the socket handler sees the broken connection
                    pass
