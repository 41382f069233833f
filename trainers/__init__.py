"""The training core: env, PPO with the ID head, student, actuator, robot model."""

import os

# MuJoCo picks its OpenGL backend when first imported, and this package is where it is first imported. EGL
# renders without a display (lab/replay/video.py); GLFW, its default, aborts the process when there is none. A
# caller's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")
