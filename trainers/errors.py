"""The error type for bad user input (config, files, robot models): the CLI prints its message as one line; and the
one line that names any error in a tag, a trial record or another message."""

from __future__ import annotations

import re


class UserInputError(ValueError):
    """Bad input from the user; the message names the problem and the fix."""


def first_line(exc: BaseException, limit: int = 160) -> str:
    """The error's first line without colour codes, cut at a word boundary before ``limit`` characters."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).strip()  # torch colours parts of its messages
    if not text:
        return type(exc).__name__
    line = text.splitlines()[0]
    return line if len(line) <= limit else line[:limit].rsplit(" ", 1)[0] + " ..."
