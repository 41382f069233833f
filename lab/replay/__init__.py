"""Seeing policies: Rerun recordings of rollouts or robot logs, reading a recording back, gait videos."""
