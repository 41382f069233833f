"""Resolved configs to and from JSON, their hash, and their flat form for MLflow params."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing

from lab.config.schema import TrainConfig


def to_json(cfg: TrainConfig) -> str:
    return json.dumps(cfg.to_dict(), indent=2, sort_keys=True)


def _build(cls, data):
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, hint = data[f.name], hints[f.name]
        if dataclasses.is_dataclass(hint):
            value = _build(hint, value)
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        kwargs[f.name] = value
    return cls(**kwargs)


# A key whose default changed what an older config meant: a stored config without it is read with the value
# the code had before the key existed, so old runs evaluate and resume under the physics they trained with.
LEGACY_DEFAULTS: dict[tuple[str, ...], object] = {
    ("env", "randomization", "material_combine"): "foot",  # before 2026-12-16 the draw was the contact's own
}


def from_json(text: str) -> TrainConfig:
    """Inverse of ``to_json``; keys missing from ``text`` take their defaults, or ``LEGACY_DEFAULTS``."""
    data = json.loads(text)
    for path, value in LEGACY_DEFAULTS.items():
        node = data
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict) and path[-1] not in node:
            node[path[-1]] = value
    return _build(TrainConfig, data)


def flatten(cfg: TrainConfig) -> dict[str, str]:
    """{"ppo.learning_rate": "0.001", ...} for MLflow params."""
    out: dict[str, str] = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else k, v)
        else:
            out[prefix] = json.dumps(value) if isinstance(value, (list, tuple)) else str(value)

    walk("", cfg.to_dict())
    return out


# config keys that name a run or its seed and change none of its numbers; a setup is every other key
NOT_SETUP_KEYS = ("env.seed", "run.seed", "run.config", "run.profile", "run.experiment")

# keys added after runs were trained, with the value that does what the code did before them: at that value a key
# stays out of the hash, so those runs keep their setup (a study reuses a teacher by its hash, lab/sweep/trial.py)
ADDED_KEYS = {
    "env.commands.protocol_share": "0.0",  # 2026-12-22: DAgger robots on the protocol (lab distill)
    "env.randomization.com_reveal_s": "0.0",  # 2026-12-24: the privileged COM ramped in after a spawn (lab distill)
}


def config_hash(cfg: TrainConfig) -> str:
    """sha256 (12 hex) of the resolved config without ``NOT_SETUP_KEYS`` (nor ``ADDED_KEYS`` at their old value): equal for the seeds of one setup,
    different for setups that differ in anything that shapes their numbers (threads, iterations, selection)."""
    flat = {k: v for k, v in flatten(cfg).items() if k not in NOT_SETUP_KEYS and ADDED_KEYS.get(k) != v}
    return hashlib.sha256(json.dumps(flat, sort_keys=True).encode()).hexdigest()[:12]
