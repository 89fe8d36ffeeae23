"""``johnnie-bench campaign FILE``: a list of fault scenarios (runs × seeds) as independent bench runs in parallel,
and a table of what became of each: survived / safe stop / fell, frames lost versus injected, log intact.

A campaign file (TOML, validated on load)::

    name = "smoke"
    scenario = "stand"          # default of every run: a shipped scenario or a path
    duration = 1.5              # default simulated seconds of every run
    seeds = [1]                 # default seeds: each run is repeated with each
    expect = "survived"         # default expected outcome: survived | safe_stop | fell

    [[run]]
    name = "bus-off-can1"
    expect = "safe_stop"
    [[run.fault]]               # the entries of a scenario's [[fault]] (bench.faults), added to the scenario's own
    kind = "bus_off"
    bus = "can1"
    start = 0.8
    duration = 0.1

Every run is the whole bench as ``johnnie-bench run`` starts it (plant, boards, host, logger as processes, in
lockstep, each run on a private UDP port range), in a worker process of its own: faults act where they act in a
real run, the log is the real logger's, and runs cannot disturb each other. The runs' scenario files (the base
scenario plus the run's faults) and logs go to the output directory.

Judged from each log: **fell** — the pelvis went below 0.6 m before the host stopped safely (or without a safe
stop); **safe stop** — the host entered SAFE_STOP (the robot may sink afterwards: the amplifiers are off, on the
robot the safety crane takes it); **survived** — neither. **Frames injected lost**: what the bus faults dropped,
by their own count (``/faults``); **counted lost**: every frame the nodes announced to the lockstep clock minus
the frames the log holds from a node (not a fault's duplicates or babble) — the two must agree. **Log intact**:
the log opens and every message in its summary reads back. Exit 0 if every run ended as expected with agreeing
counts and an intact log, 1 otherwise, 2 for a bad campaign file.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

from bench import scenario as scenarios
from bench.faults import FAULT_SCHEMA, parse
from bench.toml_config import ConfigError, load_toml
from bench.toml_config import integer as _integer
from bench.toml_config import number as _number
from canbus.host_local_udp import free_port_range

OUTCOMES = ("survived", "safe_stop", "fell")
FELL_BELOW_M = 0.6  # as bench.run_summary
BUS_PORTS = 8  # consecutive UDP ports a run's transport needs (5 buses, spare)

CAMPAIGN_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "run"],
    "properties": {
        "name": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "scenario": {"type": "string", "minLength": 1},
        "duration": _number(0.05, 600, "simulated seconds of each run"),
        "seeds": {"type": "array", "items": _integer(0, 2**32 - 1, "seed"), "minItems": 1},
        "expect": {"enum": list(OUTCOMES)},
        "boards_per_process": _integer(1, 8, "boards hosted by one process"),
        "run": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "additionalProperties": False,
                "required": ["name"],
                "properties": {
                    "name": {"type": "string", "minLength": 1, "pattern": "^[A-Za-z0-9_.-]+$"},
                    "scenario": {"type": "string", "minLength": 1},
                    "duration": _number(0.05, 600, "simulated seconds of the run"),
                    "seeds": {"type": "array", "items": _integer(0, 2**32 - 1, "seed"), "minItems": 1},
                    "expect": {"enum": list(OUTCOMES)},
                    "fault": {"type": "array", "items": FAULT_SCHEMA},
                },
            },
        },
    },
}


class CampaignError(ConfigError):
    """A campaign file that cannot be used (file, key, why)."""


@dataclass(frozen=True)
class CampaignJob:
    """One run of the campaign: a scenario file (base + faults) with a seed and a duration."""

    run: str
    fault: str  # short description for the table
    seed: int
    scenario_path: str
    duration_s: float
    expect: str
    log_path: str
    boards_per_process: int = 8


@dataclass
class CampaignRow:
    job: CampaignJob
    outcome: str  # survived | safe_stop | fell | error
    injected_lost: int = 0
    counted_lost: int = 0
    injected: dict[str, int] = field(default_factory=dict)  # every count of the faults' end events, summed
    log_intact: bool = False
    wall_s: float = 0.0
    error: str = ""

    @property
    def counts_agree(self) -> bool:
        return self.injected_lost == self.counted_lost

    @property
    def as_expected(self) -> bool:
        return self.outcome == self.job.expect and self.counts_agree and self.log_intact


@dataclass(frozen=True)
class Campaign:
    name: str
    source: Path
    jobs: tuple[CampaignJob, ...]


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


def fault_tables(faults: list[dict]) -> str:
    """``[[fault]]`` tables of ``faults`` (appended to a scenario's text: a TOML array of tables may continue)."""
    lines = []
    for fault in faults:
        lines += ["", "[[fault]]", *(f"{key} = {_toml_value(value)}" for key, value in fault.items())]
    return "\n".join(lines) + "\n"


def load(path: Path, out_dir: Path) -> Campaign:
    """The campaign in ``path``, its runs' scenario files written to ``out_dir``; raises :class:`CampaignError`."""
    try:
        raw, _ = load_toml(path, CAMPAIGN_SCHEMA)
    except ConfigError as exc:
        raise CampaignError(str(exc)) from None
    name = Path(path).name
    jobs = []
    seen = set()
    for i, run in enumerate(raw["run"]):
        if run["name"] in seen:
            raise CampaignError(f"{name}: run.{i}.name: {run['name']!r} is used twice")
        seen.add(run["name"])
        base_name = run.get("scenario", raw.get("scenario", "stand"))
        if not Path(base_name).is_absolute() and (Path(path).parent / base_name).exists():
            base_name = str(Path(path).parent / base_name)
        try:
            base = scenarios.load(base_name)
        except ConfigError as exc:
            raise CampaignError(f"{name}: run.{i}.scenario: {exc}") from None
        duration = run.get("duration", raw.get("duration", base.duration_s))
        faults = run.get("fault", [])
        try:
            specs = parse(faults, path)
        except ConfigError as exc:
            raise CampaignError(str(exc).replace("fault.", f"run.{i}.fault.", 1)) from None
        for spec in specs:
            if spec.start_s + spec.duration_s > duration:
                end = spec.start_s + spec.duration_s
                raise CampaignError(
                    f"{name}: run.{i}.fault.{spec.index}: ends at {end:g} s, after the run's {duration:g} s "
                    "(a fault must end within the run, so that its end and counts are logged)"
                )
        scenario_path = out_dir / f"{run['name']}.toml"
        scenario_path.write_text(base.text.rstrip("\n") + "\n" + (fault_tables(faults) if faults else ""))
        try:
            scenarios.load(str(scenario_path))
        except ConfigError as exc:
            raise CampaignError(f"{name}: run.{i}: the scenario with its faults is not valid: {exc}") from None
        fault_text = ", ".join(s.describe() for s in specs) or "none"
        for seed in run.get("seeds", raw.get("seeds", [base.seed])):
            jobs.append(
                CampaignJob(
                    run["name"],
                    fault_text,
                    seed,
                    str(scenario_path),
                    float(duration),
                    run.get("expect", raw.get("expect", "survived")),
                    str(out_dir / f"{run['name']}-s{seed}.mcap"),
                    raw.get("boards_per_process", 8),
                )
            )
    return Campaign(raw["name"], Path(path), tuple(jobs))


def run_job(job: CampaignJob) -> CampaignRow:
    """One campaign run (in a worker process): the bench, then the judgement from its log."""
    from bench.run import BenchError, BenchRun, RunOptions

    started = time.monotonic()
    transport = f"udp:239.74.{164 + os.getpid() % 8}.{1 + os.getpid() % 250}:{free_port_range(BUS_PORTS)}"
    options = RunOptions(
        scenarios.load(job.scenario_path),
        transport,
        Path(job.log_path),
        duration_s=job.duration_s,
        seed=job.seed,
        boards_per_process=job.boards_per_process,
        progress=False,
    )
    try:
        bench = BenchRun(options)
        outcome = bench.execute()
    except (BenchError, ConfigError) as exc:
        return CampaignRow(job, "error", wall_s=time.monotonic() - started, error=str(exc))
    row = judge(job, bench.plant_summary or {}, outcome.died)
    row.wall_s = time.monotonic() - started
    return row


def judge(job: CampaignJob, plant_summary: dict, died: list[str]) -> CampaignRow:
    """Outcome, lost frames and log integrity of a finished run, from its log and the plant's frame counts."""
    from bench.log_reader import BenchLogReader, LogReadError
    from canbus.matrix import CommunicationMatrix

    row = CampaignRow(job, "error", error="; ".join(died))
    safe_stop_ns = fell_ns = None
    logged: dict[str, int] = {}
    read = 0
    try:
        log = BenchLogReader(Path(job.log_path))
        for m in log.messages():
            read += 1
            _note(m, row, logged)
            if m.topic == "/log" and m.data.get("name") == "host" and "SAFE STOP" in m.data.get("message", ""):
                safe_stop_ns = m.log_time_ns if safe_stop_ns is None else safe_stop_ns
            elif m.topic == "/ground_truth" and fell_ns is None and m.data["base_position"][2] < FELL_BELOW_M:
                fell_ns = m.log_time_ns
    except LogReadError as exc:
        row.error = row.error or str(exc)
        return row
    stats = log.summary.statistics
    row.log_intact = stats is not None and read == stats.message_count
    row.injected_lost = row.injected.get("dropped", 0)
    announced = plant_summary.get("frames_sent", [])
    buses = sorted(CommunicationMatrix.load().buses.values(), key=lambda b: b.index)
    row.counted_lost = sum(announced[b.index] - logged.get(b.name, 0) for b in buses if b.index < len(announced))
    if died or not announced:
        row.error = row.error or "no frame counts from the plant"
        return row
    if fell_ns is not None and (safe_stop_ns is None or fell_ns < safe_stop_ns):
        row.outcome = "fell"
    elif safe_stop_ns is not None:
        row.outcome = "safe_stop"
    else:
        row.outcome = "survived"
    return row


def _note(m, row: CampaignRow, logged: dict[str, int]) -> None:
    """Count a log message: the faults' totals (end events) and the frames a node sent, per bus."""
    from bench.logger_process import INJECTED_PREFIX

    if m.topic == "/faults" and m.data["phase"] == "end":
        for key, n in m.data["counts"].items():
            row.injected[key] = row.injected.get(key, 0) + n
    elif m.topic.endswith("/frames") and not m.data["sender"].startswith(INJECTED_PREFIX):
        bus = m.topic.split("/")[2]
        logged[bus] = logged.get(bus, 0) + 1


def run_campaign(
    campaign: Campaign, jobs: int = 2, on_done: Callable[[int, int, CampaignRow], None] | None = None
) -> list[CampaignRow]:
    """Every job of ``campaign`` on ``jobs`` worker processes (one fresh process per run); rows in job order."""
    rows: dict[int, CampaignRow] = {}
    context = get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context, max_tasks_per_child=1) as pool:
        futures = {pool.submit(run_job, job): i for i, job in enumerate(campaign.jobs)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                rows[i] = future.result()
            except Exception as exc:  # a worker that died: the row says so, the campaign goes on
                rows[i] = CampaignRow(campaign.jobs[i], "error", error=f"{type(exc).__name__}: {exc}")
            if on_done is not None:
                on_done(len(rows), len(campaign.jobs), rows[i])
    return [rows[i] for i in range(len(campaign.jobs))]


@dataclass
class CampaignTotals:
    """The closing numbers of a campaign."""

    runs: int
    outcomes: dict[str, int]
    injected_lost: int
    counted_lost: int
    as_expected: int

    @classmethod
    def of(cls, rows: list[CampaignRow]) -> CampaignTotals:
        outcomes = {o: 0 for o in (*OUTCOMES, "error")}
        for row in rows:
            outcomes[row.outcome] += 1
        return cls(
            len(rows),
            outcomes,
            sum(r.injected_lost for r in rows),
            sum(r.counted_lost for r in rows),
            sum(r.as_expected for r in rows),
        )


def rows_json(rows: list[CampaignRow]) -> str:
    return json.dumps([{**asdict(r), "as_expected": r.as_expected} for r in rows], indent=2)


def print_table(campaign: Campaign, rows: list[CampaignRow]) -> None:
    """The campaign's table and its closing numbers (rich)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"campaign {campaign.name} — {campaign.source}")
    for column, justify in [
        ("run", "left"),
        ("fault", "left"),
        ("seed", "right"),
        ("outcome", "left"),
        ("expected", "left"),
        ("frames injected lost", "right"),
        ("counted lost", "right"),
        ("other injected", "left"),
        ("log intact", "left"),
    ]:
        table.add_column(column, justify=justify)
    for r in rows:
        style = "" if r.as_expected else "red"
        other = ", ".join(f"{k} {v}" for k, v in sorted(r.injected.items()) if k != "dropped")
        outcome = r.outcome.replace("_", " ") + (f" ({r.error})" if r.error else "")
        table.add_row(
            r.job.run,
            r.job.fault,
            str(r.job.seed),
            outcome,
            r.job.expect.replace("_", " "),
            str(r.injected_lost),
            str(r.counted_lost),
            other,
            "yes" if r.log_intact else "NO",
            style=style,
        )
    console = Console(width=None if sys.stdout.isatty() else 200)  # a log file gets the whole table
    console.print(table)
    t = CampaignTotals.of(rows)
    console.print(
        f"{t.runs} runs: {t.outcomes['survived']} survived, {t.outcomes['safe_stop']} safe stop, {t.outcomes['fell']} "
        f"fell, {t.outcomes['error']} errors; frames injected lost {t.injected_lost}, counted lost {t.counted_lost}; "
        f"{t.as_expected}/{t.runs} as expected"
    )
