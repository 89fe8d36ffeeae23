"""``johnnie-bench run``: the whole robot on one transport — plant, every board, the host and the logger as
separate processes — for a scenario, in lockstep or real time; then the summary and a pass/fail exit code.

Start order: the logger (it binds the telemetry socket), the plant (it creates the boards' wiring and the clock
socket), then the boards and the host; in realtime the plant hands them one t = 0 once all have registered.
Stop order: the plant first — in lockstep its STOP ends every follower —, the logger last, so that the log is
always finished.
"""

from __future__ import annotations

import json
import select
import shutil
import signal
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from bench.analysis.run_summary import RunSummary, summarize
from bench.log.log_reader import BenchLogReader
from bench.machine_cpu import CpuTimes, steal_share_since
from bench.plant.plant_faults import plant_faults_to_json
from bench.runner.faults import FaultPlan
from bench.runner.processes import Child, ProcessGroup
from bench.runner.scenario import Scenario, ScenarioError
from canbus.bus_faults import bus_faults_to_json
from canbus.matrix import CommunicationMatrix
from dbc import dbc_files
from firmware_emulator.board_faults import board_faults_to_json
from host_controller.host_faults import host_faults_to_json

MODEL_PATH = Path(__file__).resolve().parents[1] / "plant" / "johnnie.xml"
DEFAULT_BOARDS_PER_PROCESS = 8
"""All eight boards in one process by default: each board is still its own firmware with its own CAN identity and
0.4 ms period, but one process instead of eight keeps 2 cores from spending the tick on waking processes and on
running the lockstep bus models eight times (``--boards-per-process 1`` gives every board a process of its own)."""
EARLY_FOLLOWERS = ("host", "logger")  # they read only CAN frames: their tick k+1 overlaps the plant's step


class BenchError(Exception):
    """The run could not be completed (a child died, a start timed out); the log is kept."""


@dataclass
class RunOptions:
    scenario: Scenario
    transport: str
    out: Path
    clock: str = "lockstep"
    duration_s: float | None = None  # default: the scenario's
    seed: int | None = None
    boards_per_process: int = DEFAULT_BOARDS_PER_PROCESS
    progress: bool = True
    viewer: bool = False  # a live MuJoCo window on the plant (desktop)
    live: str | None = None  # HOST:PORT: serve the log's channels to Foxglove while running (bench.log.foxglove_live)

    @property
    def duration(self) -> float:
        return self.duration_s if self.duration_s is not None else self.scenario.duration_s

    @property
    def run_seed(self) -> int:
        return self.seed if self.seed is not None else self.scenario.seed


@dataclass
class RunOutcome:
    summary: RunSummary | None
    failures: list[str] = field(default_factory=list)
    died: list[str] = field(default_factory=list)
    interrupted: bool = False
    steal_share: float | None = None  # of the machine's CPU the hypervisor took during the run (bench.machine_cpu)

    @property
    def passed(self) -> bool:
        return self.summary is not None and not self.failures and not self.died and not self.interrupted


def board_groups(boards: list[str], per_process: int) -> list[list[str]]:
    return [boards[i : i + per_process] for i in range(0, len(boards), max(1, per_process))]


def follower_name(group: list[str]) -> str:
    return group[0] if len(group) == 1 else "boards:" + "+".join(group)


