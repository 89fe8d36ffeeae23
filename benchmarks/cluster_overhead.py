"""A campaign on the local process pool vs on a local Ray with the same CPUs: the overhead of Ray as a ratio, and
the figures that say how a campaign scales on a cluster (Ray's start-up, a task's latency, the logs' transfer).

    python benchmarks/cluster_overhead.py                  # the smoke campaign's first 6 runs
    python benchmarks/cluster_overhead.py --runs 0         # all of it (20 runs)

Ray is started here the way ``--cluster ray`` starts it: in a private network namespace (the script re-runs itself
inside one), on loopback, no dashboard. Three passes over the same runs, one after the other:

- local pool, ``--jobs`` = the CPUs;
- Ray, each run reserving one CPU: the local pool's concurrency, so the ratio is Ray's own overhead;
- Ray, each run reserving its default (one CPU per process of the run, at most a node's CPUs).

Every pass must give the same frames hash per run. Needs ``pip install -e ".[cluster]"``.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.experiments import campaign as campaigns  # noqa: E402
from bench.experiments.cluster import (  # noqa: E402
    ClusterSpec,
    connect,
    needs_private_network,
    require_ray,
    rerun_in_private_network,
)


def blob(megabytes: float) -> bytes:
    """A task for Ray: ``megabytes`` of bytes to send back (as a run's log comes back)."""
    return os.urandom(int(megabytes * 1e6))


def ray_figures(megabytes: float) -> tuple[float, float, float, float]:
    """(start-up [s], latency of a trivial task on a warm worker [s], transfer of task results to the driver [MB/s],
    shutdown [s]) of one local Ray session, started as ``--cluster ray`` starts it."""
    import ray

    started = time.monotonic()
    connect(ClusterSpec("ray"))
    startup = time.monotonic() - started
    task = ray.remote(blob)
    ray.get([task.remote(0.0) for _ in range(4)])  # workers up
    started = time.monotonic()
    for _ in range(20):
        ray.get(task.remote(0.0))
    latency = (time.monotonic() - started) / 20
    started = time.monotonic()
    ray.get([task.remote(megabytes) for _ in range(4)])
    rate = 4 * megabytes / (time.monotonic() - started)
    started = time.monotonic()
    ray.shutdown()
    return startup, latency, rate, time.monotonic() - started


def pass_over(campaign, spec: ClusterSpec, cpus: int, cpus_per_run: float | None) -> tuple[float, float, list]:
    """(wall [s], CPU seconds of the processes it waited for — the local pool's workers and their bench processes;
    not Ray's, whose workers are the raylet's — and the rows)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.monotonic()
    result = campaigns.run_campaign(campaign, cpus, cluster=spec, cpus_per_run=cpus_per_run)
    wall = time.monotonic() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, result.rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--campaign", type=Path, default=ROOT / "bench" / "experiments" / "campaigns" / "smoke.toml")
    parser.add_argument("--runs", type=int, default=6, help="the campaign's first N runs (0: all)")
    parser.add_argument("--cpus", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    require_ray()
    if needs_private_network(ClusterSpec("ray")):
        return rerun_in_private_network()

    with tempfile.TemporaryDirectory(prefix="cluster-overhead-") as tmp:
        campaign = campaigns.load(args.campaign, Path(tmp))
        if args.runs:
            campaign = replace(campaign, jobs=campaign.jobs[: args.runs])
        runs = len(campaign.jobs)
        print(f"{campaign.name}: {runs} runs, {args.cpus} CPUs, machine load {os.getloadavg()[0]:.1f}", flush=True)
        startup, latency, rate, shutdown = ray_figures(5.0)
        print(
            f"local Ray: start-up {startup:.1f} s, shutdown {shutdown:.1f} s, {latency * 1e3:.1f} ms per trivial "
            f"task, {rate:.0f} MB/s of results to the driver (5 MB objects, same machine)",
            flush=True,
        )
        passes = [
            ("local pool", ClusterSpec(), None),
            ("Ray, 1 CPU per run", ClusterSpec("ray"), 1.0),
            ("Ray, default reservation", ClusterSpec("ray"), None),
        ]
        results = {}
        for label, spec, cpus_per_run in passes:
            wall, cpu, rows = pass_over(campaign, spec, args.cpus, cpus_per_run)
            results[label] = (wall, cpu, rows)
            print(f"{label:26} {wall:7.1f} s wall, {wall / runs:5.1f} s per run", flush=True)
        log_mb = sum(Path(j.log_path).stat().st_size for j in campaign.jobs if Path(j.log_path).exists()) / 1e6
    local_wall, local_cpu, local_rows = results["local pool"]
    print()
    print("| pass | wall [s] | per run [s] | ratio to the local pool |")
    print("| --- | --- | --- | --- |")
    for label, (wall, _, _) in results.items():
        print(f"| {label} | {wall:.1f} | {wall / runs:.1f} | {wall / local_wall:.2f} |")
    print()
    print(
        f"CPU per run on the local pool: {local_cpu / runs:.1f} s (the pool's processes used "
        f"{local_cpu / local_wall:.2f} CPUs on average); logs {log_mb / runs:.1f} MB per run"
    )
    same = all([r.frames_hash for r in rows] == [r.frames_hash for r in local_rows] for _, _, rows in results.values())
    print(f"same frames hash per run in every pass: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
