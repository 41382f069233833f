"""The rooms of lab/ import one way (docs/layout.md): a room may import the rooms below it, never one above, and
the test finds a planted upward import."""

from __future__ import annotations

import ast
import os

from lab.store.paths import PROJECT_ROOT

# bottom to top, as docs/layout.md draws them: each room may import those before it
ROOMS = ("config", "store", "evaluation", "replay", "training", "reporting", "results", "sweep", "tools", "cli")


def upward_imports(lab_dir: str) -> list[str]:
    """'file: room -> module' for every import (at module level or in a function) of a lab module from a room above
    the importing one's."""
    rank = {room: i for i, room in enumerate(ROOMS)}
    found = []
    for root, _, files in os.walk(lab_dir):
        for name in sorted(files):
            if not name.endswith(".py"):
                continue
            path = os.path.join(root, name)
            parts = os.path.relpath(path, lab_dir).split(os.sep)
            if len(parts) < 2 or parts[0] not in rank:
                continue
            for node in ast.walk(ast.parse(open(path).read())):
                module = node.module if isinstance(node, ast.ImportFrom) else None
                if isinstance(node, ast.Import):
                    module = node.names[0].name
                if module and module.startswith("lab.") and module.split(".")[1] in rank \
                        and rank[module.split(".")[1]] > rank[parts[0]]:
                    found.append(f"{os.path.relpath(path, lab_dir)}: {parts[0]} -> {module}")
    return found


def test_no_room_of_lab_imports_a_room_above_it():
    assert upward_imports(str(PROJECT_ROOT / "lab")) == []


def test_a_planted_upward_import_is_found(tmp_path):
    lab = tmp_path / "lab"
    (lab / "store").mkdir(parents=True)
    (lab / "store" / "ok.py").write_text("from lab.config.io import config_hash\n")
    (lab / "store" / "bad.py").write_text("def f():\n    from lab.training.train import train\n    return train\n")
    assert upward_imports(str(lab)) == ["store/bad.py: store -> lab.training.train"]


def test_every_room_is_placed():
    rooms = {d for d in os.listdir(PROJECT_ROOT / "lab") if (PROJECT_ROOT / "lab" / d / "__init__.py").is_file()}
    assert rooms == set(ROOMS)

