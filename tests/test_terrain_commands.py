"""Terrain heights and curriculum, and the command generator."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from trainers.env.commands import CommandGenerator
from trainers.env.config import CommandConfig
from trainers.env.scene import compile_scene
from trainers.env.terrain import (
    TERRAIN_TYPES,
    Terrain,
    TerrainConfig,
    TerrainCurriculum,
)
from trainers.robot.model import ContactOptions


@pytest.fixture(scope="module")
def rough():
    return Terrain.generate(TerrainConfig(kind="rough", levels=4, columns=5, tile_size=4.0, border=1.0))


def test_sampler_matches_mujoco_heightfield(rough):
    scene = compile_scene(None, ContactOptions(), rough)
    m, d = scene.model, mujoco.MjData(scene.model)
    mujoco.mj_forward(m, d)
    terrain_geom = m.geom("terrain").id
    rng = np.random.default_rng(0)
    pts = rng.uniform(1.5, 16.0, (40, 2))
    errs = []
    for p in pts:
        gid = np.array([-1], dtype=np.int32)
        dist = mujoco.mj_ray(m, d, np.array([p[0], p[1], 10.0]), np.array([0, 0, -1.0]), None, 1, -1, gid)
        assert gid[0] == terrain_geom
        errs.append(10.0 - dist - float(rough.height_at(torch.as_tensor(p))))
    # MuJoCo triangulates each cell, the sampler is bilinear: equal at samples, close between them
    assert np.median(np.abs(errs)) < 0.01 and np.max(np.abs(errs)) < 0.06


def test_tiles_by_type_and_difficulty(rough):
    assert set(rough.tile_types) <= set(TERRAIN_TYPES) and len(rough.tile_types) == 5
    h, s = rough.heights, 0.1
    # each tile's centre platform is flat; harder levels have taller features
    spans = []
    for level in range(4):
        x0 = int((1.0 + level * 4.0) / s)
        col = rough.tile_types.index("stairs_up")
        y0 = int((1.0 + col * 4.0) / s)
        tile = h[y0:y0 + 40, x0:x0 + 40]
        centre = tile[15:25, 15:25]
        assert np.ptp(centre) == 0.0
        spans.append(np.ptp(tile))
    assert spans == sorted(spans) and spans[0] > 0
    # stairs: step height 0.05 + 0.18 d at level 1 of 4 (d = 0.25) -> 0.095 m per step
    x0, y0 = int((1.0 + 4.0) / s), int((1.0 + rough.tile_types.index("stairs_up") * 4.0) / s)
    steps = np.unique(np.round(h[y0 + 20, x0:x0 + 40], 6))
    np.testing.assert_allclose(np.diff(steps), 0.095, atol=1e-9)


def test_flat_terrain_is_a_plane():
    flat = Terrain.generate(TerrainConfig(kind="flat"))
    assert flat.heights is None and flat.height_at(torch.zeros((3, 2))).tolist() == [0, 0, 0]
    with pytest.raises(ValueError, match="terrain.kind"):
        Terrain.generate(TerrainConfig(kind="bumpy"))


def test_curriculum_promotes_far_walkers_and_demotes_short_ones(rough):
    cur = TerrainCurriculum(rough, 4, np.random.default_rng(0))
    cur.level[:] = torch.tensor([1, 1, 1, 3])
    ids = torch.arange(4)
    # tile 4 m: > 2 m walked -> up; < half of commanded -> down; in between -> stay; top level -> random
    cur.update(ids, walked=torch.tensor([2.5, 0.5, 1.5, 3.0]), commanded=torch.tensor([4.0, 4.0, 2.0, 4.0]))
    assert cur.level[:3].tolist() == [2, 0, 1]
    assert 0 <= cur.level[3] <= 3
    np.testing.assert_allclose(cur.origins(torch.tensor([0]))[0, :2], rough.tile_origins[2, int(cur.column[0]), :2])


def test_paper_protocol_commands():
    gen = CommandGenerator(CommandConfig(mode="protocol"), 2, 0.02, np.random.default_rng(0))
    gen.reset(torch.arange(2))
    seen = []
    for _ in range(750):  # 15 s
        seen.append(float(gen.commands[0, 0]))
        gen.step()
    seen = np.array(seen)
    assert seen[0] == 0.6 and seen[249] == 0.6 and seen[250] == -0.6 and seen[499] == -0.6 and seen[500] == 0.6
    assert set(np.unique(seen)) == {-0.6, 0.6}


def test_random_commands_in_ranges_and_resampled_on_timer():
    cfg = CommandConfig(resample_s=1.0)
    gen = CommandGenerator(cfg, 500, 0.02, np.random.default_rng(1))
    gen.reset(torch.arange(500))
    c = gen.commands.numpy()
    assert (np.abs(c) <= 1.0).all()
    small = np.linalg.norm(c[:, :2], axis=1) < 0.2
    assert (c[small, :2] == 0).all() and (~small).sum() > 400
    before = c.copy()
    for _ in range(49):
        gen.step()
    assert np.array_equal(gen.commands.numpy(), before)
    gen.step()  # t = 1 s: resampled
    assert not np.array_equal(gen.commands.numpy(), before)


def test_a_protocol_share_puts_the_first_envs_on_the_schedule_and_leaves_the_others_draws_alone():
    """protocol_share 0.25 of 8 envs: envs 0, 1 follow the protocol (0.6 for 250 steps, then -0.6) through
    resets and resamples; envs 2-7 get exactly the commands they get with share 0 (the same draws)."""
    cfg = CommandConfig(resample_s=1.0)
    plain = CommandGenerator(cfg, 8, 0.02, np.random.default_rng(3))
    mixed = CommandGenerator(CommandConfig(resample_s=1.0, protocol_share=0.25), 8, 0.02, np.random.default_rng(3))
    assert mixed.on_protocol.tolist() == [True, True] + [False] * 6
    for gen in (plain, mixed):
        gen.reset(torch.arange(8))
    for step in range(300):
        if step == 120:  # env 1 and env 5 start over (a fall): env 1's schedule restarts at +0.6
            for gen in (plain, mixed):
                gen.reset(torch.tensor([1, 5]))
        expect0 = 0.6 if step < 250 else -0.6
        expect1 = 0.6 if step < 120 + 250 else -0.6
        assert mixed.commands[0].tolist() == [expect0, 0.0, 0.0] and mixed.commands[1].tolist() == [expect1, 0.0, 0.0]
        assert torch.equal(mixed.commands[2:], plain.commands[2:]), step
        for gen in (plain, mixed):
            gen.step()


def test_the_paper_profile_uses_the_papers_slopes_only_and_legged_gym_stays_an_option():
    from lab.config.presets import resolve

    paper = resolve("baseline", "paper", 0).env.terrain
    assert paper.kind == "rough" and paper.mix == "paper" and paper.levels == 10
    small = TerrainConfig(kind="rough", mix="paper", levels=2, columns=4, tile_size=2.0, border=0.5)
    assert Terrain.generate(small).tile_types == ["smooth_slope", "smooth_slope", "rough_slope", "rough_slope"]
    lg = TerrainConfig(kind="rough", mix="legged_gym", levels=2, columns=10, tile_size=2.0, border=0.5)
    # legged_gym's shares 0.1 / 0.1 / 0.35 / 0.25 / 0.2 over 10 columns: 1, 1, 3-4, 2-3, 2 columns
    types = Terrain.generate(lg).tile_types
    assert types.count("smooth_slope") == 1 and types.count("discrete") == 2 and "stairs_up" in types
    with pytest.raises(ValueError, match="terrain.mix"):
        TerrainConfig(mix="mountain").validate()