class BenchRun:
    """One run; :meth:`execute` blocks until it is over."""

    def __init__(self, options: RunOptions, on_progress=None) -> None:
        self.options = options
        self.faults = FaultPlan.build(options.scenario.faults, options.run_seed)
        if self.faults.bus and options.clock != "lockstep":
            name = options.scenario.source.name
            raise ScenarioError(f"{name}: bus faults act in the lockstep bus model: they need --clock lockstep")
        self.matrix = CommunicationMatrix.load()
        self.group = ProcessGroup()
        self.workdir = Path(tempfile.mkdtemp(prefix="johnnie-bench-"))
        self.clock_socket = str(self.workdir / "clock.sock")
        self.telemetry_socket = str(self.workdir / "telemetry.sock")
        self.region_prefix = f"jb{self.workdir.name.rsplit('-', 1)[-1]}"
        self.on_progress = on_progress
        self.plant_summary: dict | None = None  # the plant's last line: ticks, wall time, lockstep stats
        self._stop_requested = False
        self.restarted: list[str] = []  # board processes a board_restart fault killed and the bench started again

    # --- the command lines --------------------------------------------------------------------------------------
    def _lockstep(self) -> bool:
        return self.options.clock == "lockstep"

    def _board_groups(self) -> list[list[str]]:
        """Boards per process; in lockstep a board with a board_restart fault has a process of its own (the fault
        kills that process, see `_restart`)."""
        dying = self._restart_times() if self._lockstep() else {}
        shared = [b for b in self.matrix.boards if b not in dying]
        return board_groups(shared, self.options.boards_per_process) + [[b] for b in dying]

    def _restart_times(self) -> dict[str, list[int]]:
        """Board -> the ends of its board_restart faults [ns], when its restarted process joins again."""
        return {
            board: sorted(f.end_ns for f in faults if f.kind == "board_restart")
            for board, faults in self.faults.boards.items()
            if any(f.kind == "board_restart" for f in faults)
        }

    def _plant_argv(self) -> list[str]:
        o, s = self.options, self.options.scenario
        argv = [
            "-m",
            "bench.plant",
            "--clock",
            o.clock,
            "--duration",
            str(o.duration),
            "--seed",
            str(o.run_seed),
            "--region-prefix",
            self.region_prefix,
            "--telemetry",
            self.telemetry_socket,
            "--progress",
        ]
        argv += ["--socket", self.clock_socket]  # realtime: only for the common start (the logger just listens)
        followers = ["host", *(follower_name(g) for g in self._board_groups())]
        for follower in ["logger", *followers] if self._lockstep() else followers:
            argv += ["--follower", follower]
        if self._lockstep():
            for follower in EARLY_FOLLOWERS:
                argv += ["--early-follower", follower]
        if s.plant.get("ideal_sensors"):
            argv.append("--ideal-sensors")
        if not s.plant.get("gear_friction", True):
            argv.append("--no-gear-friction")
        if (perturb := s.plant.get("perturb")) is not None:
            argv += ["--perturb", f"{perturb['share']},{perturb.get('seed', s.seed)}"]
        if "knee" in s.plant:
            argv += ["--knee", str(s.plant["knee"])]
        if o.viewer:
            argv.append("--viewer")
        if s.plant.get("terrain"):
            argv += ["--terrain", json.dumps(s.plant["terrain"])]
        for push in s.pushes:
            argv += ["--push", ",".join(str(v) for v in (push.start_s, push.duration_s, *push.force, push.body))]
        if self.faults.plant:
            argv += ["--faults", plant_faults_to_json(self.faults.plant)]
        return argv

    def _bus_fault_args(self) -> list[str]:
        return ["--bus-faults", bus_faults_to_json(self.faults.bus)] if self.faults.bus else []

    def _clock_args(self) -> list[str]:
        return ["--clock", self.options.clock, "--clock-socket", self.clock_socket]  # realtime: the common start

    def _logger_argv(self) -> list[str]:
        o = self.options
        argv = [
            "-m",
            "bench.log.logger_process",
            "--out",
            str(o.out),
            "--transport",
            o.transport,
            "--telemetry-socket",
            self.telemetry_socket,
        ]
        if self._lockstep():
            argv += ["--clock-socket", self.clock_socket]
        for path in [*dbc_files(), MODEL_PATH, o.scenario.source]:
            argv += ["--attach", str(path)]
        argv += ["--model", str(MODEL_PATH)]  # the log's 3D scene (bench.log.foxglove_scene)
        if o.live is not None:
            argv += ["--live", o.live]
        if o.scenario.plant.get("terrain"):
            argv += ["--terrain", json.dumps(o.scenario.plant["terrain"])]
        for key, value in self.metadata().items():
            argv += ["--meta", f"{key}={value}"]
        return argv + self._bus_fault_args()

    def _board_argv(self, group: list[str]) -> list[str]:
        argv = [
            "-m",
            "firmware_emulator.board_process",
            "--transport",
            self.options.transport,
            "--wiring-prefix",
            self.region_prefix,
            "--telemetry",
            self.telemetry_socket,
            *self._clock_args(),
        ]
        for board in group:
            argv += ["--board", board]
        faults = self.faults.for_boards(group)
        if faults:
            argv += ["--faults", board_faults_to_json(faults)]
        return argv + self._bus_fault_args()

    def _host_argv(self) -> list[str]:
        s = self.options.scenario
        argv = [
            "-m",
            "host_controller.host_process",
            "--transport",
            self.options.transport,
            "--controller",
            s.controller,
            "--telemetry",
            self.telemetry_socket,
        ]
        argv += self._clock_args()
        if not self._lockstep():
            argv += ["--duration", str(10 * self.options.duration + 60)]  # an upper bound: the bench stops it
        if s.host.get("modeled_compute_ms"):
            argv += ["--modeled-compute-ms", str(s.host["modeled_compute_ms"])]
        if s.gait:
            argv += ["--gait", json.dumps(s.gait)]
        if "stale_cycles_limit" in s.host:
            argv += ["--stale-cycles-limit", str(s.host["stale_cycles_limit"])]
        if self.faults.host:
            argv += ["--faults", host_faults_to_json(self.faults.host)]
        return argv + self._bus_fault_args()

    def metadata(self) -> dict[str, str]:
        from bench.versions import versions

        o = self.options
        return {
            "scenario": o.scenario.name,
            "controller": o.scenario.controller,
            "seed": str(o.run_seed),
            "clock": o.clock,
            "transport": o.transport,
            "duration_s": str(o.duration),
            **versions(),
        }

    # --- running -------------------------------------------------------------------------------------------------
    def execute(self) -> RunOutcome:
        started, cpu = time.monotonic(), CpuTimes.now()
        in_main_thread = threading.current_thread() is threading.main_thread()  # signals go to the main thread
        signals = (signal.SIGINT, signal.SIGTERM) if in_main_thread else ()
        previous = {sig: signal.signal(sig, self._request_stop) for sig in signals}
        outcome = RunOutcome(None)
        try:
            self._start_all()
            self._watch(outcome)
        finally:
            self.group.stop(order=("plant", "host", *(follower_name(g) for g in self._board_groups()), "logger"))
            self.group.close()
            shutil.rmtree(self.workdir, ignore_errors=True)  # sockets and the children's stderr (read by now)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        wall = time.monotonic() - started
        outcome.interrupted, outcome.steal_share = self._stop_requested, steal_share_since(cpu)
        if self.options.out.exists():
            outcome.summary = summarize(BenchLogReader(self.options.out), wall, self.matrix)
            if not outcome.died and not outcome.interrupted:
                outcome.failures = outcome.summary.failures(self.options.scenario.passing)
        return outcome

    def _request_stop(self, signum, _frame) -> None:
        self._stop_requested = True

    def _start_all(self) -> None:
        group, workdir = self.group, self.workdir
        logger = group.add("logger", self._logger_argv(), workdir)
        group.start(logger)
        self._wait_for(Path(self.telemetry_socket), logger, "the logger's telemetry socket")
        plant = group.add("plant", self._plant_argv(), workdir, stdout_pipe=True)
        group.start(plant)
        self._wait_for(Path(self.clock_socket), plant, "the plant's clock socket")  # after its wiring regions
        for board_group in self._board_groups():
            group.start(group.add(follower_name(board_group), self._board_argv(board_group), workdir))
        group.start(group.add("host", self._host_argv(), workdir))

    def _wait_for(self, path: Path, child: Child, what: str, timeout_s: float = 300.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not path.exists():
            if child.returncode is not None:
                raise BenchError(f"{child.name} died before {what} appeared ({child.why()})")
            if time.monotonic() > deadline:
                raise BenchError(f"{what} did not appear within {timeout_s:g} s")
            time.sleep(0.02)

    def _watch(self, outcome: RunOutcome) -> None:
        """Follow the plant's progress lines until it ends; stop early when any child dies or a stop is asked."""
        plant = next(c for c in self.group.children if c.name == "plant")
        assert plant.popen is not None and plant.popen.stdout is not None
        stream = plant.popen.stdout
        restarts = self._restart_times() if self._lockstep() else {}
        while not self._stop_requested:
            dead = [c for c in self.group.dead() if not self._restart(c, restarts)]
            if dead:
                outcome.died = [f"{c.name}: {c.why()}" for c in dead]
                return
            ready, _, _ = select.select([stream], [], [], 0.2)
            if ready:
                line = stream.readline()
                if not line:  # the plant ended
                    break
                self._progress(line)
        if self._stop_requested:
            return
        plant.popen.wait()
        if self._lockstep():  # the followers end on the plant's STOP; in realtime the bench stops them
            self.group.wait(30.0)
        outcome.died = [f"{c.name}: {c.why()}" for c in self.group.dead()]

    def _restart(self, child: Child, restarts: dict[str, list[int]]) -> bool:
        """A board process its board_restart fault killed (SIGKILL): start it again to join at the fault's end."""
        if child.returncode != -signal.SIGKILL or not restarts.get(child.name):
            return False
        self.group.restart(child, ["--join-at-ns", str(restarts[child.name].pop(0))])
        self.restarted.append(child.name)
        return True

    def _progress(self, line: str) -> None:
        try:
            record = json.loads(line)
        except ValueError:
            return
        if isinstance(record, dict) and "ticks" in record:
            self.plant_summary = record
        if self.on_progress is not None and "progress_t_ns" in record:
            self.on_progress(record["progress_t_ns"] / 1e9, record["wall_s"])
