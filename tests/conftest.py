"""Test setup: telemetry off, HOME-writing caches inside a temp dir, torch on one thread."""

from __future__ import annotations

import os
import tempfile

_HOME = tempfile.mkdtemp(prefix="idh-test-home-")
os.environ["HOME"] = _HOME
os.environ["MLFLOW_DISABLE_TELEMETRY"] = "true"
os.environ["RERUN_ANALYTICS"] = "false"
os.environ.setdefault("IDH_DATA_DIR", os.path.join(_HOME, "data"))

import torch  # noqa: E402

torch.set_num_threads(1)
