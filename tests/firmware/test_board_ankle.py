"""The ankle board's foot torque loop through CAN (section III-C, Fig. 6): a scripted host sends a rectangular foot
torque reference in ANKLE_TORQUE mode; the left foot stands on the MuJoCo plant, every other joint held by the
plant's PD, the knee (TORQUE in this mode) by the same PD's torque sent as its setpoint. And the swing foot:
without load the ankle holds the setpoint position."""

from __future__ import annotations

import numpy as np
import pytest

from bench.plant.plant import JOINT_INDEX, Plant, PlantConfig
from bench.plant.sensors import SensorConfig
from canbus.codec import BusCodec
from canbus.protocol import BoardCommand, BoardState, ControlMode
from firmware_emulator.board import STIFF_SOLE_DESIGN, Board
from firmware_emulator.wiring import BoardCommands

from .board_host import MATRIX, MS, TICK_NS, BoardBench

BOARD = "shank_l"
RISE_TIME_BOUND = 0.012  # s, 10-90 %: the stiff sole's loop is ~100 Hz, feedback comes every 2 ms
OVERSHOOT_BOUND = 0.40  # of the 2 ms samples the host sees, which carry ±1 N·m of encoder-velocity noise
TRACKING_TOLERANCE = 1.5  # N·m, mean error over a settled plateau (the body sways over the foot: see the report)


def foot_torque_reference(t: float) -> tuple[float, float]:
    """(T_x, T_y) N·m like Fig. 6: T_y 0 → +10 → −10, T_x 0 → −5."""
    ty = 0.0 if t < 0.2 else (10.0 if t < 0.45 else -10.0)
    tx = -5.0 if t >= 0.35 else 0.0
    return tx, ty


