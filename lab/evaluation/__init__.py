"""Judging policies: loading a run's or an exported student's policy, rollouts under the paper's protocol,
robot logs (`lab eval`), the walk-check verdict and `lab bench learn`."""
