"""Speed of the full bench in lockstep: real-time factor and where the time goes.

Runs ``johnnie-bench run`` in-process (:class:`bench.runner.run.BenchRun`, logging on, the host-local UDP transport on
a port of its own) for the ``stand`` scenario and, if it is shipped, ``walk``; prints per scenario

* the real-time factor of the lockstep loop (simulated time / the plant's wall time from its first to its last
  tick) and of the whole command (start-up and summary included),
* the wall time per 400 us tick,
* the CPU time of every child process (user + system from ``/proc/<pid>/stat``, sampled while it runs) as
  seconds, as CPU per tick and as a share of the machine's cores over the loop's wall time.

Run: ``.venv/bin/python benchmarks/bench_speed.py [--duration S] [--boards-per-process N] [SCENARIO ...]``.
``--profile DIR`` runs every child under cProfile with a CPU-time clock (``time.process_time``: waiting for the
clock, the bus or the scheduler costs nothing) and prints each child's top functions by CPU time; the
``.prof`` files stay in DIR for ``python -m pstats``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import runpy
import shlex
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.machine_cpu import CpuTimes  # noqa: E402
from bench.runner import scenario as scenarios  # noqa: E402
from bench.runner.run import BenchRun, RunOptions  # noqa: E402
from bench.runner.scenario import SCENARIO_DIR  # noqa: E402

TICK_S = 400e-6
_CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of process ``pid`` (all its threads), None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime (fields 14, 15 of proc(5))


@dataclass
class CpuSampler:
    """Samples the CPU time of a bench's children every ``period_s`` until stopped (the last value before a
    child exits is kept: at most one period of its CPU is missed)."""

    run: BenchRun
    period_s: float = 0.05
    cpu: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            for child in list(self.run.group.children):
                if child.popen is not None and (seconds := cpu_seconds(child.popen.pid)) is not None:
                    self.cpu[child.name] = max(seconds, self.cpu.get(child.name, 0.0))

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


@dataclass
class LoopClock:
    """The plant's progress reports: simulated and wall time, and every child's CPU time, at the first and the
    last report (the lockstep loop proper, without start-up and shutdown)."""

    run: BenchRun | None = None
    first: tuple[float, float] | None = None  # (sim_s, wall_s)
    last: tuple[float, float] | None = None
    cpu_first: dict[str, float] = field(default_factory=dict)
    cpu_last: dict[str, float] = field(default_factory=dict)
    machine: list[CpuTimes | None] = field(default_factory=lambda: [None, None])  # at the first and last report

    def __call__(self, sim_s: float, wall_s: float) -> None:
        cpu, machine = self._cpu(), CpuTimes.now()
        if self.first is None:
            self.first, self.cpu_first, self.machine[0] = (sim_s, wall_s), cpu, machine
        self.last, self.cpu_last, self.machine[1] = (sim_s, wall_s), cpu, machine

    def machine_loop(self) -> CpuTimes:
        """The machine's CPU time between the first and the last report (zeros without /proc/stat)."""
        first, last = self.machine
        return last.since(first) if first is not None and last is not None else CpuTimes(0.0, 0.0, 0.0)

    def _cpu(self) -> dict[str, float]:
        children = self.run.group.children if self.run is not None else []
        found = {c.name: cpu_seconds(c.popen.pid) for c in children if c.popen is not None}
        return {name: seconds for name, seconds in found.items() if seconds is not None}

    def loop_cpu(self) -> dict[str, float]:
        """CPU seconds of each child between the first and the last report."""
        return {name: self.cpu_last[name] - self.cpu_first.get(name, 0.0) for name in self.cpu_last}

    def rtf(self) -> tuple[float, float]:
        """(simulated seconds, wall seconds) between the first and the last progress report."""
        if self.first is None or self.last is None or self.last[1] <= self.first[1]:
            return float("nan"), float("nan")
        return self.last[0] - self.first[0], self.last[1] - self.first[1]


