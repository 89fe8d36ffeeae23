"""One walking trial on the in-process harness, judged from the plant's ground truth: did the robot walk the gait?

The unit of ``johnnie-bench sweep``: a controller, a commanded speed and step length, and the delays of
the loop — the host's computation latency, the buses' bit rate, the orientation sensor's bandwidth. The harness
runs the very boards, host and bus timing of ``johnnie-bench run`` in one process (:mod:`bench.runner.in_process`), with
the plant's sensor noise and gear friction on.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

TICK_S = 400e-6
#: The base (pelvis) below this means the robot fell [m] (standing: 0.85 m).
FALL_HEIGHT = 0.6
#: A trial walked if the COM advanced at least this share of the reference's advance.
DISTANCE_SHARE = 0.8


@dataclass(frozen=True)
class TrialSettings:
    """controller: hold | impedance | computed-torque; speed [m/s]; step_length [m]; compute_ms: the host's
    computation latency [ms]; bitrate: of every bus [bit/s]; gyro_hz: orientation sensor bandwidth [Hz];
    gait_options: further gait options of the controller ((name, value) pairs, e.g. fast_walk's
    ``multibody_zmp``)."""

    controller: str
    speed: float
    step_length: float
    n_steps: int = 6
    compute_ms: float = 0.0
    bitrate: int = 1_000_000
    gyro_hz: float = 85.0
    seed: int = 1
    gait_options: tuple[tuple[str, bool], ...] = ()


@dataclass(frozen=True)
class TrialResult:
    settings: TrialSettings
    fell: bool
    distance: float  # COM advance along x [m]
    planned: float  # the reference COG's advance [m]
    sim_s: float
    wall_s: float

    @property
    def walked(self) -> bool:
        return not self.fell and self.distance >= DISTANCE_SHARE * self.planned

    def record(self) -> dict:
        return asdict(self.settings) | {
            "fell": self.fell,
            "distance": self.distance,
            "planned": self.planned,
            "walked": self.walked,
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
        }


def run_trial(settings: TrialSettings) -> TrialResult:
    """Run the trial to its end or to the fall."""
    from bench.plant.plant import PlantConfig
    from bench.plant.sensors import SensorConfig
    from bench.runner.in_process import InProcessBench
    from canbus.matrix import CommunicationMatrix
    from host_controller.host import Host, HostTiming
    from host_controller.host_process import make_controller
    from host_controller.inverse_kinematics import InverseKinematics

    gait = {"speed": settings.speed, "step_length": settings.step_length, "n_steps": settings.n_steps}
    gait |= dict(settings.gait_options)
    matrix = CommunicationMatrix.load()
    matrix = replace(matrix, buses={n: replace(b, bitrate=settings.bitrate) for n, b in matrix.buses.items()})
    controller = make_controller(settings.controller, gait, latency_ms=settings.compute_ms)
    host = Host(matrix, controller, HostTiming(modeled_compute_ns=round(settings.compute_ms * 1e6)))
    knee = float(InverseKinematics().stand(controller.gait).q[3])
    sensors = SensorConfig(gyro_bandwidth_hz=settings.gyro_hz)
    bench = InProcessBench(host, PlantConfig(seed=settings.seed, sensors=sensors), matrix=matrix, knee=knee)
    start_x = float(bench.plant.ground_truth().com[0])
    reference = controller.reference
    planned = float(reference.sample(reference.end_time).cog_position[0] - reference.sample(0.0).cog_position[0])
    started = time.perf_counter()
    fell = False
    # boards up (~0.2 s), the controller's blend into the standing pose, the gait, 1 s of standing after it
    ticks = round((0.25 + controller.settle_s + reference.end_time + 1.0) / TICK_S)
    for k in range(ticks):
        bench.tick()
        if k % 25 == 0 and bench.plant.ground_truth().base_position[2] < FALL_HEIGHT:
            fell = True
            break
    truth = bench.plant.ground_truth()
    return TrialResult(
        settings,
        fell,
        float(truth.com[0]) - start_x,
        planned,
        truth.t_ns * 1e-9,
        time.perf_counter() - started,
    )


def km_h(speed: float) -> float:
    return float(np.round(speed * 3.6, 2))
