"""Binary packets of the robot link (client ⇄ robot_server), in the spirit of Franka's FCI.

Every packet starts with the same little-endian header::

    magic u32 | kind u8 | flags u8 | dof u16 | session u32 | seq u32 | stamp f64   (24 bytes)

``stamp`` is the sender's ``time.perf_counter()`` [s] at sending (CLOCK_MONOTONIC on Linux,
shared by processes on one machine). Arrays are little-endian float64.

* HELLO (client): header only. Answered by INFO: ``timestep f64`` (flags: HAS_WRENCH).
* RESET (client): ``state_loss f64 | loss_seed u32 | q[n] | v[n]``: reset the plant, start a
  session, stream STATE packets from seq 0.
* COMMAND (client, one per tick): ``state_seq u32 | tau[n]``; ``seq`` counts commands.
* STATE (server, one per tick): ``t f64 | command_seq u32 | q[n] | v[n] | tau_applied[n] |
  wrench[6]``; flags: HAS_WRENCH, SAFE_STATE, HELD (no new command this tick).
* BYE (client): end the session; answered by STATS (``u64`` counters, ServerStatistics order).
* SHUTDOWN (client): the server exits.
"""

from __future__ import annotations

import enum
import struct

import numpy as np

from roboctl.types import FloatArray

LOOPBACK = "127.0.0.1"
MAGIC = 0x52435431  # "RCT1"
HEADER = struct.Struct("<IBBHIId")
RESET_EXTRA = struct.Struct("<dI")
STATE_EXTRA = struct.Struct("<dI")
COMMAND_EXTRA = struct.Struct("<I")
INFO_EXTRA = struct.Struct("<d")
STATS_FIELDS = 9
STATS_EXTRA = struct.Struct(f"<{STATS_FIELDS}Q")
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


def header(kind: Kind, dof: int, session: int, seq: int, stamp: float, flags: int = 0) -> bytes:
    """The 24-byte header."""
    return HEADER.pack(MAGIC, kind, flags, dof, session & 0xFFFFFFFF, seq & 0xFFFFFFFF, stamp)


def vector(data: bytes | bytearray | memoryview, offset: int, n: int) -> FloatArray:
    """``n`` float64 at ``offset``, copied out of the buffer."""
    return np.frombuffer(data, dtype="<f8", count=n, offset=offset).astype(np.float64)


def state_size(dof: int) -> int:
    """Bytes in a STATE packet."""
    return HEADER.size + STATE_EXTRA.size + 8 * (3 * dof + 6)


def command_size(dof: int) -> int:
    """Bytes in a COMMAND packet."""
    return HEADER.size + COMMAND_EXTRA.size + 8 * dof


def loopback_only(host: str) -> str:
    """``host`` if it is the IPv4 loopback (``localhost`` maps to it), else ValueError."""
    if host in (LOOPBACK, "localhost"):
        return LOOPBACK
    raise ValueError(f"robot links are loopback-only: use host {LOOPBACK!r}, got {host!r}")
