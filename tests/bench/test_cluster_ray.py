"""``--cluster ray`` for real: a local Ray (in a private network namespace, so nothing of it listens beyond this
machine's loopback) runs a small campaign with the same outcomes and the same frames as the local pool, retries
a run whose worker is killed, and after Ctrl-C writes the table of what finished; a campaign joins a Ray cluster
started beforehand (``ray:HOST:PORT``). The sweep on Ray is tested beside the local one, in test_sweep.py.

Skips only where Ray is not installed (``pip install -e ".[cluster]"``; CI installs it)."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bench.experiments.cluster import in_private_network, private_network_command
from tests.bench.test_campaign import CAMPAIGN

pytest.importorskip("ray")

# the local pool's small campaign (two runs of 0.8 s simulated; the bench runs at about a tenth of real time here)
MINI = CAMPAIGN
TABLE_KEYS = ("outcome", "injected_lost", "counted_lost", "injected", "log_intact", "frames_hash")
STARTED = re.compile(r"^started (\S+) seed (\d+) on worker pid (\d+) \(node \w+\)$")


def _interruptible() -> None:
    """In the child before exec: Ctrl-C raises, even where the suite runs as a background job, whose children
    inherit SIGINT ignored (and Python keeps a signal ignored at start-up ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Campaign:
    """``johnnie-bench campaign`` (or ``what``, e.g. ``sweep``) as a child in a session of its own (a terminal's
    Ctrl-C goes to its group); its stdout read line by line as it comes.

    Its temporary files, and its Ray workers' (who inherit the environment), go to a directory of the test's own
    (``TMPDIR``), removed by :meth:`stop`: a worker the test kills, or Ray cancels, cannot remove its scratch
    directory. Ray keeps its usual ``/tmp/ray`` (``RAY_TMPDIR``; its socket paths must fit in 107 bytes)."""

    def __init__(self, path: Path, out: Path, *options: str, what: str = "campaign") -> None:
        command = [sys.executable, "-m", "bench", what, str(path), "--out", str(out), *options]
        self.scratch = tempfile.mkdtemp(prefix="johnnie-test-")
        self.popen = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            preexec_fn=_interruptible,
            env={**os.environ, "TMPDIR": self.scratch, "RAY_TMPDIR": os.environ.get("RAY_TMPDIR", "/tmp")},
        )
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pattern: str, timeout_s: float = 400.0) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if (match := re.search(pattern, line)) is not None:
                    return match
            if self.popen.poll() is not None and not self.reader.is_alive():
                break
            time.sleep(0.1)
        raise AssertionError(f"no line {pattern!r} in:\n" + "\n".join(self.lines) + self.stderr())

    def finish(self, timeout_s: float = 600.0) -> int:
        code = self.popen.wait(timeout_s)
        self.reader.join(10)
        return code

    def stderr(self) -> str:
        return "" if self.popen.poll() is None or self.popen.stderr is None else self.popen.stderr.read()

    def stop(self) -> None:
        """Whatever happens in the test: nothing of the campaign is left (its own session, by its group id; its
        temporary files)."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(30)
        shutil.rmtree(self.scratch, ignore_errors=True)


def _rows(out: Path) -> dict[str, dict]:
    return {r["job"]["run"]: r for r in json.loads((out / "campaign.json").read_text())}


def _ray_listeners_in_this_network() -> list[str]:
    """Listening TCP sockets of Ray's processes that this network namespace can reach."""
    listening = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout.splitlines()
    return [line for line in listening if re.search(r'"(gcs_server|raylet|ray::[^"]*)"', line)]


