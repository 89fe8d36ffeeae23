"""Where campaign and sweep runs go (bench.experiments.cluster), their progress (bench.progress) and JUnit XML
(bench.experiments.junit), and campaign grids — everything that needs no Ray; tests/bench/test_cluster_ray.py runs Ray
itself."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bench.experiments.campaign import CampaignError, CampaignJob, CampaignRow, junit_cases, load
from bench.experiments.cluster import STOP_GRACE_S, ClusterError, ClusterSpec, Task, run_tasks
from bench.experiments.junit import write_junit
from bench.experiments.sweep import Setting, Sweep, SweepResult
from bench.experiments.sweep import junit_cases as sweep_cases
from bench.experiments.walk_trial import TrialResult, TrialSettings
from bench.progress import ProgressReporter


def _bench(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "bench", *args], capture_output=True, text=True, timeout=120, check=False, **kwargs
    )


@pytest.mark.parametrize(
    ("text", "spec"),
    [
        ("local", ClusterSpec()),
        ("ray", ClusterSpec("ray")),
        ("ray:auto", ClusterSpec("ray", "auto")),
        ("ray:10.0.0.5:6379", ClusterSpec("ray", "10.0.0.5:6379")),
        ("ray:ray://head:10001", ClusterSpec("ray", "ray://head:10001")),
    ],
)
def test_cluster_specs(text, spec):
    assert ClusterSpec.parse(text) == spec
    assert spec.starts_ray == (text == "ray")


@pytest.mark.parametrize("text", ["", "ray:", "dask", "Ray"])
def test_a_bad_cluster_spec_is_refused(text):
    with pytest.raises(ClusterError, match="use local, ray"):
        ClusterSpec.parse(text)


def test_without_ray_the_cli_says_so_in_one_line_and_exits_2(tmp_path):
    code = "import sys; sys.modules['ray'] = None; from bench.cli import main; sys.exit(main(sys.argv[1:]))"
    for command in (["campaign", "bench/experiments/campaigns/smoke.toml", "--out", str(tmp_path)], ["sweep"]):
        done = subprocess.run(
            [sys.executable, "-c", code, *command, "--cluster", "ray"], capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and 'pip install "johnnie-bench[cluster]"' in done.stderr
        assert "Traceback" not in done.stderr


def test_jobs_belongs_to_the_local_pool(tmp_path):
    done = _bench("campaign", "bench/experiments/campaigns/smoke.toml", "--out", str(tmp_path), "--cluster", "bogus")
    assert done.returncode == 2 and "--cluster 'bogus'" in done.stderr
    done = _bench("campaign", "bench/experiments/campaigns/smoke.toml", "--out", str(tmp_path), "--jobs", "0")
    assert done.returncode == 2 and "--jobs 0: must be at least 1" in done.stderr


# --- progress ---------------------------------------------------------------------------------------------------------
def test_without_a_terminal_progress_is_one_plain_line_per_tenth_of_the_work():
    stream = io.StringIO()
    with ProgressReporter("campaign x", 20, "runs", stream=stream, tty=False) as progress:
        for done in range(21):
            progress.update(done, running=2, failed=done // 7)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0].startswith("campaign x: 2/20 runs (10%), running 2, failed 0, elapsed 0:00:00, ETA ")
    assert lines[-1].startswith("campaign x: 20/20 runs (100%), running 2, failed 2, ") and "ETA 0:00:00" in lines[-1]


def test_a_jump_over_several_tenths_prints_one_line_and_the_eta_follows_the_rate():
    stream = io.StringIO()
    progress = ProgressReporter(
        "run walk", 22.5, "s", stream=stream, tty=False, done_format="sim {done:.1f}/{total:.1f}"
    )
    progress.started -= 30.0  # 30 s of wall time so far
    progress.update(7.5, rtf=0.25)
    assert stream.getvalue().splitlines() == [
        "run walk: sim 7.5/22.5 s (33%), rtf 0.25, elapsed 0:00:30, ETA 0:01:00",
    ]
    progress.update(8.0)
    assert len(stream.getvalue().splitlines()) == 1  # still in the same tenth


def test_on_a_terminal_progress_is_a_bar_not_lines():
    stream = io.StringIO()
    with ProgressReporter("campaign x", 4, "runs", stream=stream, tty=True) as progress:
        for done in range(5):
            progress.update(done, running=1, failed=0)
        assert progress._bar is not None
    assert "campaign x: " not in stream.getvalue()


def test_quiet_progress_prints_nothing():
    stream = io.StringIO()
    with ProgressReporter("x", 2, stream=stream, tty=False, enabled=False) as progress:
        progress.update(2)
        progress.print("a run finished")
    assert stream.getvalue() == ""


# --- JUnit ------------------------------------------------------------------------------------------------------------
def _job(run: str, expect: str = "survived") -> CampaignJob:
    return CampaignJob(run, "drop can4 20%", 3, "x.toml", 1.0, expect, f"/tmp/{run}-s3.mcap")


def test_junit_has_one_case_per_run_and_the_failure_says_why(tmp_path):
    rows = [
        CampaignRow(_job("ok"), "survived", 5, 5, log_intact=True, wall_s=12.5),
        CampaignRow(_job("pushed"), "fell", 0, 0, log_intact=True, wall_s=20.0),
        CampaignRow(_job("lossy"), "survived", 5, 4, log_intact=True),
        CampaignRow(_job("broken"), "error", error="plant: exit code 1"),
    ]
    path = tmp_path / "junit.xml"
    write_junit(path, "campaign mini", junit_cases(rows))
    suite = ET.parse(path).getroot().find("testsuite")
    assert suite.get("tests") == "4" and suite.get("failures") == "2" and suite.get("errors") == "1"
    cases = {c.get("name"): c for c in suite.findall("testcase")}
    assert list(cases) == ["ok seed 3", "pushed seed 3", "lossy seed 3", "broken seed 3"]
    assert cases["ok seed 3"].find("failure") is None and cases["ok seed 3"].get("time") == "12.500"
    assert cases["pushed seed 3"].find("failure").get("message") == "ended fell, expected survived"
    assert cases["lossy seed 3"].find("failure").get("message") == "frames injected lost 5 but counted lost 4"
    assert cases["broken seed 3"].find("error").get("message") == "plant: exit code 1"


def test_sweep_junit_fails_a_trial_below_the_expected_speed_that_did_not_walk(tmp_path):
    setting = Setting("paper")
    sweep = Sweep("s", ("impedance",), (setting,), ((0.333, 0.35), (0.667, 0.55)), expect_kmh={"impedance": 1.2})
    slow = TrialResult(TrialSettings("impedance", 0.333, 0.35), True, 0.4, 2.0, 3.0, 50.0)
    fast = TrialResult(TrialSettings("impedance", 0.667, 0.55), True, 0.2, 3.0, 2.0, 40.0)
    path = tmp_path / "sweep.xml"
    write_junit(path, "sweep s", sweep_cases(sweep, SweepResult([(setting, slow), (setting, fast)])))
    cases = {c.get("name"): c for c in ET.parse(path).getroot().iter("testcase")}
    failure = cases["paper: impedance 1.2 km/h"].find("failure").get("message")
    assert failure.startswith("fell after 0.40 of 2.00 m; the sweep expects impedance to walk every gait up to 1.2")
    assert cases["paper: impedance 2.4 km/h"].find("failure") is None  # faster than expected: a result, no failure


# --- grids ------------------------------------------------------------------------------------------------------------
GRID = """name = "grid"
scenario = "stand"
duration = 1.0
seeds = { first = 3, last = 5 }

