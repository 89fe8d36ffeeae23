"""Inverse kinematics cost per host cycle: the default gait (2.4 km/h, 0.55 m steps, 20 steps, start and
stop) sampled every 2 ms, warm-started, one IK call per cycle.

Prints: time per call (median, 99th percentile, max) [µs], Newton iterations per call, largest task
residual, joints clamped. Then the whole controller cycle as the host runs it in a walk (reference sample,
inverse kinematics, inverse-dynamics feed-forward, the ankle impedance cascade, setpoint frames: the host's
``compute_ns`` per cycle) over a 2-step impedance walk of the default gait, twice: in the walk on the in-process
harness (the plant's and the boards' Python between two host cycles evicts the host's code and data from the
core's caches), and alone (the same frames fed again to a fresh host in lockstep, nothing else in the process: the
host process of the realtime configuration, which has a core of its own; its setpoints are checked equal to the
walk's); its slot is the 0.8 ms of the 2 ms cycle after the 1.2 ms compute point. The same with the capture-point
step adjustment on (gait.step_adjustment), and with the gait of the shipped ``walk`` scenario (the step adjustment
and the heading and swing-leg holds, 2 steps). Last, the adjustment's own parts: the capture-point estimate and the
landing planner, run every cycle, and the reference's re-plan (``move_landing``), run only when the landing moves by
more than 1 cm: at once, and deferred as the host runs it (one single support per cycle).
Run: ``.venv/bin/python benchmarks/inverse_kinematics_timing.py [n_steps]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from host_controller.gait_parameters import GaitParameters
from host_controller.inverse_kinematics import InverseKinematics
from host_controller.reference_trajectory import ReferenceGenerator

DT = 0.002


def main() -> None:
    gait = GaitParameters(n_steps=int(sys.argv[1]) if len(sys.argv) > 1 else 20)
    gen = ReferenceGenerator(gait)
    ik = InverseKinematics()
    ik.stand(gait)
    times, iterations, residual, clamped = [], [], 0.0, set()
    for t in np.arange(0.0, gen.end_time, DT):
        ref = gen.sample(t)
        start = time.perf_counter()
        sol = ik.solve_reference(ref, dt=DT)
        times.append(time.perf_counter() - start)
        iterations.append(sol.iterations)
        residual = max(residual, sol.residual)
        clamped |= set(sol.clamped)
    us = 1e6 * np.array(times)
    print(f"{len(us)} calls over {gen.end_time:.1f} s of walk ({gait.n_steps} steps)")
    print(f"time per call: median {np.median(us):.0f} us, p99 {np.percentile(us, 99):.0f} us, max {us.max():.0f} us")
    print(f"iterations per call: mean {np.mean(iterations):.2f}, max {max(iterations)}")
    print(f"largest task residual {residual:.1e} (m or rad); clamped joints: {sorted(clamped) or 'none'}")
    from host_controller.impedance_walk import ImpedanceWalkController

    walk = GaitParameters(n_steps=2)
    print_host_cycle("impedance", *walk_compute_ms(lambda: ImpedanceWalkController(walk), walk))
    adjusted = GaitParameters(n_steps=2, step_adjustment=True)
    print_host_cycle(
        "impedance + step adjustment", *walk_compute_ms(lambda: ImpedanceWalkController(adjusted), adjusted)
    )
    from bench.runner.scenario import load

    shipped = GaitParameters(**{**load("walk").gait, "n_steps": 2})
    print_host_cycle("walk scenario's", *walk_compute_ms(lambda: ImpedanceWalkController(shipped), shipped))
    print_adjustment_parts()


def print_adjustment_parts() -> None:
    """The step adjustment's per-cycle parts and a re-plan, timed alone [µs]."""
    from host_controller.capture_point import CapturePointStepper, TiltCapturePointEstimate

    gait = GaitParameters(n_steps=20)
    rng = np.random.default_rng(1)
    estimate, stepper = TiltCapturePointEstimate(gait.z_cog, DT), CapturePointStepper(gait)
    gen = ReferenceGenerator(gait)
    stance, landing = gen.plan.footsteps[5], gen.plan.footsteps[6]
    per_cycle = []
    for _ in range(5000):
        angles, rates = rng.normal(0, 0.03, 3), rng.normal(0, 0.3, 3)
        start = time.perf_counter()
        error = estimate.update(angles, rates)
        stepper.adjust(stance, landing, error, 0.3)
        per_cycle.append(time.perf_counter() - start)
    at_once, per_step = [], []
    for k in range(40):
        i = 3 + k % 10
        for defer in (False, True):
            gen = ReferenceGenerator(gait)
            t = gen.single_support_start(i) + 0.2
            start = time.perf_counter()
            gen.move_landing(t, gen.plan.footsteps[i + 2].position[:2] + np.array([-0.03, 0.05]), defer=defer)
            (per_step if defer else at_once).append(time.perf_counter() - start)
            while defer:
                start = time.perf_counter()
                defer = gen.replan_step()
                per_step.append(time.perf_counter() - start)
    for name, times in (
        ("estimate + planner, every cycle", per_cycle),
        ("re-plan at once (move_landing)", at_once),
        ("re-plan deferred, per cycle (move_landing(defer=True), replan_step)", per_step),
    ):
        us = 1e6 * np.array(times)
        print(f"{name}: median {np.median(us):.0f} us, p99 {np.percentile(us, 99):.0f} us, max {us.max():.0f} us")


def walk_compute_ms(make_controller, gait: GaitParameters) -> tuple[np.ndarray, np.ndarray]:
    """The host's controller computation per cycle [ms] (``compute_ns``) over the gait of the controllers that
    ``make_controller()`` makes (walking controllers for `gait`): in the walk on the in-process harness, and alone
    (the frames the host received in that walk fed to a fresh host, tick by tick; it must send the same frames).
    The cycles of the settle blend before the gait are left out."""
    from bench.runner.in_process import InProcessBench
    from canbus.matrix import CommunicationMatrix
    from host_controller.host import Host

    matrix = CommunicationMatrix.load()
    host = Host(matrix, make_controller())
    inputs, outputs = [], []
    tick = host.tick

    def recorded(t_ns, deliveries):
        inputs.append((t_ns, list(deliveries)))
        outputs.append(sent := tick(t_ns, deliveries))
        return sent

    host.tick = recorded
    bench = InProcessBench(host, knee=float(InverseKinematics().stand(gait).q[3]))
    bench.run(0.25 + host.controller.settle_s + host.controller.reference.end_time)
    alone = Host(matrix, make_controller())
    for (t_ns, deliveries), sent in zip(inputs, outputs, strict=True):
        if _frames(alone.tick(t_ns, deliveries)) != _frames(sent):
            raise SystemExit(f"the host alone sent other frames than in the walk at {t_ns / 1e9:.4f} s")
    return _gait_compute_ms(host), _gait_compute_ms(alone)


def _frames(frames) -> list[tuple]:
    return [(f.bus, f.arbitration_id, f.data) for f in frames]


def _gait_compute_ms(host) -> np.ndarray:
    start = host.controller.gait_start_ns
    return np.array([r.compute_ns for r in host.reports if r.compute_ns and r.t_ns >= start]) * 1e-6


def print_host_cycle(name: str, in_walk: np.ndarray, alone: np.ndarray) -> None:
    for where, ms in (("in the walk", in_walk), ("alone", alone)):
        print(
            f"host cycle of the {name} walk, {where} ({ms.size} cycles): median {np.median(ms):.3f} ms, "
            f"p99 {np.percentile(ms, 99):.3f} ms, max {ms.max():.3f} ms"
        )


if __name__ == "__main__":
    main()
