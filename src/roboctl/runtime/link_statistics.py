"""Counters of the robot link, as the client and as the server see it."""

from __future__ import annotations

from typing import NamedTuple


class PacketRejections(NamedTuple):
    """Packets the robot server dropped, by reason (``_udp_packets.Reject``, in its order).

    Attributes:
        size: Not the exact length of their kind (truncated, extended, or shorter than a
            header); nothing in them was parsed.
        magic: Not robot-link packets at all.
        kind: A kind the server does not accept.
        mac: Not sealed with the link's key (forged, corrupted, or another key's).
        session: Authenticated, but for another session or challenge (stale or replayed).
        replay: Authenticated, but with a sequence number not above the last accepted one.
        peer: RESET, COMMAND or BYE from a sender other than the session's peer (a hijack
            attempt, or a second client while one is served).
        rate: Over their sender's rate limit: dropped unread (a flood).
        limits: RESETs outside the robot's joint limits, or with non-finite values.
    """

    size: int = 0
    magic: int = 0
    kind: int = 0
    mac: int = 0
    session: int = 0
    replay: int = 0
    peer: int = 0
    rate: int = 0
    limits: int = 0

    @property
    def total(self) -> int:
        """All rejected packets."""
        return sum(self)


class LinkStatistics(NamedTuple):
    """What the client side of a robot link counted since its last ``reset``.

    Attributes:
        states_received: Authentic STATE packets of the session that arrived.
        states_used: States handed to the loop (the newest at each tick).
        states_late: States that arrived but were not used (older than one already used,
            or superseded by a newer one queued behind it).
        states_lost: Sequence numbers never received (``newest seq + 1 − received``).
        ticks_extrapolated: Ticks with no new state within the timeout: the last state was
            extrapolated (``q += q̇ Δt``).
        commands_sent: COMMAND packets sent.
        commands_dropped: Commands dropped by client-side fault injection.
        deadline_misses: Commands that left more than one period after the state they answer
            arrived (the loop overran its tick).
        longest_miss_streak: Most consecutive extrapolated ticks.
        packets_rejected: Datagrams from the server's address that failed the length, kind
            or MAC check (never parsed).
    """

    states_received: int = 0
    states_used: int = 0
    states_late: int = 0
    states_lost: int = 0
    ticks_extrapolated: int = 0
    commands_sent: int = 0
    commands_dropped: int = 0
    deadline_misses: int = 0
    longest_miss_streak: int = 0
    packets_rejected: int = 0


class ServerStatistics(NamedTuple):
    """What the robot server counted over one session (sent back when the session ends).

    Attributes:
        ticks: Plant ticks stepped.
        commands_received: Authentic COMMAND packets of the session that arrived.
        commands_missed: Ticks without a new command (the last one was held).
        commands_late: Commands older than one already applied (discarded).
        commands_invalid: Commands with NaN/inf torques (discarded, never applied).
        states_dropped: States dropped by server-side fault injection.
        overruns: Ticks the server itself started more than a period late.
        longest_miss_streak: Most consecutive ticks without a new command.
        safe_state: 1 if the server went to its safe state (gravity compensation and
            damping) in this session, else 0.
        rejected: Packets dropped since the session began, by reason.
    """

    ticks: int = 0
    commands_received: int = 0
    commands_missed: int = 0
    commands_late: int = 0
    commands_invalid: int = 0
    states_dropped: int = 0
    overruns: int = 0
    longest_miss_streak: int = 0
    safe_state: int = 0
    rejected: PacketRejections = PacketRejections()

    def counters(self) -> tuple[int, ...]:
        """Every counter, flat (the STATS packet's order)."""
        return (*self[:-1], *self.rejected)

    @classmethod
    def from_counters(cls, values: tuple[int, ...]) -> ServerStatistics:
        """Inverse of :meth:`counters`."""
        n = len(cls._fields) - 1
        counts = dict(zip(cls._fields[:n], values[:n], strict=True))
        return cls(**counts, rejected=PacketRejections(*values[n:]))
