"""Helpers shared by the phone tests: a phone server on loopback, its next status on a socket, and waiting for
a condition."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import aiohttp

from taskctl.teleop.phone.certs import server_context
from taskctl.teleop.phone.link import PhoneLink
from taskctl.teleop.phone.server import PhoneServer


def start_server(
    links: PhoneLink | dict[str, PhoneLink], token: str, certificate: tuple[Path, Path], commands: list[str]
) -> PhoneServer:
    """A started server on a free loopback port, its commands appended to ``commands`` (answered "ok"),
    session state "idle", a status every 20 ms."""
    server = PhoneServer(
        links,
        token,
        command=lambda line: commands.append(line) or "ok",
        state=lambda: "idle",
        ssl_context=server_context(*certificate),
        port=0,
        status_period=0.02,
    )
    server.start()
    return server


def wait_for(condition: Callable[[], object], timeout: float = 10.0) -> None:
    """Poll ``condition`` every 20 ms until it is true; fails the test after ``timeout`` [s]."""
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


async def next_status(
    ws: aiohttp.ClientWebSocketResponse, until: Callable[[dict], bool] = lambda status: True
) -> dict:
    """The first status message on ``ws`` (answering pings on the way) for which ``until`` holds."""
    while True:
        message = json.loads((await ws.receive(timeout=10)).data)
        if message["type"] == "status" and until(message):
            return message
        if message["type"] == "ping":
            await ws.send_json({"type": "pong", "ts": message["ts"], "tp": 0.0})
