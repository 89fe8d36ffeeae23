"""The plant: Johnnie's MuJoCo model, drives, sensors, the wiring to the boards and the lockstep master."""

import os

# Offscreen rendering on machines without a GPU (Mesa llvmpipe); MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")
