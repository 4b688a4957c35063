"""RobotServerProcess: a robot_server started as a child process, and always stopped."""

from __future__ import annotations

import logging
import os
import selectors
import subprocess
import sys
import time
from types import TracebackType

from roboctl.errors import RoboctlError

logger = logging.getLogger(__name__)


class RobotServerProcess:
    """``python -m roboctl.runtime.robot_server`` in a child process, on 127.0.0.1.

    Use as a context manager (or call :meth:`stop` in a ``finally``): the process is
    terminated (then killed) on exit; it also exits by itself after ``silence_timeout``
    seconds without a packet.

    Args:
        robot: Built-in robot name.
        timestep: Tick period [s].
        silence_timeout: The server exits after this long without any packet [s].
        max_missed_commands: Consecutive ticks without a command before its safe state.
        lifetime: Hard bound on the server's run time [s].
        friction: Simulate the robot's joint friction.
        start_timeout: Longest wait for the server to report ``READY`` [s].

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
    ) -> None:
        command = [
            sys.executable, "-m", "roboctl.runtime.robot_server", "--robot", robot,
            "--port", "0", "--timestep", repr(timestep),
            "--silence-timeout", repr(silence_timeout),
            "--max-missed-commands", str(max_missed_commands), "--lifetime", repr(lifetime),
        ]  # fmt: skip
        if not friction:
            command.append("--no-friction")
        # One BLAS thread: the server's matrices are tiny and it must not fight the client.
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self.process = subprocess.Popen(  # our own module, no shell
            command, stdout=subprocess.PIPE, stderr=None, env=env, text=True
        )
        try:
            port = self._await_ready(start_timeout)
        except BaseException:
            self.stop()
            raise
        self.address: tuple[str, int] = ("127.0.0.1", port)
        """``(host, port)`` the server listens on."""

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
        if self.running:
            self.process.kill()
        self.process.wait(timeout=5.0)

    def stop(self, timeout: float = 2.0) -> int | None:
        """Terminate the process (SIGTERM, then SIGKILL after ``timeout`` s); its exit code."""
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

    def __enter__(self) -> RobotServerProcess:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
