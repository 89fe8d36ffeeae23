"""A lockstep follower standing in for all joint boards: PD hold from the encoder counts, through the regions.

``python -m tests.plant.pd_follower SOCKET REGION_PREFIX NAME``. Exits non-zero if the peers relayed by the
master are not its own ack of the previous tick.
"""

from __future__ import annotations

import sys

import numpy as np

from bench.plant.drive import DRIVES
from bench.plant.plant import standing_pose
from canbus.lockstep_clock import TICK_NS, LockstepClock
from firmware_emulator.wiring import BOARD_JOINTS, JOINT_NAMES, BoardWiring, region_name

KP, KD = 3000.0, 60.0


def main(socket_path: str, prefix: str, name: str) -> int:
    boards = {b: BoardWiring.attach(region_name(prefix, b), b) for b, joints in BOARD_JOINTS.items() if joints}
    q_ref = dict(zip(JOINT_NAMES, standing_pose(), strict=True))
    last_q: dict[str, np.ndarray] = {}
    with LockstepClock(socket_path, name) as clock:
        while (tick := clock.wait_tick()) is not None:
            if tick.k > 0 and tick.peers != {name: str(tick.k - 1).encode()}:
                return 3
            for board, wiring in boards.items():
                s = wiring.read_sensors()
                if s.t_ns != tick.t_ns:
                    return 4
                ratio = np.array([DRIVES[j].ratio for j in wiring.joints])
                q = s.encoder_counts * 2 * np.pi / (ratio * 2000)
                q_dot = (q - last_q.get(board, q)) / (TICK_NS * 1e-9)
                last_q[board] = q
                ref = np.array([q_ref[j] for j in wiring.joints])
                wiring.write_commands(KP * (ref - q) - KD * q_dot, np.ones(len(q), bool), tick.t_ns)
            clock.ack(str(tick.k).encode())
    for wiring in boards.values():
        wiring.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
