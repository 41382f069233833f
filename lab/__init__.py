"""The toolkit around the training core: CLI, run records, evaluation, sweeps, reports' inputs."""

import os

# MuJoCo picks its OpenGL backend when first imported: EGL renders without a display (lab/video.py). Set
# before anything imports mujoco; a caller's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")
