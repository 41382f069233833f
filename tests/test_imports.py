"""The package's layering, from its source: no import circle among its modules (imports inside functions
included), trainers/ knows nothing of lab/, MLflow, Optuna or the CLI, and reports/ never imports lab/."""

from __future__ import annotations

import ast
import pathlib

from lab.store.paths import PROJECT_ROOT

PACKAGES = ("lab", "trainers", "reports")


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (PROJECT_ROOT / pkg).rglob("*.py"):
            name = ".".join(f.relative_to(PROJECT_ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = f
    return out


def _imports(f: pathlib.Path) -> set[str]:
    """Every module name ``f`` imports, at any depth of its code."""
    names = set()
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return names


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: {d for d in _imports(f) if d in mods and d != m} for m, f in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle, or None (depth-first search with the path on a stack)."""
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                return path[path.index(dep):] + [dep]
            if dep not in state:
                found = visit(dep, path + [dep])
                if found:
                    return found
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            found = visit(start, [start])
            if found:
                return found
    return None


def test_no_import_circle():
    assert _cycle(_graph()) is None, " -> ".join(_cycle(_graph()))


def test_the_cycle_finder_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_trainers_and_reports_stay_in_their_layers():
    for name, f in _modules().items():
        imported = _imports(f)
        if name.startswith("trainers"):
            bad = {i for i in imported if i.split(".")[0] in ("lab", "reports", "mlflow", "optuna", "argparse")}
            assert not bad, (name, bad)
        if name.startswith("reports"):
            bad = {i for i in imported if i.split(".")[0] in ("lab", "mlflow", "optuna")}
            assert not bad, (name, bad)


def test_lab_is_grouped_in_rooms_each_saying_what_it_holds():
    lab = PROJECT_ROOT / "lab"
    assert sorted(f.name for f in lab.glob("*.py")) == ["__init__.py"]  # every module lives in a room
    rooms = [d for d in lab.iterdir() if d.is_dir() and any(d.glob("*.py"))]
    assert {d.name for d in rooms} >= {"cli", "store", "training", "evaluation", "sweep", "replay", "reporting"}
    for room in rooms:
        tree = ast.parse((room / "__init__.py").read_text())
        assert ast.get_docstring(tree), f"lab/{room.name}/__init__.py says what the room holds"
