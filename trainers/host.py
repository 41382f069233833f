"""The one conversion from the env's tensors to the host's numpy, for analysis code (gait meter, eval, replay)."""

from __future__ import annotations

import numpy as np
import torch


def to_host(x) -> np.ndarray:
    """``x`` as a numpy array on the host: a view of a CPU tensor's memory, a copy of another device's."""
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)
