"""What a config field may hold, declared beside the field: ``gamma: Annotated[float, Range(0, 1)] = 0.99``;
a field of a ``Literal[...]`` type (``actuator: Actuator = "net"``) declares its choices by its type.

Each declaration states a field's allowed values once; ``check_fields`` walks a whole (nested) dataclass
config and raises one ``UserInputError`` naming the first key whose value breaks its declaration. Checks that
relate two fields (a window inside another, a file that must exist) stay with the config's own ``validate``;
a field whose values are checked there, or that may hold anything, says so with ``Checked(why)``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import dataclass

from trainers.errors import UserInputError


@dataclass(frozen=True)
class Range:
    """A number, or every number of a tuple, in the interval from ``low`` to ``high``; an end marked open
    excludes its bound. ``pair``: a (low, high) tuple whose first element is not above its second."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    pair: bool = False

    def describe(self) -> str:
        """"lie in [0, 1)", "be > 0", "be a finite number"."""
        if self.low > -math.inf and self.high < math.inf:
            return (f"lie in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                    f"{')' if self.high_open else ']'}")
        if self.low > -math.inf:
            return f"be {'>' if self.low_open else '>='} {self.low:g}"
        if self.high < math.inf:
            return f"be {'<' if self.high_open else '<='} {self.high:g}"
        return "be a finite number"

    def problem(self, value) -> str | None:
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return f"must be a number, got {v!r}"
            if not math.isfinite(v):
                return f"must be finite, got {v}"
            if v < self.low or (self.low_open and v == self.low) or v > self.high or (self.high_open and v == self.high):
                where = "every element " if isinstance(value, tuple) else ""
                return f"{where}must {self.describe()}, got {_show(value)}"
        if self.pair and (len(values) != 2 or values[0] > values[1]):
            return f"must be a (low, high) pair with low <= high, got {_show(value)}"
        return None


@dataclass(frozen=True)
class OneOf:
    """One of a fixed set of names (or numbers)."""

    choices: tuple

    def problem(self, value) -> str | None:
        if isinstance(value, bool) or value not in self.choices:
            return f"must be one of {', '.join(map(str, self.choices))}, got {value!r}"
        return None


@dataclass(frozen=True)
class Flag:
    """true or false."""

    def problem(self, value) -> str | None:
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"


@dataclass(frozen=True)
class Checked:
    """A field with no range of its own: ``why`` says what may go there and which code checks it."""

    why: str

    def problem(self, value) -> str | None:
        return None


# the ranges that recur
POSITIVE = Range(0, low_open=True)
NON_NEGATIVE = Range(0)
UNIT = Range(0, 1)  # a share or probability, ends included
AT_LEAST_ONE = Range(1)
FINITE = Range()
FLAG = Flag()

CONSTRAINTS = (Range, OneOf, Flag, Checked)


def _show(value) -> str:
    return str(list(value)) if isinstance(value, tuple) else repr(value)


@functools.cache  # a class's annotations are evaluated once (typing.get_type_hints)
def declarations(cls) -> dict[str, object]:
    """{field name: its declaration} of a dataclass type; a field without one maps to None."""
    hints = typing.get_type_hints(cls, include_extras=True)
    out = {}
    for f in dataclasses.fields(cls):
        meta = getattr(hints[f.name], "__metadata__", ())
        out[f.name] = next((m for m in meta if isinstance(m, CONSTRAINTS)), None) or _literal(hints[f.name])
    return out


def _literal(hint) -> OneOf | None:
    """A ``Literal[...]`` field (also inside ``Annotated`` or ``| None``) declares its choices itself."""
    if typing.get_origin(hint) is typing.Annotated:
        hint = typing.get_args(hint)[0]
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = options[0] if len(options) == 1 else hint
    return OneOf(typing.get_args(hint)) if typing.get_origin(hint) is typing.Literal else None


def check_fields(config, prefix: str = "") -> None:
    """Raise UserInputError with one line for the first field of ``config`` (a dataclass, walked into nested
    dataclasses) whose value breaks its declaration; the line names the key and how to set it."""
    for name, rule in declarations(type(config)).items():
        value = getattr(config, name)
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(value):
            check_fields(value, key + ".")
            continue
        if value is None or rule is None:
            continue
        problem = rule.problem(value)
        if problem:
            raise UserInputError(f"{key} {problem}; set another value with --set {key}=...")


def undeclared(config, prefix: str = "") -> list[str]:
    """Keys of ``config``'s fields (nested) that declare nothing: the schema test wants none."""
    out = []
    for name, rule in declarations(type(config)).items():
        value = getattr(config, name)
        if dataclasses.is_dataclass(value):
            out += undeclared(value, f"{prefix}{name}.")
        elif rule is None:
            out.append(f"{prefix}{name}")
    return out