@pytest.fixture(scope="module")
def mini(tmp_path_factory) -> tuple[Path, dict[str, dict]]:
    """The small campaign's file and its rows on the local pool."""
    base = tmp_path_factory.mktemp("mini")
    path = base / "mini.toml"
    path.write_text(MINI)
    out = base / "local"
    done = subprocess.run(
        [sys.executable, "-m", "bench", "campaign", str(path), "--jobs", "2", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return path, _rows(out)


def test_ray_gives_the_local_pools_table_and_frames_even_when_a_worker_is_lost(mini, tmp_path):
    path, local = mini
    out = tmp_path / "ray"
    junit = tmp_path / "junit.xml"
    campaign = Campaign(path, out, "--cluster", "ray", "--cpus-per-run", "1", "--junit", str(junit))
    try:
        started = campaign.wait_for(STARTED.pattern.replace(r"(\S+)", "(drop-can4)"))
        pid = int(started.group(3))
        # nothing of the Ray this command started can be reached from here, unless here is private itself
        assert in_private_network() or _ray_listeners_in_this_network() == []
        time.sleep(4.0)  # mid-run: its bench processes are up
        os.kill(pid, signal.SIGKILL)  # the worker running drop-can4, by the PID it reported
        code = campaign.finish()
    finally:
        campaign.stop()
    text = "\n".join(campaign.lines)
    assert code == 0, text + campaign.stderr()
    retried = [m for line in campaign.lines if (m := STARTED.match(line)) and m.group(1) == "drop-can4"]
    assert len(retried) == 2 and int(retried[1].group(3)) != pid  # started again, on another worker
    rows = _rows(out)
    for run, row in local.items():
        assert {k: rows[run][k] for k in TABLE_KEYS} == {k: row[k] for k in TABLE_KEYS}, run
    assert rows["drop-can4"]["attempts"] == 2 and rows["bus-cut-can1"]["attempts"] == 1
    assert "retried (2 attempts)" in text
    # the logs came back to --out from the workers' scratch directories
    assert all((out / f"{run}-s1.mcap").stat().st_size > 100_000 for run in local)
    names = [c.get("name") for c in ET.parse(junit).getroot().iter("testcase")]
    assert sorted(names) == ["bus-cut-can1 seed 1", "drop-can4 seed 1"]


def test_ctrl_c_on_ray_cancels_what_is_left_and_writes_the_table_of_what_finished(mini, tmp_path):
    path, local = mini
    out = tmp_path / "ray"
    cpus = str(os.cpu_count() or 1)  # every run takes all CPUs of the node: one after the other
    campaign = Campaign(path, out, "--cluster", "ray", "--cpus-per-run", cpus)
    try:
        first = campaign.wait_for(r"^\[1/2\] (\S+) seed 1: ").group(1)
        second = next(run for run in local if run != first)
        pid = int(campaign.wait_for(STARTED.pattern.replace(r"(\S+)", f"({second})")).group(3))
        time.sleep(3.0)
        os.killpg(campaign.popen.pid, signal.SIGINT)  # Ctrl-C at the terminal
        code = campaign.finish(timeout_s=120)
    finally:
        campaign.stop()
    assert code == 130, "\n".join(campaign.lines)
    assert "interrupted: 1 of 2 runs finished, the rest cancelled" in campaign.stderr()
    rows = _rows(out)
    assert list(rows) == [first] and rows[first]["frames_hash"] == local[first]["frames_hash"]
    assert f"{first}" in "\n".join(campaign.lines[-8:])  # the table of what finished
    assert not (out / f"{second}-s1.mcap").exists() and not (out / f"{second}-s1.json").exists()
    assert _gone(pid, 20.0)  # the cancelled run's worker


def _gone(pid: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


# the small campaign's first run alone
ONE_RUN = MINI[: MINI.index('\n[[run]]\nname = "bus-cut-can1"')] + "\n"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_campaign_joins_a_running_ray_cluster_and_gives_the_local_pools_table(mini, tmp_path):
    """``--cluster ray:HOST:PORT``: a Ray head started beforehand with ``ray start`` (as a user's cluster would be)
    runs the campaign. Head, campaign and ``ray stop`` run in one private network namespace (so the head, which
    listens on every address, reaches nothing) and one PID namespace: there ``ray stop``, which stops every Ray
    process it can see by name, sees only this cluster's; and should the test fail midway, ending the namespace's
    first process (by its process group) ends every process in it."""
    _, local = mini
    path = tmp_path / "one.toml"
    path.write_text(ONE_RUN)
    out = tmp_path / "joined"
    port = _free_port()
    temp_dir = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # short: Ray's socket paths must fit in 107 bytes
    ray = shlex.quote(str(Path(sys.executable).with_name("ray")))
    script = f"""set -e
{ray} start --head --node-ip-address 127.0.0.1 --port {port} --num-cpus 2 --include-dashboard=false \
  --disable-usage-stats --temp-dir {shlex.quote(temp_dir)}
trap '{ray} stop' EXIT
{shlex.quote(sys.executable)} -m bench campaign {shlex.quote(str(path))} --out {shlex.quote(str(out))} \
  --cluster ray:127.0.0.1:{port} --cpus-per-run 1
"""
    command = private_network_command(["sh", "-c", script])
    command[1:1] = ["--pid", "--fork", "--kill-child", "--mount-proc"]  # unshare's: a PID namespace of its own
    child = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        output, _ = child.communicate(timeout=600)
        # the campaign was a driver of that cluster (not of a Ray of its own, whose logs would be elsewhere)
        drivers = list(Path(temp_dir).glob("session_latest/logs/python-core-driver-*.log"))
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait(30)
        shutil.rmtree(temp_dir, ignore_errors=True)
    assert child.returncode == 0, output
    assert f"campaign mini: 1 runs on the Ray cluster at 127.0.0.1:{port}," in output
    assert len(drivers) == 1, drivers
    assert any(STARTED.match(line) for line in output.splitlines()), output
    rows = _rows(out)
    assert list(rows) == ["drop-can4"]
    assert {k: rows["drop-can4"][k] for k in TABLE_KEYS} == {k: local["drop-can4"][k] for k in TABLE_KEYS}
    assert "Stopped all" in output  # ray stop ran, after the campaign
