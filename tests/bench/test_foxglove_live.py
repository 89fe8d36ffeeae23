"""The live view: a Foxglove WebSocket client (see SUBPROTOCOLS) connects to a running bench on
127.0.0.1, subscribes to a CAN signal channel and the 3D channels and receives their records; the server is gone
after the run; and a lockstep run's frames are the same with the live view as without."""

from __future__ import annotations

import json
import os
import socket
import struct
import threading
import time

import orjson
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from bench.log import foxglove_live
from bench.log.foxglove_channels import ROBOT_TOPIC, TRANSFORMS_TOPIC, TRUTH_TOPIC
from bench.log.foxglove_live import LiveAddress, LiveView
from bench.log.log_reader import BenchLogReader
from bench.runner import scenario
from bench.runner.run import BenchRun, RunOptions
from tests.conftest import free_port_range

# The client offers the Foxglove WebSocket protocol by both its names: foxglove-sdk 0.30.3's server accepts only
# its current one, "foxglove.sdk.v1" (it answers "foxglove.websocket.v1" alone with HTTP 400), which keeps the
# ops of foxglove.websocket.v1 (serverInfo, advertise, subscribe, binary message data).
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
SIGNAL_TOPIC = "/can/can0/IMU_RATES"
WANTED = (SIGNAL_TOPIC, TRANSFORMS_TOPIC, ROBOT_TOPIC, TRUTH_TOPIC)
MESSAGE_DATA = 0x01  # the server's binary opcode: subscription id (u32), log time (u64), payload
RUN_S = 3.0  # simulated seconds: several seconds of wall time to connect (twice, if need be) and receive in
PLAIN_S = 1.0  # simulated seconds of the run without the live view that the live run's frames are held to
RECONNECT_S = 2.0  # wall seconds a client waits for a record of every wanted channel before connecting again


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _spec() -> str:
    return f"udp:239.74.163.{10 + os.getpid() % 200}:{free_port_range()}"  # as conftest's udp_spec


def _connect(port: int, deadline: float):
    """Connect once the logger's server is up (it starts with the logger)."""
    while True:
        try:
            return connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=2)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def _receive(port: int, deadline: float) -> tuple[dict[str, dict], dict[str, list[tuple[int, bytes]]]]:
    """Subscribe to WANTED as they are advertised; (advertised channels by topic, received records per topic).

    A client that connects while the logger creates its channels (all at the first records, at the logger's
    start) can miss a channel's advertisement (seen with foxglove-sdk 0.30.3 for /3d/robot), or get the
    advertisement and then nothing on its subscription (seen for /3d/truth, a 50 Hz channel): like a viewer's
    user, the client connects again once if a wanted channel has not sent a record within ``RECONNECT_S`` of
    the first advertisement."""
    received: dict[str, list[tuple[int, bytes]]] = {t: [] for t in WANTED}
    channels = _session(port, deadline, received, RECONNECT_S)
    if not all(received.values()):
        channels = _session(port, deadline, received, None)
    return channels, received


def _session(port: int, deadline: float, received: dict, patience_s: float | None) -> dict[str, dict]:
    """One connection: subscribes and receives until ``received`` has enough, the deadline, or (``patience_s``)
    that long after the first advertisement without a record of every wanted channel; the advertised channels."""
    channels: dict[str, dict] = {}
    subscription_topic: dict[int, str] = {}
    first_advertised = None
    with _connect(port, deadline) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        while time.monotonic() < deadline and not _enough(received):
            waited = time.monotonic() - first_advertised if first_advertised is not None else 0.0
            if patience_s is not None and waited > patience_s and not all(received.values()):
                break
            try:
                frame = ws.recv(timeout=1)
            except TimeoutError:
                continue
            except ConnectionClosed:
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise":
                    first_advertised = first_advertised or time.monotonic()
                    subscriptions = []
                    for channel in message["channels"]:
                        channels[channel["topic"]] = channel
                        if channel["topic"] in WANTED:
                            sub_id = len(subscription_topic) + 1
                            subscription_topic[sub_id] = channel["topic"]
                            subscriptions.append({"id": sub_id, "channelId": channel["id"]})
                    if subscriptions:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            elif frame[0] == MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                received[subscription_topic[sub_id]].append((log_time, frame[13:]))
    return channels


def _enough(received: dict[str, list]) -> bool:
    """Two records of every wanted channel (one of the robot, which is sent once)."""
    return all(len(v) >= (1 if k == ROBOT_TOPIC else 2) for k, v in received.items())


def _frames(path) -> list[tuple]:
    log = BenchLogReader(path)
    topics = [t for t in log.topics if t.endswith("/frames")]
    return [(m.topic, m.log_time_ns, m.publish_time_ns, json.dumps(m.data)) for m in log.messages(topics)]


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """A stand run with the live view on a free loopback port and a client receiving during it."""
    out = tmp_path_factory.mktemp("live") / "live.mcap"
    port = _free_port()
    options = RunOptions(
        scenario.load("stand"), _spec(), out, duration_s=RUN_S, progress=False, live=f"127.0.0.1:{port}"
    )
    result = {}
    runner = threading.Thread(target=lambda: result.setdefault("outcome", BenchRun(options).execute()))
    runner.start()
    try:
        channels, received = _receive(port, time.monotonic() + 60)
    finally:
        runner.join(120)
    return out, port, result["outcome"], channels, received