[[run]]
name = "drop"
[[run.fault]]
kind = "drop"
start = 0.5
duration = 0.2
grid = { bus = ["can1", "can4"], share = [0.1, 0.5] }

[[run]]
name = "restart"
seeds = [9]
[[run.fault]]
kind = "board_restart"
board = "hip_r"
start = 0.5
duration = 0.2
"""


def test_a_grid_expands_to_every_combination_times_every_seed(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(GRID)
    campaign = load(path, tmp_path)
    names = sorted({job.run for job in campaign.jobs})
    assert names == [
        "drop-buscan1-share0.1",
        "drop-buscan1-share0.5",
        "drop-buscan4-share0.1",
        "drop-buscan4-share0.5",
        "restart",
    ]
    assert len(campaign.jobs) == 4 * 3 + 1
    assert sorted(j.seed for j in campaign.jobs if j.run == "drop-buscan4-share0.5") == [3, 4, 5]
    scenario = (tmp_path / "drop-buscan4-share0.5.toml").read_text()
    assert 'bus = "can4"' in scenario and "share = 0.5" in scenario and "grid" not in scenario
    # a run's reservation: plant, host, logger, one process for 7 boards, one for the board that restarts
    assert {j.run: j.processes for j in campaign.jobs}["restart"] == 5
    assert {j.run: j.processes for j in campaign.jobs}["drop-buscan1-share0.1"] == 4


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("share = [0.1, 0.5]", "share = [0.1, 5]", "run.0.fault.0.grid.share.1: 5 is greater than the maximum of 1.0"),
        ('bus = ["can1", "can4"]', 'bus = ["can1", "can9"]', "run.0.fault.0.grid.bus.1: 'can9' is not one of"),
        ("share = [0.1, 0.5]", "share = []", "run.0.fault.0.grid.share: [] should be non-empty"),
        ("grid = { bus", "grid = { nope = [1], bus", "run.0.fault.0.grid: Additional properties are not allowed"),
        ("last = 5", "last = 2", "seeds.last: 2 is below first (3)"),
        ('kind = "drop"\nstart', 'kind = "drop"\nid = 3\nstart', "run.0.fault.0.id: does not apply to kind 'drop'"),
        ('grid = { bus = ["can1", "can4"], ', "grid = { ", "run.0.fault.0: 'bus' is a required property"),
    ],
)
def test_a_bad_grid_is_refused_naming_the_key(tmp_path, old, new, message):
    assert old in GRID
    path = tmp_path / "bad.toml"
    path.write_text(GRID.replace(old, new, 1))
    with pytest.raises(CampaignError) as err:
        load(path, tmp_path)
    assert str(err.value).startswith("bad.toml: ") and message in str(err.value), str(err.value)


# --- the local pool ---------------------------------------------------------------------------------------------------
def nap(seconds: float) -> int:
    """A task for the pool: sleep, then say which process ran it."""
    time.sleep(seconds)
    return os.getpid()


def test_the_local_pool_runs_each_task_in_a_fresh_process():
    tasks = [Task(f"t{i}", nap, 0.2) for i in range(4)]
    batch = run_tasks(tasks, ClusterSpec(), jobs=2)
    pids = [batch.results[f"t{i}"].value for i in range(4)]
    assert not batch.interrupted and len(set(pids)) == 4 and os.getpid() not in pids


def test_progress_never_counts_more_tasks_running_than_the_pool_has_workers():
    """ProcessPoolExecutor queues one task more than ``max_workers`` and reports it running: with one worker and
    two tasks, both futures say running while only one process exists. The progress line must not say 2."""
    events = []
    batch = run_tasks([Task("a", nap, 1.0), Task("b", nap, 1.0)], ClusterSpec(), jobs=1, on_event=events.append)
    assert not batch.interrupted and batch.results["a"].value != batch.results["b"].value
    assert [e.key for e in events if e.kind == "finished"] == ["a", "b"]
    assert max(e.running for e in events) == 1


@pytest.fixture
def at_a_terminal():
    """Ctrl-C raises KeyboardInterrupt in this process, as at a terminal, also where the suite runs as a background
    job: a shell without job control starts it with SIGINT ignored, Python keeps it ignored, and the batch (rightly)
    leaves an ignored Ctrl-C alone; the test's SIGINT would then go nowhere and its 600 s tasks run out."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.usefixtures("at_a_terminal")
