"""Robot-link benchmark: what authentication costs per packet and per 1 kHz round trip.

Run: python benchmarks/bench_link.py [--ticks 2000] [--json]

* Per packet [µs]: the MAC of a COMMAND (7 joints) and of a STATE, keyed BLAKE2b-128 (what the
  link uses) against HMAC-SHA256 truncated to 128 bits (the alternative); ``Sealer.open`` of a
  STATE; the server's handling of a junk packet that reaches the MAC check and of one dropped
  unread by the rate limit (what a flood costs it).
* Loopback round trip at 1 kHz [µs]: seal a COMMAND, send, receive, open, seal a STATE, send,
  receive, open — sockets in one process, paced at 1 kHz, authenticated and with the MAC
  replaced by a constant (everything else equal), alternating in the same run.
* The whole link at 1 kHz: a robot server process and a UdpRobotLink, authenticated and with
  the null MAC (server and client alike), one after the other in the same run, then
  authenticated while a third process floods the server with junk: the wait for each state
  after its command [µs], the period error (client view), ticks held and extrapolated.

The machine is shared: quote medians; the tails reflect the load.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import json
import multiprocessing
import socket
import sys
import time
from contextlib import contextmanager, suppress
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from roboctl.models import load_robot, robot_description
from roboctl.runtime import _udp_packets as pk
from roboctl.runtime.robot_server import RobotServer
from roboctl.runtime.udp_link import UdpRobotLink

sys.path.insert(0, str(Path(__file__).parent))
from _timing import per_call_us

N = 7
KEY = pk.new_key()


def _null_mac(self: pk.Sealer, data: bytes | bytearray | memoryview) -> bytes:
    return bytes(pk.MAC_SIZE)


@contextmanager
def null_mac():
    """Every Sealer in this process with a constant MAC (authentication off, rest equal)."""
    original = pk.Sealer.mac
    pk.Sealer.mac = _null_mac  # type: ignore[method-assign]
    try:
        yield
    finally:
        pk.Sealer.mac = original  # type: ignore[method-assign]


def packet_rows() -> dict[str, tuple[float, float]]:
    sealer = pk.Sealer(KEY)
    command = sealer.seal(pk.Kind.COMMAND, N, 1, 1, 0.0, pk.COMMAND_EXTRA.pack(0) + bytes(8 * N))
    state_body = pk.STATE_EXTRA.pack(0.0, 0) + bytes(8 * (3 * N + 6))
    state = sealer.seal(pk.Kind.STATE, N, 1, 1, 0.0, state_body)
    sizes = pk.server_sizes(N)
    rows: dict[str, tuple[float, float]] = {}
    for name, packet in (("COMMAND", command), ("STATE", state)):
        data = packet[: -pk.MAC_SIZE]
        rows[f"{name} ({len(packet)} B): BLAKE2b-128 keyed"] = per_call_us(
            lambda d=data: sealer.mac(d)
        )
        rows[f"{name} ({len(packet)} B): HMAC-SHA256/128"] = per_call_us(
            lambda d=data: hmac.digest(KEY, d, hashlib.sha256)[:16]
        )
    rows["Sealer.open(STATE), authentic"] = per_call_us(lambda: sealer.open(state, sizes))
    with null_mac():
        null_state = pk.Sealer(KEY).seal(pk.Kind.STATE, N, 1, 1, 0.0, state_body)
        rows["Sealer.open(STATE), null MAC"] = per_call_us(lambda: sealer.open(null_state, sizes))
    # A clock that moves only when told: the flooder's bucket refills only when it moves.
    clock = [0.0]
    server = RobotServer(
        robot_description("panda"), key=KEY, friction=False, clock=lambda: clock[0]
    )
    try:
        junk = sealer.seal(pk.Kind.COMMAND, N, 1, 1, 0.0, b"\0" * (4 + 8 * N))
        forged = junk[: -pk.MAC_SIZE] + bytes(pk.MAC_SIZE)

        def checked() -> None:
            clock[0] += 1.0  # a full bucket each time: the MAC check runs
            server.handle(forged, ("127.0.0.1", 9))

        rows["server.handle: forged COMMAND (MAC checked)"] = per_call_us(checked)
        for _ in range(100):
            server.handle(forged, ("127.0.0.1", 10))
        rows["server.handle: flood packet (rate-limited, unread)"] = per_call_us(
            lambda: server.handle(forged, ("127.0.0.1", 10))
        )
    finally:
        server.close()
    return rows


def loopback_round_trip_us(ticks: int) -> dict[str, tuple[float, float]]:
    """Seal→send→recv→open→seal→send→recv→open at 1 kHz, with and without the MAC."""
    client, server = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for sock in (client, server):
        sock.bind((pk.LOOPBACK, 0))
    client.connect(server.getsockname())
    buffer = bytearray(pk.MAX_PACKET)
    tau = np.zeros(N)
    state_body = pk.STATE_EXTRA.pack(0.0, 0) + bytes(8 * (3 * N + 6))
    client_sizes, server_sizes = pk.client_sizes(N), pk.server_sizes(N)
    samples: dict[str, list[float]] = {"authenticated": [], "null MAC": []}
    clock = time.perf_counter
    deadline = clock()
    for tick in range(2 * ticks):
        mode = "authenticated" if tick % 2 == 0 else "null MAC"
        with null_mac() if mode == "null MAC" else _nothing():
            sealer = pk.Sealer(KEY)
            deadline += 1e-3
            while clock() < deadline:
                pass
            start = clock()
            body = pk.COMMAND_EXTRA.pack(tick) + tau.astype("<f8").tobytes()
            client.send(sealer.seal(pk.Kind.COMMAND, N, 1, tick + 1, start, body))
            nbytes, sender = server.recvfrom_into(buffer)
            head = sealer.open(memoryview(buffer)[:nbytes], client_sizes)
            assert isinstance(head, pk.Header)
            server.sendto(sealer.seal(pk.Kind.STATE, N, 1, tick, clock(), state_body), sender)
            nbytes = client.recv_into(buffer)
            assert isinstance(sealer.open(memoryview(buffer)[:nbytes], server_sizes), pk.Header)
            samples[mode].append((clock() - start) * 1e6)
    client.close()
    server.close()
    return {
        f"loopback round trip: {mode}": (float(np.median(v)), float(np.percentile(v, 99)))
        for mode, v in samples.items()
    }


@contextmanager
def _nothing():
    yield


def _serve(null: bool, key: bytes, ports: multiprocessing.Queue) -> None:
    """A robot server process for the benchmark (null: its MAC replaced, as in the client)."""
    import os

    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    with null_mac() if null else _nothing():
        server = RobotServer(robot_description("panda"), key=key, friction=False)
        ports.put(server.address[1])
        try:
            server.serve()
        finally:
            server.close()


def _flood(port: int, started: multiprocessing.Queue) -> None:
    """Junk at ``port`` as fast as one process can send it (until killed)."""
    junk = pk.MAGIC_BYTES + bytes(96)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        started.put(True)
        while True:
            with suppress(OSError):  # a full buffer: keep sending
                sock.sendto(junk, (pk.LOOPBACK, port))


MODES = ("authenticated", "null MAC", "authenticated, flooded")


def link_rows(ticks: int) -> dict[str, dict[str, float]]:
    """The full link at 1 kHz: per-tick wait for the state after the command, and the period
    error between states [µs], authenticated, with the null MAC, and authenticated while
    another process floods the server with junk."""
    model = load_robot("panda")
    gravity = model.gravity(model.home)
    context = multiprocessing.get_context("spawn")
    results: dict[str, dict[str, float]] = {}
    for mode in MODES:
        null = mode == "null MAC"
        ports = context.Queue()
        process = context.Process(target=_serve, args=(null, KEY, ports), daemon=True)
        process.start()
        flooder = None
        try:
            port = ports.get(timeout=60)
            if mode.endswith("flooded"):
                started = context.Queue()
                flooder = context.Process(target=_flood, args=(port, started), daemon=True)
                flooder.start()
                started.get(timeout=60)  # the flood is on before the session starts
            with null_mac() if null else _nothing():
                link = UdpRobotLink((pk.LOOPBACK, port), key=KEY, max_missed_states=10**6)
                link.reset(model.home)
                waits, arrivals = np.empty(ticks), np.empty(ticks)
                for i in range(ticks):
                    start = time.perf_counter()
                    link.step(gravity)
                    arrivals[i] = link.last_receive_time
                    waits[i] = (arrivals[i] - start) * 1e6
                stats = link.statistics
                server_stats = link.close(shutdown_server=True)
        finally:
            if flooder is not None:
                flooder.kill()
                flooder.join()
            process.join(timeout=5)
            if process.is_alive():
                process.kill()
        error = np.abs(np.diff(arrivals) - 1e-3) * 1e6
        results[mode] = {
            "state_wait_p50_us": float(np.median(waits)),
            "state_wait_p99_us": float(np.percentile(waits, 99)),
            "period_error_p50_us": float(np.median(error)),
            "period_error_p99_us": float(np.percentile(error, 99)),
            "ticks_extrapolated": stats.ticks_extrapolated,
            "ticks_held": -1 if server_stats is None else server_stats.commands_missed,
            "junk_rejected": -1 if server_stats is None else server_stats.rejected.total,
        }
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000, help="1 kHz ticks per measurement")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    rows = {**packet_rows(), **loopback_round_trip_us(args.ticks)}
    link = link_rows(args.ticks)
    if args.json:
        print(json.dumps({"per_call_us": rows, "link_1khz": link}))
        return
    console = Console()
    table = Table(title="Robot link: authentication per packet and per round trip")
    table.add_column("")
    table.add_column("median [µs]", justify="right")
    table.add_column("p99 [µs]", justify="right")
    for name, (median, p99) in rows.items():
        table.add_row(name, f"{median:.2f}", f"{p99:.2f}")
    console.print(table)
    loop = Table(title=f"Full link at 1 kHz, {args.ticks} ticks each (client view)")
    loop.add_column("")
    for mode in link:
        loop.add_column(mode, justify="right")
    for key in next(iter(link.values())):
        loop.add_row(key, *(f"{link[mode][key]:.1f}" for mode in link))
    console.print(loop)


if __name__ == "__main__":
    main()
