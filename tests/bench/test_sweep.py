"""``johnnie-bench sweep``: the sweep file is validated, the highest stable speed is the last of an unbroken run
of walked gaits, and a real (tiny) sweep runs its trials as processes and writes the table, JSON and plot, on the
local pool and on a local Ray with the same trial."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bench.experiments.sweep import SWEEP_DIR, Setting, Sweep, format_table, highest_stable, load
from bench.experiments.walk_trial import TrialResult, TrialSettings
from bench.toml_config import ConfigError

TINY = """
name = "tiny"
n_steps = 1
controllers = ["impedance"]
[[setting]]
label = "paper"
compute_ms = 4.0
[[gait]]
speed = 0.2
step_length = 0.2
"""


def test_the_shipped_sweep_loads():
    sweep = load(SWEEP_DIR / "paper.toml")
    assert set(sweep.controllers) == {"computed-torque", "impedance"}
    assert len(sweep.trials()) == len(sweep.settings) * 2 * len(sweep.gaits)
    speeds = [g.speed for g in sweep.gaits]
    assert speeds == sorted(speeds) and max(speeds) == pytest.approx(1.0)  # up to 3.6 km/h
    fastest = {t.controller: t for _, t in sweep.trials() if t.speed == max(speeds)}
    assert dict(fastest["impedance"].gait_options) == {"multibody_zmp": True, "hold_swing": True}  # fast_walk's
    assert fastest["computed-torque"].gait_options == ()  # options of the impedance controller only


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (TINY.replace('"impedance"', '"hold"'), "controllers.0"),
        (TINY.replace("compute_ms = 4.0", "compute_ms = -1.0"), "setting.0.compute_ms"),
        (TINY.replace("speed = 0.2", "speed = 9.0"), "gait.0.speed"),
        (TINY + '[[setting]]\nlabel = "paper"\n', "labels must differ"),
        (TINY.replace("step_length = 0.2", "step_length = 0.2\nimpedance = { lift = true }"), "gait.0.impedance"),
    ],
)
def test_a_bad_sweep_file_names_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load(path)


def _result(controller: str, speed: float, walked: bool) -> TrialResult:
    settings = TrialSettings(controller, speed, 0.3)
    return TrialResult(settings, fell=not walked, distance=1.0 if walked else 0.1, planned=1.0, sim_s=1, wall_s=1)


def test_highest_stable_speed_stops_at_the_first_gait_that_did_not_walk():
    setting = Setting("s")
    sweep = Sweep("x", ("impedance", "computed-torque"), (setting,), ((0.2, 0.2), (0.4, 0.3), (0.6, 0.4)))
    results = [
        (setting, _result("impedance", 0.2, True)),
        (setting, _result("impedance", 0.4, True)),
        (setting, _result("impedance", 0.6, False)),
        (setting, _result("computed-torque", 0.2, False)),
        (setting, _result("computed-torque", 0.4, True)),  # a faster one that walked does not count
        (setting, _result("computed-torque", 0.6, False)),
    ]
    best = highest_stable(sweep, results)
    assert best == {("s", "impedance"): 0.4, ("s", "computed-torque"): None}
    assert "| s | 0 | 1000 k | 85 | 1.4 | none |" in format_table(sweep, best)


@pytest.fixture(scope="module")
def tiny_local(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess, Path]:
    """The tiny sweep's file, its run on the local pool (one worker, with --junit) and that run's --out."""
    base = tmp_path_factory.mktemp("tiny")
    path = base / "tiny.toml"
    path.write_text(TINY)
    out = base / "out"
    cmd = [sys.executable, "-m", "bench", "sweep", str(path), "--jobs", "1", "--out", str(out)]
    done = subprocess.run([*cmd, "--junit", str(base / "junit.xml")], capture_output=True, text=True, timeout=900)
    return path, done, out


def test_a_tiny_sweep_runs_end_to_end(tiny_local):
    _, done, out = tiny_local
    assert done.returncode == 0, done.stderr
    assert "[1/1] paper: impedance 0.7 km/h" in done.stdout
    trials = json.loads((out / "sweep.json").read_text())
    assert len(trials) == 1 and trials[0]["sim_s"] > 2.0 and trials[0]["controller"] == "impedance"
    assert trials[0]["walked"] == (not trials[0]["fell"] and trials[0]["distance"] >= 0.8 * trials[0]["planned"])
    assert Path(out / "sweep.png").stat().st_size > 1000
    assert_junit_of_tiny(out.parent / "junit.xml", trials[0])


def _sweep_trials(out: Path) -> list[dict]:
    """The outcomes of ``sweep.json``, without the wall time (which no two runs share)."""
    return [{k: v for k, v in trial.items() if k != "wall_s"} for trial in json.loads((out / "sweep.json").read_text())]


def test_a_sweep_on_ray_gives_the_local_pools_trials_and_writes_its_junit(tiny_local, tmp_path):
    """``--cluster ray`` alone: a local Ray (in a private network, so nothing of it listens beyond this machine's
    loopback) gives the local pool's trial. Skips only where Ray is not installed (CI installs it)."""
    pytest.importorskip("ray")
    path, local, local_out = tiny_local
    assert local.returncode == 0, local.stderr
    out, junit = tmp_path / "ray", tmp_path / "j.xml"
    cmd = [sys.executable, "-m", "bench", "sweep", str(path), "--out", str(out), "--cluster", "ray"]
    sweep = subprocess.Popen(
        [*cmd, "--junit", str(junit)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        stdout, stderr = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:  # whatever happens in the test: nothing of the sweep is left (its own session)
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait(30)
    assert sweep.returncode == 0, stdout + stderr
    assert "sweep tiny: 1 trials on a local Ray (private network)" in stdout
    trials = _sweep_trials(out)
    assert len(trials) == 1 and trials == _sweep_trials(local_out)  # same seed, same fall or walk, distance
    assert_junit_of_tiny(junit, json.loads((out / "sweep.json").read_text())[0])


def assert_junit_of_tiny(junit: Path, trial: dict) -> None:
    """The tiny sweep's ``--junit``: one test case, named by setting, controller and speed (0.2 m/s = 0.72 km/h),
    passed (the tiny sweep expects no speed) and carrying the trial's verdict and distance from ``sweep.json``."""
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("name") == "sweep tiny" and suite.get("tests") == "1" and suite.get("failures") == "0"
    (case,) = suite.findall("testcase")
    assert case.get("name") == "paper: impedance 0.72 km/h" and case.get("classname") == "sweep tiny"
    assert case.find("failure") is None and case.find("error") is None
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    verdict = "walked" if trial["walked"] else ("fell" if trial["fell"] else "too short")
    assert props == {
        "verdict": verdict,
        "distance_m": f"{trial['distance']:.3f}",
        "planned_m": f"{trial['planned']:.3f}",
    }
    assert abs(float(case.get("time")) - trial["wall_s"]) < 1e-3


def test_sweep_cli_rejects_bad_input_without_a_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 3")
    done = subprocess.run(
        [sys.executable, "-m", "bench", "sweep", str(path)], capture_output=True, text=True, check=False
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr and "bad.toml" in done.stderr
