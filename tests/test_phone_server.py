"""The phone server over real TLS sockets on 127.0.0.1: token, one operator, caps, rejected input counted."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import aiohttp
import pytest
from phone_cases import next_status, start_server

from taskctl.teleop.phone.certs import ensure_certificate
from taskctl.teleop.phone.link import PhoneLink
from taskctl.teleop.phone.protocol import MAX_MESSAGE_BYTES
from taskctl.teleop.phone.server import PhoneServer

TOKEN = "t0k3n-" + "a" * 20
ROW = [1.0, 0.0, 0.0, 9.81, 0.0, 0.0, 0.0, 0]


@pytest.fixture(scope="module")
def certificate(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return ensure_certificate(tmp_path_factory.mktemp("cert"), addresses=["127.0.0.1"])


@pytest.fixture
def served(certificate: tuple[Path, Path]) -> Iterator[tuple[PhoneServer, PhoneLink, list[str]]]:
    link, commands = PhoneLink(), []
    server = start_server(link, TOKEN, certificate, commands)
    yield server, link, commands
    server.stop()


def _url(server: PhoneServer, path: str, token: str | None = TOKEN) -> str:
    return f"https://127.0.0.1:{server.port}{path}" + ("" if token is None else f"?token={token}")


def _run(coroutine: object) -> object:
    return asyncio.run(coroutine)  # type: ignore[arg-type]


def test_certificate_is_reused_and_covers_loopback(certificate: tuple[Path, Path]) -> None:
    from cryptography import x509

    cert = x509.load_pem_x509_certificate(certificate[0].read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "localhost" in san.get_values_for_type(x509.DNSName)
    assert "127.0.0.1" in [str(a) for a in san.get_values_for_type(x509.IPAddress)]
    again = ensure_certificate(certificate[0].parent, addresses=["127.0.0.1"])
    assert again[0].read_bytes() == certificate[0].read_bytes()  # cached, not regenerated
    assert certificate[1].stat().st_mode & 0o077 == 0  # the key is the user's only


def test_missing_or_wrong_token_is_forbidden_and_nothing_reaches_the_session(served: tuple) -> None:
    server, link, commands = served

    async def go() -> list[int]:
        statuses = []
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            for token in (None, "", "wrong", TOKEN[:-1], TOKEN + "x"):
                for path in ("/", "/ws"):
                    async with http.get(_url(server, path, token)) as response:
                        statuses.append(response.status)
                with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                    await http.ws_connect(_url(server, "/ws", token))
                statuses.append(info.value.status)
            async with http.get(_url(server, "/")) as response:
                assert response.status == 200 and 'id="hold"' in await response.text()
                assert "no-store" in response.headers["Cache-Control"]
        return statuses

    statuses = _run(go())
    assert set(statuses) == {403}
    assert server.forbidden == len(statuses) and link.received == 0 and commands == [] and not link.connected


def test_plain_http_is_refused(served: tuple) -> None:
    server, link, _ = served

    async def go() -> None:
        async with aiohttp.ClientSession() as http:
            with pytest.raises(aiohttp.ClientError):
                await http.get(f"http://127.0.0.1:{server.port}/?token={TOKEN}")

    _run(go())
    assert link.received == 0


def test_one_operator_others_read_only(served: tuple) -> None:
    server, link, commands = served

    async def go() -> tuple[dict, dict]:
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            first = await http.ws_connect(_url(server, "/ws"))
            second = await http.ws_connect(_url(server, "/ws"))
            await second.send_json({"type": "imu", "s": [ROW]})
            await second.send_json({"type": "cmd", "cmd": "start"})
            # (a status pushed before the server read both messages would not count them yet)
            viewer = await next_status(second, lambda status: sum(status["drops"].values()) >= 2)
            await first.send_json({"type": "imu", "s": [ROW]})
            await first.send_json({"type": "cmd", "cmd": "start"})
            operator = await next_status(
                first, lambda status: status["role"] == "operator" and link.received >= 1
            )
            await first.close()
            third = await http.ws_connect(_url(server, "/ws"))  # the operator left: a new one may take over
            taken = await next_status(third)
            await second.close()
            await third.close()
            return viewer, operator | {"third": taken["role"]}

    viewer, operator = _run(go())
    assert viewer["role"].startswith("viewer") and viewer["drops"] == {"not_operator": 2}
    assert operator["role"] == "operator" and operator["third"] == "operator"
    assert link.received == 1 and commands == ["start"]


def test_malformed_flood_is_counted_and_changes_nothing(served: tuple) -> None:
    server, link, commands = served
    garbage = [
        "{",
        "null",
        '{"type": "imu", "s": [[1, 2]]}',
        '{"type": "imu", "s": [[1, 0, 0, NaN, 0, 0, 0, 0]]}',
        '{"type": "cmd", "cmd": "exit"}',
        '{"type": "launch"}',
    ]

    async def go() -> dict:
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            ws = await http.ws_connect(_url(server, "/ws"))
            for k in range(1200):
                await ws.send_str(garbage[k % len(garbage)])
            await ws.send_bytes(b"\x00\x01")
            await asyncio.sleep(0.3)  # the rate cap refills
            await ws.send_json({"type": "imu", "s": [[5.0, *ROW[1:]]]})
            await ws.send_json({"type": "imu", "s": [[4.0, *ROW[1:]], [5.0, *ROW[1:]]]})  # time going back
            status = await next_status(ws, until=lambda s: s["dropped"] >= 1203)
            await ws.close()
            return status

    status = _run(go())
    drops = status["drops"]
    assert sum(drops.values()) == status["dropped"] == 1200 + 1 + 2  # every message or row, once
    assert {"malformed_json", "wrong_type", "non_finite", "unknown_type", "time_backwards"} <= set(drops)
    assert drops["rate_limited"] > 0  # 1200 messages at once exceed the 500-message burst
    assert drops["time_backwards"] == 2  # 4.0 after 5.0, and 5.0 again
    assert link.received == 1 and commands == []  # only the one good row


def test_oversized_message_closes_that_client_only(served: tuple) -> None:
    server, link, _ = served

    async def go() -> int | None:
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            ws = await http.ws_connect(_url(server, "/ws"))
            await ws.send_str("x" * (MAX_MESSAGE_BYTES + 10))
            closed = (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED)
            while (await ws.receive(timeout=5)).type not in closed:
                pass  # statuses queued before the close
            code = ws.close_code
            again = await http.ws_connect(_url(server, "/ws"))  # the server is still there
            status = await next_status(again)
            await again.close()
            assert status["role"] == "operator"
            return code

    assert _run(go()) in (1009, 1006)  # 1009 sent; the client may see the TCP close first
    assert link.drops["too_large"] >= 1 and link.received == 0
