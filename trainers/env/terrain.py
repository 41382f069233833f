"""Terrain: a flat plane, or a rough heightfield of tiles in rows of rising difficulty, and its curriculum.

The rough terrain follows legged_gym's layout: ``levels`` rows (x) of rising difficulty times
``columns`` (y) of terrain types, each tile ``tile_size`` metres square, with a flat border around.
Tile types by column share (``mix``): legged_gym's smooth slope 0.1, rough slope 0.1, stairs up 0.35,
stairs down 0.25, discrete obstacles 0.2, or the paper's smooth and rough slopes (0.5 each). With difficulty d = level / levels in [0, 0.9]:
slope = 0.4 d, step height = 0.05 + 0.18 d (steps 0.31 m deep), obstacle height = 0.05 + 0.2 d,
rough-slope noise +-0.05 m. Every tile has a flat 2 m platform at its centre where robots spawn.
Stairs up: the platform is the pit and robots climb out; stairs down: the platform is the top.

Curriculum (legged_gym's rule): at a reset, a robot that walked farther than half a tile moves one
level up (past the top level it is sent to a random level); one that walked less than half the
distance its commands asked for moves one level down (not below 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import mujoco
import numpy as np
import torch
from torch import Tensor

from trainers.errors import UserInputError
from trainers.fields import AT_LEAST_ONE, FINITE, FLAG, NON_NEGATIVE, POSITIVE, UNIT, OneOf, check_fields
from trainers.robot.model import ROBOT_GROUP_CONTYPE, TERRAIN_CONTYPE

TERRAIN_TYPES = ("smooth_slope", "rough_slope", "stairs_up", "stairs_down", "discrete")
# Column shares of the tile types, by name: the paper's "smooth and rough terrains with 10 levels of
# progressive hardness" (slopes only), and legged_gym's default mix (60% stairs and obstacles).
TerrainKind = Literal["flat", "rough"]  # TerrainConfig.kind
TERRAIN_MIXES = {"paper": (0.5, 0.5, 0.0, 0.0, 0.0), "legged_gym": (0.1, 0.1, 0.35, 0.25, 0.2)}


@dataclass
class TerrainConfig:
    kind: TerrainKind = "flat"
    levels: Annotated[int, AT_LEAST_ONE] = 10
    columns: Annotated[int, AT_LEAST_ONE] = 10
    tile_size: Annotated[float, POSITIVE] = 8.0  # m
    border: Annotated[float, NON_NEGATIVE] = 4.0  # m of flat ground around the tiles
    horizontal_scale: Annotated[float, POSITIVE] = 0.1  # m per heightfield sample
    mix: Annotated[str, OneOf((*TERRAIN_MIXES, "custom"))] = "legged_gym"  # a name of TERRAIN_MIXES, or "custom" to use ``proportions``
    proportions: Annotated[tuple[float, ...], UNIT] = (0.1, 0.1, 0.35, 0.25, 0.2)  # shares of TERRAIN_TYPES when mix = custom
    platform: Annotated[float, NON_NEGATIVE] = 2.0  # m, flat square at each tile centre
    curriculum: Annotated[bool, FLAG] = True
    max_init_level: Annotated[int, NON_NEGATIVE] = 5
    seed: Annotated[int, NON_NEGATIVE] = 0
    foot_height_grid: Annotated[tuple[float, ...], FINITE] = (-0.1, 0.0, 0.1)  # m offsets of the 3x3 height samples per foot

    def shares(self) -> tuple[float, ...]:
        """Column shares of TERRAIN_TYPES: the named mix's, or ``proportions`` for mix = custom."""
        return self.proportions if self.mix == "custom" else TERRAIN_MIXES[self.mix]

    def validate(self) -> None:
        """One line for a field outside its declaration (``trainers.fields``) or shares that do not sum to 1."""
        check_fields(self, "env.terrain.")
        if len(self.proportions) != len(TERRAIN_TYPES) or abs(sum(self.proportions) - 1) > 1e-6:
            raise UserInputError(f"env.terrain.proportions must be {len(TERRAIN_TYPES)} shares summing to 1, got "
                                 f"{list(self.proportions)}")


