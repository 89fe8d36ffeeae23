"""A recorded sequence of plant states (times and MuJoCo qpos), the input of the renderer."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Trajectory:
    """States at integer-nanosecond times; ``qpos`` rows follow johnnie.xml's qpos layout."""

    times_ns: list[int] = field(default_factory=list)
    qpos: list[np.ndarray] = field(default_factory=list)

    def append(self, t_ns: int, qpos: np.ndarray) -> None:
        self.times_ns.append(int(t_ns))
        self.qpos.append(np.array(qpos, dtype=float))

    def __len__(self) -> int:
        return len(self.times_ns)

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, times_ns=np.array(self.times_ns, dtype=np.int64), qpos=np.array(self.qpos))

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        with np.load(path) as f:
            return cls([int(t) for t in f["times_ns"]], list(f["qpos"]))
