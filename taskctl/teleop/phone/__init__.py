"""Live phone teleoperation: the driver's own HTTPS page and secure WebSocket (``server``, ``page.html``),
its protocol (``protocol``), the hand-over to the control loop and the live source (``link``), the WebXR
pose mapping (``webxr``), Sensor Logger's push (``sensorlogger``), the self-signed certificate (``certs``)
and the ``taskctl teleop --source phone|sensorlogger`` wiring (``teleop``)."""

from taskctl.teleop.phone.certs import ensure_certificate, server_context
from taskctl.teleop.phone.link import DEADMAN, ImuRecorder, LivePhone, PhoneLink
from taskctl.teleop.phone.protocol import ClockSync, PoseSample, ProtocolError, RateCap, parse
from taskctl.teleop.phone.sensorlogger import SensorLoggerPush
from taskctl.teleop.phone.server import PhoneServer, page_html
from taskctl.teleop.phone.teleop import LIVE_SOURCES, PhoneTeleop, add_arguments, imu_csv_path
from taskctl.teleop.phone.webxr import XR_TO_BASE, XrMapping

__all__ = [
    "DEADMAN",
    "LIVE_SOURCES",
    "XR_TO_BASE",
    "ClockSync",
    "ImuRecorder",
    "LivePhone",
    "PhoneLink",
    "PhoneServer",
    "PhoneTeleop",
    "PoseSample",
    "ProtocolError",
    "RateCap",
    "SensorLoggerPush",
    "XrMapping",
    "add_arguments",
    "ensure_certificate",
    "imu_csv_path",
    "page_html",
    "parse",
    "server_context",
]
