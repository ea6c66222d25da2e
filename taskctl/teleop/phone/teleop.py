"""``taskctl teleop --source phone``: the phone server wired to the session (``taskctl.teleop.prompt``)."""

from __future__ import annotations

import argparse
import secrets
import sys
from pathlib import Path

import numpy as np

from taskctl.model import RobotModel
from taskctl.teleop.phone.certs import ensure_certificate, local_addresses, server_context
from taskctl.teleop.phone.link import DEADMAN, ImuRecorder, LivePhone, PhoneLink
from taskctl.teleop.phone.sensorlogger import SensorLoggerPush
from taskctl.teleop.phone.server import PhoneServer
from taskctl.teleop.session import Session
from taskctl.teleop.sources import EE_FRAME

LIVE_SOURCES = ("phone", "sensorlogger")
MIN_TOKEN = 16  # characters of a --token


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("phone (--source phone | sensorlogger)")
    group.add_argument("--port", type=int, default=8443, help="HTTPS port of the page and socket")
    group.add_argument("--lan", action="store_true", help="listen on the LAN address (default: 127.0.0.1)")
    group.add_argument("--token", default=None, help=f"access token (≥ {MIN_TOKEN} chars; default: random)")
    group.add_argument("--cert", type=Path, default=None, help="TLS certificate PEM (default: self-signed)")
    group.add_argument("--key", type=Path, default=None, help="TLS key PEM (with --cert)")
    group.add_argument("--deadman", type=float, default=DEADMAN, help="hold the robot after this gap [s]")


def imu_csv_path(log: Path) -> Path:
    """Where the raw samples are recorded: beside the joint log, ``<log stem>.imu.csv``."""
    return log.with_name(log.stem + ".imu.csv")


class PhoneTeleop:
    """The link, the server and the source factory of a live phone session.

    Args:
        model: the robot model (the start pose of the tracked frame comes from it).
        token: the access token; host/port: where to listen; cert/key: TLS files.
        deadman: hold the robot after this long without a sample [s].
        imu_csv: where to record the raw samples (None: not recorded).
        sensorlogger: also take Sensor Logger pushes on ``POST /push`` (the URL printed is that endpoint).
    """

    def __init__(
        self,
        model: RobotModel,
        token: str,
        cert: Path,
        key: Path,
        host: str = "127.0.0.1",
        port: int = 8443,
        deadman: float = DEADMAN,
        imu_csv: Path | None = None,
        sensorlogger: bool = False,
    ) -> None:
        if not deadman > 0:
            raise ValueError(f"--deadman must be positive, got {deadman}")
        self.model, self.token, self.host, self.port, self.deadman = model, token, host, port, deadman
        self.context = server_context(cert, key)
        self.link = PhoneLink(ImuRecorder(imu_csv) if imu_csv is not None else None)
        self.server: PhoneServer | None = None
        self.push = SensorLoggerPush(self.link) if sensorlogger else None

    @classmethod
    def from_args(cls, args: argparse.Namespace, model: RobotModel, source: str) -> PhoneTeleop:
        token = args.token if args.token is not None else secrets.token_urlsafe(16)  # 128 bits
        if len(token) < MIN_TOKEN:
            raise ValueError(f"--token must have at least {MIN_TOKEN} characters")
        if (args.cert is None) != (args.key is None):
            raise ValueError("--cert and --key go together")
        lan = [a for a in local_addresses() if "." in a and not a.startswith("127.")] if args.lan else []
        if args.lan and not lan:
            raise ValueError("--lan: this machine has no LAN IPv4 address")
        host = lan[0] if lan else "127.0.0.1"
        cert, key = (args.cert, args.key) if args.cert is not None else ensure_certificate()
        sensorlogger = source == "sensorlogger"
        return cls(
            model, token, cert, key, host, args.port, args.deadman, imu_csv_path(args.log), sensorlogger
        )

    @property
    def url(self) -> str:
        name = "localhost" if self.host == "127.0.0.1" else self.host
        port = self.server.port if self.server is not None else self.port
        path = "push" if self.push is not None else ""
        return f"https://{name}:{port}/{path}?token={self.token}"

    def make_source(self, q: np.ndarray) -> LivePhone:
        """The source for start configuration ``q`` [rad] (rebuilt by the session on stop)."""
        self.model.update(q)
        return LivePhone(self.link, self.model.frame_pose(EE_FRAME), self.deadman)

    def notify(self, message: str) -> None:
        """The session's messages: printed and shown on the page."""
        self.link.message = message.splitlines()[0] if message else ""
        print(message, flush=True)

    def start(self, session: Session) -> None:
        """Listen and print the URL and its QR code."""
        self.server = PhoneServer(
            self.link,
            self.token,
            command=session.command,
            state=lambda: session.state.value,
            ssl_context=self.context,
            host=self.host,
            port=self.port,
            push=self.push,
        )
        self.server.start()
        what = "Sensor Logger's HTTP push URL" if self.push is not None else "open on the phone"
        print(f"{what}: {self.url}", flush=True)
        print_qr(self.url)

    def stop(self) -> str:
        """Stop listening, close the recording; returns the counts line (also printed)."""
        if self.server is not None:
            self.server.stop()
        if self.link.recorder is not None:
            self.link.recorder.close()
        forbidden = 0 if self.server is None else self.server.forbidden
        line = (
            f"phone: {self.link.received} rows received, dropped: {self.link.drops.summary()}, "
            f"{forbidden} forbidden requests"
        )
        print(line, flush=True)
        return line


def print_qr(text: str) -> None:
    """``text`` as a QR code on the terminal (skipped where ``qrcode`` cannot draw)."""
    import qrcode

    code = qrcode.QRCode(border=1)
    code.add_data(text)
    try:
        code.print_ascii(out=sys.stdout, invert=True)
    except (UnicodeEncodeError, OSError):
        print("(the terminal cannot draw the QR code)")
