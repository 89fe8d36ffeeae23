"""Replay: a log's frames back onto buses with their timing and filters; into a fresh host against its setpoints."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest

from bench import machine_cpu
from bench.cli import main
from bench.log.log_reader import BenchLogReader
from bench.log.mcap_log import BenchLog
from bench.machine_cpu import CpuTimes
from bench.replay import process_replay
from bench.replay.bus_replay import ReplayError, ReplayOptions, logged_deliveries, parse_ids, replay_to_buses, select
from bench.replay.process_replay import replay_into_host
from canbus.bus_timing import Delivery
from canbus.codec import BusCodec
from canbus.lockstep_clock import TICK_NS
from canbus.matrix import CommunicationMatrix
from canbus.transport import open_bus
from host_controller.host import HoldController, Host

REFERENCE = Path(__file__).resolve().parents[1] / "reference_logs" / "stand.mcap"
MATRIX = CommunicationMatrix.load()
KNEE_L = list(MATRIX.joints).index("knee_l")


def write_small_log(path: Path, cycles: int = 20, clock: str = "lockstep") -> None:
    """Per 1 ms: SYNC (host) on can0 and can1, then a knee feedback (shank_l) on can1."""
    log = BenchLog(path)
    log.metadata("bench", {"scenario": "test", "clock": clock})
    for bus in MATRIX.buses.values():
        log.attach(bus.path.name, bus.path.read_bytes(), "text/x-dbc")
    codecs = {name: BusCodec(bus) for name, bus in MATRIX.buses.items()}
    for k in range(cycles):
        t = k * 1_000_000
        for bus in ("can0", "can1"):
            frame = codecs[bus].encode("SYNC", {"cycle": k}, sender="host")
            log.frame(Delivery(frame, t, t, t + 60_000), "host")
        feedback = codecs["can1"].encode("FEEDBACK_KNEE_L", {"position": 0.01 * k}, sender="shank_l")
        log.frame(Delivery(feedback, t + 100_000, t + 100_000, t + 240_000), "shank_l")
    log.finish()


class Receivers:
    """python-can virtual buses listening on the channels a ``virtual:NAME*`` spec opens."""

    def __init__(self, spec: str, indices: dict[str, int]) -> None:
        self.buses = {name: open_bus(spec, i) for name, i in indices.items()}

    def drain(self, name: str) -> list:
        out = []
        while (msg := self.buses[name].recv(0.0)) is not None:
            out.append(msg)
        return out

    def close(self) -> None:
        for bus in self.buses.values():
            bus.shutdown()


@pytest.fixture
def virtual_spec():
    return f"virtual:replay-{uuid.uuid4().hex[:8]}-*"


def _replay(tmp_path, spec, options: ReplayOptions, cycles: int = 20):
    path = tmp_path / "small.mcap"
    write_small_log(path, cycles)
    deliveries = logged_deliveries(BenchLogReader(path))
    receivers = Receivers(spec, {"can0": 0, "can1": 1})
    senders = {name: open_bus(spec, i) for name, i in (("can0", 0), ("can1", 1))}
    try:
        stats = replay_to_buses(deliveries, senders, options)
        return stats, {name: receivers.drain(name) for name in ("can0", "can1")}
    finally:
        receivers.close()
        for bus in senders.values():
            bus.shutdown()


def test_bus_replay_sends_every_frame_in_order_and_never_early(tmp_path, virtual_spec):
    stats, got = _replay(tmp_path, virtual_spec, ReplayOptions())
    assert stats.sent == {"can0": 20, "can1": 40}
    assert [m.arbitration_id for m in got["can0"]] == [0x080] * 20
    assert [m.arbitration_id for m in got["can1"]] == [0x080, 0x183] * 20  # SYNC, FEEDBACK_KNEE_L
    assert [m.data[0] for m in got["can0"]] == list(range(20))  # SYNC cycle counter, in the logged order
    assert len(stats.errors_us) == 60 and min(stats.errors_us) >= 0  # paced by sleeping: late, never early
    assert stats.wall_s >= 0.019  # the logged span, 60 µs .. 19.24 ms


def test_bus_replay_filters_by_id_bus_and_window(tmp_path, virtual_spec):
    options = ReplayOptions(ids=parse_ids("0x180-0x1FF"), start_s=0.005, end_s=0.010)
    stats, got = _replay(tmp_path, virtual_spec, options)
    assert stats.sent == {"can1": 5} and not got["can0"]
    assert [m.arbitration_id for m in got["can1"]] == [0x183] * 5
    stats, got = _replay(tmp_path, virtual_spec, ReplayOptions(buses=("can0",)))
    assert stats.sent == {"can0": 20} and not got["can1"]


def test_bus_replay_rate_and_loop(tmp_path, virtual_spec):
    stats, got = _replay(tmp_path, virtual_spec, ReplayOptions(rate=4.0, loop=True, passes=3), cycles=40)
    assert stats.passes == 3 and stats.sent == {"can0": 120, "can1": 240}
    assert [m.data[0] for m in got["can0"]] == list(range(40)) * 3
    span = 3 * 0.040 / 4  # a pass lasts the log's span plus one median gap, a quarter of it at rate 4
    assert stats.wall_s >= span * 0.9  # paced by sleeping: never faster; how close to it is a wall-clock figure
    # (benchmarks/wall_clock_checks.py). The schedule it paces to, in log time: per 1 ms cycle the two SYNCs end at
    # +60 µs and the feedback at +240 µs, so offsets from the first frame are k ms and k ms + 180 µs; the loop
    # period is the last offset (39.18 ms) plus the median gap between send times (180 µs; 820 µs is the other)
    path = tmp_path / "small.mcap"
    chosen, offsets, period = select(logged_deliveries(BenchLogReader(path)), ReplayOptions(rate=4.0, loop=True))
    assert offsets == [o for k in range(40) for o in (k * 1_000_000,) * 2 + (k * 1_000_000 + 180_000,)]
    assert period == 39_180_000 + 180_000 and len(chosen) == 120


def test_parse_ids():
    assert parse_ids("0x180-0x1FF,0x080, 12") == ((0x180, 0x1FF), (0x80, 0x80), (12, 12))
    for bad in ("0x18G", "0x200-0x100", "", "1-2-3"):
        with pytest.raises(ReplayError, match="--ids"):
            parse_ids(bad)


def test_bus_replay_cli(tmp_path, virtual_spec, capsys, monkeypatch):
    path = tmp_path / "small.mcap"
    write_small_log(path)
    samples = iter([CpuTimes(10.0, 10.0, 0.0), CpuTimes(12.0, 17.0, 1.0)])  # before and after the timed loop
    monkeypatch.setattr(machine_cpu.CpuTimes, "now", classmethod(lambda cls, path=None: next(samples)))
    receivers = Receivers(virtual_spec, {"can1": 1})
    try:
        assert main(["replay", str(path), "--bus", virtual_spec, "--buses", "can1", "--ids", "0x080"]) == 0
        assert len(receivers.drain("can1")) == 20
    finally:
        receivers.close()
    out = capsys.readouterr().out
    assert "sent 20 frames (can1 20)" in out and "send-time error p50" in out
    assert "meanwhile the hypervisor took 10.0% of this machine's CPU (steal)" in out


def test_reference_log_replays_into_the_host_identically(capsys):
    assert REFERENCE.stat().st_size < 1_000_000
    assert main(["replay", str(REFERENCE), "--into", "host"]) == 0
    out = capsys.readouterr().out
    assert "(hold)" in out and "every setpoint matches the log" in out
    compared = int(out.split(": ")[1].split()[0])
    assert compared > 1000  # the boards were enabled and held for a while


def test_the_host_gets_every_received_frame_once_at_the_first_tick_at_or_after_its_end(monkeypatch):
    """What the lockstep host process got: each frame another node sent, at the first tick not before its receive
    time, in the order of receive time and then bus."""
    seen: list[tuple[int, list[Delivery]]] = []

    class Recording(Host):
        def tick(self, t_ns, deliveries):
            seen.append((t_ns, list(deliveries)))
            return super().tick(t_ns, deliveries)

    monkeypatch.setattr(process_replay, "Host", Recording)
    reference = BenchLogReader(REFERENCE)
    assert replay_into_host(reference).identical

    def key(d: Delivery) -> tuple:
        return d.frame.bus, d.frame.arbitration_id, d.frame.data, d.frame.sender, d.queued_ns, d.end_ns

    received = [key(d) for d in logged_deliveries(reference) if d.frame.sender != "host"]
    assert sorted(key(d) for _, ds in seen for d in ds) == sorted(received)
    assert [t for t, _ in seen] == [k * TICK_NS for k in range(len(seen))]
    for t_ns, deliveries in seen:
        assert all(t_ns - TICK_NS < d.end_ns <= t_ns for d in deliveries)
        order = [(d.end_ns, MATRIX.buses[d.frame.bus].index) for d in deliveries]
        assert order == sorted(order)


class OffsetHold(HoldController):
    """A changed controller: holds the left knee 1 mrad more bent."""

    def setpoints(self, t_ns, state):
        sp = super().setpoints(t_ns, state)
        sp.position[KNEE_L] += 1e-3
        return sp


def test_a_changed_controller_fails_with_the_differing_signals_named(capsys, monkeypatch):
    result = replay_into_host(BenchLogReader(REFERENCE), controller=OffsetHold())
    assert not result.identical
    assert set(result.counts) == {"SETPOINT_KNEE_L.position"}
    first = result.first["SETPOINT_KNEE_L.position"][0]
    assert first.replayed - first.logged == pytest.approx(1e-3, abs=1e-4)
    monkeypatch.setattr(process_replay, "make_controller", lambda name, gait: OffsetHold())
    assert main(["replay", str(REFERENCE), "--into", "host"]) == 1
    out = capsys.readouterr().out
    assert "SETPOINT_KNEE_L.position:" in out and "differ; first at" in out and "(diff +0.001" in out
    assert main(["replay", str(REFERENCE), "--into", "host", "--tolerance", "0.002"]) == 0
    assert main(["replay", str(REFERENCE), "--into", "host", "--tolerance", "0.0005"]) == 1


def test_another_controller_by_name_differs(capsys):
    assert main(["replay", str(REFERENCE), "--into", "host", "--controller", "impedance"]) == 1
    assert "differences in" in capsys.readouterr().out


def test_a_setpoint_missing_from_the_log_is_a_difference(tmp_path):
    """The reference log without one knee setpoint: the replayed host sends it, the log has no such frame."""
    reference = BenchLogReader(REFERENCE)
    path = tmp_path / "gap.mcap"
    log = BenchLog(path)
    log.metadata("bench", reference.metadata["bench"])
    for name, data in reference.attachments().items():
        log.attach(name, data, "text/plain")
    knee = MATRIX.buses["can1"].db.get_message_by_name("SETPOINT_KNEE_L").frame_id
    dropped = None
    for d in logged_deliveries(reference):
        if dropped is None and d.frame.bus == "can1" and d.frame.arbitration_id == knee and d.queued_ns > 300_000_000:
            dropped = d.queued_ns
            continue
        log.frame(d, d.frame.sender)
    log.finish()
    result = replay_into_host(BenchLogReader(path))
    assert result.counts == {"SETPOINT_KNEE_L": 1}
    (missing,) = result.first["SETPOINT_KNEE_L"]
    assert missing.t_ns == dropped and missing.logged is None and missing.replayed is not None
    assert "logged no frame" in missing.describe()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--bus", "virtual:x", "--ids", "0x8G"], "--ids"),
        (["--bus", "virtual:x", "--buses", "can9"], "no bus can9"),
        ([], "either --bus"),
        (["--bus", "virtual:x", "--into", "host"], "either --bus"),
        (["--bus", "virtual:x", "--start", "2", "--end", "1"], "--end"),
    ],
)
def test_bad_options_exit_2_with_one_line(argv, message, tmp_path, capsys):
    path = tmp_path / "small.mcap"
    write_small_log(path)
    assert main(["replay", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_bad_logs_exit_2_with_one_line(tmp_path, capsys):
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(REFERENCE.read_bytes()[:200_000])
    foreign = tmp_path / "foreign.mcap"
    foreign.write_text("not a log\n")
    realtime = tmp_path / "realtime.mcap"
    write_small_log(realtime, clock="realtime")
    for path, message in ((truncated, "recover"), (foreign, "not an MCAP"), (realtime, "lockstep")):
        for argv in (["--into", "host"], ["--bus", "virtual:x"]) if path != realtime else (["--into", "host"],):
            assert main(["replay", str(path), *argv]) == 2
            err = capsys.readouterr().err
            assert message in err and err.count("\n") == 1, err
