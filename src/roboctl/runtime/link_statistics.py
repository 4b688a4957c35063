"""Counters of the robot link, as the client and as the server see it."""

from __future__ import annotations

from typing import NamedTuple


class LinkStatistics(NamedTuple):
    """What the client side of a robot link counted since its last ``reset``.

    Attributes:
        states_received: STATE packets of the session that arrived.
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
    """

    states_received: int
    states_used: int
    states_late: int
    states_lost: int
    ticks_extrapolated: int
    commands_sent: int
    commands_dropped: int
    deadline_misses: int
    longest_miss_streak: int


class ServerStatistics(NamedTuple):
    """What the robot server counted over one session (sent back when the session ends).

    Attributes:
        ticks: Plant ticks stepped.
        commands_received: COMMAND packets of the session that arrived.
        commands_missed: Ticks without a new command (the last one was held).
        commands_late: Commands older than one already applied (discarded).
        commands_invalid: Commands with NaN/inf torques (discarded, never applied).
        states_dropped: States dropped by server-side fault injection.
        overruns: Ticks the server itself started more than a period late.
        longest_miss_streak: Most consecutive ticks without a new command.
        safe_state: 1 if the server went to its safe state (gravity compensation and
            damping) in this session, else 0.
    """

    ticks: int
    commands_received: int
    commands_missed: int
    commands_late: int
    commands_invalid: int
    states_dropped: int
    overruns: int
    longest_miss_streak: int
    safe_state: int
