"""The link's UDP side: URL forms, the non-blocking socket and its peers, send and receive.

Network trouble never raises here: each failed socket operation is counted in a
:class:`SendErrors`, which also keeps the first one as a line for the end-of-run report.
"""

from __future__ import annotations

import contextlib
import re
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from flightid.errors import InputError

DEFAULT_URL = "udpout:127.0.0.1:14550"
"""Where QGroundControl and ``mavproxy.py --master=udpin:127.0.0.1:14550`` listen."""

URL_FORMS = (
    "udpout:HOST:PORT (send to a ground station listening there, e.g. "
    f"{DEFAULT_URL}) or udpin:HOST:PORT (listen there and stream to the ground stations "
    "that send to it)"
)

MAX_DATAGRAMS_PER_CALL = 16
MAX_PEERS = 8

_URL_PATTERN = re.compile(r"^(udpout|udpin):([^:\s]+):(\d{1,5})$")

Address = tuple[str, int]


def load_pymavlink() -> tuple[Any, Any]:
    """pymavlink's ``mavutil`` and MAVLink 2 ``common`` dialect, imported here and only here
    because pymavlink is an optional extra (``pip install 'flightid[mavlink]'``)."""
    try:
        from pymavlink import mavutil

        # Encode and decode with the MAVLink 2 dialect module itself rather than through
        # mavutil's process-wide dialect: that one is chosen by the MAVLINK20 environment
        # variable when mavutil is *first imported* (by anyone), and is switched again by
        # any connection that hears MAVLink 2, so setting the variable here could be too
        # late or could change other code's links. mavutil only opens the socket.
        from pymavlink.dialects.v20 import common
    except ImportError as error:
        raise InputError(f"MAVLink telemetry needs pymavlink: pip install 'flightid[mavlink]' ({error})") from None
    return mavutil, common


@dataclass(frozen=True)
class Endpoint:
    """A parsed link URL: ``udpout`` sends to HOST:PORT, ``udpin`` listens there (port 0: any)."""

    url: str
    mode: str
    host: str
    port: int

    @property
    def listening(self) -> bool:
        """Whether the link listens (``udpin``) rather than sends to one station (``udpout``)."""
        return self.mode == "udpin"


def parse_url(url: str) -> Endpoint:
    """The :class:`Endpoint` of `url`; InputError naming the URL and the forms expected."""
    match = _URL_PATTERN.match(url) if isinstance(url, str) else None
    if match is None:
        raise InputError(f"MAVLink URL {url!r} is not supported; expected {URL_FORMS}")
    mode, host, port_text = match.groups()
    port = int(port_text)
    lowest = 0 if mode == "udpin" else 1
    if not lowest <= port <= 65535:
        raise InputError(f"MAVLink URL {url!r}: port {port} is out of range {lowest}..65535; expected {URL_FORMS}")
    return Endpoint(url=url, mode=mode, host=host, port=port)


class SendErrors:
    """Failed socket and tlog operations: how many, and the first as one line."""

    def __init__(self) -> None:
        self.count = 0
        self.first: str | None = None

    def record(self, error: BaseException, context: str) -> None:
        """Count `error`, which happened while `context` (e.g. ``"sending to HOST:PORT"``)."""
        self.count += 1
        if self.first is None:
            hint = " (no ground station listening?)" if isinstance(error, ConnectionRefusedError) else ""
            self.first = f"{type(error).__name__} {context}: {error}{hint}"


