"""Configurations, profiles and --set overrides resolve to the documented values."""

from __future__ import annotations

import pytest

from lab.config.io import config_hash, from_json, to_json
from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from trainers.errors import UserInputError


def test_paper_configurations_and_profiles():
    assert (resolve("baseline").idh.head, resolve("no_aux").idh.alpha_dyn, resolve("no_aux").idh.w_dyn) == \
        (False, 0.0, -5e-4)
    w = resolve("with_aux")
    assert (w.idh.alpha_dyn, w.idh.w_dyn) == (3e-4, -1e-2)
    p = resolve("with_aux", "paper")
    assert (p.env.num_envs, p.env.terrain.kind, p.run.iterations) == (4096, "rough", 5000)
    assert (p.ppo.num_steps_per_env, p.ppo.num_learning_epochs, p.ppo.num_mini_batches, p.ppo.desired_kl) == \
        (24, 5, 4, 0.01)
    c = resolve("baseline", "cpu_pd")
    assert (c.env.robot.actuator, c.env.robot.kp, c.env.robot.kd, c.env.randomization.enabled) == ("pd", 40.0, 1.0, False)
    assert resolve("baseline", "cpu").env.randomization.enabled and resolve("baseline", "cpu").env.robot.actuator == "net"
    cpu = resolve("with_aux", "cpu")  # v22 (BENCHMARKS.md): normalized inputs, 768 envs, validated checkpoints
    assert (cpu.policy.obs_normalization, cpu.run.iterations, resolve("baseline", "cpu_plain").policy.obs_normalization) == \
        (True, 400, False)
    assert (cpu.run.select_checkpoint, cpu.run.validation_every, cpu.run.save_interval) == ("validation", 20, 20)
    assert resolve("with_aux", "cpu_plain").run.select_checkpoint == "last"
    assert (cpu.env.num_envs, resolve("baseline", "cpu_plain").env.num_envs) == (768, 1024)


def test_overrides_types_and_the_rsl_dict():
    cfg = resolve("with_aux", "smoke", 3, ["ppo.learning_rate=5e-4", "env.rewards.weights.power=-1e-4",
                                           "policy.actor_hidden=256,128", "env.noise.enabled=false"])
    assert cfg.ppo.learning_rate == 5e-4 and cfg.env.rewards.weights == {"power": -1e-4}
    assert cfg.policy.actor_hidden == (256, 128) and cfg.env.noise.enabled is False and cfg.env.seed == 3
    d = to_rsl_rl(cfg)
    assert d["actor"]["class_name"] == "trainers.ppo.idh_actor:IDHActor"
    assert d["algorithm"]["class_name"] == "trainers.ppo.idh_ppo:IDHPPO" and d["actor"]["num_torques"] == 12
    assert d["algorithm"]["alpha_dyn"] == 3e-4 and d["actor"]["hidden_dims"] == [256, 128]
    assert from_json(to_json(cfg)) == cfg
    assert config_hash(cfg) == config_hash(resolve("with_aux", "smoke", 4, ["ppo.learning_rate=5e-4",
                                                                           "env.rewards.weights.power=-1e-4",
                                                                           "policy.actor_hidden=256,128",
                                                                           "env.noise.enabled=false"]))
    from trainers.env.go2_env import GO2Env

    with pytest.raises(UserInputError, match="unknown reward term"):  # a typo in a weight's name
        GO2Env(resolve("with_aux", "smoke", 0, ["env.rewards.weights.powr=-1"]).env)


def test_optional_fields_parse_as_their_type_or_none():
    """`T | None` fields: a number parses as T, none/null gives None, anything else one clear line."""
    assert resolve("baseline", "smoke", 0).env.robot.joint_damping is None  # the MJCF's damping
    cfg = resolve("baseline", "smoke", 0, ["env.robot.joint_damping=0.5", "env.robot.xml=/tmp/go2.xml"])
    assert cfg.env.robot.joint_damping == 0.5 and isinstance(cfg.env.robot.joint_damping, float)
    assert cfg.env.robot.xml == "/tmp/go2.xml"
    assert resolve("baseline", "smoke", 0, ["env.robot.joint_damping=0.5", "env.robot.joint_damping=none"]
                   ).env.robot.joint_damping is None
    assert from_json(to_json(cfg)) == cfg
    with pytest.raises(UserInputError, match="expected float or none"):
        resolve("baseline", "smoke", 0, ["env.robot.joint_damping=soft"])
    with pytest.raises(UserInputError, match="joint_damping must be >= 0"):
        resolve("baseline", "smoke", 0, ["env.robot.joint_damping=-1"])
    with pytest.raises(UserInputError, match=r"stop_at_tracking must lie in \[0, 1\]"):
        resolve("baseline", "smoke", 0, ["run.stop_at_tracking=1.5"])


@pytest.mark.parametrize("assignment, needle", [
    ("idh.alpha_dyn=nan", "finite"),
    ("ppo.gamma=nan", "finite"),
    ("env.rewards.weights.power=inf", "finite"),
    ("env.rewards.weights.powr=-1e-4", "unknown reward term"),
    ("env.num_envs=0", "env.num_envs"),
    ("env.randomization.friction=0.5", "expected 2 numbers"),
    ("env.curriculum.assist_iterations=[1,2,3]", "expected 2 numbers"),
    ("ppo.gamma=[0.9,0.99]", "expected float"),
    ("env.rewards.clearance_target=0", "clearance_target must be > 0"),
    ("env.randomization.material_combine=max", "material_combine must be one of average, foot"),
    ("env.randomization.ground_restitution=1.0", "ground_restitution must lie in"),
    ("env.rewards.air_time_target=-0.5", "air_time_target must be > 0"),
])
def test_non_finite_numbers_unknown_terms_and_zero_envs_are_named(assignment, needle):
    with pytest.raises(UserInputError, match=needle):
        resolve("with_aux", "cpu", 0, [assignment])


def test_a_config_stored_before_material_combine_existed_reads_as_foot():
    import json

    cfg = resolve("baseline", "cpu", 0)
    assert cfg.env.randomization.material_combine == "average"  # today's default
    old = json.loads(to_json(cfg))
    del old["env"]["randomization"]["material_combine"]  # what a run recorded before the key had
    assert from_json(json.dumps(old)).env.randomization.material_combine == "foot"
    assert from_json(to_json(cfg)) == cfg  # a stored key is taken as stored


def test_the_cpu_profile_still_hashes_as_the_committed_teachers():
    """The study reuses a teacher by its config hash: every v23 teacher committed under results/ has the hash of
    today's `cpu` profile for its configuration (a new config key at its old value stays out of the hash,
    ADDED_KEYS), and the same key at another value is another setup."""
    import glob
    import json
    import os

    from lab.config.io import ADDED_KEYS

    root = os.path.join(os.path.dirname(__file__), "..", "results")
    checked = 0
    for folder in ("cpu-v23", "cpu-paper"):
        for path in sorted(glob.glob(os.path.join(root, folder, "runs", "*", "run.json"))):
            with open(path) as f:
                tags = json.load(f)["tags"]
            if tags.get("idh.kind") == "teacher":
                cfg = resolve(tags["idh.config"], "cpu", int(tags["idh.seed"]))
                assert config_hash(cfg) == tags["idh.config_hash"], path
                checked += 1
    assert checked >= 14
    base = resolve("no_aux", "cpu", 0)
    for key in ADDED_KEYS:
        assert config_hash(resolve("no_aux", "cpu", 0, [f"{key}=0.5"])) != config_hash(base), key
