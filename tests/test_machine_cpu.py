"""The machine's CPU time by kind, read from ``/proc/stat``'s first line: the hypervisor's steal apart from busy
and idle time, and the steal share of an interval."""

from __future__ import annotations

import os

import pytest

from bench import machine_cpu
from bench.machine_cpu import CpuTimes, steal_share_since

TICK = 1.0 / os.sysconf("SC_CLK_TCK")


def _stat(tmp_path, line: str):
    path = tmp_path / "stat"
    path.write_text(line + "\ncpu0 1 2 3 4 5 6 7 8 0 0\n")
    return str(path)


def test_the_first_line_splits_into_busy_idle_and_steal(tmp_path):
    # user nice system idle iowait irq softirq steal guest guest_nice
    found = CpuTimes.now(_stat(tmp_path, "cpu  100 20 30 400 5 6 7 80 9 10"))
    assert found == pytest.approx(CpuTimes((100 + 20 + 30 + 6 + 7) * TICK, (400 + 5) * TICK, 80 * TICK))


def test_a_kernel_without_steal_has_none_and_no_stat_file_gives_none(tmp_path):
    assert CpuTimes.now(_stat(tmp_path, "cpu  1 2 3 4")) == pytest.approx(CpuTimes(6 * TICK, 4 * TICK, 0.0))
    assert CpuTimes.now(str(tmp_path / "missing")) is None
    assert CpuTimes.now(_stat(tmp_path, "intr 1 2 3")) is None


def test_the_steal_share_of_an_interval():
    later = CpuTimes(12.0, 17.0, 1.0).since(CpuTimes(10.0, 10.0, 0.0))
    assert later == CpuTimes(2.0, 7.0, 1.0) and later.steal_share == pytest.approx(0.1)


def test_steal_since_is_none_where_nothing_was_measured(monkeypatch):
    samples = iter([CpuTimes(2.0, 3.0, 1.0), CpuTimes(1.0, 1.0, 0.0), None])
    monkeypatch.setattr(machine_cpu.CpuTimes, "now", classmethod(lambda cls, path=None: next(samples)))
    assert steal_share_since(None) is None  # no first sample
    assert steal_share_since(CpuTimes(1.0, 1.0, 0.0)) == pytest.approx(0.25)
    assert steal_share_since(CpuTimes(1.0, 1.0, 0.0)) is None  # not one clock tick in between
    assert steal_share_since(CpuTimes(1.0, 1.0, 0.0)) is None  # no /proc/stat


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="Linux only: /proc/stat")
def test_this_machines_totals_grow():
    first = CpuTimes.now()
    sum(range(3_000_000))
    later = CpuTimes.now()
    assert first is not None and later is not None
    assert later.busy + later.idle + later.steal > first.busy + first.idle + first.steal