@dataclass
class SpeedResult:
    """One run of the bench, measured."""

    name: str
    duration_s: float
    boards_per_process: int
    status: str
    sim_s: float  # simulated time between the plant's first and last progress report
    wall_s: float  # wall time between them
    total_wall_s: float  # the whole command
    whole_cpu: dict[str, float]  # per child, whole run
    loop_cpu: dict[str, float]  # per child, between the first and last progress report
    others_s: float  # CPU of every other process of the machine during the loop
    steal_s: float  # CPU time the hypervisor took from this machine during the loop (bench.machine_cpu)
    lockstep: dict | None  # the plant's LockstepStats per tick

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s

    def print(self) -> None:
        ticks, cores = self.sim_s / TICK_S, os.cpu_count() or 1
        core_s, total = self.wall_s * cores, sum(self.loop_cpu.values())
        print(f"\n== {self.name}: {self.duration_s:g} s simulated, {self.boards_per_process} boards per process")
        print(f"outcome                           {self.status}")
        print(f"real-time factor, lockstep loop   {self.rtf:6.3f}   ({self.sim_s:.2f} s sim in {self.wall_s:.2f} s)")
        whole = self.duration_s / self.total_wall_s
        print(f"real-time factor, whole command   {whole:6.3f}   ({self.total_wall_s:.1f} s wall, start-up included)")
        print(f"wall time per tick                {self.wall_s / ticks * 1e6:6.0f} us   (real time: 400 us)")
        bound = self.sim_s / (total / cores)
        print(f"CPU-bound limit                   {bound:6.3f}   (RTF if the children's CPU filled all {cores} cores)")
        print(f"CPU per process: whole run | lockstep loop: per tick, share of {cores} cores over the loop's wall")
        for child in sorted(self.whole_cpu, key=lambda c: -self.loop_cpu.get(c, 0.0)):
            _cpu_line(child, self.whole_cpu[child], self.loop_cpu.get(child, 0.0), ticks, core_s)
        _cpu_line("all children", sum(self.whole_cpu.values()), total, ticks, core_s)
        others = f"{self.others_s:7.2f} s {'':15s} {self.others_s / core_s:6.1%}"
        print(f"  {'other processes (machine)':28s} {'':7s}   | {others}")
        steal = f"{self.steal_s:7.2f} s {'':15s} {self.steal_s / core_s:6.1%}"
        print(f"  {'taken by the hypervisor':28s} {'':7s}   | {steal}   (steal: no process of this machine ran)")
        if self.lockstep:
            ls = self.lockstep
            print(
                f"per tick, seen from the plant (lockstep master): its own work {ls['master_us']:.0f} us, "
                f"sending the TICKs {ls['send_us']:.0f} us; from TICK to ACK:"
            )
            for follower, us in sorted(ls["ack_us"].items(), key=lambda item: -item[1]):
                print(f"  {follower:28s} {us:7.0f} us")


def bench_one(
    name: str, duration: float | None, boards_per_process: int, port: int, live: str | None = None
) -> SpeedResult:
    scenario = scenarios.load(name)
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as tmp:
        options = RunOptions(
            scenario,
            f"udp:239.74.171.{port % 200 + 20}:{port}",
            Path(tmp) / f"{name}.mcap",
            duration_s=duration,
            boards_per_process=boards_per_process,
            progress=False,
            live=live,
        )
        clock = LoopClock()
        run = BenchRun(options, on_progress=clock)
        clock.run = run
        started = time.monotonic()
        with CpuSampler(run) as sampler:
            outcome = run.execute()
        total_wall = time.monotonic() - started
    sim, wall = clock.rtf()
    loop, machine = clock.loop_cpu(), clock.machine_loop()
    return SpeedResult(
        name,
        options.duration,
        boards_per_process,
        "PASS" if outcome.passed else f"FAIL {outcome.failures or outcome.died}",
        sim,
        wall,
        total_wall,
        dict(sampler.cpu),
        loop,
        machine.busy - sum(loop.values()),
        machine.steal,
        (getattr(run, "plant_summary", None) or {}).get("lockstep"),
    )


