"""The offscreen renderer writes playable MP4 and GIF files (MUJOCO_GL=egl, no GPU)."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from bench.plant.plant import Plant
from bench.plant.render import frame_indices, render_trajectory
from bench.plant.trajectory import Trajectory


def test_frame_indices_pick_the_last_state_before_each_frame() -> None:
    assert frame_indices([0, 10_000_000, 40_000_000, 50_000_000], fps=50) == [0, 1, 2]  # frames at 0, 20, 40 ms


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_renders_a_playable_video(tmp_path: Path, suffix: str) -> None:
    plant = Plant()
    hold = plant.reset_standing()
    trajectory = Trajectory()
    for _ in range(6):
        trajectory.append(*plant.state()[:2])
        plant.run(50, hold)  # 20 ms apart
    trajectory.save(tmp_path / "t.npz")
    trajectory = Trajectory.load(tmp_path / "t.npz")
    path = tmp_path / f"stand{suffix}"
    frames = render_trajectory(trajectory, path, fps=50, width=160, height=120)
    assert frames == 6
    video = imageio.mimread(path)
    assert len(video) == 6 and video[0].shape == (120, 160, 3)
    assert np.std(video[0]) > 10  # a picture, not a blank frame
