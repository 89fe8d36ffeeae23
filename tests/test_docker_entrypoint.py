"""The container entrypoint's vcan logic, with stand-ins for `ip`, `id`, `setpriv` and `johnnie-bench` on PATH
(no Docker engine runs here; the image itself is linted with hadolint in CI)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ENTRYPOINT = Path(__file__).resolve().parents[1] / "docker" / "entrypoint.sh"


def _fake_bin(tmp_path: Path, ip_add_error: str = "", uid: int = 0) -> Path:
    """``ip`` logs its calls to ip.log; ``ip link show`` fails (no interface yet); ``ip link add`` prints
    ``ip_add_error`` and fails if it is given."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    log = tmp_path / "ip.log"
    fail = f'echo "{ip_add_error}" >&2; exit 2' if ip_add_error else "exit 0"
    scripts = {
        "ip": f'echo "$@" >> {log}\ncase "$1 $2" in\n  "link show") exit 1 ;;\n  "link add") {fail} ;;\nesac\nexit 0',
        "id": f"echo {uid}",
        "setpriv": 'echo "setpriv $*"',
        "johnnie-bench": 'echo "johnnie-bench $*"',
    }
    for name, body in scripts.items():
        path = bin_dir / name
        path.write_text("#!/bin/sh\n" + body + "\n")
        path.chmod(0o755)
    return bin_dir


def _run(tmp_path: Path, bin_dir: Path, *args: str) -> subprocess.CompletedProcess:
    env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path)}
    return subprocess.run(["sh", str(ENTRYPOINT), *args], env=env, capture_output=True, text=True, timeout=30)


def test_creates_the_five_vcan_interfaces_then_runs_the_bench_as_the_bench_user(tmp_path):
    result = _run(tmp_path, _fake_bin(tmp_path), "run", "walk")
    assert result.returncode == 0, result.stderr
    calls = (tmp_path / "ip.log").read_text().splitlines()
    assert [c for c in calls if c.startswith("link add")] == [f"link add dev vcan{i} type vcan" for i in range(5)]
    assert [c for c in calls if c.startswith("link set up")] == [f"link set up vcan{i}" for i in range(5)]
    assert result.stdout.strip() == "setpriv --reuid=bench --regid=bench --init-groups johnnie-bench run walk"


def test_without_root_it_runs_the_bench_directly(tmp_path):
    result = _run(tmp_path, _fake_bin(tmp_path, uid=1000), "timing", "/logs/x.mcap")
    assert result.stdout.strip() == "johnnie-bench timing /logs/x.mcap"


@pytest.mark.parametrize(
    ("error", "code", "advice"),
    [
        ("Error: Unknown device type.", 3, "sudo modprobe vcan"),
        ("RTNETLINK answers: Operation not permitted", 4, "cap_add NET_ADMIN"),
        ("something else broke", 5, "cannot create vcan0: something else broke"),
    ],
)
def test_a_missing_vcan_module_or_capability_is_explained(tmp_path, error, code, advice):
    result = _run(tmp_path, _fake_bin(tmp_path, ip_add_error=error), "run")
    assert result.returncode == code
    assert advice in result.stderr
    assert "johnnie-bench run" not in result.stdout  # the bench does not start


def test_the_entrypoint_is_executable():
    assert os.access(ENTRYPOINT, os.X_OK)
