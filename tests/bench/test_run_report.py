"""``johnnie-bench run``'s summary table: what the run measured, and the share of the machine's CPU that its
hypervisor took meanwhile where the kernel reports it (the reason a realtime run on a shared VM misses)."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from bench.analysis.run_summary import RunSummary
from bench.runner import run_report
from bench.runner.run import RunOutcome

STEAL_ROW = "CPU taken by the hypervisor (steal)"


def _table(monkeypatch, outcome: RunOutcome) -> str:
    console = Console(record=True, width=120)
    monkeypatch.setattr(run_report, "console", console)
    run_report.print_outcome(outcome, Path("run.mcap"))
    return console.export_text()


def test_the_summary_names_the_hypervisors_share_where_it_was_measured(monkeypatch):
    summary = RunSummary(duration_s=2.0, wall_s=4.0, host_cycles=1000, deadline_misses=3, events=["controller started"])
    text = _table(monkeypatch, RunOutcome(summary, steal_share=0.023))
    assert "RTF 0.50" in text and "1000, 3" in text
    assert next(line for line in text.splitlines() if STEAL_ROW in line).rstrip(" │").endswith("2.3%")
    assert STEAL_ROW not in _table(monkeypatch, RunOutcome(summary))  # not measured: no row