def test_a_client_receives_a_signal_channel_and_the_3d_channels_while_the_bench_runs(live_run):
    out, _, outcome, channels, received = live_run
    assert outcome.passed
    assert channels[SIGNAL_TOPIC]["encoding"] == "json" and channels[SIGNAL_TOPIC]["schemaEncoding"] == "jsonschema"
    assert channels[TRANSFORMS_TOPIC]["encoding"] == "protobuf"
    assert channels[TRANSFORMS_TOPIC]["schemaName"] == "foxglove.FrameTransforms"
    for topic in WANTED:
        counts = {t: len(r) for t, r in received.items()}
        assert received[topic], (topic, "advertised" if topic in channels else "never advertised", counts)
    rates = orjson.loads(received[SIGNAL_TOPIC][0][1])
    assert {"rate_x", "rate_y", "rate_z"} <= rates.keys()
    log_time, data = received[TRANSFORMS_TOPIC][-1]
    pelvis = FrameTransforms.FromString(data).transforms[0]
    truth = {m.log_time_ns: m.data for m in BenchLogReader(out).messages(["/ground_truth"])}
    assert [pelvis.translation.x, pelvis.translation.y, pelvis.translation.z] == truth[log_time]["base_position"]
    robot = SceneUpdate.FromString(received[ROBOT_TOPIC][0][1])  # sent again to a client that came later
    assert len(robot.entities) == 20


def test_the_server_is_stopped_after_the_run(live_run):
    _, port, _, _, _ = live_run
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=2):
        pass


def test_a_lockstep_run_s_frames_are_the_same_with_the_live_view(live_run, tmp_path):
    """The live run's frames are those of a run without the live view, compared over the shorter run's
    ``PLAIN_S`` (same seed) less its last 10 ms, where the end of a run flushes the buses."""
    out, _, _, _, _ = live_run
    plain = tmp_path / "plain.mcap"
    assert BenchRun(RunOptions(scenario.load("stand"), _spec(), plain, duration_s=PLAIN_S, progress=False)).execute()
    before = int((PLAIN_S - 0.01) * 1e9)
    expected = [f for f in _frames(plain) if f[1] < before]
    assert len(expected) > 1000
    assert [f for f in _frames(out) if f[1] < before] == expected


@pytest.mark.parametrize(
    ("text", "address", "loopback"),
    [
        (None, ("127.0.0.1", 8765), True),
        ("127.0.0.1:9000", ("127.0.0.1", 9000), True),
        (":9001", ("127.0.0.1", 9001), True),
        ("localhost", ("localhost", 8765), True),
        ("[::1]:9002", ("::1", 9002), True),
        ("0.0.0.0:8765", ("0.0.0.0", 8765), False),
    ],
)
def test_the_live_address_is_loopback_unless_named(text, address, loopback):
    parsed = LiveAddress.parse(text)
    assert (parsed.host, parsed.port) == address and parsed.loopback is loopback


def test_a_bad_port_is_refused():
    with pytest.raises(ValueError, match="port"):
        LiveAddress.parse("127.0.0.1:http")


class _Channel:
    """A stand-in for the SDK's channel as its WebSocket server feeds it: a record reaches a client only once the
    server has taken its subscription in (``taken_in``), which happens after the server has called
    ``on_subscribe``."""

    def __init__(self, topic: str, **_: object) -> None:
        self.topic, self.taken_in, self.logged = topic, False, []

    def log(self, data: bytes, log_time: int) -> None:
        if self.taken_in:
            self.logged.append((data, log_time))

    def close(self) -> None:
        pass


def test_the_robot_reaches_a_client_that_subscribed_before_the_sdk_took_it_in_and_before_the_first_record(
    monkeypatch,
):
    """The server reports a subscription before its channel has the subscriber: the robot's one record, logged
    in between, goes out again with the next time broadcasts (every 20 ms of log time) for a second of wall
    time, then no more."""
    monkeypatch.setattr(foxglove_live.foxglove, "Channel", _Channel)
    view = LiveView(LiveAddress("127.0.0.1", 0))
    wall = [100.0]
    view._clock = lambda: wall[0]
    try:
        view.channel(1, ROBOT_TOPIC, ("foxglove.SceneUpdate", "protobuf", b""), "protobuf")
        view.channel(2, SIGNAL_TOPIC, ("IMU_RATES", "jsonschema", b"{}"), "json")
        robot = view._channels[1]
        view.subscribed(ROBOT_TOPIC, +1)  # the server's callback: the SDK has no subscriber yet
        view.subscribed(SIGNAL_TOPIC, +1)
        view.message(1, 10, b"robot")
        view.message(2, 20, b"{}")
        assert robot.logged == []
        robot.taken_in = True
        for k in range(1, 40):
            wall[0] += 0.05  # 50 ms of wall time a broadcast: the second is over after 20 of them
            view.message(2, k * foxglove_live.TIME_EVERY_NS, b"{}")
        assert robot.logged and set(robot.logged) == {(b"robot", 10)}
        assert foxglove_live.LATCHED_RESENDS <= len(robot.logged) <= foxglove_live.LATCHED_RESEND_S / 0.05 + 1
    finally:
        view.stop()
