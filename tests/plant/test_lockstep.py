"""The lockstep clock protocol, and determinism of the plant under it (in-process and through the socket)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from bench.plant.harness import PlantRunner, PlantWiring
from bench.plant.lockstep_master import FollowerDisconnected, LockstepMaster
from bench.plant.plant import Plant, PlantConfig
from canbus.lockstep_clock import TICK_NS, LockstepClock, Tick

REPO = Path(__file__).resolve().parents[2]


def _follower(path: str, name: str, ticks: list[Tick], stop_after: int | None = None) -> None:
    with LockstepClock(path, name) as clock:
        while (tick := clock.wait_tick()) is not None:
            ticks.append(tick)
            if stop_after is not None and len(ticks) == stop_after:
                return  # leaves without acking: a dead board
            clock.ack(f"{name}:{tick.k}".encode())


def _start(path: str, name: str, ticks: list[Tick], stop_after: int | None = None) -> threading.Thread:
    t = threading.Thread(target=_follower, args=(path, name, ticks, stop_after), daemon=True)
    t.start()
    return t


def test_ticks_carry_the_previous_acks_and_stop_ends_the_run(tmp_path: Path) -> None:
    path = str(tmp_path / "clock.sock")
    got: dict[str, list[Tick]] = {"a": [], "b": []}
    with LockstepMaster(path, ["a", "b"], timeout_s=10) as master:
        threads = [_start(path, n, got[n]) for n in got]
        master.wait_for_followers()
        for k in range(5):
            acks = master.tick(k, k * TICK_NS)
            assert acks == {"a": f"a:{k}".encode(), "b": f"b:{k}".encode()}
        master.stop()
        for t in threads:
            t.join(5)
            assert not t.is_alive()  # wait_tick returned None after STOP
    for name in got:
        assert [t.k for t in got[name]] == list(range(5))
        assert [t.t_ns for t in got[name]] == [k * 400_000 for k in range(5)]
        assert got[name][0].peers == {}
        assert got[name][3].peers == {"a": b"a:2", "b": b"b:2"}
    assert not os.path.exists(path)


def test_a_follower_leaves_and_its_restart_joins_at_the_announced_time(tmp_path: Path) -> None:
    """LEAVE instead of an ACK at tick 2, returning at tick 6: no ticks for it in between, the master holds tick 6
    until the restarted follower has joined (however late its process starts), and it gets ticks from 6 on."""
    path = str(tmp_path / "clock.sock")
    stay: list[Tick] = []
    first: list[int] = []
    again: list[Tick] = []
    opened: list[int] = []

    def dying() -> None:
        with LockstepClock(path, "board") as clock:
            while (tick := clock.wait_tick()) is not None:
                first.append(tick.k)
                if tick.k == 2:
                    clock.leave(6 * TICK_NS)
                    return
                clock.ack(b"x")

    def restarted() -> None:
        with LockstepClock(path, "board", join_at_ns=6 * TICK_NS) as clock:
            opened.append(clock.wait_admitted())  # here a board opens its transport
            clock.ready()
            while (tick := clock.wait_tick()) is not None:
                again.append(tick)
                clock.ack(b"y")

    with LockstepMaster(path, ["host", "board"], timeout_s=10, early=["host"]) as master:
        host = _start(path, "host", stay)
        threading.Thread(target=dying, daemon=True).start()
        master.wait_for_followers()
        for k in range(3):
            master.tick(k, k * TICK_NS, (k + 1) * TICK_NS)
        assert master.left == {"board": 6 * TICK_NS}
        for k in range(3, 5):
            assert set(master.tick(k, k * TICK_NS, (k + 1) * TICK_NS)) == {"host"}
        late = threading.Timer(0.3, lambda: threading.Thread(target=restarted, daemon=True).start())
        late.start()
        acks = master.tick(5, 5 * TICK_NS, 6 * TICK_NS)  # admits the joiner before the early host gets tick 6
        assert set(acks) == {"host"} and not master.left
        for k in range(6, 9):
            assert master.tick(k, k * TICK_NS, (k + 1) * TICK_NS if k < 8 else None) == {
                "host": f"host:{k}".encode(),
                "board": b"y",
            }
        master.stop()
        host.join(5)
    assert first == [0, 1, 2]
    assert opened == [6] and [t.k for t in again] == [6, 7, 8]
    assert [t.k for t in stay] == list(range(9))


def test_a_follower_that_disconnects_is_named(tmp_path: Path) -> None:
    path = str(tmp_path / "clock.sock")
    with LockstepMaster(path, ["good", "dead"], timeout_s=10) as master:
        threads = [_start(path, "good", []), _start(path, "dead", [], stop_after=3)]
        master.wait_for_followers()
        with pytest.raises(FollowerDisconnected, match="'dead'") as err:
            for k in range(10):
                master.tick(k, k * TICK_NS)
        assert err.value.follower == "dead"
        master.stop()
        threads[0].join(5)


def _final_state(seed: int, ticks: int = 200) -> tuple[np.ndarray, np.ndarray]:
    plant = Plant(PlantConfig(seed=seed))
    hold = plant.reset_standing()
    sensor_log = []
    for _ in range(ticks):
        r = plant.sample_sensors()
        sensor_log.append(np.concatenate([r.gyro, r.accel, r.foot_wrench["l"]]))
        plant.set_commands(hold.torque(plant.joint_positions(), plant.joint_velocities()))
        plant.advance_tick()
    return plant.data.qpos.copy(), np.array(sensor_log)


def test_same_seed_gives_identical_states_and_samples() -> None:
    (qa, sa), (qb, sb), (_, sc) = _final_state(7), _final_state(7), _final_state(8)
    assert np.array_equal(qa, qb) and np.array_equal(sa, sb)
    assert not np.array_equal(sa, sc)


def _socket_run(tmp_path: Path, seed: int, tag: str) -> np.ndarray:
    path = str(tmp_path / f"{tag}.sock")
    prefix = f"jbtest{os.getpid()}{tag}"
    plant = Plant(PlantConfig(seed=seed))
    plant.reset_standing()
    with PlantWiring(prefix) as wiring, LockstepMaster(path, ["boards"], timeout_s=30) as master:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tests.plant.pd_follower", path, prefix, "boards"],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )
        try:
            master.wait_for_followers()
            result = PlantRunner(plant, wiring, master, record_every=50).run_lockstep(250)
            assert proc.wait(timeout=30) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert result.ticks == 250 and len(result.trajectory) == 5
    return np.concatenate([np.ravel(q) for q in result.trajectory.qpos] + [plant.data.qpos])


def test_lockstep_through_the_socket_with_a_follower_process_is_deterministic(tmp_path: Path) -> None:
    a = _socket_run(tmp_path, seed=5, tag="a")
    b = _socket_run(tmp_path, seed=5, tag="b")
    assert np.array_equal(a, b)
    z0 = a[2]
    assert abs(a[-28 + 2] - z0) < 0.005  # the follower's PD from encoder counts really held the robot up
