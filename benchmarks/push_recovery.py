"""The push envelope of the impedance controller walking at 2.4 km/h: the largest impulse it survives by direction.

    .venv/bin/python benchmarks/push_recovery.py [--directions 0,45,...] [--phases ss_early,...] [--seeds 1,2,3]
        [--adjustment off|on|both] [--steps N] [--push-s S] [--max-impulse NS] [--resolution NS] [--jobs J]
        [--perturb SHARE] [--foot-lift M] [--heading-hold] [--hold-swing] [--plot FILE.png]

The walk of the ``walk`` scenario (0.55 m steps at 0.667 m/s, impedance control, sensor noise and gear friction
on) for ``--steps`` steps on the in-process harness (every frame over the CAN timing models). In the third single
support (or the double support after it) the torso is pushed for ``--push-s`` (0.1 s) horizontally in a direction
given in degrees from +x (0 forward, 90 left, 180 backward, 270 right). Phases: ``ss_early`` / ``ss_mid`` /
``ss_late`` at 10 / 40 / 70 % of the single support, ``ds`` at the start of the double support after it. The
robot survives if the pelvis stays above 0.6 m and the host does not stop safely until 1.5 s after the gait's
end (or after the push, if later). The impulse is bisected between 0 and ``--max-impulse`` N·s down to
``--resolution`` (0.5 N·s) for every direction × phase × seed × adjustment (off: the fixed footstep plan; on:
the capture-point step adjustment, gait.step_adjustment); the cell's figure is the smallest over the seeds. It
prints every trial, a table and, with ``--plot``, a polar plot of the envelope. The full grid is
8 directions × 4 phases × 3 seeds; ``--directions``, ``--phases`` and ``--seeds`` take reduced ones.
``--perturb 0.1``: the plant is not the host's model (masses, COMs, inertias, gear friction and sole stiffness
each by its own factor within ±10 %, perturbation seed 1: the README's perturbed plant; bench.plant.perturbation).
``--foot-lift`` [m]: how high the swing foot is lifted (the walk's 0.03 m by default). ``--heading-hold``: with
the adjustment on, the footsteps are also turned against the heading lost to the feet turning on the ground
(gait.heading_hold, as in the shipped walks; off by default, as the README's envelope was measured).
``--hold-swing``: with the adjustment on, the swing leg held on its path against the stance leg's deviation
(gait.hold_swing, as in the shipped walks; off by default, likewise).
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

from host_controller.gait_parameters import GaitParameters

ENABLE_S = 0.25  # the host starts its controller about 0.22 s in
AFTER_S = 1.5
FELL_BELOW_M = 0.6
PHASES = {"ss_early": 0.1, "ss_mid": 0.4, "ss_late": 0.7, "ds": None}
PUSHED_SINGLE = 2  # the third single support
DEFAULT_LIFT_M = GaitParameters.foot_lift  # the walk's swing-foot lift [m]
MAX_LIFT_M = 0.08  # the inverse kinematics follows the walk without a clamped joint up to here


@dataclass(frozen=True)
class PushedWalk:
    """One cell of the envelope: the walk (``steps`` steps, swing-foot lift ``foot_lift`` [m], step adjustment
    on or off, plant noise ``seed``, perturbation share ``perturb``) and where its push goes (``direction_deg``
    from +x, gait ``phase``, ``push_s`` [s] long)."""

    direction_deg: float
    phase: str
    seed: int
    adjustment: bool
    steps: int
    push_s: float
    perturb: float = 0.0
    foot_lift: float = DEFAULT_LIFT_M
    heading_hold: bool = False  # with the adjustment only
    hold_swing: bool = False  # with the adjustment only


def survives(walk: PushedWalk, impulse: float) -> tuple[bool, str, float]:
    """The walk with one push of ``impulse`` [N·s]; (survived, why not, wall s)."""
    from bench.plant.perturbation import ModelPerturbation
    from bench.plant.plant import PlantConfig
    from bench.runner.in_process import InProcessBench
    from canbus.matrix import CommunicationMatrix
    from canbus.protocol import HostState
    from host_controller.host import Host
    from host_controller.impedance_walk import ImpedanceWalkController

    gait = GaitParameters(
        speed=0.667,
        step_length=0.55,
        n_steps=walk.steps,
        step_adjustment=walk.adjustment,
        heading_hold=walk.adjustment and walk.heading_hold,
        hold_swing=walk.adjustment and walk.hold_swing,
        foot_lift=walk.foot_lift,
    )
    controller = ImpedanceWalkController(gait)
    host = Host(CommunicationMatrix.load(), controller)
    perturbation = ModelPerturbation(walk.perturb, seed=1) if walk.perturb else None
    bench = InProcessBench(host, PlantConfig(seed=walk.seed, perturbation=perturbation), knee=0.9815)
    plant = bench.plant
    started = time.perf_counter()
    while host.state not in (HostState.WALKING, HostState.SAFE_STOP):
        bench.tick()
    gait_start = controller.gait_start_ns * 1e-9
    ss_start = controller.reference.single_support_start(PUSHED_SINGLE)
    share = PHASES[walk.phase]
    offset = gait.single_support_time if share is None else share * gait.single_support_time
    push_at = gait_start + ss_start + offset
    force = impulse / walk.push_s
    angle = math.radians(walk.direction_deg)
    vector = (force * math.cos(angle), force * math.sin(angle), 0.0)
    plant.push("torso", vector, round(walk.push_s * 1e9), round(push_at * 1e9))
    end = max(gait_start + controller.reference.end_time, push_at + walk.push_s) + AFTER_S
    while plant.t_ns * 1e-9 < end:
        bench.tick()
        if plant.tick % 25 == 0 and plant.ground_truth().base_position[2] < FELL_BELOW_M:
            return False, f"fell at {plant.t_ns * 1e-9:.2f} s", time.perf_counter() - started
        if host.state is HostState.SAFE_STOP:
            return False, f"safe stop at {plant.t_ns * 1e-9:.2f} s", time.perf_counter() - started
    return True, "", time.perf_counter() - started


def bisect(walk: PushedWalk, max_impulse: float, resolution: float) -> tuple[float, list]:
    """The largest impulse survived [N·s], to ``resolution``, and the trials (impulse, ok, why, wall s)."""
    low, high, trials = 0.0, max_impulse, []

    def trial(impulse: float) -> bool:
        ok, why, wall = survives(walk, impulse)
        trials.append((impulse, ok, why, wall))
        return ok

    if trial(high):
        return high, trials
    while high - low > resolution:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if trial(mid) else (low, mid)
    return low, trials


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--directions", type=_floats, default=_floats("0,45,90,135,180,225,270,315"),
                    help="push directions [deg from +x] (8)")  # fmt: skip
    ap.add_argument("--phases", default=",".join(PHASES), help=f"gait phases ({','.join(PHASES)})")
    ap.add_argument("--seeds", default="1,2,3", help="plant noise seeds (1,2,3)")
    ap.add_argument("--adjustment", choices=("off", "on", "both"), default="both", help="step adjustment (both)")
    ap.add_argument("--steps", type=int, default=6, help="steps of the walk (6)")
    ap.add_argument("--push-s", type=float, default=0.1, help="push duration [s] (0.1)")
    ap.add_argument("--max-impulse", type=float, default=32.0, help="upper end of the bisection [N·s] (32)")
    ap.add_argument("--resolution", type=float, default=0.5, help="bisection resolution [N·s] (0.5)")
    ap.add_argument("--jobs", type=int, default=2, help="walks in parallel (2)")
    ap.add_argument("--perturb", type=float, default=0.0, help="plant perturbation share, e.g. 0.1 (0: nominal)")
    ap.add_argument("--foot-lift", type=float, default=DEFAULT_LIFT_M,
                    help=f"swing foot's lift [m] ({DEFAULT_LIFT_M:g}, the walk's)")  # fmt: skip
    ap.add_argument("--heading-hold", action="store_true", help="with the adjustment: the heading hold too (off)")
    ap.add_argument("--hold-swing", action="store_true", help="with the adjustment: the swing leg held too (off)")
    ap.add_argument("--plot", help="write a polar plot of the envelope to this PNG")
    args = ap.parse_args()
    phases = [p for p in args.phases.split(",") if p]
    if not 0.0 <= args.perturb < 1.0:
        ap.error(f"--perturb: {args.perturb} outside [0, 1)")
    if not 0.0 < args.foot_lift <= MAX_LIFT_M:
        ap.error(f"--foot-lift: {args.foot_lift} m outside (0, {MAX_LIFT_M}]")
    if unknown := set(phases) - set(PHASES):
        ap.error(f"--phases: unknown {sorted(unknown)} (known: {', '.join(PHASES)})")
    seeds = [int(s) for s in args.seeds.split(",") if s]
    modes = {"off": [False], "on": [True], "both": [False, True]}[args.adjustment]
    cells = list(itertools.product(modes, phases, args.directions, seeds))
    plant = f"perturbed plant (±{args.perturb:.0%}, seed 1)" if args.perturb else "nominal plant"
    print(
        f"walk 0.55 m steps at 0.667 m/s (2.4 km/h), {args.steps} steps, foot lift {args.foot_lift:g} m, "
        f"push {args.push_s:g} s on the torso, {plant}"
        + (", heading hold on" if args.heading_hold else "")
        + (", swing leg held" if args.hold_swing else "")
    )
    envelope: dict[tuple[bool, str, float], float] = {}
    with ProcessPoolExecutor(args.jobs) as pool:
        walks = [
            PushedWalk(
                d, p, s, m, args.steps, args.push_s, args.perturb, args.foot_lift, args.heading_hold, args.hold_swing
            )
            for m, p, d, s in cells
        ]
        futures = {pool.submit(bisect, walk, args.max_impulse, args.resolution): walk for walk in walks}
        for future in as_completed(futures):  # each cell's trials as soon as it is done
            walk = futures[future]
            largest, trials = future.result()
            for impulse, ok, why, wall in trials:
                print(f"  adj {'on ' if walk.adjustment else 'off'} {walk.phase:8} {walk.direction_deg:5.0f}° "
                      f"seed {walk.seed} {impulse:6.2f} N·s: {'survived' if ok else why} ({wall:.0f} s wall)",
                      flush=True)  # fmt: skip
            key = (walk.adjustment, walk.phase, walk.direction_deg)
            envelope[key] = min(envelope.get(key, math.inf), largest)
    print("\nlargest impulse survived [N·s] (smallest over the seeds), by push direction [deg from +x, 90 = left]")
    print("| adjustment | phase | " + " | ".join(f"{d:g}°" for d in args.directions) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in args.directions) + " |")
    for mode, phase in itertools.product(modes, phases):
        row = " | ".join(f"{envelope[(mode, phase, d)]:.1f}" for d in args.directions)
        print(f"| {'on' if mode else 'off'} | {phase} | {row} |")
    if args.plot:
        _plot(args.plot, envelope, modes, phases, args.directions)


def _plot(path: str, envelope: dict, modes: list[bool], phases: list[str], directions: list[float]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="polar")
    order = sorted(directions)
    for mode, phase in itertools.product(modes, phases):
        angles = [math.radians(d) for d in order] + [math.radians(order[0])]
        radii = [envelope[(mode, phase, d)] for d in order] + [envelope[(mode, phase, order[0])]]
        ax.plot(angles, radii, "-o" if mode else "--o", label=f"adjustment {'on' if mode else 'off'}, {phase}")
    ax.set_title("largest push survived [N·s] at 2.4 km/h (0° forward, 90° left)")
    ax.legend(loc="lower left", fontsize=8, bbox_to_anchor=(-0.1, -0.15))
    fig.savefig(path, dpi=100, bbox_inches="tight")


if __name__ == "__main__":
    main()