def test_ctrl_c_keeps_what_finished_and_cancels_the_rest():
    tasks = [Task("quick", nap, 0.1), *(Task(f"slow{i}", nap, 600.0) for i in range(3))]
    events = []

    def listen(event):
        events.append(event)
        if event.kind == "finished" and event.key == "quick":  # the first one back: Ctrl-C
            threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()

    started = time.monotonic()
    batch = run_tasks(tasks, ClusterSpec(), jobs=2, on_event=listen)
    # the 600 s naps were stopped, not waited for, nor left to the grace period's end: the replacement worker of
    # "quick", which was not there for the SIGINT, does not start the nap it takes after it
    assert time.monotonic() - started < STOP_GRACE_S
    assert batch.interrupted
    assert isinstance(batch.results["quick"].value, int) and not batch.results["quick"].cancelled
    assert all(batch.results[f"slow{i}"].cancelled for i in range(3))
    assert [e.key for e in events if e.kind == "finished"] == ["quick"]


def mark_and_nap(arg: tuple[str, float]) -> int:
    """A task for the pool: write ``path`` (it has started), then sleep."""
    path, seconds = arg
    Path(path).write_text(str(os.getpid()))
    time.sleep(seconds)
    return os.getpid()


@pytest.mark.usefixtures("at_a_terminal")
def test_after_ctrl_c_the_replacement_worker_does_not_start_the_next_task(tmp_path):
    """One worker, two long tasks. Ctrl-C during the first: its worker stops it and exits, and the pool starts a
    replacement for the second task, already handed to the executor's queue (so it cannot be cancelled). That
    worker never got the SIGINT; it must not start the task (the stop file), and the batch must not wait out the
    grace period for it."""
    marks = [tmp_path / "first", tmp_path / "second"]
    tasks = [Task(mark.name, mark_and_nap, (str(mark), 600.0)) for mark in marks]

    def ctrl_c_once_the_first_runs() -> None:
        deadline = time.monotonic() + 120.0
        while not marks[0].exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=ctrl_c_once_the_first_runs, daemon=True).start()
    started = time.monotonic()
    batch = run_tasks(tasks, ClusterSpec(), jobs=1)
    elapsed = time.monotonic() - started
    assert batch.interrupted and marks[0].exists()
    assert not marks[1].exists()  # the second task never ran
    assert elapsed < STOP_GRACE_S
    assert batch.results["first"].cancelled and batch.results["second"].cancelled