def mujoco_alone_rtf(seconds: float = 2.0) -> float:
    """Real-time factor of MuJoCo's ``mj_step`` alone on the bench's model (standing, 200 us steps): the yardstick
    that makes a bench figure comparable across machines (bench RTF / this)."""
    import mujoco

    from bench.plant.plant import STEPS_PER_TICK, TICK_NS, Plant

    plant = Plant()
    plant.reset_standing()
    steps = round(seconds * 1e9 / TICK_NS) * STEPS_PER_TICK
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(plant.model, plant.data)
    return seconds / (time.perf_counter() - start)


def _cpu_line(name: str, whole_s: float, loop_s: float, ticks: float, core_s: float) -> None:
    print(f"  {name:28s} {whole_s:7.2f} s | {loop_s:7.2f} s {loop_s / ticks * 1e6:6.0f} us/tick {loop_s / core_s:6.1%}")


def profile_child(out_dir: str, argv: list[str]) -> None:
    """Run ``python -m MODULE ARGS`` (``argv`` = ``["-m", MODULE, *ARGS]``) under cProfile with a CPU clock."""
    module = argv[1]
    sys.argv = [module, *argv[2:]]
    profile = cProfile.Profile(time.process_time)
    try:
        profile.runcall(runpy.run_module, module, run_name="__main__", alter_sys=True)
    finally:
        profile.dump_stats(str(Path(out_dir) / f"{module}-{os.getpid()}.prof"))


def print_profiles(out_dir: Path, top: int = 25) -> None:
    for path in sorted(out_dir.glob("*.prof")):
        print(f"\n-- {path.name}: top {top} by CPU time incl. callees")
        pstats.Stats(str(path)).sort_stats("cumulative").print_stats(top)


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--profile-child":
        profile_child(sys.argv[2], sys.argv[3:])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="default: stand, and walk if shipped")
    ap.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--boards-per-process", type=int, default=None, help="default: RunOptions' default")
    ap.add_argument("--repeat", type=int, default=1, help="runs per scenario; the best is shown (shared machines)")
    ap.add_argument("--live", metavar="HOST:PORT", help="run with the live view (Foxglove WebSocket) on HOST:PORT")
    ap.add_argument("--profile", type=Path, metavar="DIR", help="profile every child (CPU time) into DIR")
    args = ap.parse_args()
    names = args.scenarios or ["stand", *(["walk"] if (SCENARIO_DIR / "walk.toml").exists() else [])]
    per_process = args.boards_per_process or RunOptions.__dataclass_fields__["boards_per_process"].default
    if args.profile is not None:
        args.profile.mkdir(parents=True, exist_ok=True)
        wrapper = [str(Path(__file__).resolve()), "--profile-child", str(args.profile.resolve())]
        os.environ["JOHNNIE_BENCH_CHILD_WRAPPER"] = shlex.join(wrapper)
    before = mujoco_alone_rtf()
    print(f"MuJoCo mj_step alone (this machine, now)  real-time factor {before:.2f}")
    best: list[SpeedResult] = []
    for i, name in enumerate(names):
        results = []
        for r in range(args.repeat):
            port = 47300 + 10 * (os.getpid() % 50) + i * 5 + r
            results.append(bench_one(name, args.duration, per_process, port, args.live))
        if args.repeat > 1:
            print(f"\n{name}: loop RTF of {args.repeat} runs: {', '.join(f'{r.rtf:.3f}' for r in results)}; the best:")
        best.append(max(results, key=lambda r: r.rtf))
        best[-1].print()
    after = mujoco_alone_rtf()
    mujoco_rtf = (before + after) / 2
    print(f"\nMuJoCo mj_step alone: real-time factor {before:.2f} before, {after:.2f} after the runs")
    for result in best:
        print(f"{result.name:10s} bench RTF {result.rtf:6.3f} = {result.rtf / mujoco_rtf:6.1%} of MuJoCo alone")
    if args.profile is not None:
        print_profiles(args.profile)


if __name__ == "__main__":
    main()