def run_foot_on_plant(duration: float = 0.7):
    """Returns feedback times (s), sole-centre (T_x, T_y) from FT frames, references, and the board."""
    plant = Plant(PlantConfig(seed=3, sensors=SensorConfig.ideal()))
    hold = plant.reset_standing()
    board = Board(MATRIX, BOARD)
    codec = BusCodec(MATRIX.buses[MATRIX.boards[BOARD].bus])
    joints = MATRIX.boards[BOARD].joints
    standing = hold.q_ref[[JOINT_INDEX[j] for j in joints]]
    inbox, forces, samples = [], {}, []
    start_k = 150  # boot is over: the host sets the mode, enables and sends setpoints
    for k in range(round(duration * 1e9 / TICK_NS) + start_k):
        t_ns = k * TICK_NS
        host = []
        if k == start_k:
            host.append(codec.encode("NMT", {"command": BoardCommand.SET_MODE, "node": 2, "mode": 4}))
        if k == start_k + 50:
            host.append(codec.encode("NMT", {"command": BoardCommand.ENABLE, "node": 2}))
        if k >= start_k and t_ns % MATRIX.host_cycle_ns == 0:
            host.append(codec.encode("SYNC", {"cycle": k // 5 % 65536}))
            tx, ty = foot_torque_reference((k - start_k) * TICK_NS * 1e-9)
            knee = hold.torque(plant.joint_positions(), plant.joint_velocities())[JOINT_INDEX[joints[0]]]
            for joint, q, torque in zip(joints, standing, (knee, ty, tx), strict=True):
                values = {"position": q, "velocity": 0.0, "torque": torque, "mode": int(ControlMode.ANKLE_TORQUE)}
                host.append(codec.encode(MATRIX.joints[joint].setpoint, values))
        out = board.step(t_ns, plant.sample_sensors().for_board(BOARD), inbox)
        inbox = host
        for frame in out.frames:
            decoded = codec.decode(frame)
            if decoded.name == "FT_FORCES_L":
                forces = decoded.signals
            elif decoded.name == "FT_TORQUES_L":
                s = decoded.signals
                h = STIFF_SOLE_DESIGN.sensor_height
                sole = (s["tx"] - h * forces["fy"], s["ty"] + h * forces["fx"])
                samples.append(((k - start_k) * TICK_NS * 1e-9, *sole))
        plant.set_commands(hold.torque(plant.joint_positions(), plant.joint_velocities()))
        if board.firmware.state == BoardState.ENABLED:
            plant.apply_board_commands({BOARD: BoardCommands(out.joint_torque, out.amplifier_enable)})
        plant.advance_tick()
    t, tx, ty = np.array(samples).T
    return t, tx, ty, board


def step_figures(t: np.ndarray, y: np.ndarray, t_step: float, before: float, after: float, settle: float):
    """10-90 % rise time (s) and overshoot (fraction of the step) of the step at ``t_step``."""
    seg = (t >= t_step) & (t < t_step + settle)
    ts, ys = t[seg] - t_step, (y[seg] - before) / (after - before)
    rise = ts[np.argmax(ys >= 0.9)] - ts[np.argmax(ys >= 0.1)]
    return rise, max(0.0, ys.max() - 1.0)


@pytest.fixture(scope="module")
def foot_run():
    return run_foot_on_plant()


def test_ankle_torque_loop_tracks_a_rectangular_foot_torque_on_the_plant(foot_run):
    t, tx, ty, board = foot_run
    assert board.in_contact and board.firmware.invalid_frames == 0
    figures = {
        "T_y 0 -> +10": step_figures(t, ty, 0.2, 0.0, 10.0, 0.25),
        "T_y +10 -> -10": step_figures(t, ty, 0.45, 10.0, -10.0, 0.25),
        "T_x 0 -> -5": step_figures(t, tx, 0.35, 0.0, -5.0, 0.1),
    }
    for name, (rise, overshoot) in figures.items():
        print(f"{name}: rise {rise * 1e3:.1f} ms, overshoot {overshoot * 100:.0f} %")
        assert rise < RISE_TIME_BOUND and overshoot < OVERSHOOT_BOUND, name
    for lo, hi, ref_x, ref_y in ((0.1, 0.2, 0.0, 0.0), (0.3, 0.35, 0.0, 10.0), (0.4, 0.45, -5.0, 10.0),
                                 (0.55, 0.7, -5.0, -10.0)):  # fmt: skip
        window = (t >= lo) & (t < hi)
        assert ty[window].mean() == pytest.approx(ref_y, abs=TRACKING_TOLERANCE), (lo, hi)
        assert tx[window].mean() == pytest.approx(ref_x, abs=TRACKING_TOLERANCE), (lo, hi)


def test_a_swing_foot_in_ankle_torque_mode_holds_the_setpoint_position_until_it_is_loaded():
    bench = BoardBench(BOARD, setpoint_mode=ControlMode.ANKLE_TORQUE)
    bench.run(0.06)
    bench.nmt(BoardCommand.SET_MODE, ControlMode.ANKLE_TORQUE)
    bench.run(0.03)
    bench.nmt(BoardCommand.ENABLE)
    target = 0.01  # rad: the host's swing-foot position; the torque field (foot torque) is ignored in the air
    bench.setpoints = {"knee_l": (0.0, 0.0, 0.0), "ankle_pitch_l": (target, 0.0, 8.0), "ankle_roll_l": (0.0, 0.0, -3.0)}
    bench.run(0.3)
    assert not bench.board.in_contact
    pitch = bench.frames("FEEDBACK_ANKLE_PITCH_L")[-1].signals
    assert pitch["position"] == pytest.approx(target, abs=3e-4)
    assert abs(bench.frames("FEEDBACK_ANKLE_ROLL_L")[-1].signals["position"]) < 3e-4
    bench.wrench = np.array([0.0, 0.0, 200.0, 0.0, 0.0, 0.0])  # touch-down: the loop takes over
    bench.run(0.01)
    assert bench.board.in_contact
    assert bench.board.controllers[1].mode == ControlMode.ANKLE_TORQUE
    assert bench.frames("FT_FORCES_L", bench.t_ns - 2 * MS)[-1].signals["fz"] == pytest.approx(200.0, abs=0.5)
