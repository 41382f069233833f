"""N simulations as one MuJoCo Warp ``Data`` of N worlds, behind ``ShardedBatch``'s interface (env.backend=warp).

The state lives on warp's device and nowhere else: ``views`` and ``expand`` are torch tensors of the warp
arrays themselves (``warp.to_torch``, no copy), so the env's substep loop writes ctrl into the Data the next
``mujoco_warp.step`` reads, the randomizer writes the batched model fields (body_ipos, geom_friction,
geom_solref: one row per world) into the Model, and ``pull`` copies qpos, qvel and sensordata into the env's
tensors on the same device (float32 -> float64). On CUDA nothing crosses to the host in a policy step but the
contact-capacity check (two integers) and the env's ids of resets; on warp's CPU device the arrays are host
memory (how the tests run it).

Differences from ``mujoco.batch.Batch`` the env has to know about:
- ``forward(ids)``: mujoco_warp's forward runs every world; the sensordata of the other worlds is put back,
  so they keep MuJoCo's one-substep lag (their next step recomputes every derived field from the state);
- ``unstable()``: mujoco_warp does not reset a diverging world itself; non-finite states reach the env,
  which resets them (its finite check);
- contacts and constraint rows are preallocated (``nconmax`` per world, ``njmax`` per world); an overflow
  raises ``UserInputError`` naming the key to raise, at the next ``pull`` of sensordata.
Warp computes in float32, MuJoCo C in float64 (tests/test_warp_backend.py measures the difference).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import torch
from torch import Tensor

from trainers.errors import UserInputError

BATCHED_MODEL_FIELDS = ("body_ipos", "geom_friction", "geom_solref")  # what DomainRandomizer writes
STATE_FIELDS = ("qpos", "qvel", "ctrl", "sensordata")


def import_warp():
    """(warp, mujoco_warp), or one line naming the install command."""
    try:
        import warp

        warp.config.quiet = True  # before mujoco_warp initializes warp: no banner on every env build
        import mujoco_warp
    except ImportError as exc:
        raise UserInputError(f"env.backend=warp needs {exc.name}, which the CPU install leaves out; "
                             f"install the GPU extra: pip install '.[gpu]'") from None
    return warp, mujoco_warp


class _Shard:
    """What the env's substep loop calls ``batch.step()`` on."""

    def __init__(self, owner: "WarpBatch"):
        self._owner = owner

    def step(self) -> None:
        self._owner.step()

    def forward(self) -> None:
        self._owner.forward()


class WarpBatch:
    """``ShardedBatch``'s interface (one shard) over mujoco_warp (module doc)."""

    def __init__(self, model: mujoco.MjModel, nsim: int, device: str = "cpu", nconmax: int = 32, njmax: int = 128):
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        try:
            self.wp_device = wp.get_device(device)
        except (RuntimeError, ValueError) as exc:
            raise UserInputError(f"env.warp.device {device!r} is not a warp device here ({exc}); "
                                 f"use cpu, or cuda on a machine with a GPU") from None
        self.device = torch.device(wp.device_to_torch(self.wp_device))  # where views / expand live, as torch names it
        self.nsim, self.nshard, self.nthread = nsim, 1, 1
        self.slices = [slice(0, nsim)]
        self.batches = [_Shard(self)]
        self.nconmax, self.njmax = nconmax, njmax
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(model, batch_sizes={f: nsim for f in BATCHED_MODEL_FIELDS})
            self.d = mjw.make_data(model, nworld=nsim, nconmax=nconmax, njmax=njmax)
        self._views = {name: [wp.to_torch(getattr(self.d, name))] for name in STATE_FIELDS}
        self._model = {name: [wp.to_torch(getattr(self.m, name))] for name in BATCHED_MODEL_FIELDS}

    # ---------------------------------------------------------------------------- ShardedBatch's API
    def unstable(self) -> np.ndarray:
        """(nsim,) bool, all False: mujoco_warp leaves a diverging world's NaNs for the env to find."""
        return np.zeros(self.nsim, dtype=bool)

    def views(self, name: str) -> list[Tensor]:
        """[the torch tensor of a Data field (nsim, ...)], the warp array's own memory: ctrl written there is
        what the next step reads; qpos / qvel / sensordata (and any other field) are current after each step."""
        if name not in self._views:
            self._views[name] = [self._wp.to_torch(getattr(self.d, name))]
        return self._views[name]

    def expand(self, name: str) -> list[Tensor]:
        """[the torch tensor of a per-world model field (nsim, ...)], the Model's own memory."""
        if name not in self._model:
            raise KeyError(f"{name} is not a batched model field here ({', '.join(BATCHED_MODEL_FIELDS)})")
        return self._model[name]

    def split(self, ids: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        ids = np.asarray(ids, dtype=np.int64)
        return [(0, ids, np.arange(len(ids)))] if len(ids) else []

    def pull(self, name: str, out: Tensor) -> Tensor:
        """Copy field ``name`` of every world into ``out`` (nsim, ...), on its own device and dtype."""
        if name == "sensordata":
            self._check_capacity()
        out.copy_(self.views(name)[0])
        return out

    def push(self, name: str, ids: np.ndarray, values: Tensor) -> None:
        view = self.views(name)[0]
        view[torch.as_tensor(ids, device=view.device)] = values.to(view)

    def reset(self, ids: np.ndarray, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> None:
        """mj_resetData of worlds ``ids`` (``stage`` is Batch's option; warp's reset has none)."""
        mask = torch.zeros(self.nsim, dtype=torch.bool, device=self.device)
        mask[torch.as_tensor(ids, device=self.device)] = True
        with self._wp.ScopedDevice(self.wp_device):
            self._mjw.reset_data(self.m, self.d, reset=self._wp.from_torch(mask, dtype=self._wp.bool))

    def forward(self, ids: np.ndarray | None = None) -> None:
        """mj_forward of worlds ``ids`` (all when None); the others' sensordata is kept (module doc)."""
        sensordata = self.views("sensordata")[0]
        keep = None
        if ids is not None:
            others = torch.ones(self.nsim, dtype=torch.bool, device=self.device)
            others[torch.as_tensor(ids, device=self.device)] = False
            keep = (others, sensordata[others].clone())
        with self._wp.ScopedDevice(self.wp_device):
            self._mjw.forward(self.m, self.d)
        if keep is not None:
            sensordata[keep[0]] = keep[1]

    def step(self) -> None:
        """One physics step of every world."""
        with self._wp.ScopedDevice(self.wp_device):
            self._mjw.step(self.m, self.d)

    def parallel(self, fn: Callable[[int], None]) -> None:
        fn(0)

    def close(self) -> None:
        pass

    def _check_capacity(self) -> None:
        """One line when contacts or constraint rows overflowed their preallocation (module doc)."""
        nacon, nefc = int(self.d.nacon.numpy()[0]), int(self.d.nefc.numpy().max())
        if nacon > self.d.naconmax:
            raise UserInputError(f"MuJoCo Warp found {nacon} contacts, more than the {self.d.naconmax} allocated "
                                 f"({self.nconmax} a world); raise env.warp.nconmax")
        if nefc > self.njmax:
            raise UserInputError(f"MuJoCo Warp needed {nefc} constraint rows in one world, more than "
                                 f"env.warp.njmax = {self.njmax}; raise env.warp.njmax")
