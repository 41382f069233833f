"""The toolkit around the training core: CLI, run records, evaluation, sweeps, reports' inputs."""

import trainers  # noqa: F401  (first: it chooses MuJoCo's rendering backend before anything imports mujoco)
