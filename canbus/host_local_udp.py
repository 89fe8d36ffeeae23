"""The host-local fallback transport: python-can's ``udp_multicast`` bus that can never leave this machine.

For machines without SocketCAN. Every frame is a UDP datagram to an IPv4 multicast group sent with
``IP_MULTICAST_TTL = 0`` (python-can's ``hop_limit=0``): the kernel loops it back to the sockets of this host
and drops it before any network device, so no frame of the bench ever leaves the machine. For extra isolation
CI runs the same transport inside a private network namespace (see ``.ci/run``).

python-can's bus delivers a sender's own datagrams back to it (multicast loopback) and cannot turn that off
(``receive_own_messages`` is not implemented there). This plug-in tags every frame it sends with a per-bus-object
tag in the packed ``channel`` field and drops received frames that carry its own tag, so it behaves like
SocketCAN with ``receive_own_messages=False``; the tag's first part is the sending node's name, which the bench
uses to log the sender.
"""

from __future__ import annotations

import ipaddress
import itertools
import os
import socket
import time
from typing import Any

import can
from can.interfaces.udp_multicast import UdpMulticastBus

DEFAULT_GROUP = "239.74.163.10"
DEFAULT_PORT = 43200
RECEIVE_BUFFER_BYTES = 16 * 1024 * 1024
_TAG_SEPARATOR = "#"
_instance_counter = itertools.count()


def sender_of(channel: object) -> str:
    """The node name in a frame's ``channel`` tag set by :class:`HostLocalUdpBus` ("" if there is none)."""
    if isinstance(channel, str) and _TAG_SEPARATOR in channel:
        return channel.split(_TAG_SEPARATOR, 1)[0]
    return ""


class HostLocalUdpBus(UdpMulticastBus):
    """A multicast bus on an IPv4 group with TTL 0: host-local, never on the network.

    :param channel: IPv4 multicast group (224.0.0.0/4).
    :param port: UDP port; one port per logical CAN bus.
    :param sender: name of the node using this bus object (logged as the frame's sender).
    """

    def __init__(self, channel: str = DEFAULT_GROUP, port: int = DEFAULT_PORT, sender: str = "", **kwargs: Any) -> None:
        try:
            group = ipaddress.IPv4Address(channel)
        except ValueError as exc:
            raise can.CanInitializationError(f"{channel!r} is not an IPv4 address") from exc
        if not group.is_multicast:
            raise can.CanInitializationError(f"{channel} is not an IPv4 multicast group (224.0.0.0/4)")
        kwargs.pop("hop_limit", None)
        super().__init__(channel=channel, port=port, hop_limit=0, fd=False, **kwargs)
        self._enlarge_receive_buffer()
        self._tag = _TAG_SEPARATOR.join((sender or "node", str(os.getpid()), str(next(_instance_counter))))
        self.channel_info = f"host-local udp {channel}:{port} (TTL 0)"

    def _enlarge_receive_buffer(self) -> None:
        """Room for bursts: a datagram costs ~1 KiB of socket buffer, so the default 208 KiB drops a burst of
        ~250 frames, while a CAN controller would only see them one after the other."""
        sock = self._multicast._socket  # python-can keeps it private
        force = getattr(socket, "SO_RCVBUFFORCE", None)
        try:
            sock.setsockopt(socket.SOL_SOCKET, force, RECEIVE_BUFFER_BYTES)  # as root: above rmem_max
        except (OSError, TypeError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        msg.channel = self._tag
        super().send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            msg, filtered = super()._recv_internal(remaining)
            if msg is None or msg.channel != self._tag:
                return msg, filtered
            if deadline is not None and time.monotonic() >= deadline:
                return None, filtered