class UdpTransport:
    """The link's non-blocking UDP socket: to one ground station (``udpout``) or to its peers (``udpin``).

    A ``udpin`` transport streams to every sender of a valid message, at most 8.

    Parameters
    ----------
    endpoint : Endpoint
        Where to send or listen.
    mavutil : module
        ``pymavlink.mavutil``, which opens the socket.
    dialect : module
        ``pymavlink.dialects.v20.common``, which decodes what arrives.
    system_id, component_id : int
        MAVLink source ids.
    errors : SendErrors
        Where failed socket operations are counted.

    Raises
    ------
    InputError
        The host cannot be resolved or the socket cannot be opened.
    """

    def __init__(
        self, endpoint: Endpoint, *, mavutil: Any, dialect: Any, system_id: int, component_id: int, errors: SendErrors
    ) -> None:
        url = endpoint.url
        self.errors = errors
        self.destination: Address | None = None
        if not endpoint.listening:
            try:
                self.destination = (socket.gethostbyname(endpoint.host), endpoint.port)
            except OSError as error:
                raise InputError(f"MAVLink URL {url!r}: cannot resolve host {endpoint.host!r} ({error})") from None
        try:
            self._connection = mavutil.mavlink_connection(url, source_system=system_id, source_component=component_id)
        except (OSError, ValueError) as error:
            raise InputError(f"cannot open MAVLink link {url!r}: {error}; expected {URL_FORMS}") from None
        self._listening = endpoint.listening
        # mavudp.write swallows every socket error, so the link does its own I/O on the
        # non-blocking socket in order to count them.
        self._socket: socket.socket = self._connection.port
        self._socket.setblocking(False)
        self.peers: list[Address] = []
        self._connected = False
        if self.destination is not None:
            # A connected UDP socket hears only its ground station, and is the only kind
            # to which Linux reports an ICMP port unreachable (as ConnectionRefusedError).
            try:
                self._socket.connect(self.destination)
                self._connected = True
            except OSError as error:
                errors.record(error, f"connecting to {endpoint.host}:{endpoint.port}")
        self._decoder = dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._decoder.robust_parsing = True
        self.received: dict[str, int] = {}

    @property
    def local_address(self) -> Address | None:
        """The (host, port) the socket is bound to, or None if it has no port yet."""
        try:
            host, port = self._socket.getsockname()[:2]
        except OSError:
            return None
        return None if port == 0 else (host, port)

    def send(self, datagram: bytes, *, to: Address | None = None) -> None:
        """Send `datagram` to `to`, else to the ground station or to every peer; errors are counted."""
        if to is not None:
            targets: list[Address] = [to]
        elif self.destination is not None:
            targets = [self.destination]
        else:
            targets = self.peers
        for target in targets:
            try:
                if self._connected:
                    self._socket.send(datagram)
                else:
                    self._socket.sendto(datagram, target)
            except OSError as error:
                self.errors.record(error, f"sending to {target[0]}:{target[1]}")

    def receive(self) -> Iterator[tuple[Any, Address]]:
        """Yield (message, sender) for each valid message waiting, reading at most 16 datagrams.

        Every message is counted in :attr:`received` by type, ``BAD_DATA`` for undecodable
        bytes (which are not yielded). Never blocks.
        """
        for _ in range(MAX_DATAGRAMS_PER_CALL):
            try:
                data, sender = self._socket.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:
                # A refused earlier send is reported here as often as on the next send.
                self.errors.record(error, "on the MAVLink socket")
                return
            try:
                messages = self._decoder.parse_buffer(data) or []
            except Exception:
                messages = []
                self._count("BAD_DATA")
            for message in messages:
                kind = message.get_type()
                self._count(kind)
                if kind == "BAD_DATA":
                    continue
                if self._listening and sender not in self.peers and len(self.peers) < MAX_PEERS:
                    self.peers.append(sender)
                yield message, sender

    def close(self) -> None:
        """Close the socket."""
        with contextlib.suppress(OSError):
            self._connection.close()

    def _count(self, kind: str) -> None:
        self.received[kind] = self.received.get(kind, 0) + 1


class NoTransport:
    """No socket: a link that only records its .tlog (``url`` None)."""

    local_address = None
    listening = False

    def __init__(self) -> None:
        self.received: dict[str, int] = {}
        self.peers: list[Address] = []

    def send(self, datagram: bytes, *, to: Address | None = None) -> None:
        pass

    def receive(self) -> Iterator[tuple[Any, Address]]:
        return iter(())

    def close(self) -> None:
        pass

