"""A live MuJoCo viewer on the running plant, for a desktop (``johnnie-bench run --viewer``).

A plant observer: MuJoCo's passive viewer window shows the plant's state, synchronised every ``every`` ticks
(30 frames per simulated second by default). On a machine without a display it fails at start with a clear
error instead of in the middle of a run.
"""

from __future__ import annotations

import os

from bench.plant.plant import Plant


class ViewerError(Exception):
    """No window can be opened (no display, no GL)."""


class LiveViewer:
    def __init__(self, plant: Plant, every: int = 83) -> None:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ViewerError("--viewer needs a desktop (no DISPLAY); use `johnnie-bench render LOG -o walk.mp4`")
        import mujoco.viewer  # imported only here: it needs GLFW and a display

        try:
            self.handle = mujoco.viewer.launch_passive(plant.model, plant.data)
        except Exception as exc:  # GLFW reports failures with several exception types
            raise ViewerError(f"--viewer: cannot open a window: {exc}") from exc
        self.every = every

    def __call__(self, plant: Plant) -> None:
        if plant.tick % self.every == 0 and self.handle.is_running():
            self.handle.sync()

    def close(self) -> None:
        self.handle.close()
