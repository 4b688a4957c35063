"""A robot server process for the UDP tests, always stopped (import the fixture)."""

from __future__ import annotations

import pytest

from roboctl.runtime.robot_server_process import RobotServerProcess


@pytest.fixture(scope="module", name="robot_server")
def robot_server_fixture():
    """One panda server (frictionless) per test module; every test opens its own session.
    The silence timeout and lifetime make it exit by itself should the stop be missed."""
    server = RobotServerProcess("panda", silence_timeout=30.0, lifetime=120.0, friction=False)
    try:
        yield server
    finally:
        server.stop()
        assert not server.running
