"""N simulations as K ``mujoco.batch.Batch`` shards, each stepped (with its actuator model) by its own thread.

With K = 1 this is one Batch using ``nthread`` threads. With K > 1 (K = 2 is the env's default) each
shard's Batch has nthread / K threads and each shard runs its decimation loop (actuator model + physics)
on its own Python thread, so the actuator model of one shard can overlap the physics of another. The
env staggers the shards (shard k starts its first actuator call after shard k-1's), so two nets do not
run at once. Measured (BENCHMARKS.md): on the 2-core AMD EPYC box K = 2 gives 3-4% more env steps/s
than K = 1 (flat and rough), on the earlier Intel box the same within +-2%; raw physics of two shards
is ~2-3% slower than one Batch. Every shard is a plain
Batch, so the layout never changes the physics; only the actuator net's float32 matmuls round
differently for other batch shapes (~1e-7 relative).

The backend interface the env sees (``WarpBatch`` has the same) is in torch tensors of the backend's own
memory: ``views`` and ``expand`` are ``torch.as_tensor`` of the Batch's bound arrays (CPU, float64, no copy);
the env copies the state it reads into its own (N, ...) tensors (``pull``) and writes rows back (``push``)
when it resets envs. Env ids (``split``, ``reset``, ``forward``) are host integer arrays.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import mujoco
import mujoco.batch
import numpy as np
import torch
from torch import Tensor


def _tensor_of(array: np.ndarray) -> Tensor:
    """A CPU tensor of ``array``'s memory. The output fields a Batch fills after each step (sensordata, xpos,
    xquat) are read-only numpy arrays, on which torch warns that writes are undefined: they are only read."""
    if array.flags.writeable:
        return torch.as_tensor(array)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return torch.as_tensor(array)


class ShardedBatch:
    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int, nshard: int = 1):
        nshard = max(1, min(nshard, nsim, nthread))
        bounds = np.linspace(0, nsim, nshard + 1).round().astype(int)
        self.nsim = nsim
        self.slices = [slice(int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:])]
        self.nthread = nthread
        per_shard = max(1, nthread // nshard)
        self.batches = [mujoco.batch.Batch(model, nsim=s.stop - s.start, nthread=per_shard) for s in self.slices]
        self._shard_of = np.repeat(np.arange(nshard), [s.stop - s.start for s in self.slices])
        self._pool = ThreadPoolExecutor(nshard - 1, thread_name_prefix="mj-shard") if nshard > 1 else None
        self.device = torch.device("cpu")  # where views / expand live: MuJoCo C's memory
        self._views: dict[str, list[Tensor]] = {}
        self._unstable_seen = np.zeros(nsim, dtype=np.int64)
        # Batch.bind of an output field (sensordata) makes a buffer that only later forward / step calls fill:
        # bound after the env's first reset + forward it read zeros (every foot at the origin) until the
        # first step. Binding the state the env reads up front makes that first forward land in it.
        for name in self.BOUND_FIELDS:
            self.views(name)

    BOUND_FIELDS = ("qpos", "qvel", "ctrl", "sensordata")

    UNSTABLE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                         mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)

    def unstable(self) -> np.ndarray:
        """(nsim,) bool: simulations MuJoCo found non-finite or huge (and reset itself) since the last call."""
        counts = np.concatenate([b.warning[:, [int(w) for w in self.UNSTABLE_WARNINGS], 1].sum(1)
                                 for b in self.batches])
        rose = counts > self._unstable_seen
        self._unstable_seen = counts
        return rose

    @property
    def nshard(self) -> int:
        return len(self.batches)

    def views(self, name: str) -> list[Tensor]:
        """Per-shard tensors of an MjData field (the Batch's live arrays, or the output copies it fills after
        each step / forward), bound once; writes to input fields (qpos, qvel, ctrl) reach the next step."""
        if name not in self._views:
            self._views[name] = [_tensor_of(b.bind(name)) for b in self.batches]
        return self._views[name]

    def expand(self, name: str) -> list[Tensor]:
        """Per-shard per-simulation tensors of a model field (``Batch.expand``'s arrays): writes reach the
        next step."""
        return [_tensor_of(b.expand(name)) for b in self.batches]

    def split(self, ids: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Group global env ids by shard: (shard, local ids, positions of those ids in ``ids``)."""
        ids = np.asarray(ids, dtype=np.int64)
        shard = self._shard_of[ids]
        out = []
        for k in np.unique(shard):
            sel = np.where(shard == k)[0]
            out.append((int(k), ids[sel] - self.slices[k].start, sel))
        return out

    def pull(self, name: str, out: Tensor) -> Tensor:
        """Copy a field of every shard into ``out`` (nsim, ...), on its own device and dtype."""
        for s, v in zip(self.slices, self.views(name)):
            out[s] = v
        return out

    def push(self, name: str, ids: np.ndarray, values: Tensor) -> None:
        """Write rows ``values`` (len(ids), ...) of a state field for global env ids."""
        views = self.views(name)
        for k, local, sel in self.split(ids):
            views[k][torch.as_tensor(local)] = values[torch.as_tensor(sel, device=values.device)].to(views[k])

    def reset(self, ids: np.ndarray, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> None:
        for k, local, _ in self.split(ids):
            self.batches[k].reset(local, stage=stage)

    def forward(self, ids: np.ndarray | None = None) -> None:
        if ids is None:
            for b in self.batches:
                b.forward()
            return
        for k, local, _ in self.split(ids):
            self.batches[k].forward(local)

    def parallel(self, fn: Callable[[int], None]) -> None:
        """Run fn(k) for every shard k, shard 0 on this thread, the others on the pool; re-raise errors."""
        futures = [self._pool.submit(fn, k) for k in range(1, self.nshard)] if self._pool else []
        try:
            fn(0)
        finally:
            for f in futures:
                f.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
