"""A run's configuration: the typed schema, the profiles and configurations (presets), `--set` overrides,
JSON and the config hash (io), and the rsl-rl dict a run hands the runner (rsl)."""
