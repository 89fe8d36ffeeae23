"""The whole bench as processes: a short run passes and logs everything, runs are reproducible, and every way of
ending a run (finish, SIGTERM, a dead child, a killed bench) leaves a readable log."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import jsonschema
import pytest

from bench.cli import main
from bench.log.log_reader import BenchLogReader, LogReadError
from bench.log.recover import recover
from bench.runner import scenario
from bench.runner.run import BenchRun, RunOptions

SHORT_S = 0.4  # simulated seconds: boot (50 ms), enable (~120 ms), then standing


def _options(tmp_path, udp_spec, name="stand", duration=SHORT_S, out="run.mcap", **kwargs) -> RunOptions:
    return RunOptions(scenario.load(name), udp_spec, tmp_path / out, duration_s=duration, progress=False, **kwargs)


def _frames(path) -> dict[str, list[tuple]]:
    log = BenchLogReader(path)
    out: dict[str, list[tuple]] = {}
    for m in log.messages([t for t in log.topics if t.endswith("/frames")]):
        out.setdefault(m.topic, []).append((m.log_time_ns, m.publish_time_ns, m.data["id"], tuple(m.data["data"])))
    return out


def test_a_short_stand_run_passes_and_its_log_is_complete_and_valid(tmp_path, udp_spec):
    bench = BenchRun(_options(tmp_path, udp_spec))
    outcome = bench.execute()
    assert outcome.passed, (outcome.died, outcome.failures)
    log = BenchLogReader(tmp_path / "run.mcap")
    validators = {}  # one per channel: jsonschema.validate would check the schema again for every message
    for channel in log.summary.channels.values():
        if channel.message_encoding == "protobuf":  # the 3D scene: tests/bench/test_foxglove_scene.py
            continue
        schema = json.loads(log.summary.schemas[channel.schema_id].data)
        cls = jsonschema.validators.validator_for(schema)
        cls.check_schema(schema)
        validators[channel.topic] = cls(schema)
    validated = 0
    for message in log.messages():
        if message.topic in validators:
            validators[message.topic].validate(message.data)
            validated += 1
    assert validated > 1000
    assert {"/3d/robot", "/3d/transforms", "/3d/truth"} <= set(log.topics)
    assert {"johnnie.xml", "stand.toml", "can0.dbc", "can4.dbc"} <= set(log.attachments())
    meta = log.metadata["bench"]
    assert meta["scenario"] == "stand" and meta["clock"] == "lockstep" and meta["git_commit"]
    counts = log.message_counts()
    for bus in ("can0", "can1", "can2", "can3", "can4"):
        assert counts[f"/can/{bus}/SYNC"] == round(SHORT_S / 0.002)  # one SYNC per 2 ms host cycle, every bus
    assert counts["/ground_truth"] == round(SHORT_S / 0.002)
    assert counts["/timing/bus_load"] == round(SHORT_S / 0.010)  # one per 10 ms window, every bus in each
    assert counts["/3d/transforms"] == round(SHORT_S / 0.020) and counts["/3d/robot"] == 1
    sent = bench.plant_summary["frames_sent"]  # what every node announced to the clock, per bus index
    assert [counts[f"/can/can{i}/frames"] for i in range(5)] == sent  # the log holds every frame sent
    logged = log.metadata["frames_logged"]
    assert {bus: int(n) for bus, n in logged.items()} == {
        t.split("/")[2]: counts[t] for t in counts if t.endswith("/frames")
    }
    assert outcome.summary.host_cycles > 0 and outcome.summary.deadline_misses == 0


WALL_CLOCK_FIELDS = {"/timing/host": "compute_ns", "/timing/plant": "wall_ns"}  # measured, not simulated


def _records(path) -> dict[str, list[tuple]]:
    """Every record of the log but the raw frames, per topic, with its wall-clock measurements left out; sorted,
    since records of one virtual time from different processes (the boards' boot events) arrive in any order."""
    log = BenchLogReader(path)
    out: dict[str, list[tuple]] = {}
    for m in log.messages([t for t in log.topics if not t.endswith("/frames")]):
        if not isinstance(m.data, dict):  # a 3D channel's protobuf message: its bytes
            text = m.data.SerializeToString(deterministic=True).hex()
        else:
            data = {k: v for k, v in m.data.items() if k != WALL_CLOCK_FIELDS.get(m.topic)}
            text = json.dumps(data, sort_keys=True)
        out.setdefault(m.topic, []).append((m.log_time_ns, m.publish_time_ns, text))
    return {topic: sorted(records) for topic, records in out.items()}


def test_lockstep_runs_are_determined_by_seed_and_config_not_by_how_boards_share_processes(tmp_path, udp_spec):
    """Same seed: identical frames, ground truth, decoded signals, telemetry and events, whether the 8 boards run
    in one process or in three. Another seed: other sensor noise, so other frames."""
    first = BenchRun(_options(tmp_path, udp_spec, duration=0.3, out="a.mcap")).execute()
    second = BenchRun(_options(tmp_path, udp_spec, duration=0.3, out="b.mcap", boards_per_process=3)).execute()
    other = BenchRun(_options(tmp_path, udp_spec, duration=0.3, out="c.mcap", seed=2)).execute()
    assert first.passed and second.passed and other.passed
    a, b, c = (_frames(tmp_path / f"{name}.mcap") for name in "abc")
    assert a.keys() == b.keys() and sum(len(v) for v in a.values()) > 1000
    for topic in a:
        assert a[topic] == b[topic], topic
    records_a, records_b, records_c = (_records(tmp_path / f"{name}.mcap") for name in "abc")
    assert {"/ground_truth", "/timing/host", "/timing/plant", "/log", "/3d/transforms"} <= records_a.keys()
    assert records_a == records_b
    assert a["/can/can0/frames"] != c["/can/can0/frames"]  # the IMU's noise
    assert records_a["/can/can1/FT_FORCES_L"] != records_c["/can/can1/FT_FORCES_L"]  # the foot sensor's
    # (the hold controller holds the encoders' noise-free positions, so the physics, and the ground truth, is
    # the same for every seed)


def test_a_whole_bench_runs_under_the_realtime_clock(tmp_path, udp_spec):
    """Every process on the wall clock. On 2 shared cores the bench cannot keep up with real time (the robot
    may fall), so only what holds at any speed is checked: it runs to its end, every bus carries SYNC and
    feedback, the log's times are wall-clock receive stamps (the kernel's on SocketCAN) inside the run, sent
    before received, every node's t = 0 is the plant's (its START, once all have registered), and every child is
    gone afterwards."""
    started_ns = time.time_ns()
    run = BenchRun(_options(tmp_path, udp_spec, duration=0.5, clock="realtime"))
    outcome = run.execute()
    ended_ns = time.time_ns()
    assert not outcome.died, outcome.died
    assert not run.group.running() and not run.workdir.exists()
    if os.path.exists("/proc/stat"):  # the share of the machine's CPU its hypervisor took meanwhile
        assert outcome.steal_share is not None and 0.0 <= outcome.steal_share < 1.0
    log = BenchLogReader(tmp_path / "run.mcap")
    assert log.metadata["bench"]["clock"] == "realtime"
    counts = log.message_counts()
    for bus in ("can0", "can1", "can2", "can3", "can4"):
        assert counts[f"/can/{bus}/SYNC"] > 0 and counts[f"/can/{bus}/frames"] > counts[f"/can/{bus}/SYNC"]
    assert counts["/can/can1/FEEDBACK_KNEE_L"] > 0
    frames = list(log.messages([t for t in log.topics if t.endswith("/frames")]))
    assert all(started_ns < m.publish_time_ns <= m.log_time_ns < ended_ns for m in frames)
    assert counts["/ground_truth"] > 0
    plant_t0 = next(log.messages(["/ground_truth"])).log_time_ns  # tick 0
    host_first = next(log.messages(["/timing/host"])).log_time_ns  # its first 2 ms cycle, on its own t = 0
    assert 0 <= host_first - plant_t0 < 20_000_000, (host_first - plant_t0) / 1e6  # one t = 0, not two starts


def test_bus_faults_are_refused_outside_lockstep_before_anything_starts(tmp_path, capsys):
    path = tmp_path / "faulty.toml"
    drop = '[[fault]]\nkind = "drop"\nbus = "can1"\nstart = 0.5\nduration = 0.1\n'
    path.write_text('name = "faulty"\nduration = 1\n' + drop)
    out = tmp_path / "never.mcap"
    assert main(["run", str(path), "--clock", "realtime", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "faulty.toml: bus faults act in the lockstep bus model: they need --clock" in err[0]
    assert not out.exists()
    realtime = tmp_path / "realtime.toml"
    realtime.write_text(path.read_text().replace("duration = 1\n", 'duration = 1\nclock = "realtime"\n', 1))
    assert main(["run", str(realtime), "--quiet", "--out", str(out)]) == 2  # the scenario's own clock
    assert "need --clock lockstep" in capsys.readouterr().err and not out.exists()


def _run_in_thread(bench: BenchRun) -> tuple[threading.Thread, dict]:
    result: dict = {}

    def target() -> None:
        result["outcome"] = bench.execute()

    thread = threading.Thread(target=target)
    return thread, result


def test_a_dead_board_stops_the_run_names_it_and_keeps_the_log(tmp_path, udp_spec):
    simulating = threading.Event()
    bench = BenchRun(
        _options(tmp_path, udp_spec, duration=30.0, boards_per_process=1),  # shank_l in a process of its own
        lambda sim_s, wall_s: sim_s > 0.2 and simulating.set(),
    )
    thread, result = _run_in_thread(bench)
    thread.start()
    try:
        assert simulating.wait(120), "the bench did not get going"
        victim = next(c for c in bench.group.children if c.name == "shank_l")
        os.kill(victim.popen.pid, signal.SIGKILL)
        thread.join(60)
        assert not thread.is_alive()
    finally:
        bench.group.stop()
    outcome = result["outcome"]
    assert not outcome.passed
    assert any(line.startswith("shank_l: killed by SIGKILL") for line in outcome.died), outcome.died
    assert not bench.group.running()
    assert BenchLogReader(tmp_path / "run.mcap").message_counts()["/ground_truth"] > 0


def _wait_for_log(path, growth=150_000, timeout_s=120.0) -> None:
    """Until the logger has flushed simulation data beyond the attachments it writes first (chunks are flushed
    every second of wall time)."""
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert time.monotonic() < deadline, "the bench did not start"
        time.sleep(0.2)
    time.sleep(0.5)
    start = path.stat().st_size
    while path.stat().st_size < start + growth:
        assert time.monotonic() < deadline, "the bench did not get going"
        time.sleep(0.2)


@pytest.fixture
def short_tmp():
    """A directory of the test's own with a short path, removed after it: a bench killed with SIGKILL cannot
    remove its temporary directory, and its Unix sockets' paths must fit in 107 bytes (pytest's ``tmp_path``
    under xdist is too long for them)."""
    path = Path(tempfile.mkdtemp(prefix="jb-test-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


def _start_cli_run(out, udp_spec, tmpdir, **popen) -> subprocess.Popen:
    """``johnnie-bench run stand`` for 30 s simulated (far longer than the tests let it run), its temporary
    directory (sockets, the children's stderr) made in ``tmpdir``."""
    argv = ["run", "stand", "--transport", udp_spec, "--duration", "30", "--out", str(out), "--quiet"]
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.Popen([sys.executable, "-m", "bench", *argv], env=env, **popen)


def test_sigterm_stops_every_child_and_finishes_the_log(tmp_path, udp_spec, short_tmp):
    out = tmp_path / "term.mcap"
    bench = _start_cli_run(out, udp_spec, short_tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_log(out)
        bench.send_signal(signal.SIGTERM)
        stdout, stderr = bench.communicate(timeout=60)
    finally:
        if bench.poll() is None:
            bench.kill()
            bench.wait(10)
    assert bench.returncode == 1  # interrupted is not a pass
    assert "interrupted" in stdout and "Traceback" not in stderr
    assert BenchLogReader(out).message_counts()["/ground_truth"] > 0


def test_a_bench_killed_with_sigkill_leaves_a_log_that_recover_salvages(tmp_path, udp_spec, short_tmp):
    out = tmp_path / "killed.mcap"
    bench = _start_cli_run(out, udp_spec, short_tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_log(out)
        bench.kill()  # the children die with it (PR_SET_PDEATHSIG); the logger cannot finish the file
        bench.wait(10)
        time.sleep(1.0)
    finally:
        if bench.poll() is None:
            bench.kill()
    with pytest.raises(LogReadError, match="recover"):
        BenchLogReader(out)
    fixed = tmp_path / "fixed.mcap"
    result = recover(out, fixed)
    assert not result.complete and result.messages > 0
    log = BenchLogReader(fixed)
    assert log.message_counts()["/ground_truth"] > 0 and "johnnie.xml" in log.attachments()


# run long enough to walk, turn, step up or be pushed on the in-process harness, from these very command lines
# (tests/bench/test_shipped_walks.py, tests/in_process_scenario.py)
WALKED_IN_PROCESS = ("walk", "curve", "uneven", "push")


@pytest.mark.parametrize("name", [n for n in scenario.shipped() if n not in WALKED_IN_PROCESS])
def test_every_other_shipped_scenario_starts_the_whole_bench(tmp_path, udp_spec, name):
    """A short run of each shipped scenario as processes: everything starts, the host enables the boards and
    runs its controller, nothing dies, the log is complete. (The full acceptance walks are in benchmarks/.)"""
    outcome = BenchRun(_options(tmp_path, udp_spec, name=name, duration=0.3)).execute()
    assert not outcome.died, outcome.died
    assert outcome.summary.host_started, outcome.summary.events
    assert not outcome.summary.fell
    assert BenchLogReader(tmp_path / "run.mcap").message_counts()["/ground_truth"] == 150


RESTART = """
name = "restart"
duration = 1.0
seed = 1
[host]
controller = "hold"
[[fault]]
kind = "board_restart"
board = "hip_r"
start = 0.5
duration = 0.2
"""


def test_a_board_restart_kills_the_board_process_and_a_new_one_joins_at_the_faults_end(tmp_path, udp_spec):
    """In lockstep the fault is a real process death: hip_r's process leaves the run and is killed (SIGKILL) at
    0.5 s, the bench starts it again and it joins at 0.7 s with a fresh firmware; the host stopped safely."""
    path = tmp_path / "restart.toml"
    path.write_text(RESTART)
    options = RunOptions(scenario.load(str(path)), udp_spec, tmp_path / "run.mcap", progress=False)
    run = BenchRun(replace(options, boards_per_process=8))
    outcome = run.execute()
    assert not outcome.died, outcome.died
    assert run.restarted == ["hip_r"]  # its process died by SIGKILL and was started again
    assert not run.workdir.exists()  # the run's sockets and stderr files are cleaned up
    log = BenchLogReader(tmp_path / "run.mcap")
    events = [(m.log_time_ns, m.data["name"], m.data["message"]) for m in log.messages(["/log"])]
    faults = [(m.log_time_ns, m.data["phase"], m.data["counts"]) for m in log.messages(["/faults"])]
    assert faults == [(500_000_000, "start", {}), (700_000_000, "end", {"dead_periods": 500})]
    assert (500_000_000, "hip_r", "processor dead (board_restart): process killed") in events
    stop = next(t for t, name, text in events if name == "host" and text.startswith("SAFE STOP"))
    assert 500_000_000 < stop < 520_000_000
    boots = [t for t, name, text in events if name == "hip_r" and text.endswith("boot complete")]
    assert boots == [50_000_000, 750_000_000]  # boot takes 50 ms from power-on, again after the restart
    assert not [e for e in events if e[1] == "hip_r" and 500_000_000 < e[0] < 700_000_000]  # dead: nothing said
