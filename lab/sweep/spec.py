"""A study file (``studies/*.toml``): its fields, and the checks that turn a bad one into one line."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from lab.config.schema import experiment_name
from lab.store.paths import PROJECT_ROOT, data_dir
from trainers.errors import UserInputError

STUDIES_DIR = PROJECT_ROOT / "studies"
# a search study's space and score when its file leaves them out (studies/*.toml): alpha_dyn log-uniform, w_dyn
# negative log-uniform, the efficiency terms of its score
SPACE_DEFAULTS = {"alpha_dyn": [1e-5, 1e-2], "w_dyn": [-1e-1, -1e-4]}
EFFICIENCY_TERMS = ["power", "action_rate", "torques"]
KINDS = ("search", "grid", "map")  # sampler-proposed points; configurations once each; coefficient points x seeds
TRAINERS = ("ppo", "stand_in")  # [trainer] kind: real trainings, or lab/sweep/stand_in.py's runs with no env step
STAND_IN_EXPERIMENT_SUFFIX = "-stand-in"  # stand-in runs live beside, never among, the profile's trainings


@dataclass
class StudySpec:
    name: str
    base_config: str
    profile: str
    seeds: list[int]
    kind: str = "search"
    trials: int = 10
    points: list = field(default_factory=list)  # a grid's configuration names; a map's point tables (map_design.py)
    sampler: str = "tpe"
    seed: int = 0
    space: dict = field(default_factory=dict)
    objective: dict = field(default_factory=dict)
    pruner: dict = field(default_factory=dict)
    fault: dict = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)  # --set assignments for every training
    trainer: dict = field(default_factory=dict)  # kind = "ppo" (default) | "stand_in", seconds (a stand-in seed)
    student: dict | None = None  # [student]: each seed's student, verdict and robot logs (lab/sweep/student_stage.py)
    results: str = ""  # a results folder each finished teacher and student is exported into ("": none)
    reuses: list[str] = field(default_factory=list)  # committed results folders whose teachers a map reuses as they are
    results_video_steps: int = -1  # policy steps of each exported run's gait GIF: -1 the export's default, 0 none
    results_video_seeds: list[int] | None = None  # the seeds whose exports carry a GIF (None: every seed)
    description: str = ""
    path: str = ""

    @property
    def stand_in(self) -> bool:
        return self.trainer.get("kind", "ppo") == "stand_in"

    @property
    def experiment(self) -> str:
        """The MLflow experiment of the study's runs: the profile's (``idh-PROFILE``), or ``idh-PROFILE-stand-in``."""
        return experiment_name(self.profile) + (STAND_IN_EXPERIMENT_SUFFIX if self.stand_in else "")


def study_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml":
        if not p.is_file():
            raise UserInputError(f"study file {name_or_path!r} does not exist")
        return p
    p = STUDIES_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        known = ", ".join(sorted(f.stem for f in STUDIES_DIR.glob("*.toml"))) or "none"
        raise UserInputError(f"unknown study {name_or_path!r}; known: {known} (files in {STUDIES_DIR})")
    return p


def load_spec(name_or_path: str, profile: str | None = None) -> StudySpec:
    """Parse and check a study file; UserInputError with one line for any problem."""
    from lab.config.presets import CONFIGURATIONS, PROFILES  # here, not above: presets imports torch
    from lab.sweep.map_design import map_points  # (it imports presets)

    path = study_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"study file {path}: invalid TOML ({exc})") from None
    known = set(StudySpec.__dataclass_fields__) - {"path"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UserInputError(f"study file {path}: unknown key(s) {', '.join(unknown)}")
    missing = [k for k in ("name", "base_config", "profile", "seeds") if k not in raw]
    if missing:
        raise UserInputError(f"study file {path}: missing {', '.join(missing)}")
    _check_tables(raw, path)
    spec = StudySpec(**raw, path=str(path))
    if spec.results and not Path(spec.results).is_absolute():  # a results folder names a place in the project
        spec.results = str(PROJECT_ROOT / spec.results)
    if profile and profile != spec.profile and spec.results:
        # the study's results folder holds runs of the study file's profile alone (a committed study's folder must
        # not take smoke teachers): another profile's exports go to a folder of the data dir named for it
        spec.results = str(data_dir() / "results" / f"{Path(spec.results).name}-{profile}")
    if profile:
        spec.profile = profile
    if spec.kind not in KINDS:
        raise UserInputError(f"study file {path}: kind must be {', '.join(KINDS)}, got {spec.kind!r}")
    if not isinstance(spec.reuses, list) or not all(isinstance(r, str) for r in spec.reuses):
        raise UserInputError(f"study file {path}: reuses lists results folders, e.g. [\"results/cpu-paper\"]")
    spec.reuses = [r if Path(r).is_absolute() else str(PROJECT_ROOT / r) for r in spec.reuses]
    if spec.profile not in PROFILES:
        raise UserInputError(f"study file {path}: unknown profile {spec.profile!r}")
    for c in [spec.base_config, *(spec.points if spec.kind == "grid" else [])]:
        if not isinstance(c, str) or c not in CONFIGURATIONS:
            raise UserInputError(f"study file {path}: unknown configuration {c!r}")
    if not spec.seeds or not all(isinstance(s, int) for s in spec.seeds):
        raise UserInputError(f"study file {path}: seeds must be a non-empty list of integers")
    if spec.kind == "grid" and not spec.points:
        raise UserInputError(f"study file {path}: a grid study needs points")
    if spec.kind == "map":
        map_points(spec)
    if spec.kind == "search":
        for key in ("alpha_dyn", "w_dyn"):
            r = spec.space.get(key, SPACE_DEFAULTS[key])
            if not (isinstance(r, list) and len(r) == 2 and all(_is_number(v) for v in r)):
                raise UserInputError(f"study file {path}: space.{key} must be a range [low, high], got {r!r}")
        lo, hi = spec.space.get("w_dyn", SPACE_DEFAULTS["w_dyn"])
        if not (lo < hi < 0):
            raise UserInputError(f"study file {path}: space.w_dyn must be [low, high] with low < high < 0")
        a_lo, a_hi = spec.space.get("alpha_dyn", SPACE_DEFAULTS["alpha_dyn"])
        if not (0 < a_lo < a_hi):
            raise UserInputError(f"study file {path}: space.alpha_dyn must be [low, high] with 0 < low < high")
    return spec


# The keys each table of a study file may hold and the type of each value (see studies/dyn_coeffs.toml).
TABLE_KEYS: dict[str, dict[str, tuple[type, ...]]] = {
    "space": {"alpha_dyn": (list,), "w_dyn": (list,), "alpha_zero_share": (bool,)},
    "objective": {"efficiency_terms": (list,), "tracking_tolerance": (int, float), "baseline_tracking": (int, float, str),
                  "last_k": (int,), "eval_steps": (int,)},
    "pruner": {"kind": (str,), "warmup_seeds": (int,), "startup_trials": (int,)},
    "fault": {"heartbeat_s": (int,), "grace_s": (int,), "max_retry": (int,)},
    "trainer": {"kind": (str,), "seconds": (int, float)},
    "student": {"distill": (list,), "eval_runs": (int,), "eval_steps": (int,), "check_eval_steps": (int,),
                "check_gait_envs": (int,)},
}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_tables(raw: dict, path: Path) -> None:
    """Unknown keys and wrongly typed values in a study file's tables: UserInputError naming the key."""
    for table, keys in TABLE_KEYS.items():
        given = raw.get(table, {})
        if not isinstance(given, dict):
            raise UserInputError(f"study file {path}: [{table}] must be a table, got {given!r}")
        for key, value in given.items():
            if key not in keys:
                raise UserInputError(f"study file {path}: unknown key {table}.{key}; known: {', '.join(keys)}")
            types = keys[key]
            if not isinstance(value, types) or (bool not in types and isinstance(value, bool)) \
                    or (isinstance(value, float) and not math.isfinite(value)):
                want = " or ".join(t.__name__ for t in types)
                raise UserInputError(f"study file {path}: {table}.{key} must be {want}, got {value!r}")
    if raw.get("objective", {}).get("baseline_tracking", "auto") not in ("auto",) and \
            isinstance(raw["objective"]["baseline_tracking"], str):
        raise UserInputError(f"study file {path}: objective.baseline_tracking must be \"auto\" or a number")
    if raw.get("pruner", {}).get("kind", "median") not in ("median", "none"):
        raise UserInputError(f"study file {path}: pruner.kind must be median or none, got {raw['pruner']['kind']!r}")
    trainer = raw.get("trainer", {})
    if trainer.get("kind", "ppo") not in TRAINERS:
        raise UserInputError(f"study file {path}: trainer.kind must be {' or '.join(TRAINERS)}, got {trainer['kind']!r}")
    if trainer.get("seconds", 0) < 0:
        raise UserInputError(f"study file {path}: trainer.seconds must be >= 0, got {trainer['seconds']!r}")
    for key, value in raw.get("student", {}).items():
        if key == "distill" and not all(isinstance(a, str) and "=" in a for a in value):
            raise UserInputError(f"study file {path}: student.distill lists KEY=VALUE strings (lab distill --set), "
                                 f"got {value!r}")
        if key != "distill" and value < 1:
            raise UserInputError(f"study file {path}: student.{key} must be >= 1, got {value!r}")
    steps = raw.get("results_video_steps", -1)
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < -1:
        raise UserInputError(f"study file {path}: results_video_steps must be an integer >= 0 (0: no GIF; -1 or "
                             f"unset: the export's default), got {steps!r}")
    video_seeds = raw.get("results_video_seeds")
    if video_seeds is not None and (not isinstance(video_seeds, list) or not all(
            isinstance(x, int) and not isinstance(x, bool) for x in video_seeds)):
        raise UserInputError(f"study file {path}: results_video_seeds lists the seeds whose exports carry a gait GIF "
                             f"(e.g. [0]), got {video_seeds!r}")
    if not isinstance(raw.get("results", ""), str):
        raise UserInputError(f"study file {path}: results must be a folder name (a string), got {raw['results']!r}")
