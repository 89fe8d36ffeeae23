"""The live view: the log's channels served over the Foxglove WebSocket protocol while the bench runs.

``johnnie-bench run --live [HOST:PORT]`` has the logger start Foxglove SDK's WebSocket server
(``foxglove.start_server``, subprotocol ``foxglove.websocket.v1``) on ``127.0.0.1:8765`` unless the user names
another address: nothing listens beyond loopback by default. Every channel the logger writes to the MCAP log is
advertised with the same topic, schema and encoding, and every record written is also sent to the clients that
subscribed to its channel — so Foxglove (Open connection → Foxglove WebSocket → ``ws://127.0.0.1:8765``) shows a
running bench with the layout of ``docs/foxglove-layout.json``. Records carry their log time (virtual time in
lockstep), and the server broadcasts that time (``Capability.Time``) so Foxglove's clock is the run's.

Nothing of the run depends on it: the logger only listens to the buses, records are handed to the SDK's
server (which queues them per client on its own threads and drops the oldest for a slow client), and a record of
a channel nobody subscribed to costs a few comparisons. The server stops when the logger ends.
"""

from __future__ import annotations

import ipaddress
import time
from dataclasses import dataclass

import foxglove
from foxglove.websocket import Capability, ChannelView

from bench.log.foxglove_channels import ROBOT_TOPIC

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
TIME_EVERY_NS = 20_000_000  # how often (log time) the server broadcasts the run's time
LATCHED_RESENDS = 5  # a latched record goes again to a new subscriber with at least this many time broadcasts
LATCHED_RESEND_S = 1.0  # and with every time broadcast for this long (wall clock) after the subscription
STOP_FLUSH_S = 0.2  # at stop, a latched record just sent gets this long (wall clock) to leave before the server stops


@dataclass(frozen=True)
class LiveAddress:
    """Where the live view listens."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @classmethod
    def parse(cls, text: str | None) -> LiveAddress:
        """``HOST:PORT``, ``HOST`` or ``:PORT`` (None or empty: 127.0.0.1:8765); ValueError for anything else."""
        if not text:
            return cls()
        port_text: str | None = None
        if text.startswith("["):  # [IPv6]:PORT
            host, _, rest = text[1:].partition("]")
            port_text = rest[1:] if rest.startswith(":") else None
        elif text.count(":") == 1:
            host, port_text = text.split(":")
        else:
            host = text
        if port_text is not None and not (port_text.isdigit() and int(port_text) <= 65535):
            raise ValueError(f"--live {text!r}: the port must be 0..65535")
        return cls(host or DEFAULT_HOST, int(port_text) if port_text else DEFAULT_PORT)

    @property
    def loopback(self) -> bool:
        """The address is this machine's own (127.0.0.0/8, ::1, localhost)."""
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"


