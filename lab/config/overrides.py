"""`--set section.field=value` overrides on a dataclass config, typed by the field's current value."""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import typing

from trainers.errors import UserInputError


def _paths(obj, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        out += _paths(value, path + ".") if dataclasses.is_dataclass(value) else [path]
    return out


class _Refused(Exception):
    """A value that parses but is not allowed (its message is the one line to show)."""


def _parse(text: str, current, key: str):
    """Parse ``text`` as the type of ``current``; raise UserInputError naming key and expected type."""
    low = text.strip().lower()
    try:
        if isinstance(current, bool):
            if low in ("true", "1", "yes", "on"):
                return True
            if low in ("false", "0", "no", "off"):
                return False
            raise ValueError
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            value = float(text)
            if not math.isfinite(value):
                raise _Refused(f"--set {key}={text}: must be a finite number")
            return value
        if isinstance(current, tuple):
            items = json.loads(text) if text.strip().startswith("[") else [t for t in text.split(",") if t.strip()]
            kind = type(current[0]) if current else float
            if len(current) == 2 and kind in (int, float) and len(items) != 2:  # a (low, high) range or window
                raise _Refused(f"--set {key}={text}: expected 2 numbers like {list(current)}, got {len(items)}")
            return tuple(_parse(str(i), kind(), key) for i in items)
        if current is None or isinstance(current, str):
            return None if low in ("none", "null") and current is None else text
    except _Refused as refused:
        raise UserInputError(str(refused)) from None
    except (ValueError, json.JSONDecodeError):
        pass
    raise UserInputError(f"--set {key}={text}: expected {type(current).__name__} (current value {current!r})")


def _parse_field(text: str, obj, name: str, key: str):
    """Parse ``text`` for field ``name`` of dataclass ``obj``: typed by its current value, or for a
    ``T | None`` field (e.g. env.robot.joint_damping) by T, with none/null giving None."""
    hint = typing.get_type_hints(type(obj))[name]  # the declared type, without its Annotated declaration
    optional = [t for t in typing.get_args(hint) if t is not type(None)] if type(None) in typing.get_args(hint) else None
    current = getattr(obj, name)
    if optional is None:
        return _parse(text, current, key)
    if text.strip().lower() in ("none", "null"):
        return None
    base = optional[0]
    try:
        return _parse(text, base() if current is None and base in (float, int, bool) else current, key)
    except UserInputError:
        raise UserInputError(f"--set {key}={text}: expected {base.__name__} or none") from None


def _assign(chain: list, obj, name: str, value) -> None:
    """``obj.name = value``, where a frozen dataclass (e.g. env.sim, MuJoCo's options) is replaced in its
    parent by a copy with the new value."""
    while dataclasses.is_dataclass(obj) and obj.__dataclass_params__.frozen:
        value = dataclasses.replace(obj, **{name: value})
        obj, name = chain.pop()
    setattr(obj, name, value)


def apply_override(cfg, assignment: str) -> None:
    """Apply one ``a.b.c=value`` to ``cfg`` in place."""
    if "=" not in assignment:
        raise UserInputError(f"--set {assignment!r}: use KEY=VALUE, e.g. --set ppo.learning_rate=5e-4")
    key, text = assignment.split("=", 1)
    parts = key.strip().split(".")
    obj = cfg
    chain = []  # (dataclass, field name) from cfg down to obj: a frozen one is rebuilt, not assigned
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(obj, dict):  # e.g. env.rewards.weights.power=-1e-4
            if not last:
                break
            current = obj.get(part, 0.0)
            obj[part] = _parse(text, current, key)
            return
        if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
            break
        if last:
            _assign(chain, obj, part, _parse_field(text, obj, part, key))
            return
        chain.append((obj, part))
        obj = getattr(obj, part)
    close = difflib.get_close_matches(key, _paths(cfg), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else "; see `lab config show` for the keys"
    raise UserInputError(f"unknown config key {key!r}{hint}")
