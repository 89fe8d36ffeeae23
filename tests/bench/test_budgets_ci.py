"""CI's timing gate: a short walk in lockstep keeps every budget of budgets.toml (virtual time: deterministic)."""

from __future__ import annotations

from pathlib import Path

from bench import scenario
from bench.cli import main
from bench.run import BenchRun, RunOptions

BUDGETS = Path(__file__).resolve().parents[2] / "budgets.toml"


def test_a_short_walk_keeps_the_timing_budgets(tmp_path, udp_spec, capsys):
    out = tmp_path / "walk.mcap"
    outcome = BenchRun(RunOptions(scenario.load("walk"), udp_spec, out, duration_s=2.5, progress=False)).execute()
    assert not outcome.died and outcome.summary.host_started and not outcome.summary.fell
    assert main(["timing", str(out), "--budget", str(BUDGETS)]) == 0
    assert "every budget of" in capsys.readouterr().out
