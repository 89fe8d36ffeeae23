"""The acceptance walks (20 steps at 2.4 km/h, curves, uneven ground, stopping) on the in-process lockstep
harness (all frames over the CAN timing models), judged from the plant's ground truth — never the host's estimate.

    .venv/bin/python benchmarks/walk_acceptance.py [scenario ...] [--ideal] [--jobs N]

Scenarios are the shipped TOML files (default: walk slow_walk curve uneven push). Per run it prints: fell or not
(base below ``[pass] min_base_height``), the base's lowest height, distance, the mean COM speed of the steady
part (single supports 2 … n − 1 of the reference timeline) against the command, the mean step length (advance
of a landing over the previous one, along the walking direction at that step), lateral drift (largest |y| of the
base; for curves the heading change instead), the largest ankle torque relative to its eq. 4 limit (|T_x|/(0.5·F_z·l_y),
|T_y|/(0.5·F_z·l_x) in the sole frame while F_z > 40 N, from the plant's contact wrenches), and the host's compute
time per cycle (median, max, from ``host.reports``), and how many swing feet met the ground early and landed
where they were (impedance_walk: ``early_touch_downs``; 0: none did). ``--ideal``: sensor noise and gear friction
off.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

DEFAULT = ("walk", "slow_walk", "curve", "uneven", "push")
CONTACT_FZ = 40.0
TICK_S = 400e-6


@dataclass
class Result:
    name: str
    fell: bool
    base_min: float
    distance: float
    speed: float
    command: float
    step_length: float
    command_step: float
    drift: float
    turn: float
    ankle_ratio: tuple[float, float]
    compute_ms: tuple[float, float]
    touch_downs: int
    wall_s: float
    sim_s: float
    passed: dict[str, bool]


def run(name: str, ideal: bool = False) -> Result:
    from bench.plant.drive import GearFriction
    from bench.plant.plant import PlantConfig
    from bench.plant.sensors import SensorConfig
    from bench.plant.terrain import TerrainBox
    from bench.runner import scenario as scenarios
    from bench.runner.in_process import InProcessBench
    from canbus.matrix import CommunicationMatrix
    from firmware_emulator.wiring import JOINT_NAMES
    from host_controller.gait_parameters import GaitParameters
    from host_controller.host import Host
    from host_controller.impedance_walk import ImpedanceWalkController

    sc = scenarios.load(name)
    gait_table = dict(sc.gait)
    if "ground_heights" in gait_table:
        gait_table["ground_heights"] = tuple(gait_table["ground_heights"])
    gait = GaitParameters(**gait_table)
    controller = ImpedanceWalkController(gait)
    host = Host(CommunicationMatrix.load(), controller)
    ideal = ideal or sc.plant.get("ideal_sensors", False)
    terrain = tuple(TerrainBox(**box) for box in sc.plant.get("terrain", ()))
    from bench.plant.perturbation import ModelPerturbation

    perturb = sc.plant.get("perturb")
    config = PlantConfig(
        seed=sc.seed,
        sensors=SensorConfig.ideal() if ideal else SensorConfig(),
        terrain=terrain,
        perturbation=None if perturb is None else ModelPerturbation(perturb["share"], perturb.get("seed", sc.seed)),
    )
    bench = InProcessBench(host, config, knee=sc.plant.get("knee", float(controller.stand_q[3])))
    plant = bench.plant
    if ideal or not sc.plant.get("gear_friction", True):
        for joint in JOINT_NAMES:
            plant.set_gear_friction(joint, GearFriction(0.0, 0.0))
    for p in sc.pushes:
        plant.push(p.body, p.force, round(p.duration_s * 1e9), round(p.start_s * 1e9))
    min_height = sc.passing.get("min_base_height", 0.6)
    sole_sites = {s: plant.contacts.sole_site[s] for s in ("l", "r")}
    samples, ratios, landings = [], [0.0, 0.0], []
    loaded = {"l": True, "r": True}
    fell = False
    started = time.perf_counter()
    for k in range(round(sc.duration_s / TICK_S)):
        bench.tick()
        if k % 5:
            continue
        gt = plant.ground_truth()
        q = gt.base_quaternion
        yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        samples.append((gt.t_ns * 1e-9, *gt.com, *gt.base_position, yaw))
        for s in ("l", "r"):
            foot = gt.feet[s]
            fz = float(foot.force[2])
            rot = plant.data.site_xmat[sole_sites[s]].reshape(3, 3)
            if fz > CONTACT_FZ:
                tx, ty, _ = rot.T @ foot.torque
                tx_max, ty_max = gait.foot.torque_limits(fz)
                ratios[0] = max(ratios[0], abs(tx) / tx_max)
                ratios[1] = max(ratios[1], abs(ty) / ty_max)
                if not loaded[s]:
                    landings.append((gt.t_ns * 1e-9, s, plant.data.site_xpos[sole_sites[s]].copy(), yaw))
            loaded[s] = fz > CONTACT_FZ
        if gt.base_position[2] < min_height:
            fell = True
            break
    wall = time.perf_counter() - started
    data = np.array(samples)
    t = data[:, 0]
    gait_start = controller.gait_start_ns * 1e-9
    ref = controller.reference
    n_single = len(ref.plan) - 2
    t_a = gait_start + ref.single_support_start(min(2, n_single - 1))
    t_b = gait_start + ref.single_support_start(max(n_single - 2, 1))
    speed = float("nan")
    if not fell and t_b > t_a:
        ia, ib = np.searchsorted(t, [t_a, t_b])
        ib = min(ib, len(t) - 1)
        if gait.turn_per_step == 0.0:
            speed = float(np.linalg.norm(data[ib, 1:3] - data[ia, 1:3]) / (t[ib] - t[ia]))
        else:  # along the curve: COM path with the two-step lateral sway averaged out
            xy = _smooth(data[ia : ib + 1, 1:3], round(2 * gait.step_duration / (t[1] - t[0])))
            path = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
            speed = path / (t[ib] - t[ia] - 2 * gait.step_duration)
    # A foot that touches down more than once before the other lands (a scuff in the swing, a bounce) counts
    # once, at its last touchdown.
    landings = [a for a, b in itertools.pairwise([*landings, (0.0, "", None, 0.0)]) if a[1] != b[1]]
    advances = []
    for (_, _, p0, y0), (_, _, p1, _) in itertools.pairwise(landings):
        advances.append(float(np.array([math.cos(y0), math.sin(y0)]) @ (p1 - p0)[:2]))
    regular = advances[1:-1]  # the first and the closing step are half steps
    reports = [r.compute_ns for r in host.reports if r.compute_ns]
    compute = (float(np.median(reports)) * 1e-6, float(np.max(reports)) * 1e-6) if reports else (0.0, 0.0)
    distance = float(data[-1, 1] - data[0, 1])
    drift = float(np.max(np.abs(data[:, 5])))
    base_min = float(np.min(data[:, 6]))
    turn = float(data[-1, 7] - data[0, 7])
    command = gait.step_length / gait.step_duration
    crit = sc.passing
    passed = {"upright": not fell}
    if "min_distance" in crit:
        passed["distance"] = distance >= crit["min_distance"]
    if "max_lateral_drift" in crit:
        passed["drift"] = drift <= crit["max_lateral_drift"]
    if "speed_tolerance" in crit:
        passed["speed"] = abs(speed / command - 1.0) <= crit["speed_tolerance"]
    if "min_turn" in crit:
        passed["turn"] = turn >= crit["min_turn"]
    return Result(
        name + (" (ideal)" if ideal else ""),
        fell,
        base_min,
        distance,
        speed,
        command,
        float(np.mean(regular)) if regular else float("nan"),
        gait.step_length,
        drift,
        turn,
        (ratios[0], ratios[1]),
        compute,
        controller.early_touch_downs,
        wall,
        float(t[-1]),
        passed,
    )


def _smooth(xy: np.ndarray, window: int) -> np.ndarray:
    """Moving average over ``window`` samples (1: unchanged)."""
    if window <= 1:
        return xy
    kernel = np.ones(window) / window
    return np.column_stack([np.convolve(xy[:, i], kernel, mode="valid") for i in range(xy.shape[1])])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=list(DEFAULT))
    ap.add_argument("--ideal", action="store_true", help="sensor noise and gear friction off")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    from bench.runner import scenario as scenarios

    for name in args.scenarios:  # a scenario that does not load: its error, before any walk starts
        try:
            scenarios.load(name)
        except scenarios.ScenarioError as exc:
            ap.error(str(exc))
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run, args.scenarios, [args.ideal] * len(args.scenarios)))
    print(
        f"{'run':18} {'fell':5} {'z min':>6} {'dist m':>7} {'speed m/s':>10} {'cmd':>6} {'err %':>6} {'step m':>7} "
        f"{'drift m':>8} {'turn °':>7} {'Tx/lim':>7} {'Ty/lim':>7} {'host ms med/max':>16} "
        f"{'early':>5} {'sim s':>6} {'wall s':>7}  pass"
    )
    for r in results:
        err = 100 * (r.speed / r.command - 1) if r.speed == r.speed else float("nan")
        verdict = "PASS" if all(r.passed.values()) else "FAIL " + ",".join(k for k, v in r.passed.items() if not v)
        print(
            f"{r.name:18} {'yes' if r.fell else 'no':5} {r.base_min:6.3f} {r.distance:7.3f} {r.speed:10.3f} "
            f"{r.command:6.3f} {err:6.1f} "
            f"{r.step_length:7.3f} {r.drift:8.3f} {math.degrees(r.turn):7.1f} {r.ankle_ratio[0]:7.2f} "
            f"{r.ankle_ratio[1]:7.2f} {r.compute_ms[0]:7.3f}/{r.compute_ms[1]:<8.3f} {r.touch_downs:5d} "
            f"{r.sim_s:6.1f} {r.wall_s:7.1f}  "
            f"{verdict}"
        )


if __name__ == "__main__":
    main()
