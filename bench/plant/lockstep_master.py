"""Master side of the lockstep clock (protocol in ``canbus.lockstep_clock``): the plant hands out virtual time."""

from __future__ import annotations

import contextlib
import os
import selectors
import socket
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

from canbus.lockstep_clock import (
    LockstepError,
    MessageReader,
    MessageType,
    Tick,
    decode_ack,
    encode_tick,
    recv_message,
    send_message,
)


class FollowerDisconnected(LockstepError):
    """A follower closed its connection before the run was over."""

    def __init__(self, name: str) -> None:
        super().__init__(f"lockstep follower {name!r} disconnected")
        self.follower = name


@dataclass
class LockstepStats:
    """Where a lockstep run's wall time went, seen from the master (for the speed benchmark)."""

    ticks: int = 0
    master_ns: int = 0  # from all acks of one tick to the TICK of the next: the plant's own work
    send_ns: int = 0  # sending the TICKs
    ack_ns: dict[str, int] = field(default_factory=dict)  # per follower: from the first TICK sent to its ACK

    def per_tick_us(self) -> dict:
        n = max(1, self.ticks)
        return {
            "ticks": self.ticks,
            "master_us": round(self.master_ns / n / 1e3, 1),
            "send_us": round(self.send_ns / n / 1e3, 1),
            "ack_us": {name: round(ns / n / 1e3, 1) for name, ns in sorted(self.ack_ns.items())},
        }


class LockstepMaster:
    """Listens on ``path``; ``wait_for_followers()``, then one ``tick(k, t_ns)`` per tick, then ``stop()``."""

    def __init__(self, path: str, followers: Iterable[str], timeout_s: float = 60.0) -> None:
        self.path = path
        self.expected = set(followers)
        self.timeout_s = timeout_s
        self.peers: dict[str, bytes] = {}
        self._conns: dict[str, socket.socket] = {}
        self._readers: dict[str, MessageReader] = {}
        self._selector = selectors.DefaultSelector()
        self.stats = LockstepStats()
        self._sent_ns = 0
        self._acked_ns = 0
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._listener.bind(path)
        self._listener.listen(len(self.expected) + 4)

    def wait_for_followers(self) -> None:
        """Block until every expected follower has connected and registered."""
        deadline = time.monotonic() + self.timeout_s
        while set(self._conns) != self.expected:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                missing = sorted(self.expected - set(self._conns))
                raise LockstepError(f"lockstep followers never registered: {', '.join(missing)}")
            self._listener.settimeout(remaining)
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            conn.settimeout(remaining)
            msg = recv_message(conn)
            conn.settimeout(None)
            if msg is None or msg[0] is not MessageType.REGISTER:
                conn.close()
                continue
            name = msg[1].decode()
            if name not in self.expected or name in self._conns:
                conn.close()
                raise LockstepError(f"unexpected or duplicate lockstep follower {name!r}")
            self._conns[name] = conn
            self._readers[name] = MessageReader(conn)
            self._selector.register(conn, selectors.EVENT_READ, name)

    def tick(self, k: int, t_ns: int) -> dict[str, bytes]:
        """Send TICK(k, t_ns, last acks) to every follower and block until all have acked; returns the acks."""
        self.send_tick(k, t_ns)
        return self.collect_acks(k)

    def send_tick(self, k: int, t_ns: int) -> None:
        """The first half of :meth:`tick`: TICK(k, t_ns, last acks) to every follower."""
        self._sent_ns = now = time.perf_counter_ns()
        if self._acked_ns:
            self.stats.master_ns += now - self._acked_ns
        body = encode_tick(Tick(k, t_ns, self.peers))
        for name, conn in self._conns.items():
            try:
                send_message(conn, MessageType.TICK, body)
            except OSError:
                raise FollowerDisconnected(name) from None
        self.stats.send_ns += time.perf_counter_ns() - now

    def collect_acks(self, k: int) -> dict[str, bytes]:
        """The second half of :meth:`tick`: block until every follower has acked tick ``k``; returns the acks."""
        acks: dict[str, bytes] = {}
        while len(acks) < len(self._conns):
            events = self._selector.select(self.timeout_s)
            if not events:
                late = sorted(set(self._conns) - set(acks))
                raise LockstepError(f"no ACK for tick {k} within {self.timeout_s} s from {', '.join(late)}")
            for key, _ in events:
                name = key.data
                try:
                    msg = self._readers[name].next()
                except OSError:
                    msg = None
                if msg is None:
                    raise FollowerDisconnected(name)
                kind, body = msg
                acked, payload = decode_ack(body) if kind is MessageType.ACK else (None, b"")
                if acked != k or name in acks:
                    raise LockstepError(f"follower {name!r} sent {kind.name} {acked} during tick {k}")
                acks[name] = payload
                self.stats.ack_ns[name] = self.stats.ack_ns.get(name, 0) + time.perf_counter_ns() - self._sent_ns
        self._acked_ns = time.perf_counter_ns()
        self.stats.ticks += 1
        self.peers = acks
        return acks

    def stop(self, t_ns: int = 0) -> None:
        """Tell every follower the run is over at ``t_ns`` (followers already gone are ignored). STOP carries the
        last tick's acks, so that followers can account for what was sent in it (frames still on the wire)."""
        body = encode_tick(Tick(-1, t_ns, self.peers))
        for conn in self._conns.values():
            with contextlib.suppress(OSError):
                send_message(conn, MessageType.STOP, body)

    def close(self) -> None:
        self._selector.close()
        for conn in self._conns.values():
            conn.close()
        self._conns.clear()
        self._readers.clear()
        self._listener.close()
        if os.path.exists(self.path):
            os.unlink(self.path)

    def __enter__(self) -> LockstepMaster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
