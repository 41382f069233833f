"""Generated blocks of a hand-written page: filled from the report's tables, and found stale when they differ."""

from __future__ import annotations

import pytest

from reports.generated_blocks import block_names, fill, stale
from trainers.errors import UserInputError

PAGE = """# Results

Prose a person wrote.

<!-- lab report: paper_rewards -->
old table
<!-- /lab report -->

More prose.

<!-- lab report: rewards -->
<!-- /lab report -->
"""
TABLES = {"paper_rewards": "| a | b |\n|---|---|\n| 1 | 2 |\n", "rewards": "| x |\n|---|\n| 3 |", "other": "z\n"}


def test_fill_replaces_only_the_blocks_and_a_filled_page_is_not_stale():
    filled = fill(PAGE, TABLES)
    assert block_names(filled) == ["paper_rewards", "rewards"]
    assert "old table" not in filled and "Prose a person wrote.\n" in filled and "More prose.\n" in filled
    assert "<!-- lab report: rewards -->\n| x |\n|---|\n| 3 |\n<!-- /lab report -->" in filled  # newline added
    assert stale(filled, TABLES) == [] and fill(filled, TABLES) == filled  # idempotent
    assert stale(PAGE, TABLES) == ["paper_rewards", "rewards"]
    typed = filled.replace("| 1 | 2 |", "| 1 | 2.0 |")  # a number typed over
    assert stale(typed, TABLES) == ["paper_rewards"]


@pytest.mark.parametrize("page, needle", [
    ("# no blocks\n", "has no generated block"),
    ("<!-- lab report: nosuch -->\nx\n<!-- /lab report -->\n", "block 'nosuch' names no table of the report"),
    ("<!-- lab report: rewards -->\nx\n<!-- lab report: other -->\ny\n<!-- /lab report -->\n", "is not closed"),
])
def test_a_page_without_blocks_or_with_a_bad_one_is_one_line(page, needle):
    with pytest.raises(UserInputError, match=needle) as err:
        fill(page, TABLES, "RESULTS.md")
    assert "\n" not in str(err.value)