def _tile_heights(kind: str, difficulty: float, n: int, scale: float, platform: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Heights (n, n) [m] of one tile of the given type and difficulty, platform at the centre."""
    c = (n - 1) / 2.0
    ij = np.arange(n)
    # Chebyshev distance from the tile centre [m], for pyramids
    dist = np.maximum(np.abs(ij[:, None] - c), np.abs(ij[None, :] - c)) * scale
    half_platform = platform / 2
    h = np.zeros((n, n))
    if kind in ("smooth_slope", "rough_slope"):
        slope = 0.4 * difficulty
        # pyramid: the centre platform is the top, ground falls away at `slope`
        h = -slope * np.clip(dist - half_platform, 0, None)
        h -= h.min()
        if kind == "rough_slope":
            h += rng.uniform(-0.05, 0.05, size=(n, n)).round(3)
    elif kind in ("stairs_up", "stairs_down"):
        step_h, step_w = 0.05 + 0.18 * difficulty, 0.31
        steps = np.floor(np.clip(dist - half_platform, 0, None) / step_w + (dist > half_platform))
        h = steps * step_h if kind == "stairs_up" else -steps * step_h
        h -= h.min()
    elif kind == "discrete":
        height = 0.05 + 0.2 * difficulty
        for _ in range(20):
            w, l = rng.integers(int(1 / scale), int(2 / scale), size=2)
            i, j = rng.integers(0, n - 1, size=2)
            h[i:i + w, j:j + l] = rng.choice([-height, height])
        h[dist <= half_platform] = 0.0
    return h


@dataclass
class Terrain:
    """The generated terrain: heights on a grid and the spawn origin of every tile."""

    cfg: TerrainConfig
    heights: np.ndarray | None = None  # (ny, nx) world heights [m]; None for the flat plane
    origin_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))  # world xy of heights[0, 0]
    tile_origins: np.ndarray = field(default_factory=lambda: np.zeros((1, 1, 3)))  # (levels, columns, 3)
    tile_types: list[str] = field(default_factory=lambda: ["flat"])
    _tables: dict = field(default_factory=dict, repr=False, compare=False)  # device -> heights as a tensor

    @classmethod
    def generate(cls, cfg: TerrainConfig) -> "Terrain":
        cfg.validate()
        if cfg.kind == "flat":
            return cls(cfg)
        rng = np.random.default_rng(cfg.seed)
        s = cfg.horizontal_scale
        n_tile = int(round(cfg.tile_size / s))
        n_border = int(round(cfg.border / s))
        nx = cfg.levels * n_tile + 2 * n_border  # x: levels
        ny = cfg.columns * n_tile + 2 * n_border  # y: types
        heights = np.zeros((ny, nx))
        cum = np.cumsum(cfg.shares())
        types = [TERRAIN_TYPES[int(np.searchsorted(cum, (col + 0.5) / cfg.columns))] for col in range(cfg.columns)]
        origins = np.zeros((cfg.levels, cfg.columns, 3))
        for level in range(cfg.levels):
            difficulty = level / cfg.levels
            for col in range(cfg.columns):
                tile = _tile_heights(types[col], difficulty, n_tile, s, cfg.platform, rng)
                y0, x0 = n_border + col * n_tile, n_border + level * n_tile
                heights[y0:y0 + n_tile, x0:x0 + n_tile] = tile
                cx, cy = (x0 + n_tile / 2) * s, (y0 + n_tile / 2) * s
                origins[level, col] = (cx, cy, tile[n_tile // 2, n_tile // 2])
        return cls(cfg, heights=heights, origin_xy=np.zeros(2), tile_origins=origins, tile_types=types)

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the floor (plane) or the heightfield geom to the spec."""
        common = dict(contype=TERRAIN_CONTYPE, conaffinity=ROBOT_GROUP_CONTYPE, friction=[1.0, 0.005, 0.0001])
        if self.heights is None:
            spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], **common)
            return
        ny, nx = self.heights.shape
        s = self.cfg.horizontal_scale
        lo, hi = float(self.heights.min()), float(self.heights.max())
        span = max(hi - lo, 1e-3)
        rx, ry = (nx - 1) * s / 2, (ny - 1) * s / 2
        spec.add_hfield(name="terrain", nrow=ny, ncol=nx, size=[rx, ry, span, 0.1],
                        userdata=((self.heights - lo) / span).ravel().tolist())
        spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain",
                                pos=[self.origin_xy[0] + rx, self.origin_xy[1] + ry, lo], **common)

    def height_at(self, xy: Tensor) -> Tensor:
        """Terrain height [m] at world points xy (..., 2), bilinear; 0 on the plane or off the grid."""
        if self.heights is None:
            return xy.new_zeros(xy.shape[:-1])
        H = self._height_table(xy.device)
        s = self.cfg.horizontal_scale
        ny, nx = H.shape
        fx = ((xy[..., 0] - float(self.origin_xy[0])) / s).clamp(0, nx - 1.000001)
        fy = ((xy[..., 1] - float(self.origin_xy[1])) / s).clamp(0, ny - 1.000001)
        ix, iy = fx.long(), fy.long()  # fx, fy >= 0: truncation is the floor
        tx, ty = fx - ix, fy - iy
        return ((1 - tx) * (1 - ty) * H[iy, ix] + tx * (1 - ty) * H[iy, ix + 1]
                + (1 - tx) * ty * H[iy + 1, ix] + tx * ty * H[iy + 1, ix + 1])

    def _height_table(self, device: torch.device) -> Tensor:
        """The height grid as a float64 tensor on ``device`` (made once per device)."""
        if device not in self._tables:
            self._tables[device] = torch.as_tensor(self.heights, dtype=torch.float64, device=device)
        return self._tables[device]


