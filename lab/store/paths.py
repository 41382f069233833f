"""Where the toolkit keeps its data: ``$IDH_DATA_DIR``, else ``data/`` in the project checkout."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    """The data folder (created on first use): embedded MLflow store, run folders, logs."""
    path = Path(os.environ.get("IDH_DATA_DIR") or PROJECT_ROOT / "data").resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path


def runs_dir() -> Path:
    """Local working folders of trainings (checkpoints live here and in MLflow artifacts)."""
    path = data_dir() / "runs"
    path.mkdir(parents=True, exist_ok=True)
    return path
