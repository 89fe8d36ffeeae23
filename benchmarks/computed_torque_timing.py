"""Computed-torque cost per host cycle (dynamics of eq. 8 + the box LCP of eq. 13–14), against the 2 ms host cycle.

States: the default gait (2.4 km/h, 0.55 m steps) sampled every 2 ms from the reference generator and the
inverse kinematics; every `stride`-th of them (a few hundred states) is timed, with the reference acceleration
as the command. The paper needed 4 ms on a Pentium III 800 MHz.

Prints: time per cycle (median, 99th percentile, max) [ms], per support phase too, and how often an eq. 4
limit was active. Then the whole controller cycle as the host runs it in a walk (floating-base estimate, eq. 9,
eq. 12-14, the disturbance observer, setpoint frames: the host's ``compute_ns`` per cycle) over a 2-step
computed-torque walk at 1.2 km/h on the in-process harness.
Run: ``.venv/bin/python benchmarks/computed_torque_timing.py [n_steps] [stride]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from inverse_kinematics_timing import print_host_cycle, walk_compute_ms  # this directory, first on sys.path

from host_controller.computed_torque import ComputedTorque, reference_task_acceleration
from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.reference_trajectory import ReferenceGenerator

DT = 0.002


def main() -> None:
    n_steps = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    stride = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    gait = GaitParameters(n_steps=n_steps)
    gen, ik, ct = ReferenceGenerator(gait), InverseKinematics(), ComputedTorque()
    ik.stand(gait)
    times: dict[str, list[float]] = {}
    limited = 0
    for i, t in enumerate(np.arange(0.0, gen.end_time, DT)):
        ref = gen.sample(t)
        sol = ik.solve_reference(ref, dt=DT)
        if i % stride:
            continue
        acc = reference_task_acceleration(ref)
        start = time.perf_counter()
        res = ct.solve(sol.qpos, sol.qvel, ref.support, acc)
        times.setdefault(ref.support.value, []).append(time.perf_counter() - start)
        limited += int(res.limited.any())
    every = np.concatenate([np.array(v) for v in times.values()]) * 1e3
    period = stride * DT * 1e3
    print(f"{every.size} states over {gen.end_time:.1f} s of walk ({n_steps} steps), one every {period:.0f} ms")
    p99 = np.percentile(every, 99)
    print(f"all     : median {np.median(every):.3f} ms, p99 {p99:.3f} ms, max {every.max():.3f} ms")
    for phase, v in times.items():
        ms = np.array(v) * 1e3
        print(f"{phase:8s}: median {np.median(ms):.3f} ms, max {ms.max():.3f} ms ({ms.size} states)")
    print(f"eq. 4 limit active in {limited} of {every.size} states; paper: 4 ms on a Pentium III 800 MHz")
    host_cycle()


def host_cycle() -> None:
    from host_controller.computed_torque_walk import ComputedTorqueWalkController

    gait = GaitParameters(speed=0.333, step_length=0.35, n_steps=2)
    print_host_cycle("computed-torque", *walk_compute_ms(lambda: ComputedTorqueWalkController(gait), gait))


if __name__ == "__main__":
    main()