class TerrainCurriculum:
    """Per-env terrain level and column (tensors on ``device``); spawn origins; promotion and demotion at reset."""

    def __init__(self, terrain: Terrain, num_envs: int, rng: np.random.Generator, device: str | torch.device = "cpu"):
        self.terrain = terrain
        cfg = terrain.cfg
        self.enabled = terrain.heights is not None
        levels, columns = terrain.tile_origins.shape[:2]
        max_init = min(cfg.max_init_level, levels - 1) if cfg.curriculum else levels - 1
        level = rng.integers(0, max_init + 1, size=num_envs) if self.enabled else np.zeros(num_envs, int)
        self.level = torch.as_tensor(level, dtype=torch.int64, device=device)
        self.column = (torch.arange(num_envs, device=device) % columns) if self.enabled else torch.zeros_like(self.level)
        self._origins = torch.as_tensor(terrain.tile_origins, dtype=torch.float64, device=device)
        self.rng = rng

    def origins(self, ids: Tensor) -> Tensor:
        """Spawn origins (len(ids), 3) of the given envs."""
        return self._origins[self.level[ids], self.column[ids]]

    def update(self, ids: Tensor, walked: Tensor, commanded: Tensor) -> None:
        """Promote/demote envs ``ids`` given distance walked and distance commanded [m] this episode."""
        if not (self.enabled and self.terrain.cfg.curriculum) or len(ids) == 0:
            return
        levels = self.terrain.tile_origins.shape[0]
        up = walked > self.terrain.cfg.tile_size / 2
        down = (walked < 0.5 * commanded) & ~up
        lvl = self.level[ids] + up.long() - down.long()
        top = lvl >= levels
        redraw = self.rng.integers(0, levels, size=int(top.sum()))  # past the hardest row: a random level
        lvl[top] = torch.as_tensor(redraw, device=lvl.device)
        self.level[ids] = lvl.clamp(0, levels - 1)
