"""The in-process harness is the multi-process bench without the transport: same frames, same virtual times."""

from __future__ import annotations

from bench import scenario
from bench.in_process import InProcessBench
from bench.log_reader import BenchLogReader
from bench.plant.plant import PlantConfig
from bench.run import BenchRun, RunOptions
from canbus.matrix import CommunicationMatrix
from host_controller.host import HoldController, Host

DURATION_S = 0.3


def test_in_process_run_delivers_exactly_the_frames_of_the_multi_process_run(tmp_path, udp_spec):
    stand = scenario.load("stand")
    out = tmp_path / "multi.mcap"
    outcome = BenchRun(RunOptions(stand, udp_spec, out, duration_s=DURATION_S, progress=False)).execute()
    assert outcome.passed, outcome.died
    log = BenchLogReader(out)
    multi = sorted(
        (m.log_time_ns, m.publish_time_ns, m.topic.split("/")[2], m.data["id"], tuple(m.data["data"]))
        for m in log.messages([t for t in log.topics if t.endswith("/frames")])
    )
    bench = InProcessBench(Host(CommunicationMatrix.load(), HoldController()), PlantConfig(seed=stand.seed))
    deliveries = bench.run(DURATION_S).deliveries
    end = bench.plant.t_ns
    single = sorted(
        (d.end_ns, d.queued_ns, d.frame.bus, d.frame.arbitration_id, tuple(d.frame.data)) for d in deliveries
    )
    # the multi-process log also holds the frames still on the wire after the last tick (delivered at STOP)
    assert [f for f in multi if f[0] <= end - 400_000] == [f for f in single if f[0] <= end - 400_000]
    assert len(single) > 5000