class LiveView:
    """A Foxglove WebSocket server fed with the log's records: :meth:`channel` once per channel of the log,
    :meth:`message` for each record (by the log's channel id), :meth:`stop` at the end.

    Topics in ``latched`` (the robot's geoms, which the log holds once) keep their last record, and it is sent
    again when a client subscribes to them, so a viewer that connects mid-run still sees the robot: with the next
    ``LATCHED_RESENDS`` time broadcasts (every ``TIME_EVERY_NS`` of log time) and with every one for
    ``LATCHED_RESEND_S`` of wall time. Once is not enough: the SDK's server reports a subscription before it has
    taken it in, and a record logged in between reaches nobody (seen in CI); five broadcasts were not always
    enough either (CI again), and the SDK's delay is wall time, whatever the run's speed. A scene update sent
    again only replaces the same entities."""

    def __init__(
        self, address: LiveAddress, name: str = "johnnie-bench", latched: frozenset[str] = frozenset({ROBOT_TOPIC})
    ) -> None:
        self.address = address
        self.latched = latched
        self.context = foxglove.Context()  # the bench's channels only, not the SDK's global context
        self._channels: dict[int, foxglove.Channel] = {}
        self._by_topic: dict[str, int] = {}
        self._latched_ids: set[int] = set()
        self._last: dict[int, tuple[int, bytes]] = {}  # latched channels: their last record (log time, data)
        self._resend: dict[str, tuple[int, float]] = {}  # latched topics subscribed to -> (resends left, until)
        self._clock = time.monotonic  # wall clock [s]
        self._subscribers: dict[int, int] = {}  # log channel id -> clients subscribed (kept by the listener)
        self._subscriptions = 0  # their sum
        self._next_time_ns = -1
        self.server = foxglove.start_server(
            name=name,
            host=address.host,
            port=address.port,
            capabilities=[Capability.Time],
            server_listener=_Subscriptions(self),
            context=self.context,
        )

    @property
    def watched(self) -> bool:
        """Some client is subscribed to some channel."""
        return self._subscriptions > 0

    @property
    def latched_ids(self) -> frozenset[int]:
        """The log channel ids of the latched topics."""
        return frozenset(self._latched_ids)

    @property
    def port(self) -> int:
        """The port it listens on (the one the OS chose for port 0)."""
        return self.server.port

    def channel(self, channel_id: int, topic: str, schema: tuple[str, str, bytes], message_encoding: str) -> None:
        """Advertise a channel of the log: its topic, schema (name, encoding, data) and message encoding."""
        name, encoding, data = schema
        self._by_topic[topic] = channel_id
        if topic in self.latched:
            self._latched_ids.add(channel_id)
        self._channels[channel_id] = foxglove.Channel(
            topic,
            schema=foxglove.Schema(name=name, encoding=encoding, data=data),
            message_encoding=message_encoding,
            context=self.context,
        )

    def message(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """Send a record to the clients subscribed to its channel, and every ``TIME_EVERY_NS`` of log time the
        run's time (and the latched records due again). The subscriptions are counted here (the server's
        callbacks): with nobody subscribed to anything a record costs two comparisons and no call into the SDK."""
        if channel_id in self._latched_ids:
            self._last[channel_id] = (log_time_ns, data)
        if not self._subscriptions:  # nobody is watching
            return
        if log_time_ns >= self._next_time_ns:
            self._next_time_ns = log_time_ns + TIME_EVERY_NS
            self.server.broadcast_time(log_time_ns)
            if self._resend:
                self._send_latched()
        if self._subscribers.get(channel_id):
            self._channels[channel_id].log(data, log_time=log_time_ns)

    def subscribed(self, topic: str, change: int) -> None:
        """A client subscribed to ``topic`` (change +1) or left it (−1): the server's callbacks, on its thread."""
        channel_id = self._by_topic.get(topic)
        if channel_id is None:
            return
        self._subscribers[channel_id] = max(0, self._subscribers.get(channel_id, 0) + change)
        self._subscriptions = sum(self._subscribers.values())
        if change > 0 and topic in self.latched:
            self._resend[topic] = (LATCHED_RESENDS, self._clock() + LATCHED_RESEND_S)

    def _send_latched(self) -> None:
        """The latched records due again (from this thread, before a newer record of theirs)."""
        now = self._clock()
        for topic, (left, until) in list(self._resend.items()):
            channel_id = self._by_topic[topic]
            if channel_id not in self._last:  # subscribed before the first record: it goes out when logged
                continue
            log_time_ns, data = self._last[channel_id]
            self._channels[channel_id].log(data, log_time=log_time_ns)
            if left > 1 or now < until:
                self._resend[topic] = (left - 1, until)
            else:
                self._resend.pop(topic, None)

    def stop(self) -> None:
        if self._resend:  # a client that subscribed at the very end still gets the robot
            self._send_latched()
            time.sleep(STOP_FLUSH_S)
        for channel in self._channels.values():
            channel.close()
        self.server.stop()


class _Subscriptions:
    """The server's listener (:class:`foxglove.websocket.ServerListener`): tells the view who subscribed."""

    def __init__(self, view: LiveView) -> None:
        self.view = view

    def on_subscribe(self, client: object, channel: ChannelView) -> None:
        self.view.subscribed(channel.topic, +1)

    def on_unsubscribe(self, client: object, channel: ChannelView) -> None:
        self.view.subscribed(channel.topic, -1)
