"""Sensor Logger's HTTP push as a live source: out-of-order and duplicated batches, the iOS sign, the
endpoint's token (over TLS on 127.0.0.1)."""

from __future__ import annotations

import asyncio
import json

import aiohttp
import numpy as np
import pytest

from estimators.rotations import quat_about_z
from taskctl.teleop.phone.certs import ensure_certificate, server_context
from taskctl.teleop.phone.link import PhoneLink
from taskctl.teleop.phone.protocol import ProtocolError
from taskctl.teleop.phone.sensorlogger import DUPLICATE_MESSAGE, LATE, SensorLoggerPush
from taskctl.teleop.phone.server import PhoneServer

T0_NS = 1_700_000_000_000_000_000  # UTC ns
PERIOD_NS = 10_000_000  # 100 Hz


def _entries(k: int, sign: float = 1.0) -> list[dict]:
    t = T0_NS + k * PERIOD_NS
    q = quat_about_z(0.01 * k)
    return [
        {"name": "gyroscope", "time": t, "values": {"x": 0.01 * k, "y": 0.2, "z": -0.3}},
        {"name": "totalacceleration", "time": t, "values": {"x": 0.0, "y": 0.0, "z": sign * 9.81}},
        {"name": "orientation", "time": t, "values": dict(zip(("qw", "qx", "qy", "qz"), q, strict=True))},
    ]


def _message(number: int, ks: range, sign: float = 1.0) -> bytes:
    payload = [entry for k in ks for entry in _entries(k, sign)]
    return json.dumps({"messageId": number, "sessionId": "s", "deviceId": "d", "payload": payload}).encode()


def _samples(link: PhoneLink) -> list:
    return [sample for sample, _ in link.drain()]


def test_batches_in_and_out_of_order_give_increasing_samples_once() -> None:
    link = PhoneLink()
    push = SensorLoggerPush(link)
    assert push(_message(0, range(0, 20)), arrival=100.0) == 20
    assert push(_message(2, range(40, 60)), arrival=100.4) == 20
    assert push(_message(1, range(20, 40)), arrival=100.5) == 0  # late: its samples are older than sent ones
    assert push(_message(2, range(40, 60)), arrival=100.6) == 0  # the same message again
    samples = _samples(link)
    assert len(samples) == 40 and link.drops[DUPLICATE_MESSAGE] == 1 and link.drops[LATE] == 20
    times = np.array([s.t for s in samples])
    assert np.all(np.diff(times) > 0) and times[-1] <= 100.4
    np.testing.assert_allclose(times[19] - times[0], 0.19, atol=1e-6)  # the phone's own sample times
    np.testing.assert_allclose(samples[5].gyro, [0.05, 0.2, -0.3])
    np.testing.assert_allclose(samples[5].accel, [0.0, 0.0, 9.81])
    assert push.flip is False and link.connected


def test_ios_sign_is_detected_from_the_orientation() -> None:
    link = PhoneLink()
    push = SensorLoggerPush(link)
    push(_message(0, range(0, 10), sign=-1.0), arrival=10.0)
    assert push.flip is True
    np.testing.assert_allclose(_samples(link)[3].accel, [0.0, 0.0, 9.81])


def test_hold_comes_from_the_session_clutch() -> None:
    link = PhoneLink()
    push = SensorLoggerPush(link)
    link.hold = True
    push(_message(0, range(0, 5)), arrival=1.0)
    assert all(hold for _, hold in link.drain())


@pytest.mark.parametrize("body", [b"{", b"[1, 2]", b'{"payload": 3}', b'{"payload": [5]}'])
def test_malformed_pushes_are_rejected(body: bytes) -> None:
    push = SensorLoggerPush(PhoneLink())
    with pytest.raises(ProtocolError):
        push(body, arrival=1.0)


def test_push_endpoint_over_tls_needs_the_token(tmp_path) -> None:
    link, token = PhoneLink(), "p" * 22
    cert, key = ensure_certificate(tmp_path, addresses=["127.0.0.1"])
    server = PhoneServer(
        link,
        token,
        command=lambda _: "",
        state=lambda: "idle",
        ssl_context=server_context(cert, key),
        port=0,
        push=SensorLoggerPush(link),
    )
    server.start()

    async def go() -> list[int]:
        url = f"https://127.0.0.1:{server.port}/push"
        async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as http:
            statuses = []
            for query, body in (("", _message(0, range(5))), ("?token=no", _message(0, range(5)))):
                async with http.post(url + query, data=body) as response:
                    statuses.append(response.status)
            async with http.post(f"{url}?token={token}", data=_message(0, range(5))) as response:
                statuses.append(response.status)
                assert (await response.json())["accepted"] == 5
            async with http.post(f"{url}?token={token}", data=b"{") as response:
                statuses.append(response.status)
            async with http.post(f"{url}?token={token}", data=b"x" * (70 * 1024)) as response:
                statuses.append(response.status)
            return statuses

    try:
        assert asyncio.run(go()) == [403, 403, 200, 400, 413]
    finally:
        server.stop()
    assert link.received == 5 and link.drops["malformed_json"] == 1 and link.drops["too_large"] == 1
