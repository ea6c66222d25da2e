"""``taskctl teleop --source phone``: the phone server wired to the session (``taskctl.teleop.prompt``)."""

from __future__ import annotations

import argparse
import secrets
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taskctl.model import RobotModel
from taskctl.teleop.phone.certs import ensure_certificate, local_addresses, server_context
from taskctl.teleop.phone.link import DEADMAN, ImuRecorder, LivePhone, PhoneLink
from taskctl.teleop.phone.sensorlogger import SensorLoggerPush
from taskctl.teleop.phone.server import PhoneServer
from taskctl.teleop.session import SIDES, Session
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


def imu_csv_path(log: Path, arm: str = "") -> Path:
    """Where the raw samples are recorded: beside the joint log, ``<log stem>.imu.csv``, or
    ``<log stem>.<arm>.imu.csv`` for one arm of several."""
    return log.with_name(log.stem + (f".{arm}" if arm else "") + ".imu.csv")


@dataclass(eq=False)
class LiveArm:
    """One operator slot: its name (``""`` in a one-arm session), tracked frame, link and Sensor Logger
    decoder (None: the page)."""

    name: str
    frame: str
    link: PhoneLink
    push: SensorLoggerPush | None = None


class PhoneTeleop:
    """The links, the server and the source factories of a live phone session.

    One arm: one link and ``make_source``. Several (``arms``): one server, port and token, one operator slot
    per arm (``&arm=NAME`` on its URL), each with its own link, deadman, recording and source
    (``arm_source``); a stall or disconnect of one holds that arm only.

    Args:
        model: the robot model (the start pose of the tracked frame comes from it).
        token: the access token; host/port: where to listen; cert/key: TLS files.
        deadman: hold the robot (or that arm) after this long without a sample [s].
        imu_csv: where to record the raw samples (None: not recorded); with ``arms``, arm name → path.
        sensorlogger: also take Sensor Logger pushes on ``POST /push`` (the URL printed is that endpoint).
        arms: the live arms of a two-arm session, each tracking ``<arm>_gripper`` from its own phone page
            (``SIDES``: ``left``, ``right``); empty for one arm.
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
        imu_csv: Path | Mapping[str, Path] | None = None,
        sensorlogger: bool = False,
        arms: Sequence[str] = (),
    ) -> None:
        if not deadman > 0:
            raise ValueError(f"--deadman must be positive, got {deadman}")
        if not set(arms) <= set(SIDES) or len(set(arms)) != len(arms):
            raise ValueError(f"arms must be distinct names of {SIDES}, got {tuple(arms)}")
        if arms and sensorlogger:
            raise ValueError("Sensor Logger has no hold button: a two-arm session takes the page (phone)")
        self.model, self.token, self.host, self.port, self.deadman = model, token, host, port, deadman
        self.context = server_context(cert, key)
        frames = {arm: f"{arm}_gripper" for arm in arms} or {"": EE_FRAME}
        paths = imu_csv if isinstance(imu_csv, Mapping) else dict.fromkeys(frames, imu_csv)
        self.arms = {
            name: LiveArm(name, frame, PhoneLink(ImuRecorder(paths[name]) if paths.get(name) else None))
            for name, frame in frames.items()
        }
        if sensorlogger:
            self.arms[""].push = SensorLoggerPush(self.arms[""].link)
        self.server: PhoneServer | None = None
        self._print_lock = threading.Lock()

    @classmethod
    def from_args(
        cls, args: argparse.Namespace, model: RobotModel, source: str | Sequence[str]
    ) -> PhoneTeleop:
        """From the command line: ``source`` is the one live source (one arm), or the live arms of a
        two-arm session (recorded beside the joint log as ``<log>.<arm>.imu.csv``)."""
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
        if isinstance(source, str):
            sensorlogger = source == "sensorlogger"
            return cls(
                model, token, cert, key, host, args.port, args.deadman, imu_csv_path(args.log), sensorlogger
            )
        paths = {arm: imu_csv_path(args.log, arm) for arm in source}
        return cls(model, token, cert, key, host, args.port, args.deadman, paths, arms=tuple(source))

    @property
    def link(self) -> PhoneLink:
        """The link of the first (in a one-arm session: the only) arm."""
        return next(iter(self.arms.values())).link

    def url_for(self, arm: str = "") -> str:
        """The URL to open for ``arm`` (``""``: the one arm of a one-arm session)."""
        name = "localhost" if self.host == "127.0.0.1" else self.host
        port = self.server.port if self.server is not None else self.port
        path = "push" if self.arms[arm].push is not None else ""
        return f"https://{name}:{port}/{path}?token={self.token}" + (f"&arm={arm}" if arm else "")

    @property
    def url(self) -> str:
        """The URL of the first (or only) arm."""
        return self.url_for(next(iter(self.arms)))

    def make_source(self, q: np.ndarray) -> LivePhone:
        """The source for start configuration ``q`` [rad] (rebuilt by the session on stop) of the first (or
        only) arm."""
        return self.arm_source(next(iter(self.arms)), q)

    def arm_source(self, arm: str, q: np.ndarray) -> LivePhone:
        """The source of ``arm`` for start configuration ``q`` [rad], anchored at that arm's gripper."""
        live = self.arms[arm]
        self.model.update(q)
        return LivePhone(live.link, self.model.frame_pose(live.frame), self.deadman)

    def notify(self, message: str) -> None:
        """The session's messages: printed and shown on every page."""
        for live in self.arms.values():
            live.link.message = message.splitlines()[0] if message else ""
        with self._print_lock:  # (the loop's and the prompt's messages, one line each)
            print(message, flush=True)

    def start(self, session: Session) -> None:
        """Listen and print each arm's URL and its QR code."""
        several = len(self.arms) > 1 or "" not in self.arms
        self.server = PhoneServer(
            {name: live.link for name, live in self.arms.items()} if several else self.link,
            self.token,
            command=session.command,
            state=lambda: session.state.value,
            ssl_context=self.context,
            host=self.host,
            port=self.port,
            push=self.arms[""].push if not several else None,
        )
        self.server.start()
        for name, live in self.arms.items():
            what = "Sensor Logger's HTTP push URL" if live.push is not None else "open on the phone"
            print(f"{what}{f' for the {name} arm' if name else ''}: {self.url_for(name)}", flush=True)
            print_qr(self.url_for(name))

    def stop(self) -> str:
        """Stop listening, close the recordings; returns the counts line(s) (also printed)."""
        if self.server is not None:
            self.server.stop()
        lines = []
        for name, live in self.arms.items():
            if live.link.recorder is not None:
                live.link.recorder.close()
            lines.append(
                f"phone{f' ({name} arm)' if name else ''}: {live.link.received} rows received, "
                f"dropped: {live.link.drops.summary()}"
            )
        forbidden = 0 if self.server is None else self.server.forbidden
        lines[-1] += f", {forbidden} forbidden requests"
        line = "\n".join(lines)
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
