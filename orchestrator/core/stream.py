"""Live streaming of a run's recording: :class:`UdpStream` sends one UDP datagram per recorded
sample (``--stream udp://HOST:PORT``), for a live plot or a test bench listening beside the run.

Each datagram is one JSON object (UTF-8, compact), self-describing so that a receiver may join
at any time::

    {"format":"iwm-cosim.stream","version":1,"seq":0,"time":0.0,
     "names":["vehicle.zc",...],"units":["m",...],"values":[0.0,...]}

``seq`` counts the datagrams of the run from 0 (a gap is a datagram lost on the way); ``time`` is
the sample's simulated time (s); ``names`` and ``units`` are the recording's columns and their
units (``""`` where the FMU declares none), in the recording's order, the same in every datagram;
``values`` the sample, each float written by ``repr`` (reads back to the same float), a
non-finite value as ``null``. A receiver checks ``format`` and ``version`` (a later version
may add keys; a change of meaning gets a new version).

Nothing a receiver does (or its absence) changes the run: the socket is unconnected and
non-blocking, and a send that fails is counted (:meth:`UdpStream.stats`), never raised. A
datagram that could exceed :data:`MAX_DATAGRAM` bytes is refused before the first step.
"""

from __future__ import annotations

import json
import math
import socket
from urllib.parse import urlsplit

from orchestrator.core.errors import UserError

__all__ = ["FORMAT", "VERSION", "MAX_DATAGRAM", "parse_url", "UdpStream"]

FORMAT = "iwm-cosim.stream"
VERSION = 1
MAX_DATAGRAM = 65507  # the largest UDP payload over IPv4
_WORST = -2.2250738585072014e-308  # a float with the longest repr (24 characters)


def parse_url(url) -> tuple[str, int]:
    """``(host, port)`` of ``udp://HOST:PORT`` (HOST a name, an IPv4 address or ``[IPv6]``), or
    a :class:`UserError` naming ``--stream`` and the URL. The host is not resolved here."""

    def bad(why: str) -> UserError:
        return UserError(f"--stream {url!r}: {why}; expected udp://HOST:PORT")

    if not isinstance(url, str):
        raise UserError(f"--stream: expected a URL udp://HOST:PORT, got {url!r}")
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as exc:
        raise bad(f"not a URL with a port from 1 to 65535 ({exc})") from None
    if parts.scheme != "udp":
        raise bad(f"the scheme must be udp, not {parts.scheme or 'none'!r}")
    if parts.username is not None or parts.path not in ("", "/") or parts.query or parts.fragment:
        raise bad("only a host and a port may be given")
    if not parts.hostname:
        raise bad("no host")
    if port is None:
        raise bad("no port")
    if not 1 <= port <= 65535:
        raise bad(f"port {port} is not from 1 to 65535")
    return parts.hostname, port


class UdpStream:
    """Sends the samples of a recording to ``url`` (module docstring); a sink of an
    :class:`~orchestrator.core.observer.Observer`. Resolves the host and opens the socket when
    made (a :class:`UserError` naming ``--stream`` if the host does not resolve); close it
    (:meth:`close`, or a ``with`` block) whatever happens."""

    def __init__(self, url: str):
        host, port = parse_url(url)
        self.url = url
        try:
            found = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except (OSError, UnicodeError) as exc:
            raise UserError(f"--stream {url!r}: cannot resolve host {host!r}: {exc}") from None
        # IPv4 first where a name has both (``localhost``: a receiver bound to 127.0.0.1 is the
        # usual one, and ::1 would reach nobody without a send error)
        family, kind, proto, _, address = min(found, key=lambda a: a[0] != socket.AF_INET)
        self._address = address
        try:
            self._sock = socket.socket(family, kind, proto)
        except OSError as exc:
            raise UserError(f"--stream {url!r}: cannot open a UDP socket to {address[0]}: {exc}") from None
        self._sock.setblocking(False)
        self.sent = self.errors = self.bytes = 0
        self._seq = 0
        self._head = self._middle = b""

    def begin(self, names: list[str], units: list[str]) -> None:
        """Before the first sample: the columns and their units. Raises :class:`UserError` if a
        datagram of ``len(names)`` values could exceed :data:`MAX_DATAGRAM` bytes."""
        compact = {"ensure_ascii": False, "separators": (",", ":")}
        self._head = f'{{"format":"{FORMAT}","version":{VERSION},"seq":'.encode()
        self._middle = (
            f',"names":{json.dumps(list(names), **compact)},"units":{json.dumps(list(units), **compact)},'
            '"values":['
        ).encode()
        self._seq = 0
        worst = len(self._encode(10**19, _WORST, [_WORST] * len(names)))
        if worst > MAX_DATAGRAM:
            raise UserError(
                f"--stream {self.url}: a datagram of {len(names)} signals may take {worst} bytes, more "
                f"than the {MAX_DATAGRAM} bytes a UDP datagram holds; record fewer signals (--record)"
            )

    def _encode(self, seq: int, t: float, values: list[float]) -> bytes:
        text = ",".join(map(repr, values))
        if "n" in text:  # inf or nan (a finite float's repr has digits, '.', 'e', '+' and '-')
            text = ",".join(repr(v) if math.isfinite(v) else "null" for v in values)
        time = repr(t) if math.isfinite(t) else "null"
        return b"".join(
            (self._head, str(seq).encode(), b',"time":', time.encode(), self._middle, text.encode(), b"]}")
        )

    def sample(self, t: float, row) -> None:
        """Send the sample ``row`` (a float array, the columns given to :meth:`begin`) at
        simulated time ``t``; a failed send is counted."""
        data = self._encode(self._seq, float(t), row.tolist())
        self._seq += 1
        try:
            self._sock.sendto(data, self._address)
        except OSError:  # nobody listening, a full buffer, a network down: the run goes on
            self.errors += 1
            return
        self.sent += 1
        self.bytes += len(data)

    def stats(self) -> dict:
        """``{"url", "address", "sent", "errors", "bytes"}``: the address sent to (``host:port``),
        datagrams sent, sends that failed, bytes sent."""
        return {
            "url": self.url,
            "address": f"{self._address[0]}:{self._address[1]}",
            "sent": self.sent,
            "errors": self.errors,
            "bytes": self.bytes,
        }

    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
