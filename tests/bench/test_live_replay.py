"""Replay to Foxglove: a recorded log's records reach a WebSocket client at their log times, paced by the rate,
only those of the --start/--end window, the robot's geoms (logged once, before the window) too."""

from __future__ import annotations

import json
import socket
import struct
import threading

import mujoco
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from bench.cli import main
from bench.log.foxglove_channels import ROBOT_TOPIC, TRANSFORMS_TOPIC, schema_of
from bench.log.foxglove_live import LiveAddress
from bench.log.foxglove_scene import RobotScene
from bench.log.log_reader import BenchLogReader
from bench.log.mcap_log import BenchLog, json_bytes, message_schema
from bench.replay.live_replay import replay_live
from bench.runner.run import MODEL_PATH
from tests.bench.test_foxglove_scene import standing_truth
from tests.log_builder import MATRIX

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]  # see tests/bench/test_foxglove_live.py
SIGNAL_TOPIC = "/can/can0/IMU_RATES"
PERIOD_NS = 2_000_000
RECORDS = 300  # 0.6 s of IMU_RATES and ground-truth-driven 3D records


def _write_log(path) -> None:
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    scene = RobotScene(model)
    truth = standing_truth(model)
    message = MATRIX.message("can0", "IMU_RATES")
    log = BenchLog(path)
    channel = log.channel(SIGNAL_TOPIC, "johnnie.IMU_RATES", message_schema(message))
    for i in range(RECORDS):
        t = i * PERIOD_NS
        signals = {"rate_x": 0.001 * i, "rate_y": 0.0, "rate_z": 0.0, "saturated": 0, "counter": i % 16}
        log.write(channel, t, t, json_bytes(signals))
        for record in scene.records("/ground_truth", t, truth):
            log.encoded(record.topic, schema_of(record.topic), record.log_time_ns, record.data)
    log.finish()


def _client(port: int, out: dict) -> None:
    """Subscribe to the signal and the 3D channels; collect (topic, log time, payload) until the server stops."""
    received, topics = [], {}
    with connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
        try:
            while True:
                frame = ws.recv(timeout=20)
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message["op"] == "advertise":
                        wanted = [
                            c
                            for c in message["channels"]
                            if c["topic"] in (SIGNAL_TOPIC, ROBOT_TOPIC, TRANSFORMS_TOPIC)
                        ]
                        subscriptions = [{"id": i + 1, "channelId": c["id"]} for i, c in enumerate(wanted)]
                        topics = {i + 1: c["topic"] for i, c in enumerate(wanted)}
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                elif frame[0] == 0x01:
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    received.append((topics[sub_id], log_time, frame[13:]))
        except ConnectionClosed:
            pass
    out["received"] = received


def test_a_log_replays_to_a_foxglove_client_at_its_rate_within_its_window(tmp_path):
    path = tmp_path / "log.mcap"
    _write_log(path)
    log = BenchLogReader(path)
    ready, result, out = threading.Event(), {}, {}

    def on_ready(view) -> None:
        result["port"] = view.port
        ready.set()

    def run() -> None:
        result["stats"] = replay_live(
            log, LiveAddress("127.0.0.1", 0), rate=2.0, start_s=0.2, end_s=0.5, on_ready=on_ready, wait_timeout_s=30
        )

    replay = threading.Thread(target=run)
    replay.start()
    assert ready.wait(30)
    client = threading.Thread(target=_client, args=(result["port"], out))
    client.start()
    replay.join(60)
    client.join(30)
    stats = result["stats"]
    window = range(100 * PERIOD_NS, 250 * PERIOD_NS + 1)
    signal_times = [t for topic, t, _ in out["received"] if topic == SIGNAL_TOPIC]
    assert signal_times == [i * PERIOD_NS for i in range(RECORDS) if i * PERIOD_NS in window]
    transforms = [t for topic, t, _ in out["received"] if topic == TRANSFORMS_TOPIC]
    assert transforms == list(range(200_000_000, 500_000_001, 20_000_000))
    robots = {data for topic, _, data in out["received"] if topic == ROBOT_TOPIC}  # logged at 0, before the window
    (robot,) = robots  # sent again to the new subscriber (foxglove_live.LATCHED_RESENDS), the same record
    assert len(SceneUpdate.FromString(robot).entities) == 20
    assert stats.passes == 1 and stats.span_s == 0.3
    assert 0.3 / 2.0 * 0.95 <= stats.wall_s < 3  # paced by the log's times over the rate
    with socket.socket() as s:  # the server stopped with the replay
        assert s.connect_ex(("127.0.0.1", result["port"])) != 0


def test_replay_takes_one_target(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "x.mcap"), "--live", "--into", "host"]) == 2
    assert "either --bus" in capsys.readouterr().err
