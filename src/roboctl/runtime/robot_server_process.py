"""RobotServerProcess: a robot_server started as a child process, and always stopped.

The process that starts a server makes the link's key and hands it over through a pipe the
child inherits (never argv or the environment, which other users can read); links this
process opens to that server's address find the key here (:func:`key_for`).
"""

from __future__ import annotations

import logging
import os
import selectors
import subprocess
import sys
import time
from types import TracebackType

from roboctl.errors import RoboctlError
from roboctl.runtime import _udp_packets as pk

logger = logging.getLogger(__name__)

#: Keys of the servers this process started and has not stopped, by address.
_KEYS: dict[tuple[str, int], bytes] = {}


def key_for(address: tuple[str, int]) -> bytes | None:
    """The key of the running server this process started at ``address``, if any."""
    return _KEYS.get(address)


class RobotServerProcess:
    """``python -m roboctl.runtime.robot_server`` in a child process, on 127.0.0.1.

    Use as a context manager (or call :meth:`stop` in a ``finally``): the process is
    terminated (then killed) on exit; it also exits by itself after ``silence_timeout``
    seconds without a packet. The link's key (:attr:`key`) is made here and written to a pipe
    the child inherits; ``UdpRobotLink(server.address)`` in this process finds it.

    Args:
        robot: Built-in robot name.
        timestep: Tick period [s].
        silence_timeout: The server exits after this long without any packet [s].
        max_missed_commands: Consecutive ticks without a command before its safe state.
        lifetime: Hard bound on the server's run time [s].
        friction: Simulate the robot's joint friction.
        start_timeout: Longest wait for the server to report ``READY`` [s].
        session_timeout: The server ends a session whose peer is silent this long [s].
        key: The link's key; a fresh one (``secrets.token_bytes``) by default, handed to the
            child through an inherited pipe.
        key_file: Start the server with ``--key-file`` instead (a 0600 file, as a separately
            started server reads it); :attr:`key` is then read from it.

    Raises:
        RoboctlError: If the server does not start within ``start_timeout``.
    """

    def __init__(
        self,
        robot: str = "panda",
        *,
        timestep: float = 1e-3,
        silence_timeout: float = 2.0,
        max_missed_commands: int = 20,
        lifetime: float = 600.0,
        friction: bool = True,
        start_timeout: float = 30.0,
        session_timeout: float = 1.0,
        key: bytes | None = None,
        key_file: str | os.PathLike[str] | None = None,
    ) -> None:
        if key is not None and key_file is not None:
            raise pk.LinkSetupError("pass the server's key or its key_file, not both")
        if key_file is not None:
            key = pk.read_key_file(key_file)  # refused here, before a child is started
        self.key = pk.new_key() if key is None else key
        """The link's secret key."""
        pk.Sealer(self.key)  # a short key is refused here, not by the child
        command = [
            sys.executable, "-m", "roboctl.runtime.robot_server", "--robot", robot,
            "--port", "0", "--timestep", repr(timestep),
            "--silence-timeout", repr(silence_timeout),
            "--max-missed-commands", str(max_missed_commands), "--lifetime", repr(lifetime),
            "--session-timeout", repr(session_timeout),
        ]  # fmt: skip
        if not friction:
            command.append("--no-friction")
        # One BLAS thread: the server's matrices are tiny and it must not fight the client.
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self._registered: tuple[str, int] | None = None
        if key_file is not None:
            command += ["--key-file", os.fspath(key_file)]
            self.process = self._start(command, env, ())
        else:
            # The key travels through a pipe: written whole before the child starts (it fits
            # the pipe's buffer), so the child reads it to EOF and nothing else can.
            read_end, write_end = os.pipe()
            try:
                try:
                    os.write(write_end, self.key)
                finally:
                    os.close(write_end)
                command += ["--key-fd", str(read_end)]
                self.process = self._start(command, env, (read_end,))
            finally:
                os.close(read_end)
        try:
            port = self._await_ready(start_timeout)
        except BaseException:
            self.stop()
            raise
        self.address: tuple[str, int] = (pk.LOOPBACK, port)
        """``(host, port)`` the server listens on."""
        _KEYS[self.address] = self.key
        self._registered = self.address

    @staticmethod
    def _start(
        command: list[str], env: dict[str, str], fds: tuple[int, ...]
    ) -> subprocess.Popen[str]:
        return subprocess.Popen(  # our own module, no shell
            command, stdout=subprocess.PIPE, stderr=None, env=env, text=True, pass_fds=fds
        )

    def _await_ready(self, timeout: float) -> int:
        assert self.process.stdout is not None
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            deadline = time.monotonic() + timeout
            while (remaining := deadline - time.monotonic()) > 0:
                if not selector.select(remaining):
                    break
                line = self.process.stdout.readline()
                if not line:
                    break  # the process exited
                if line.startswith("READY "):
                    return int(line.split()[1])
        raise RoboctlError(
            f"robot server did not start within {timeout:g} s (exit code "
            f"{self.process.poll()}); run python -m roboctl.runtime.robot_server to see why"
        )

    @property
    def running(self) -> bool:
        """Whether the process is still alive."""
        return self.process.poll() is None

    def kill(self) -> None:
        """Kill the process at once (SIGKILL), as a crash would (fault-injection tests)."""
        self._forget_key()
        if self.running:
            self.process.kill()
        self.process.wait(timeout=5.0)

    def stop(self, timeout: float = 2.0) -> int | None:
        """Terminate the process (SIGTERM, then SIGKILL after ``timeout`` s); its exit code."""
        self._forget_key()
        if self.running:
            self.process.terminate()
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                logger.warning("robot server ignored SIGTERM; killing it")
                self.process.kill()
                self.process.wait(timeout=timeout)
        if self.process.stdout is not None:
            self.process.stdout.close()
        return self.process.returncode

    def _forget_key(self) -> None:
        if self._registered is not None and _KEYS.get(self._registered) == self.key:
            del _KEYS[self._registered]
        self._registered = None

    def __enter__(self) -> RobotServerProcess:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
