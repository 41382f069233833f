"""Generated blocks in a hand-written Markdown page (RESULTS.md): the prose is typed, the numbers never are.

A block is the text between a marker line naming a table of the report bundle (`lab report --all`) and the
closing marker::

    <!-- lab report: paper_rewards -->
    ...the bundle's paper_rewards.md, exactly...
    <!-- /lab report -->

``fill`` puts each named table's text between its markers; ``stale`` names the blocks whose text differs from
the tables (what a test, or `lab report --check-md`, refuses).
"""

from __future__ import annotations

import re

from trainers.errors import UserInputError

OPEN = "<!-- lab report: {name} -->"
CLOSE = "<!-- /lab report -->"
_BLOCK = re.compile(r"^<!-- lab report: ([A-Za-z0-9_]+) -->\n(.*?)^<!-- /lab report -->$", re.S | re.M)


def block_names(page: str) -> list[str]:
    """The tables the page's blocks name, in order."""
    return [m.group(1) for m in _BLOCK.finditer(page)]


def _check(page: str, tables: dict[str, str], where: str) -> None:
    names = block_names(page)
    if not names:
        raise UserInputError(f"{where} has no generated block; mark one with a line {OPEN.format(name='NAME')}, the "
                             f"table, and a line {CLOSE}")
    unknown = [n for n in names if n not in tables]
    if unknown:
        raise UserInputError(f"{where}: block {unknown[0]!r} names no table of the report; known: "
                             f"{', '.join(sorted(tables))}")
    if page.count("<!-- lab report:") != len(names) or page.count(CLOSE) != len(names):
        raise UserInputError(f"{where}: a block marker is not closed (each {OPEN.format(name='NAME')} needs its own "
                             f"{CLOSE} line)")


def fill(page: str, tables: dict[str, str], where: str = "the page") -> str:
    """``page`` with each block's text replaced by its table's (``tables``: name -> Markdown, ending in a newline)."""
    _check(page, tables, where)
    return _BLOCK.sub(lambda m: f"{OPEN.format(name=m.group(1))}\n{_ending(tables[m.group(1)])}{CLOSE}", page)


def stale(page: str, tables: dict[str, str], where: str = "the page") -> list[str]:
    """The names of the page's blocks whose text is not their table's."""
    _check(page, tables, where)
    return [m.group(1) for m in _BLOCK.finditer(page) if m.group(2) != _ending(tables[m.group(1)])]


def _ending(text: str) -> str:
    return text if text.endswith("\n") else text + "\n"
