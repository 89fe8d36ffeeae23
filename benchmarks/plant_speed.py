"""Plant speed: real-time factor of the plant alone at 200 us, and ticks per second through the harness.

Prints: raw MuJoCo steps/s, plant steps/s with drives + sensors (no wiring), and plant steps/s with the wiring
regions and the lockstep clock with one follower process (the PD follower of the tests).
Run: ``.venv/bin/python benchmarks/plant_speed.py [seconds]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.plant.harness import PlantRunner, PlantWiring  # noqa: E402
from bench.plant.lockstep_master import LockstepMaster  # noqa: E402
from bench.plant.plant import STEPS_PER_TICK, TICK_NS, Plant  # noqa: E402


def report(label: str, steps: int, wall: float) -> None:
    sim = steps * TICK_NS / STEPS_PER_TICK * 1e-9
    print(f"{label:48s} {steps / wall:9.0f} steps/s   real-time factor {sim / wall:5.2f}")


def main(seconds: float = 2.0) -> None:
    ticks = round(seconds * 1e9 / TICK_NS)
    plant = Plant()
    hold = plant.reset_standing()
    m, d = plant.model, plant.data
    start = time.perf_counter()
    for _ in range(ticks * STEPS_PER_TICK):
        mujoco.mj_step(m, d)
    report("MuJoCo mj_step alone (200 us)", ticks * STEPS_PER_TICK, time.perf_counter() - start)

    plant.reset_standing()
    result = PlantRunner(plant, hold=hold).run_lockstep(ticks)
    report("plant: drives + sensors + PD hold", ticks * STEPS_PER_TICK, result.wall_s)

    plant.reset_standing()
    prefix = f"jbbench{os.getpid()}"
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "clock.sock")
        with PlantWiring(prefix) as wiring, LockstepMaster(path, ["boards"]) as master:
            proc = subprocess.Popen(
                [sys.executable, "-m", "tests.plant.pd_follower", path, prefix, "boards"],
                cwd=REPO,
                env={**os.environ, "PYTHONPATH": str(REPO)},
            )
            try:
                master.wait_for_followers()
                result = PlantRunner(plant, wiring, master).run_lockstep(ticks)
                proc.wait(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    report("harness: regions + lockstep, 1 follower process", ticks * STEPS_PER_TICK, result.wall_s)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 2.0)
