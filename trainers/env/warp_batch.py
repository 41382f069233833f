"""N simulations as one MuJoCo Warp ``Data`` of N worlds, behind ``ShardedBatch``'s interface (env.backend=warp).

The env reads and writes numpy arrays (qpos, qvel, ctrl, sensordata and the randomized model fields); this
class keeps one host array per field and moves it to or from warp's device where the env's use needs it:
- every physics step (``shard.step()``): ctrl to the device, ``mujoco_warp.step``, qpos and qvel back;
- sensordata back on ``pull`` (the env reads it once a policy step);
- the randomized model fields (body_ipos, geom_friction, geom_solref: one row per world, warp's batched
  model arrays) to the device on ``model_changed()``, which the randomizer calls after writing them.
On warp's CPU device a warp array and its ``numpy()`` share memory, so every transfer is a no-op; on CUDA
each is one copy of (N, field) float32 (ctrl, qpos and qvel 4 times a policy step). The env's own logic
(actuator net, rewards, observations, resets) stays on the host: this is the physics half of issue 14,
not yet its torch port.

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
            self.device = wp.get_device(device)
        except (RuntimeError, ValueError) as exc:
            raise UserInputError(f"env.warp.device {device!r} is not a warp device here ({exc}); "
                                 f"use cpu, or cuda on a machine with a GPU") from None
        self.nsim, self.nshard, self.nthread = nsim, 1, 1
        self.slices = [slice(0, nsim)]
        self.batches = [_Shard(self)]
        self.nconmax, self.njmax = nconmax, njmax
        self._aliased = self.device.is_cpu  # host arrays are the device arrays
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model, batch_sizes={f: nsim for f in BATCHED_MODEL_FIELDS})
            self.d = mjw.make_data(model, nworld=nsim, nconmax=nconmax, njmax=njmax)
        self._host = {name: getattr(self.d, name).numpy() for name in STATE_FIELDS}
        self._model_host = {name: getattr(self.m, name).numpy() for name in BATCHED_MODEL_FIELDS}

    # -------------------------------------------------------------------------------- host <-> device
    def _to_device(self, names, model: bool = False) -> None:
        if self._aliased:
            return
        src, dst = (self._model_host, self.m) if model else (self._host, self.d)
        for name in names:
            getattr(dst, name).assign(src[name])

    def _from_device(self, names) -> None:
        if self._aliased:
            return
        for name in names:
            self._host[name][:] = getattr(self.d, name).numpy()

    # ---------------------------------------------------------------------------- ShardedBatch's API
    def unstable(self) -> np.ndarray:
        """(nsim,) bool, all False: mujoco_warp leaves a diverging world's NaNs for the env to find."""
        return np.zeros(self.nsim, dtype=bool)

    def views(self, name: str) -> list[np.ndarray]:
        """[the host array of a Data field (nsim, ...)]: ctrl written there reaches the device at the next step,
        qpos / qvel are current after every step, sensordata after ``pull``; other fields (bench env's
        qacc_warmstart, time) are current on warp's CPU device, and on CUDA as of this call and ``upload``."""
        if name not in self._host:
            self._host[name] = getattr(self.d, name).numpy()
        return [self._host[name]]

    def upload(self, names) -> None:
        """Host arrays of ``views`` fields ``names`` were written outside the env's own path: copy them to the
        device (a no-op on warp's CPU device, where they are the device's memory)."""
        self._to_device(names)

    def expand(self, name: str) -> list[np.ndarray]:
        """[the host array of a per-world model field (nsim, ...)]; written ones reach the device on
        ``model_changed()``."""
        if name not in self._model_host:
            raise KeyError(f"{name} is not a batched model field here ({', '.join(BATCHED_MODEL_FIELDS)})")
        return [self._model_host[name]]

    def model_changed(self) -> None:
        """The arrays of ``expand`` were written: copy them to the device."""
        self._to_device(BATCHED_MODEL_FIELDS, model=True)

    def split(self, ids: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        ids = np.asarray(ids, dtype=np.int64)
        return [(0, ids, np.arange(len(ids)))] if len(ids) else []

    def pull(self, name: str, out: np.ndarray) -> np.ndarray:
        if name == "sensordata":
            self._from_device(("sensordata",))
            self._check_capacity()
        out[:] = self._host[name]
        return out

    def push(self, name: str, ids: np.ndarray, values: np.ndarray) -> None:
        self._host[name][ids] = values
        self._to_device((name,))

    def reset(self, ids: np.ndarray, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> None:
        """mj_resetData of worlds ``ids`` (``stage`` is Batch's option; warp's reset has none)."""
        mask = np.zeros(self.nsim, dtype=bool)
        mask[ids] = True
        with self._wp.ScopedDevice(self.device):
            self._mjw.reset_data(self.m, self.d, reset=self._wp.array(mask, dtype=bool))
        self._from_device(STATE_FIELDS)

    def forward(self, ids: np.ndarray | None = None) -> None:
        """mj_forward of worlds ``ids`` (all when None); the others' sensordata is kept (module doc)."""
        keep = None
        if ids is not None:
            self._from_device(("sensordata",))
            others = np.ones(self.nsim, dtype=bool)
            others[ids] = False
            keep = (others, self._host["sensordata"][others].copy())
        with self._wp.ScopedDevice(self.device):
            self._mjw.forward(self.m, self.d)
        self._from_device(("sensordata",))
        if keep is not None:
            self._host["sensordata"][keep[0]] = keep[1]
            self._to_device(("sensordata",))

    def step(self) -> None:
        """One physics step of every world."""
        self._to_device(("ctrl",))
        with self._wp.ScopedDevice(self.device):
            self._mjw.step(self.m, self.d)
        self._from_device(("qpos", "qvel"))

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
