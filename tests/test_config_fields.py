"""Every field of the training config declares what it may hold (trainers/fields.py), and `lab train` refuses
a value outside it in one line, exit 2, before anything exists.

The walk below builds its bad values from each declaration (a bound minus 1, the open bound itself, a name not
among the choices, NaN, a word where a number goes); fields checked by code of their own list a bad value here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Literal

import pytest

from lab.config.presets import resolve
from lab.config.schema import TrainConfig
from trainers.errors import UserInputError
from trainers.fields import Checked, Flag, OneOf, Range, check_fields, declarations, undeclared

# fields declared Checked(...): a value their own check refuses, or None where every value of the type is valid
CHECKED_BAD = {
    "env.robot.xml": None,  # checked when the run starts (below: test_a_bad_robot_file_leaves_nothing)
    "env.robot.actuator_net": "/nonexistent/net.pt",
    "env.commands.protocol": "[[0, 0.6, 0, 0]]",
    "env.rewards.weights": None,  # a dict: --set env.rewards.weights.NAME=W (unknown names: test_config.py)
    "env.warp.device": None,  # checked with env.backend=warp only (test_warp_backend.py)
    "env.sim.solimp": "0.9,0.95,0.001,0.5,0.5",
    "env.sim.solref": "0.02,-1",
    "ppo.noise_std_cap": "-0.5,0.3",
    "run.config": None,  # set by --config (refused by --set: test below)
    "run.profile": None,  # set by --profile
    "run.experiment": None,  # any MLflow experiment name
    "run.device": "tpu",
}


def _fields(obj=None, prefix=""):
    """(key, declaration, current value) of every leaf field of TrainConfig."""
    obj = TrainConfig() if obj is None else obj
    for name, rule in declarations(type(obj)).items():
        value = getattr(obj, name)
        if dataclasses.is_dataclass(value):
            yield from _fields(value, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", rule, value


def _number(x: float, like) -> str:
    return str(int(x)) if isinstance(like, int) and not isinstance(like, bool) else repr(float(x))


def _bad_values(key: str, rule, current) -> list[str]:
    """--set texts that break ``rule`` for a field whose default is ``current``."""
    if isinstance(rule, Checked):
        return [] if CHECKED_BAD[key] is None else [CHECKED_BAD[key]]
    if isinstance(rule, Flag):
        return ["maybe"]
    if isinstance(rule, OneOf):
        return ["nosuch"] if isinstance(rule.choices[0], str) else ["2", "nan", "abc"]
    assert isinstance(rule, Range)
    sample = current[0] if isinstance(current, tuple) else current
    if sample is None:  # an optional number (T | None): typed float
        sample = 0.0
    n = len(current) if isinstance(current, tuple) else 1
    outside = []
    if rule.low > -math.inf:
        outside.append(rule.low if rule.low_open else rule.low - 1)
    if rule.high < math.inf:
        outside.append(rule.high if rule.high_open else rule.high + 1)
    texts = [",".join([_number(v, sample)] * n) for v in outside]
    if rule.pair:  # two values inside the range, high first
        if isinstance(sample, int):
            texts.append(f"{int(rule.low) + 2},{int(rule.low) + 1}")
        else:
            base = (rule.low if rule.low > -math.inf else 0.0) + (0.25 if rule.low_open else 0.0)
            top = base + 0.5 if rule.high == math.inf else (base + rule.high) / 2
            texts.append(f"{top!r},{base!r}")
    texts.append(",".join(["nan"] * n))  # NaN: refused for a float, not an int for an int
    texts.append(",".join(["abc"] * n))  # the wrong type
    return texts


CASES = [(key, text) for key, rule, current in _fields() for text in _bad_values(key, rule, current)]


def test_every_field_declares_what_it_may_hold():
    assert undeclared(TrainConfig()) == []
    checked = [key for key, rule, _ in _fields() if isinstance(rule, Checked)]
    assert sorted(checked) == sorted(CHECKED_BAD), "a Checked field needs a bad value (or None) in CHECKED_BAD"
    assert len(list(_fields())) == 136 and len(CASES) > 300  # the schema as written; walking it all


def test_the_defaults_of_every_profile_hold():
    from lab.config.presets import CONFIGURATIONS, PROFILES

    for profile in PROFILES:
        for config in CONFIGURATIONS:
            check_fields(resolve(config, profile))  # raises on a default outside its own declaration


@pytest.mark.parametrize("key,text", CASES)
def test_a_value_outside_its_declaration_is_one_line_naming_the_key(key, text):
    overrides = [f"{key}={text}"]
    if key == "run.validation_every":  # checked against save_interval with selection on: any value it allows
        overrides = ["run.select_checkpoint=validation", *overrides]
    with pytest.raises(UserInputError) as err:
        resolve("with_aux", "smoke", 0, overrides)
    line = str(err.value)
    assert "\n" not in line and key in line, line


def test_a_pair_in_order_and_values_on_the_bounds_are_accepted():
    cfg = resolve("with_aux", "smoke", 0, ["ppo.gamma=1", "ppo.gamma=0", "env.randomization.friction=0,0",
                                            "env.rewards.soft_dof_pos_limit=1", "idh.w_dyn=0", "run.stop_at_tracking=1"])
    assert cfg.ppo.gamma == 0 and cfg.env.randomization.friction == (0.0, 0.0)
    with pytest.raises(UserInputError, match=r"soft_dof_pos_limit must lie in \(0, 1\], got 0.0"):
        resolve("with_aux", "smoke", 0, ["env.rewards.soft_dof_pos_limit=0"])


def test_frozen_sections_take_overrides_and_the_run_names_come_from_their_flags():
    cfg = resolve("with_aux", "smoke", 0, ["env.sim.iterations=4", "env.sim.cone=pyramidal"])
    assert (cfg.env.sim.iterations, cfg.env.sim.cone) == (4, "pyramidal")
    for key, flag in (("run.config", "--config"), ("run.profile", "--profile"), ("run.seed", "--seed")):
        with pytest.raises(UserInputError, match=f"use {flag} instead"):
            resolve("with_aux", "smoke", 0, [f"{key}=baseline"])


def _lab(tmp_path, monkeypatch, capsys, *args):
    """`lab ARGS` in this process (cli.main), on a data dir under tmp_path: (exit code, stderr)."""
    from lab.cli import main

    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.chdir(tmp_path)
    code = main(list(args))
    return code, capsys.readouterr().err


@pytest.mark.parametrize("setting", ["ppo.learning_rate=-1", "ppo.num_mini_batches=0", "env.episode_length_s=-1",
                                     "ppo.gamma=1.5", "ppo.clip_param=-0.2"])
def test_lab_train_refuses_out_of_range_values_with_exit_2_and_no_data(tmp_path, monkeypatch, capsys, setting):
    code, err = _lab(tmp_path, monkeypatch, capsys, "train", "--config", "with_aux", "--profile", "smoke", "--set", setting)
    assert code == 2 and err.count("\n") == 1 and setting.split("=")[0] in err, err
    assert not (tmp_path / "data").exists()


@pytest.mark.parametrize("kind", ["folder", "malformed", "net"])
def test_a_bad_robot_file_leaves_nothing(tmp_path, monkeypatch, capsys, kind):
    if kind == "net":  # the right format tag, the wrong weights
        import torch

        torch.save({"format": "idh-actuator-net/1", "state_dict": {"w": torch.zeros(2)}, "meta": {}}, tmp_path / "n.pt")
        args, expect = ["--set", f"env.robot.actuator_net={tmp_path / 'n.pt'}"], "weights of another shape"
    else:
        (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body")
        args = ["--robot-xml", str(tmp_path) if kind == "folder" else str(tmp_path / "bad.xml")]
        expect = "is a folder" if kind == "folder" else "not a valid MJCF"
    code, err = _lab(tmp_path, monkeypatch, capsys, "train", "--config", "baseline", "--profile", "smoke", *args)
    assert code == 2 and expect in err and err.count("\n") == 1, err
    assert not (tmp_path / "data").exists()


def test_a_model_that_parses_but_does_not_compile_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    from trainers.robot.model import default_robot_xml

    text = open(default_robot_xml()).read().replace(  # a collision mesh whose file is missing
        "<worldbody>", '<asset><mesh name="gone" file="/nonexistent/gone.stl"/></asset>\n<worldbody>\n'
                       '<geom type="mesh" mesh="gone"/>', 1)
    (tmp_path / "go2_missing_mesh.xml").write_text(text)
    code, err = _lab(tmp_path, monkeypatch, capsys, "train", "--config", "baseline", "--profile", "smoke", "--robot-xml",
                     str(tmp_path / "go2_missing_mesh.xml"))
    assert code == 2 and "does not compile" in err and "gone.stl" in err, err
    assert err.count("\n") == 1 and not (tmp_path / "data").exists()


def test_a_literal_field_declares_its_choices_by_its_type_also_inside_annotated_or_optional():
    @dataclasses.dataclass
    class Example:
        plain: Literal["a", "b"] = "a"
        annotated: Annotated[Literal[1, 3], "note"] = 3
        optional: Literal["x"] | None = None
        free: str = ""

    d = declarations(Example)
    assert d["plain"] == OneOf(("a", "b")) and d["annotated"] == OneOf((1, 3)) and d["optional"] == OneOf(("x",))
    assert d["free"] is None  # a str with no declaration stays undeclared
    check_fields(Example(optional="x"))
    with pytest.raises(UserInputError, match=r"^annotated must be one of 1, 3, got 2; set another value with"):
        check_fields(Example(annotated=2))
    with pytest.raises(UserInputError, match="plain must be one of a, b, got 'c'"):
        check_fields(Example(plain="c"))
