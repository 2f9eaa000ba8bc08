"""The wire format of the live teleoperator: fixed-size, versioned, checksummed UDP datagrams.

Every datagram is exactly :data:`SIZE` (268) bytes, little-endian:

======  =====  =========  ==========================================================================
offset  bytes  type       field
======  =====  =========  ==========================================================================
0       4      bytes      magic ``b"HCLV"``
4       1      uint8      version (:data:`VERSION`, 1)
5       1      uint8      type (:data:`FORWARD` 1, :data:`BACKWARD` 2, :data:`PING` 3, :data:`PONG` 4,
                          :data:`START` 5, :data:`START_ACK` 6, :data:`STOP` 7)
6       2      uint16     payload values used, ``n`` (at most :data:`PAYLOAD`)
8       8      uint64     sequence number
16      8      float64    send time (s, the sender's clock: its run time for data packets)
24      240    float64    payload, :data:`PAYLOAD` (30) values, the first ``n`` meaningful, rest 0
264     4      uint32     CRC-32 (``zlib.crc32``) of bytes 0-263
======  =====  =========  ==========================================================================

A data packet's payload is the testbed's packet vector (:mod:`huntcrossley.teleop.packets`)
without its first two entries (the sequence number and send time are in the header): forward
``[x, v]``, backward ``[echo_time, ready, force, x, v, model...]``. So the live processes pass the
components exactly the vectors the offline loop passes them (section VI's packets).

:func:`decode` refuses, in this order and without reading further, a datagram of the wrong size,
magic, version or checksum, an unknown type or a payload count over :data:`PAYLOAD`: each is counted
as *malformed* (with its reason) in a :class:`Counts`. A well-formed packet from an address other
than the peer's is counted as *foreign* by the receiver (:meth:`Counts.foreign_from`). Nothing
refused is parsed further.

Then every field of a well-formed packet is bounded before a side uses it (:func:`forward_problem`,
:func:`backward_problem`, :func:`start_problem`, :func:`pong_problem`); one that fails is counted
as malformed too, by the check it failed (:data:`CHECKS`: ``bounds`` for a sequence number, a
time, a duration or a state out of its range, ``model`` for a model vector that
:func:`huntcrossley.model.vector.model_problem` refuses, ``session`` for a start or an answer that
does not carry this session's nonce), and dropped:

- data packets: the sequence number a whole period ``0 <= seq < periods`` of the session, the
  send time its period's (``seq dt``, to half a period) and, where the receiver gives its own run
  time at arrival, not more than :data:`AHEAD_MAX` s ahead of it (a packet cannot arrive before it
  was sent: one claiming a later period would otherwise be held, and every real packet after it
  dropped as late, until the session reached that period), positions within
  :data:`POSITION_MAX` m and velocities within :data:`VELOCITY_MAX` m/s; backward ones also the
  echo NaN or within the session, ``ready`` 0 or 1, the force finite within
  :data:`FORCE_MAX` N, and the model;
- start: period 0 at most :data:`START_BEHIND` s past and :data:`START_AHEAD` s ahead on the
  follower's clock, the duration at most :data:`~huntcrossley.scenarios.MAX_SAMPLES` periods (as
  every scenario), the silence timeout positive and at most :data:`MAX_PEER_TIMEOUT` s, and the
  session's nonce.

A shared key (optional, :func:`read_key`). With one, the last :data:`MAC_SIZE` bytes of the
payload (offset 248-263, so a payload holds at most 28 values) carry a MAC: HMAC-SHA256, cut to
16 bytes, of the session nonce (float64, 0 for ping and pong, which carry it) followed by bytes
0-247 (:func:`encode` with ``key``). A receiver with the key refuses a packet whose MAC does not
verify (:func:`authentic`) as malformed (``auth``): only a holder of the key can start a session
or steer one, and a packet of an earlier session does not verify in a later one.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import socket
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from huntcrossley._validate import InputError

__all__ = ["BACKWARD", "FORWARD", "MAGIC", "PAYLOAD", "PING", "PONG", "SIZE", "START", "START_ACK",
           "STOP", "VERSION", "Counts", "Packet", "decode", "encode", "format_address",
           "parse_address"]

MAGIC = b"HCLV"
VERSION = 1
FORWARD, BACKWARD, PING, PONG, START, START_ACK, STOP = range(1, 8)
TYPES = {FORWARD: "forward", BACKWARD: "backward", PING: "ping", PONG: "pong", START: "start",
         START_ACK: "start_ack", STOP: "stop"}
#: float64 values in every payload
PAYLOAD = 30
_HEADER = struct.Struct("<4sBBHQd")
_CRC = struct.Struct("<I")
HEADER_SIZE = _HEADER.size
#: bytes in every datagram
SIZE = HEADER_SIZE + 8 * PAYLOAD + _CRC.size
#: reasons a datagram is malformed, in the order they are checked
REASONS = ("size", "magic", "version", "crc", "type")
#: checks a well-formed packet's fields may fail (module docstring), counted as malformed too
CHECKS = ("bounds", "model", "session", "auth")
#: the largest |position| (m) and |velocity| (m/s) a data packet may carry (chosen: far beyond a
#: haptic device's workspace and speed; a state beyond them is not a device's)
POSITION_MAX, VELOCITY_MAX = 10.0, 100.0
#: the largest |force| (N) a backward packet may carry (the estimators' plausibility bound)
FORCE_MAX = 1e9
#: how far (s) a data packet's send time may lie ahead of the receiver's run time at its arrival
#: (chosen: above the error of the master's clock-offset estimate, at most half its best ping
#: round trip, and short enough that a forged packet holds a side for no longer than the master's
#: silent-peer hold and fade)
AHEAD_MAX = 0.25
#: how far period 0 of a start may lie ahead (s) or behind (s) the follower's clock on arrival
START_AHEAD, START_BEHIND = 30.0, 1.0
#: the longest silence timeout (s) a start may ask for
MAX_PEER_TIMEOUT = 600.0
#: session nonces are whole numbers below 2**48 (exact in a float64 payload value)
NONCE_BITS = 48
#: bytes of a keyed datagram's MAC, at the end of its payload (module docstring)
MAC_SIZE = 16
#: the shortest and longest key a key file may hold (bytes)
KEY_MIN, KEY_MAX = 16, 4096


@dataclass(frozen=True)
class Packet:
    """A decoded datagram: its type, sequence number, send time and the ``n`` payload values."""

    type: int
    seq: int
    send_time: float
    payload: np.ndarray

    def vector(self):
        """The testbed's packet vector ``[seq, send_time, payload...]`` (data packets)."""
        out = np.empty(2 + len(self.payload))
        out[0], out[1] = self.seq, self.send_time
        out[2:] = self.payload
        return out


