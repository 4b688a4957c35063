"""Binary packets of the robot link (client ⇄ robot_server), in the spirit of Franka's FCI.

Every packet is a little-endian header, a body, and a 16-byte MAC::

    magic u32 | kind u8 | flags u8 | dof u16 | session u32 | seq u32 | stamp f64   (24 bytes)
    body (per kind, below)
    mac: keyed BLAKE2b-128 of header + body, with the link's secret key

``stamp`` is the sender's ``time.perf_counter()`` [s] at sending (CLOCK_MONOTONIC on Linux,
shared by processes on one machine). Arrays are little-endian float64. Every kind has one exact
length (for the robot's ``dof``); a packet of another length, another magic, an unknown kind or
a wrong MAC is rejected before anything in it is parsed (:meth:`Sealer.open`).

* HELLO (client): no body; ``session`` is a random nonce. Answered by INFO: ``timestep f64``
  (flags: HAS_WRENCH), whose ``seq`` echoes the nonce and whose ``session`` is a fresh random
  challenge: the RESET that follows must carry it, so a recorded RESET can never be replayed
  (each challenge is used once).
* RESET (client): ``state_loss f64 | loss_seed u32 | q[n] | v[n]``: reset the plant, start a
  session, stream STATE packets from seq 0. Refused (REFUSED answer) outside the joint limits.
* COMMAND (client, one per tick): ``state_seq u32 | tau[n]``.
* STATE (server, one per tick): ``t f64 | command_seq u32 | q[n] | v[n] | tau_applied[n] |
  wrench[6]``; flags: HAS_WRENCH, SAFE_STATE, HELD (no new command this tick).
* BYE (client): end the session; answered by STATS (``u64`` counters, ServerStatistics order,
  then the packets rejected, :class:`Reject` order).
* SHUTDOWN (client): the server exits.
* REFUSED (server, to an authenticated client only): ``reason u32`` (a :class:`Reject`).

A client's ``seq`` grows with every packet it sends in a session (RESET is 0); the server drops
one that does not (a replay, or a late duplicate).
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import secrets
import stat
import struct
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from roboctl.errors import RoboctlError
from roboctl.types import FloatArray

LOOPBACK = "127.0.0.1"
MAGIC = 0x52435432  # "RCT2" (version 2: authenticated)
MAGIC_BYTES = struct.pack("<I", MAGIC)
HEADER = struct.Struct("<IBBHIId")
RESET_EXTRA = struct.Struct("<dI")
STATE_EXTRA = struct.Struct("<dI")
COMMAND_EXTRA = struct.Struct("<I")
INFO_EXTRA = struct.Struct("<d")
REFUSED_EXTRA = struct.Struct("<I")
STATS_FIELDS = 9
MAC_SIZE = 16
#: Bytes of a generated key; keys shorter than MIN_KEY_SIZE are refused.
KEY_SIZE = 32
MIN_KEY_SIZE = 16
#: Largest datagram read; longer ones are truncated by the kernel and rejected by length.
MAX_PACKET = 2048

FLAG_HAS_WRENCH = 1
FLAG_SAFE_STATE = 2
FLAG_HELD = 4


class Kind(enum.IntEnum):
    """Packet kinds."""

    HELLO = 1
    INFO = 2
    RESET = 3
    COMMAND = 4
    STATE = 5
    BYE = 6
    STATS = 7
    SHUTDOWN = 8
    REFUSED = 9


class Reject(enum.IntEnum):
    """Why a packet was dropped (counted per reason; the order of the STATS tail)."""

    SIZE = 0  # not the exact length of its kind (or shorter than a header)
    MAGIC = 1  # not a roboctl link packet
    KIND = 2  # a kind this side does not accept
    MAC = 3  # not sealed with the link's key
    SESSION = 4  # an authenticated packet of another (old) session or an unknown challenge
    REPLAY = 5  # a sequence number not above the last accepted one
    PEER = 6  # RESET/COMMAND/BYE from a sender other than the session's peer
    RATE = 7  # over its sender's rate limit (dropped unread)
    LIMITS = 8  # a RESET outside the joint limits, or with non-finite values


STATS_EXTRA = struct.Struct(f"<{STATS_FIELDS + len(Reject)}Q")


class LinkSetupError(RoboctlError, ValueError):
    """A robot link that cannot be set up as asked: a non-loopback host, a missing or
    unsafe key file."""


class Header(NamedTuple):
    """The header of an authenticated packet."""

    kind: Kind
    flags: int
    dof: int
    session: int
    seq: int
    stamp: float


class Sealer:
    """Seals packets with the link's key and opens (checks, then parses) received ones.

    Args:
        key: The shared secret, at least 16 bytes (:func:`new_key` makes one).
    """

    def __init__(self, key: bytes) -> None:
        if not isinstance(key, bytes | bytearray) or len(key) < MIN_KEY_SIZE:
            raise LinkSetupError(
                f"a robot link key must be at least {MIN_KEY_SIZE} bytes; make one with "
                "roboctl.runtime.udp_link.write_key_file(path)"
            )
        # Keyed BLAKE2b: one pass, measured ~2.5x cheaper than HMAC-SHA256 on these packets
        # (benchmarks/bench_link.py); a copy of the keyed state skips re-keying per packet.
        self._keyed = hashlib.blake2b(key=bytes(key[:64]), digest_size=MAC_SIZE)

    def mac(self, data: bytes | bytearray | memoryview) -> bytes:
        """The 16-byte MAC of ``data``."""
        h = self._keyed.copy()
        h.update(data)
        return h.digest()

    def seal(
        self,
        kind: Kind,
        dof: int,
        session: int,
        seq: int,
        stamp: float,
        body: bytes = b"",
        flags: int = 0,
    ) -> bytes:
        """Header + ``body`` + MAC."""
        head = HEADER.pack(MAGIC, kind, flags, dof, session & 0xFFFFFFFF, seq & 0xFFFFFFFF, stamp)
        data = head + body
        return data + self.mac(data)

    def open(
        self, data: bytes | bytearray | memoryview, sizes: Mapping[int, int]
    ) -> Header | Reject:
        """``data``'s header if it is an authentic packet of a kind in ``sizes`` (kind →
        exact length), else why not. Only fixed-size checks run before the MAC, and nothing
        is parsed before it; this never raises."""
        n = len(data)
        if n < HEADER.size + MAC_SIZE:
            return Reject.SIZE
        if data[:4] != MAGIC_BYTES:
            return Reject.MAGIC
        expected = sizes.get(data[4])
        if expected is None:
            return Reject.KIND
        if n != expected:
            return Reject.SIZE
        if not hmac.compare_digest(self.mac(data[: n - MAC_SIZE]), data[n - MAC_SIZE :]):
            return Reject.MAC
        _, kind, flags, dof, session, seq, stamp = HEADER.unpack_from(data)
        return Header(Kind(kind), flags, dof, session, seq, stamp)


def vector(data: bytes | bytearray | memoryview, offset: int, n: int) -> FloatArray:
    """``n`` float64 at ``offset``, copied out of the buffer (the length is checked first)."""
    return np.frombuffer(data, dtype="<f8", count=n, offset=offset).astype(np.float64)


def _sealed(body: int) -> int:
    return HEADER.size + body + MAC_SIZE


def state_size(dof: int) -> int:
    """Bytes in a STATE packet."""
    return _sealed(STATE_EXTRA.size + 8 * (3 * dof + 6))


def command_size(dof: int) -> int:
    """Bytes in a COMMAND packet."""
    return _sealed(COMMAND_EXTRA.size + 8 * dof)


def reset_size(dof: int) -> int:
    """Bytes in a RESET packet."""
    return _sealed(RESET_EXTRA.size + 16 * dof)


def client_sizes(dof: int) -> dict[int, int]:
    """Exact length of each kind a server accepts, for a ``dof``-joint robot."""
    bare = _sealed(0)
    return {
        Kind.HELLO: bare,
        Kind.RESET: reset_size(dof),
        Kind.COMMAND: command_size(dof),
        Kind.BYE: bare,
        Kind.SHUTDOWN: bare,
    }


#: Exact length of INFO (the first answer, before the client knows the robot's dof).
INFO_SIZE = _sealed(INFO_EXTRA.size)
#: Exact length of STATS.
STATS_SIZE = _sealed(STATS_EXTRA.size)
#: Exact length of REFUSED.
REFUSED_SIZE = _sealed(REFUSED_EXTRA.size)


def server_sizes(dof: int) -> dict[int, int]:
    """Exact length of each kind a client accepts, for a ``dof``-joint robot."""
    return {
        Kind.INFO: INFO_SIZE,
        Kind.STATE: state_size(dof),
        Kind.STATS: STATS_SIZE,
        Kind.REFUSED: REFUSED_SIZE,
    }


def loopback_only(host: str) -> str:
    """``host`` if it is the IPv4 loopback (``localhost`` maps to it), else LinkSetupError."""
    if host in (LOOPBACK, "localhost"):
        return LOOPBACK
    raise LinkSetupError(
        f"robot links are loopback-only: use host {LOOPBACK!r}, got {host!r} (the link is "
        "meant for processes on one machine; do not expose the simulated robot to a network)"
    )


# ----------------------------------------------------------------------------------- keys


def new_key() -> bytes:
    """A fresh random link key (:data:`KEY_SIZE` bytes from the OS's CSPRNG)."""
    return secrets.token_bytes(KEY_SIZE)


def write_key_file(path: str | os.PathLike[str]) -> bytes:
    """Create ``path`` (mode 0600, never through an existing file or link) holding a new key
    in hex, and return the key: start ``robot_server --key-file PATH`` and connect
    ``UdpRobotLink(address, key_file=PATH)`` with it.

    Raises:
        LinkSetupError: If ``path`` exists (choose another path, or delete it) or cannot be
            created.
    """
    key = new_key()
    # O_EXCL: a file or link already there is never written through.
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError as e:
        raise LinkSetupError(
            f"key file {str(path)!r} already exists; pass it as key_file, or delete it first"
        ) from e
    except OSError as e:
        raise LinkSetupError(
            f"cannot create key file {str(path)!r} ({e.strerror}); choose a writable folder"
        ) from e
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key


def read_key_file(path: str | os.PathLike[str]) -> bytes:
    """The key in ``path`` (hex, as :func:`write_key_file` writes it).

    Raises:
        LinkSetupError: If the file is missing, not a regular file of this user, readable or
            writable by others (``chmod 600`` it), or holds no key of at least 16 bytes.
    """
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError as e:
        raise LinkSetupError(
            f"key file {name!r} does not exist; create one with write_key_file"
        ) from e
    except OSError as e:
        raise LinkSetupError(
            f"cannot open key file {name!r} ({e.strerror}); it must be a plain file, not a link"
        ) from e
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise LinkSetupError(f"key file {name!r} is not a regular file")
        if info.st_mode & 0o077:
            raise LinkSetupError(
                f"key file {name!r} is accessible by other users (mode "
                f"{stat.S_IMODE(info.st_mode):04o}); run chmod 600 {name}"
            )
        if hasattr(os, "getuid") and info.st_uid != os.getuid():
            raise LinkSetupError(
                f"key file {name!r} belongs to another user; use a key file of your own"
            )
        text = f.read(4 * KEY_SIZE + 16)
    try:
        key = bytes.fromhex(text.decode("ascii").strip())
    except (UnicodeDecodeError, ValueError) as e:
        raise LinkSetupError(
            f"key file {name!r} does not hold a hex key; create one with write_key_file"
        ) from e
    if len(key) < MIN_KEY_SIZE:
        raise LinkSetupError(
            f"key file {name!r} holds {len(key)} bytes; a key needs at least {MIN_KEY_SIZE}"
        )
    return key


def key_from_fd(fd: int) -> bytes:
    """Read a raw key from the inherited pipe ``fd`` (to its end) and close it."""
    chunks = []
    with os.fdopen(fd, "rb") as f:
        while chunk := f.read(4096):
            chunks.append(chunk)
            if sum(map(len, chunks)) > 1024:
                break
    key = b"".join(chunks)
    if len(key) < MIN_KEY_SIZE:
        raise LinkSetupError(
            f"key pipe {fd} gave {len(key)} bytes; a key needs at least {MIN_KEY_SIZE}"
        )
    return key
