"""Online DAgger: the student (TCN history encoder + a policy trunk) acts, the frozen teacher labels.

Per iteration i: ``steps`` policy steps in the env, each robot executing the teacher's action a_t with
probability beta_i and the student's a_hat_t otherwise, where beta_i = beta_start * (1 - i / beta_iterations)
for i < beta_iterations and 0 after (beta = 0 is plain on-policy DAgger); it stores the observation history
h_t, the observation o_t, the teacher's latent l_t = mu(s_hat_t) and action a_t = pi([o_t, l_t]). The
dataset aggregates the last ``buffer_iterations`` iterations' samples; ``epochs`` x ``minibatches`` Adam
steps per iteration (each epoch one iteration's worth of samples drawn from it without replacement, in
``minibatches`` minibatches) minimise

    L = ||a_t - a_hat_t||^2 + c ||l_t - l_hat_t||^2,  l_hat_t = eta(n(h_t)),  a_hat_t = pi_s([o_t, l_hat_t]),

c = ``latent_weight`` (1: the paper's loss). pi_s is a copy of the teacher's trunk pi: frozen (the gradient
flows through it into the encoder only) or, with ``train_trunk``, fine-tuned as well at its own learning
rate. n is the teacher's observation normalizer applied to every row of the history when
``normalize_history`` (the encoder then sees the inputs the teacher's trunk sees), the identity otherwise.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import torch

from trainers.errors import UserInputError
from trainers.fields import OneOf
from trainers.student.tcn import TCNEncoder


def distillation_loss(a_teacher: torch.Tensor, a_student: torch.Tensor, l_teacher: torch.Tensor,
                      l_student: torch.Tensor, latent_weight: float = 1.0) -> tuple[torch.Tensor, dict[str, float]]:
    """||a - a_hat||^2 + c ||l - l_hat||^2 (c = ``latent_weight``; 1 is the paper's), each a mean over the batch
    of the squared norm, actions (B, 12), latents (B, n_l); (loss, metrics)."""
    action = ((a_teacher - a_student) ** 2).sum(-1).mean()
    latent = ((l_teacher - l_student) ** 2).sum(-1).mean()
    return action + latent_weight * latent, {"action_mse": float(action.detach()), "latent_mse": float(latent.detach())}


HISTORY_FILLS = ("repeat", "zeros")  # DaggerConfig.history_fill


class History:
    """Ring of the last T policy observations per env, (N, T, n_o) oldest first. A robot's window starts over with
    each episode (``reset``): ``fill`` "repeat" fills it with its first observation, "zeros" puts zero rows before
    that observation (rows no robot can observe: projected gravity has norm 1), so the encoder can tell the rows it
    has seen from the ones it has not; "repeat" makes a fresh spawn look like a long, settled stand."""

    def __init__(self, num_envs: int, length: int, num_obs: int, fill: str = "repeat"):
        self.buf = torch.zeros(num_envs, length, num_obs)
        self.fill = fill

    def reset(self, ids: torch.Tensor, obs: torch.Tensor) -> None:
        """Envs ``ids`` start over from their current observation (the class doc's ``fill``)."""
        if self.fill == "zeros":
            self.buf[ids] = 0.0
            self.buf[ids, -1] = obs[ids]
        else:
            self.buf[ids] = obs[ids].unsqueeze(1)

    def push(self, obs: torch.Tensor) -> torch.Tensor:
        self.buf = torch.roll(self.buf, -1, dims=1)
        self.buf[:, -1] = obs
        return self.buf


class Student(torch.nn.Module):
    """TCN encoder + a policy trunk: a copy of the teacher's, frozen, or fine-tuned with ``train_trunk``. The
    teacher itself stays frozen and labels (``teacher_action``)."""

    def __init__(self, teacher_actor, history: int = 100, normalize_history: bool = True, train_trunk: bool = False,
                 history_fill: str = "repeat"):
        super().__init__()
        self.teacher = teacher_actor
        self.normalize_history = normalize_history
        self.history_fill = history_fill  # how its window starts at a spawn (History)
        for p in self.teacher.parameters():
            p.requires_grad_(False)
        self.trunk = copy.deepcopy(teacher_actor.mlp)
        self.trunk.requires_grad_(train_trunk)
        self.encoder = TCNEncoder(teacher_actor.obs_dim, teacher_actor._latent_dim, history)

    def _act(self, mlp, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.teacher.obs_normalizer(obs), latent], dim=-1)
        out = mlp(x)[..., :self.teacher.num_action_params]
        return self.teacher.distribution.deterministic_output(out) if self.teacher.distribution is not None else out

    def policy(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """The student's deterministic action pi_s([n(o_t), l]) from an observation and a latent."""
        return self._act(self.trunk, obs, latent)

    def teacher_action(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """The teacher's deterministic action pi([n(o_t), l]), the label."""
        return self._act(self.teacher.mlp, obs, latent)

    def teacher_latent(self, privileged: torch.Tensor) -> torch.Tensor:
        return self.teacher.encode(privileged)

    def encode(self, history: torch.Tensor) -> torch.Tensor:
        """l_hat = eta(n(h)) for a raw observation history (B, T, n_o) (module doc)."""
        return self.encoder(self.teacher.obs_normalizer(history) if self.normalize_history else history)

    def new_history(self, num_envs: int) -> History:
        """An empty window per robot, started over at a spawn as this student was trained (``history_fill``)."""
        return History(num_envs, self.encoder.history, self.encoder.num_obs, self.history_fill)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        """Student action from the observation history (B, T, n_o); o_t is its last row."""
        return self.policy(history[:, -1], self.encode(history))


SELECT_CHECKPOINT = ("validation", "last")  # DaggerConfig.select_checkpoint
ADAPT_CRITICS = ("fresh", "teacher")  # DaggerConfig.adapt_critic


# DaggerConfig fields added since 2026-12-20, with the value that does what distillation did before them, kept when
# a field's default later changes: a student recorded without the field's setting was distilled at that value, and
# a study's key of its students' settings leaves a field out at it (so that what was done before it still counts)
ADDED_DAGGER_FIELDS = {
    "protocol_share": 0.0,  # 2026-12-22: DAgger robots on the protocol's commands
    "history_fill": "repeat",  # 2026-12-22: how a robot's window starts
    "rl_iterations": 0, "rl_learning_rate": 1e-4, "rl_bc_weight": 1.0, "rl_std_scale": 1.0,  # 2026-12-22: PPO fine-tuning
    "com_reveal_s": 0.0, "adapt_iterations": 0, "adapt_critic_iterations": 60, "adapt_envs": 768,  # 2026-12-24: the teacher adapted to a ramped-in COM
    "average_iterations": 0,  # 2026-12-24 (second session): the student as its last iterations' mean weights
    "adapt_critic": "fresh",  # 2026-12-24 (fourth session): the adaptation's critic from the teacher's checkpoint
}


@dataclass
class DaggerConfig:
    """`lab distill`'s settings (``lab distill --set KEY=VALUE``); the defaults are BENCHMARKS.md's measured
    choice ("Students of the walking teachers"). A field added here takes a default that keeps the behaviour
    students had before it, and that value goes into ADDED_DAGGER_FIELDS (above), which keeps it when the default
    later changes: a student run without the field's param counts as distilled with that value
    (``unrecorded_settings``; the paper study's ``student_of``)."""

    iterations: int = 100  # a5 (BENCHMARKS.md): a2's adaptation, half its DAgger
    num_envs: int = 384  # a9 (BENCHMARKS.md): a5 with 384 robots and the weights averaged (average_iterations)
    steps: int = 24  # policy steps per iteration
    epochs: int = 2
    minibatches: int = 4
    learning_rate: float = 1e-3
    history: int = 100  # T, the paper's
    normalize_history: bool = True
    beta_start: float = 1.0  # probability of executing the teacher's action at iteration 0
    beta_iterations: int = 20  # beta falls linearly to 0 over these iterations
    buffer_iterations: int = 4  # iterations of samples the dataset aggregates
    # episodes of the DAgger env [s] (0: the teacher's): the student's falls come within ~1 s of a spawn,
    # when its window holds one observation; shorter episodes, staggered, put more start-ups in the data
    episode_length_s: float = 5.0
    latent_weight: float = 1.0  # c in ||a - a_hat||^2 + c ||l - l_hat||^2 (1: the paper's loss)
    train_trunk: bool = True  # fine-tune the policy trunk too (the teacher's stays frozen and labels)
    trunk_learning_rate: float = 1e-4
    # which iteration's student is the result (lab/training/student_selection.py): "last", or "validation": the
    # student walk-checked after iteration validation_from, every validation_every-th after it and the last, at
    # its teacher's validation seed; the first that walks there (DAgger stops), else the best-scoring
    select_checkpoint: str = "last"
    validation_from: int = 60
    validation_every: int = 20
    validation_gait_envs: int = 0  # robots of the validation's gait (falls) rollout; 0: the teacher's run.gait_eval_envs
    # share of the DAgger robots on the protocol's commands (env.commands.protocol_share: the deployment's 0.6 m/s
    # forward from a stand, then -0.6 when episodes last over 5 s), the others on the teacher's training draws
    protocol_share: float = 0.0
    # a robot's window at its spawn (History): "repeat" its first observation, "zeros" zero rows before it
    history_fill: str = "repeat"
    # the last rl_iterations of the iterations fine-tune the student with PPO on its own return, the DAgger loss
    # kept at rl_bc_weight (trainers/student/finetune.py); encoder, trunk and the teacher's critic at
    # rl_learning_rate, exploring with the teacher's action std x rl_std_scale. 0: DAgger only
    rl_iterations: int = 0
    rl_learning_rate: float = 1e-4
    rl_bc_weight: float = 1.0
    rl_std_scale: float = 1.0
    # the privileged COM ramped in over com_reveal_s after each spawn (env.randomization.com_reveal_s) in the DAgger
    # env and, before DAgger, the teacher's own PPO under it (adapt_envs robots, its PPO settings, its normalizers
    # frozen): adapt_critic_iterations of a fresh critic with the actor frozen, then adapt_iterations of both; a
    # teacher whose start-up does not rest on a COM its student cannot yet have inferred (BENCHMARKS.md, "Students
    # of the walking teachers", a2; with 100 DAgger iterations a5, the default). 0 / 0: the teacher as trained
    com_reveal_s: float = 2.0
    adapt_iterations: int = 60
    adapt_critic_iterations: int = 60
    adapt_envs: int = 768
    # the adaptation's critic: "fresh" (a new one, from the seed) or "teacher": the teacher's own critic, Adam state
    # and learning rate from its checkpoint, as when its training resumes; a run trained here has them, a committed
    # one (lab results export) holds its actor alone
    adapt_critic: str = "fresh"
    # the student is the mean of its weights after each of the last average_iterations iterations (encoder and
    # trunk; trainers/student/averaging.py; all of them when there are fewer). 0: the last iteration's; 20: a9's
    average_iterations: int = 20

    def check(self) -> None:
        """One line for a setting that cannot work (trainers.errors.UserInputError)."""
        ints = {"iterations": 1, "num_envs": 1, "steps": 1, "epochs": 1, "minibatches": 1, "history": 1,
                "beta_iterations": 0, "buffer_iterations": 1, "validation_from": 1, "validation_every": 1,
                "validation_gait_envs": 0, "rl_iterations": 0, "adapt_iterations": 0, "adapt_critic_iterations": 0,
                "adapt_envs": 1, "average_iterations": 0}
        for name, low in ints.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise UserInputError(f"distill {name} must be an integer >= {low}, got {value!r}")
        if self.average_iterations and self.select_checkpoint == "validation":
            raise UserInputError("distill select_checkpoint=validation needs average_iterations=0: a validated "
                                 "checkpoint is one iteration's student, not the mean of the last iterations")
        if self.rl_iterations > self.iterations:
            raise UserInputError(f"distill rl_iterations ({self.rl_iterations}) exceeds iterations ({self.iterations}): "
                                 "the PPO fine-tuning is the last rl_iterations of them")
        if isinstance(self.rl_std_scale, bool) or not (isinstance(self.rl_std_scale, (int, float)) and self.rl_std_scale > 0):
            raise UserInputError(f"distill rl_std_scale must be > 0 (x the teacher's action std), got {self.rl_std_scale!r}")
        for name in ("learning_rate", "trunk_learning_rate", "rl_learning_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1):
                raise UserInputError(f"distill {name} must lie in (0, 1), got {value!r}")
        for name in ("latent_weight", "rl_bc_weight", "com_reveal_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and value >= 0):
                raise UserInputError(f"distill {name} must be >= 0, got {value!r}")
        if self.adapt_iterations and not self.com_reveal_s:
            raise UserInputError("distill adapt_iterations needs com_reveal_s > 0: the adaptation trains the teacher "
                                 "under the ramped-in COM; for the teacher as trained set adapt_iterations=0 too")
        if not (isinstance(self.episode_length_s, (int, float)) and self.episode_length_s >= 0):
            raise UserInputError(f"distill episode_length_s must be >= 0 (0: the teacher's), got {self.episode_length_s!r}")
        if not (isinstance(self.protocol_share, (int, float)) and 0 <= self.protocol_share <= 1):
            raise UserInputError(f"distill protocol_share must lie in [0, 1] (a share of the robots), got "
                                 f"{self.protocol_share!r}")
        if not (isinstance(self.beta_start, (int, float)) and 0 <= self.beta_start <= 1):
            raise UserInputError(f"distill beta_start must lie in [0, 1] (a probability), got {self.beta_start!r}")
        for name, choices in (("history_fill", HISTORY_FILLS), ("adapt_critic", ADAPT_CRITICS),
                              ("select_checkpoint", SELECT_CHECKPOINT)):
            problem = OneOf(choices).problem(getattr(self, name))
            if problem:
                raise UserInputError(f"distill {name} {problem}")
        if self.minibatches > self.num_envs * self.steps:
            raise UserInputError(f"distill minibatches ({self.minibatches}) exceeds the samples of an iteration "
                                 f"(num_envs x steps = {self.num_envs * self.steps})")

    def beta(self, iteration: int) -> float:
        """beta_i = beta_start * (1 - i / beta_iterations) while i < beta_iterations, then 0."""
        if iteration >= self.beta_iterations:
            return 0.0
        return self.beta_start * (1.0 - iteration / self.beta_iterations)


class Dataset:
    """The aggregated samples (h, o, l, a) of the last ``iterations`` DAgger iterations, in one preallocated ring
    per tensor (no copy of the whole pool per iteration)."""

    def __init__(self, iterations: int):
        self.iterations, self.rings, self.added = iterations, None, 0

    def add(self, *tensors: torch.Tensor) -> None:
        """One iteration's samples, the same count every call; they replace the oldest iteration's."""
        n = len(tensors[0])
        if self.rings is None:
            self.rings = [torch.empty((self.iterations * n, *t.shape[1:]), dtype=t.dtype) for t in tensors]
        slot = self.added % self.iterations
        for ring, t in zip(self.rings, tensors):
            ring[slot * n:(slot + 1) * n] = t
        self.added += 1

    def all(self) -> tuple[torch.Tensor, ...]:
        """Everything held (views of the rings' filled part; sample order is not time order once they wrap)."""
        filled = min(self.added, self.iterations) * len(self.rings[0]) // self.iterations
        return tuple(ring[:filled] for ring in self.rings)


def collect(student: Student, env, hist: History, obs, cfg: DaggerConfig, iteration: int):
    """``cfg.steps`` policy steps of every robot, each executing the teacher's action with probability beta_i
    (module doc); (the latest observations, the samples (h, o, l, a), each (steps x N, ...))."""
    beta = cfg.beta(iteration)
    H, O, L, A = [], [], [], []
    with torch.no_grad():
        for _ in range(cfg.steps):
            h = hist.push(obs["policy"]).clone()
            l_t = student.teacher_latent(obs["privileged"])
            a_t = student.teacher_action(obs["policy"], l_t)
            H.append(h), O.append(obs["policy"]), L.append(l_t), A.append(a_t)
            action = student(h)
            if beta > 0:
                teacher_acts = torch.rand(len(action)) < beta
                action = torch.where(teacher_acts[:, None], a_t, action)
            obs, _, dones, _ = env.step(action)
            done_ids = torch.nonzero(dones).flatten()
            if len(done_ids):
                hist.reset(done_ids, obs["policy"])
    return obs, tuple(torch.cat(x) for x in (H, O, L, A))


def fit(student: Student, opt: torch.optim.Optimizer, cfg: DaggerConfig, pool: tuple[torch.Tensor, ...],
        batch: int) -> dict[str, float]:
    """``cfg.epochs`` epochs of Adam steps on the aggregated samples ``pool`` (h, o, l, a), each epoch ``batch``
    samples drawn without replacement in ``cfg.minibatches`` minibatches; the mean loss terms."""
    metrics, updates = {"action_mse": 0.0, "latent_mse": 0.0}, 0
    for _ in range(cfg.epochs):  # an epoch: one iteration's worth of samples drawn from the whole pool
        for idx in torch.randperm(len(pool[0]))[:batch].chunk(cfg.minibatches):
            h, o, l_t, a_t = (x[idx] for x in pool)
            l_hat = student.encode(h)
            loss, m = distillation_loss(a_t, student.policy(o, l_hat), l_t, l_hat, cfg.latent_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            for k in metrics:
                metrics[k] += m[k]
            updates += 1  # torch.chunk may give fewer than `minibatches` chunks (6 samples in 4: 2 + 2 + 2)
    return {k: v / updates for k, v in metrics.items()}


def dagger_iteration(student: Student, env, hist: History, obs, opt: torch.optim.Optimizer,
                     cfg: DaggerConfig, data: Dataset, iteration: int) -> tuple[object, dict[str, float]]:
    """One collection + training pass (module doc); returns the latest observations and the mean metrics."""
    obs, new = collect(student, env, hist, obs, cfg, iteration)
    data.add(*new)
    return obs, {**fit(student, opt, cfg, data.all(), len(new[0])), "beta": cfg.beta(iteration)}


def unrecorded_settings() -> dict[str, object]:
    """What a student run without a field's ``distill.*`` param was distilled with: the field's ADDED_DAGGER_FIELDS
    value, or, for a field older than that list, the default it still has."""
    return {**dataclasses.asdict(DaggerConfig()), **ADDED_DAGGER_FIELDS}
