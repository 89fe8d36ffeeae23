"""Shared fixtures: a private UDP port per test so that parallel runs never hear each other; offscreen GL."""

from __future__ import annotations

import os
import socket

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; must precede `import mujoco`

import pytest

from canbus.host_local_udp import free_port_range

HAS_AF_CAN = False
if hasattr(socket, "AF_CAN"):
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        HAS_AF_CAN = True
    except OSError:
        pass


def needs_socketcan(test):
    """A test of real SocketCAN: marked ``socketcan`` (the VM lane runs ``pytest -m socketcan`` with vcan0..4) and
    skipped only where this kernel has no AF_CAN."""
    skip = pytest.mark.skipif(not HAS_AF_CAN, reason="this kernel has no AF_CAN; the VM lane runs this")
    return pytest.mark.socketcan(skip(test))


@pytest.fixture
def udp_spec() -> str:
    """A host-local fallback spec on a private port range (group fixed, ports unique to this test)."""
    return f"udp:239.74.163.{10 + os.getpid() % 200}:{free_port_range()}"
