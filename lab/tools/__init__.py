"""Checks of the machine and the env: `lab env check` and `lab bench env`."""