def encode(kind, seq, send_time, payload=(), key=None, nonce=0.0):
    """The :data:`SIZE`-byte datagram of a packet (module docstring); with a shared ``key``, its
    MAC over the session ``nonce`` too.

    Parameters
    ----------
    kind : int
        :data:`FORWARD`, :data:`BACKWARD`, ...
    seq : int
        Sequence number, 0 to 2**64 - 1.
    send_time : float
        Send time (s).
    payload : sequence of float
        At most :data:`PAYLOAD` values.

    Examples
    --------
    >>> data = encode(FORWARD, 7, 0.007, [0.012, -0.5])
    >>> len(data), decode(data)[0].seq, decode(data)[0].payload.tolist()
    (268, 7, [0.012, -0.5])
    """
    values = np.asarray(payload, dtype="<f8").ravel()
    n = values.size
    most = PAYLOAD - (MAC_SIZE // 8 if key is not None else 0)
    if n > most:
        raise InputError(f"a payload holds at most {most} values, got {n}")
    if kind not in TYPES:
        raise InputError(f"unknown packet type {kind!r}")
    body = bytearray(SIZE - _CRC.size)
    _HEADER.pack_into(body, 0, MAGIC, VERSION, kind, n, int(seq), float(send_time))
    body[HEADER_SIZE:HEADER_SIZE + 8 * n] = values.tobytes()
    if key is not None:
        body[_MAC_AT:] = _mac(key, nonce, body)
    return bytes(body) + _CRC.pack(zlib.crc32(body))


_MAC_AT = SIZE - _CRC.size - MAC_SIZE
_NONCE = struct.Struct("<d")


def _mac(key, nonce, body):
    digest = hmac.new(key, _NONCE.pack(float(nonce)) + bytes(body[:_MAC_AT]), hashlib.sha256)
    return digest.digest()[:MAC_SIZE]


def authentic(data, key, nonce):
    """Whether the well-formed datagram ``data`` carries the MAC of ``key`` over ``nonce`` (module
    docstring)."""
    return hmac.compare_digest(bytes(data[_MAC_AT:SIZE - _CRC.size]), _mac(key, nonce, data))


def read_key(path):
    """The shared key in the file ``path`` (its bytes, surrounding whitespace stripped,
    :data:`KEY_MIN` to :data:`KEY_MAX` of them); :class:`InputError` naming the problem. The file
    is read with a size cap and never echoed."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise InputError(f"key file {path}: not a regular file")
    try:
        with path.open("rb") as fh:
            key = fh.read(KEY_MAX + 1024).strip()
    except OSError as exc:
        raise InputError(f"key file {path}: {exc.strerror or exc}") from None
    if not KEY_MIN <= len(key) <= KEY_MAX:
        got = f"more than {KEY_MAX}" if len(key) > KEY_MAX else str(len(key))
        raise InputError(f"key file {path}: a key is {KEY_MIN} to {KEY_MAX} bytes, got {got}")
    return key


def decode(data):
    """``(packet, None)`` for a well-formed datagram, ``(None, reason)`` otherwise, ``reason`` one
    of :data:`REASONS` (module docstring)."""
    if len(data) != SIZE:
        return None, "size"
    if data[:4] != MAGIC:
        return None, "magic"
    if data[4] != VERSION:
        return None, "version"
    if zlib.crc32(memoryview(data)[:SIZE - _CRC.size]) != _CRC.unpack_from(data, SIZE - _CRC.size)[0]:
        return None, "crc"
    _, _, kind, n, seq, send_time = _HEADER.unpack_from(data, 0)
    if kind not in TYPES or n > PAYLOAD:
        return None, "type"
    payload = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_SIZE).astype(float)
    return Packet(kind, seq, send_time, payload), None


@dataclass
class Counts:
    """What a socket received and refused: valid data packets ``received`` and, of those, ``late``
    (older than the one held), ``malformed`` datagrams by reason, ``foreign`` packets (well formed,
    from an address other than the peer's), and data packets ``sent``."""

    sent: int = 0
    received: int = 0
    late: int = 0
    foreign: int = 0
    reasons: dict = field(default_factory=lambda: dict.fromkeys(REASONS, 0))
    checks: dict = field(default_factory=lambda: dict.fromkeys(CHECKS, 0))
    #: the last field refusal in words (why a peer's packets are dropped, for a stop's reason)
    last_problem: str | None = None

    @property
    def malformed(self):
        return sum(self.reasons.values()) + sum(self.checks.values())

    def refuse(self, reason, problem=None):
        """Count a datagram refused by :func:`decode` (``reason``) or a packet whose fields failed
        a check (``reason`` in :data:`CHECKS`, ``problem`` saying how)."""
        if reason in self.checks:
            self.checks[reason] += 1
            self.last_problem = problem or reason
        else:
            self.reasons[reason] += 1

    def as_dict(self, lost=None):
        out = {"sent": self.sent, "received": self.received, "lost": lost, "late": self.late,
               "malformed": self.malformed, "foreign": self.foreign}
        out["malformed_by_reason"] = {**self.reasons, **self.checks}
        out["last_refused"] = self.last_problem
        return out


def _finite_within(value, bound):
    return math.isfinite(value) and abs(value) <= bound


def _data_problem(packet, periods, dt, now):
    """What is wrong with a data packet's sequence number and send time (None if nothing)."""
    if not packet.seq < periods:
        return f"sequence number {packet.seq} beyond the session's {periods} periods"
    if not (math.isfinite(packet.send_time) and abs(packet.send_time - packet.seq * dt) <= dt / 2):
        return f"send time {packet.send_time:g} s is not period {packet.seq}'s"
    if now is not None and not packet.send_time <= now + AHEAD_MAX:
        return (f"send time {packet.send_time:g} s is more than {AHEAD_MAX:g} s ahead of this side's "
                f"run time {now:.3f} s at its arrival")
    return None


def forward_problem(packet, periods, dt, now=None):
    """What is wrong with a forward packet ``[x, v]`` of a session of ``periods`` periods of
    ``dt`` s arriving at the receiver's run time ``now`` s (None: not checked; module docstring),
    in words; None if nothing."""
    if len(packet.payload) != 2:
        return f"a forward packet carries 2 values, got {len(packet.payload)}"
    problem = _data_problem(packet, periods, dt, now)
    if problem:
        return problem
    x, v = float(packet.payload[0]), float(packet.payload[1])
    if not (_finite_within(x, POSITION_MAX) and _finite_within(v, VELOCITY_MAX)):
        return f"state x = {x:g} m, v = {v:g} m/s beyond {POSITION_MAX:g} m, {VELOCITY_MAX:g} m/s"
    return None


def backward_problem(packet, periods, dt, length, now=None):
    """What is wrong with a backward packet ``[echo_time, ready, force, x, v, model...]`` of
    ``length`` values arriving at the receiver's run time ``now`` s (None: not checked; module
    docstring), in words; None if nothing. Returns ``(check, words)``
    (``check`` in :data:`CHECKS`) or None."""
    from huntcrossley.model.vector import model_problem

    if len(packet.payload) != length:
        return "bounds", (f"the follower's backward packets carry {len(packet.payload)} values, this "
                          f"master expects {length} (another estimator?)")
    problem = _data_problem(packet, periods, dt, now)
    if problem:
        return "bounds", problem
    echo, ready, force, x, v = (float(value) for value in packet.payload[:5])
    if not (math.isnan(echo) or 0.0 <= echo <= periods * dt):
        return "bounds", f"echo time {echo:g} s outside the session"
    if ready not in (0.0, 1.0):
        return "bounds", f"ready flag {ready:g}, not 0 or 1"
    if not _finite_within(force, FORCE_MAX):
        return "bounds", f"force {force:g} N beyond {FORCE_MAX:g} N"
    if not (_finite_within(x, POSITION_MAX) and _finite_within(v, VELOCITY_MAX)):
        return "bounds", f"state x = {x:g} m, v = {v:g} m/s beyond {POSITION_MAX:g} m, {VELOCITY_MAX:g} m/s"
    problem = model_problem(packet.payload[5:])
    return None if problem is None else ("model", f"model: {problem}")


def start_problem(packet, now, dt, nonce):
    """What is wrong with a start ``[period 0, duration, dt, silence timeout, nonce]`` arriving at
    ``now`` on the follower's clock, for a follower running at ``dt`` s whose session nonce is
    ``nonce`` (module docstring). Returns ``(check, words)`` or None."""
    if len(packet.payload) != 5:
        return "bounds", f"a start carries 5 values, got {len(packet.payload)}"
    start, duration, period, timeout, theirs = (float(value) for value in packet.payload)
    if theirs != nonce:
        return "session", "a start without this session's nonce"
    if not (math.isfinite(start) and -START_BEHIND <= start - now <= START_AHEAD):
        return "bounds", (f"period 0 {start - now:g} s from now, not within -{START_BEHIND:g} to "
                          f"{START_AHEAD:g} s")
    if not (math.isfinite(period) and abs(period - dt) <= 1e-12):
        return "bounds", f"the master runs at dt = {period:g} s, this follower at {dt:g} s"
    from huntcrossley.scenarios import MAX_SAMPLES

    if not (math.isfinite(duration) and 10 * dt <= duration <= MAX_SAMPLES * dt):
        return "bounds", (f"duration {duration:g} s, not within 10 to {MAX_SAMPLES:,} periods of "
                          f"{dt:g} s")
    if not (math.isfinite(timeout) and 0.0 < timeout <= MAX_PEER_TIMEOUT):
        return "bounds", f"silence timeout {timeout:g} s, not within 0 to {MAX_PEER_TIMEOUT:g} s"
    return None


def pong_problem(packet, seq, sent):
    """What is wrong with a pong answering ping ``seq`` sent at ``sent`` (its ``[echo, nonce]``),
    in words; None if nothing."""
    if packet.seq != seq or len(packet.payload) != 2 or float(packet.payload[0]) != sent:
        return "a pong that answers no ping of this master's"
    nonce = float(packet.payload[1])
    if not (math.isfinite(packet.send_time) and abs(packet.send_time) <= 1e12):
        return f"the follower's clock {packet.send_time:g} s is not a clock"
    if not (0.0 <= nonce < 2.0 ** NONCE_BITS and nonce == math.floor(nonce)):
        return f"nonce {nonce:g} is not a session nonce"
    return None


def parse_address(text, *, what="address", allow_any_port=False):
    """``(host, port)`` of ``HOST:PORT`` (``[v6]:PORT`` for IPv6), the host resolved to a numeric
    IPv4 or IPv6 address; raises :class:`InputError` naming what is wrong.

    ``allow_any_port`` accepts port 0 (the system picks one, for a socket to bind).

    Examples
    --------
    >>> parse_address("127.0.0.1:9000")
    ('127.0.0.1', 9000)
    """
    text = str(text).strip()
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise InputError(f"{what} {text!r} must be HOST:PORT")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        port = int(port_text)
    except ValueError:
        raise InputError(f"{what} {text!r}: port {port_text!r} is not a whole number") from None
    low = 0 if allow_any_port else 1
    if not low <= port <= 65535:
        raise InputError(f"{what} {text!r}: port must be in {low}-65535, got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise InputError(f"{what} {text!r}: cannot resolve host {host!r} ({exc})") from None
    infos.sort(key=lambda info: info[0] != socket.AF_INET)  # IPv4 first
    return infos[0][4][0], port


def format_address(address):
    """``HOST:PORT`` of a socket address (brackets around an IPv6 host)."""
    host, port = address[0], address[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def bind(address, what="listen"):
    """A non-blocking UDP socket bound to ``address`` (host, port); :class:`InputError` if the
    port is in use or the address not this host's."""
    family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot {what} on {format_address(address)}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    with_timestamps(sock)
    for option in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
        try:  # room for a burst (a flood of garbage is counted, not lost in the kernel)
            sock.setsockopt(socket.SOL_SOCKET, option, RECEIVE_BUFFER)
            break
        except (OSError, TypeError):
            continue
    return sock


#: receive buffer asked for each socket (bytes)
RECEIVE_BUFFER = 8 << 20


#: Linux's SO_TIMESTAMPNS (kernel receive time stamps, CLOCK_REALTIME)
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("@qq")


def with_timestamps(sock):
    """Ask the kernel to stamp each datagram's arrival (Linux); False if it cannot."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        return True
    except OSError:
        return False


def receive_all(sock, limit=4096):
    """Every datagram waiting on the non-blocking ``sock``, up to ``limit``: a list of
    ``(data, address, kernel_time)``, ``kernel_time`` the kernel's arrival stamp (s,
    CLOCK_REALTIME) or None."""
    out = []
    for _ in range(limit):
        try:
            data, anc, _flags, address = sock.recvmsg(65536, 64)
        except (BlockingIOError, InterruptedError):
            break
        except ConnectionRefusedError:  # an ICMP error from an earlier send: nobody listening
            continue
        stamp = None
        for level, kind, raw in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= _TIMESPEC.size:
                sec, nsec = _TIMESPEC.unpack_from(raw)
                stamp = sec + 1e-9 * nsec
        out.append((data, address, stamp))
    return out
