"""The MCAP log: conventions of the brief, JSON schemas that validate, recovery of a killed bench's log."""

from __future__ import annotations

import json

import jsonschema
import pytest

from bench.log_reader import BenchLogReader, LogReadError
from bench.mcap_log import BenchLog, LogLevel
from bench.recover import recover
from canbus.bus_timing import Delivery
from canbus.codec import BusCodec
from canbus.matrix import CommunicationMatrix

MATRIX = CommunicationMatrix.load()


def _write_log(path, frames=50, finish=True, flush_interval_s=1.0):
    codec = BusCodec(MATRIX.buses["can1"])
    log = BenchLog(path, flush_interval_s=flush_interval_s)
    log.metadata("bench", {"scenario": "test", "seed": "3"})
    log.attach("can1.dbc", MATRIX.buses["can1"].path.read_bytes(), "text/x-dbc")
    for i in range(frames):
        frame = codec.encode("FEEDBACK_KNEE_L", {"position": 0.001 * i, "velocity": 0.1, "status_enabled": 1})
        delivery = Delivery(frame, 400_000 * i, 400_000 * i + 1000, 400_000 * i + 140_000)
        log.frame(delivery, "shank_l")
        decoded = codec.decode(frame)
        log.decoded("can1", codec.message(decoded.name), decoded.signals, delivery)
        if i % 10 == 0:
            log.flush()
    log.event(123, LogLevel.WARNING, "host", "something happened")
    if finish:
        log.finish()
    return log


def test_log_follows_the_conventions_and_validates_against_its_schemas(tmp_path):
    path = tmp_path / "run.mcap"
    _write_log(path)
    reader = BenchLogReader(path)
    assert reader.metadata["bench"] == {"scenario": "test", "seed": "3"}
    assert "can1.dbc" in reader.attachments()
    counts = reader.message_counts()
    assert counts["/can/can1/frames"] == 50 and counts["/can/can1/FEEDBACK_KNEE_L"] == 50
    schemas = {c.topic: json.loads(reader.summary.schemas[c.schema_id].data) for c in reader.summary.channels.values()}
    for message in reader.messages():
        jsonschema.validate(message.data, schemas[message.topic])
        assert isinstance(message.log_time_ns, int) and isinstance(message.publish_time_ns, int)
    frames = list(reader.messages(["/can/can1/frames"]))
    assert frames[3].log_time_ns == 3 * 400_000 + 140_000  # receive time = end of transmission
    assert frames[3].publish_time_ns == 3 * 400_000  # send time = queued
    assert frames[3].data["direction"] == "host_rx" and frames[3].data["sender"] == "shank_l"
    decoded = list(reader.messages(["/can/can1/FEEDBACK_KNEE_L"]))
    assert decoded[10].data["position"] == pytest.approx(0.010, abs=1e-4)
    (event,) = reader.messages(["/log"])
    assert event.data["level"] == int(LogLevel.WARNING) and event.data["message"] == "something happened"


def test_a_killed_bench_leaves_a_log_that_recover_salvages(tmp_path):
    broken = tmp_path / "broken.mcap"
    log = _write_log(broken, frames=100, finish=False)
    log._file.flush()  # what SIGKILL leaves: everything flushed so far, no summary
    size = broken.stat().st_size
    with open(broken, "r+b") as f:
        f.truncate(size - 7)  # and cut in the middle of the last record
    with pytest.raises(LogReadError, match="recover"):
        BenchLogReader(broken)
    fixed = tmp_path / "fixed.mcap"
    result = recover(broken, fixed)
    assert not result.complete and result.attachments == 1
    reader = BenchLogReader(fixed)
    frames = list(reader.messages(["/can/can1/frames"]))
    assert 80 <= len(frames) < 100  # everything up to the last flush (every 10 frames)
    assert [f.data["data"][0] for f in frames] == [
        round(i * 0.001 / (3.14159265e-5)) & 0xFF for i in range(len(frames))
    ]
    assert reader.metadata["bench"]["scenario"] == "test"


def test_recover_of_a_finished_log_loses_nothing(tmp_path):
    path, fixed = tmp_path / "ok.mcap", tmp_path / "copy.mcap"
    _write_log(path)
    result = recover(path, fixed)
    assert result.complete and result.messages == 101
    assert BenchLogReader(fixed).message_counts() == BenchLogReader(path).message_counts()


@pytest.mark.parametrize("content", [b"", b"not an mcap at all", b"\x89MCAP0\r\n\x01garbage"])
def test_foreign_or_damaged_files_give_a_clear_error(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    with pytest.raises(LogReadError) as info:
        BenchLogReader(path)
    assert str(path) in str(info.value)
