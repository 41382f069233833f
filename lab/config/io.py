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


def from_json(text: str) -> TrainConfig:
    """Inverse of ``to_json``."""
    return _build(TrainConfig, json.loads(text))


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


def config_hash(cfg: TrainConfig) -> str:
    """sha256 (12 hex) of the resolved config without the seed and run bookkeeping: equal for the seeds of one setup."""
    d = cfg.to_dict()
    d["env"].pop("seed", None)
    d.pop("run", None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]
