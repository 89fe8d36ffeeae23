"""What ``johnnie-bench run`` prints: its progress while it runs (a bar on a terminal, a plain line per 10 % of
simulated time in a file or a CI log), a summary table at the end."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path

from rich.console import Console
from rich.table import Table

from bench.progress import ProgressReporter
from bench.runner.run import RunOutcome

console = Console()


@contextlib.contextmanager
def progress_bar(label: str, duration_s: float, enabled: bool = True) -> Iterator[Callable[[float, float], None]]:
    """A callback ``(sim_s, wall_s)`` that reports simulated time, the real-time factor and the ETA."""
    with ProgressReporter(label, duration_s, "s simulated", enabled=enabled, done_format="{done:.1f}/{total:.1f}") as p:

        def update(sim_s: float, wall_s: float) -> None:
            p.update(sim_s, RTF=f"{sim_s / wall_s:.2f}" if wall_s > 0 else "?")

        yield update


def print_outcome(outcome: RunOutcome, log: Path) -> None:
    s = outcome.summary
    for line in outcome.died:
        console.print(f"[red]process died[/red] {line}")
    if outcome.interrupted:
        console.print("[yellow]interrupted[/yellow]: every process stopped, log finished")
    if s is None:
        console.print(f"no log was written ({log})")
        return
    table = Table(title=f"run summary — {log}")
    table.add_column("what")
    table.add_column("value", justify="right")
    table.add_row("simulated / wall time", f"{s.duration_s:.2f} s / {s.wall_s:.1f} s (RTF {s.real_time_factor:.2f})")
    table.add_row("distance, steady speed", f"{s.distance_m:.2f} m, {s.steady_speed:.3f} m/s")
    table.add_row("lateral drift", f"{s.lateral_drift_m:.3f} m")
    table.add_row("fell", f"yes (base down to {s.min_base_height_m:.2f} m)" if s.fell else "no")
    for bus in sorted(s.frames_per_bus):
        table.add_row(f"{bus} frames, load", f"{s.frames_per_bus[bus]}, {s.bus_load.get(bus, 0):.1%}")
    table.add_row("host cycles, deadline misses", f"{s.host_cycles}, {s.deadline_misses}")
    table.add_row("unknown / invalid frames", f"{s.unknown_frames} / {s.invalid_frames}")
    if outcome.steal_share is not None:
        table.add_row("CPU taken by the hypervisor (steal)", f"{outcome.steal_share:.1%}")
    console.print(table)
    for failure in outcome.failures:
        console.print(f"[red]FAIL[/red] {failure}")
    console.print("[green]PASS[/green]" if outcome.passed else "[red]FAILED[/red]")
