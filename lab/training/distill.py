"""`lab distill --teacher RUN_ID`: train a student by online DAgger as its own MLflow run, linked to the teacher.

Logged: distill/action_mse and distill/latent_mse per iteration; student/tracking_lin_vel (mean episode
sum of the student's own rollouts); with ``select_checkpoint = "validation"`` validation/score
at each validated iteration and the chosen one in the tags idh.selected_iteration / idh.selected_by
(lab/training/student_selection.py), distill/iterations_run; at the end student/tracking_ratio = the student's mean per-step
linear-velocity reward / the teacher's, both on the paper's command protocol with the same seed.
Artifacts: student/encoder.pt (history encoder weights + sizes, and the trunk when it is not the teacher run's: fine-tuned
with train_trunk, adapted with adapt_iterations);
with adapt_iterations, student/adapted_teacher.pt (the teacher's actor after its adaptation, ``adapt_teacher``).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import os
import tempfile
import time

import torch

from lab.evaluation.policies import checkpoint_path, load_policy
from lab.store import tracking
from trainers.ppo.runner import POLICY_FORMAT
from lab.evaluation.walk_check import describe
from lab.store.run_record import (ADAPTATION_RUN_TAG, ADAPTATION_SECONDS, CONFIG_TAG, GIT_SHA_TAG, ITERATIONS_RUN, KIND_TAG, PROFILE_TAG, SEED_TAG, SELECTED_BY,
                                  SELECTED_ITERATION, TEACHER_TAG, TRACKING_RATIO, git_sha, load_run_config)
from lab.training.checkpoint_selection import VALIDATION_SCORE
from lab.training.heartbeat import Heartbeat, console_heartbeat
from lab.training.stop_signal import sigterm_raises
from lab.training.stored_adaptation import adaptation_key, find_adaptation, load_adaptation, record_adaptation
from lab.training.student_selection import StudentSelection, is_due, validate_student
from trainers.errors import UserInputError
from trainers.names import LEARNING_RATE, episode_sum_key
from trainers.ppo.runner import ACTOR_ONLY, read_checkpoint
from trainers.rsl_adapter import EmpiricalNormalization
from trainers.student.averaging import WeightAverage
from trainers.student.dagger import Dataset, DaggerConfig, Student, dagger_iteration
from trainers.student.finetune import PPOSettings, ppo_iteration, teacher_std

ACTION_MSE, LATENT_MSE, BETA = "distill/action_mse", "distill/latent_mse", "distill/beta"
ENCODER_FORMAT = "idh-student/2"  # /2 records normalize_history; /1 encoders saw the raw history
STUDENT_TRACKING = "student/tracking_lin_vel"


def _tracking_per_step(env, act, steps: int) -> float:
    """Mean per-step tracking_lin_vel reward of ``act(obs)`` over ``steps`` policy steps (``act`` sees the env
    before each step)."""
    obs, total = env.get_observations(), 0.0
    with torch.no_grad():
        for _ in range(steps):
            obs, _, _, _ = env.step(act(obs))
            total += float(env.last_terms["tracking_lin_vel"].mean())
    return total / steps


def dagger_config(assignments=(), iterations: int | None = None, num_envs: int | None = None) -> DaggerConfig:
    """`lab distill`'s settings: the defaults, then each ``KEY=VALUE`` of ``assignments`` (a DaggerConfig field;
    another name is one line listing them), then ``iterations`` / ``num_envs`` where given."""
    from lab.config.overrides import apply_override

    cfg = DaggerConfig()
    names = [f.name for f in dataclasses.fields(DaggerConfig)]
    for assignment in assignments:
        if assignment.split("=", 1)[0].strip() not in names:
            raise UserInputError(f"--set {assignment}: lab distill's settings are {', '.join(names)}")
        apply_override(cfg, assignment)
    if iterations is not None:
        cfg.iterations = iterations
    if num_envs is not None:
        cfg.num_envs = num_envs
    return cfg


def dagger_env_overrides(cfg: DaggerConfig, seed: int, threads: int = 0) -> tuple[str, ...]:
    """The teacher's env as the DAgger robots' (``--set`` overrides of its resolved config): the seed, threads,
    ``episode_length_s`` (0: the teacher's), ``com_reveal_s`` (0: the COM seen from the spawn) and
    ``protocol_share`` (0: the teacher's commands alone)."""
    out = (f"env.seed={seed}",) + ((f"env.nthread={threads}",) if threads else ())
    out += (f"env.episode_length_s={cfg.episode_length_s}",) if cfg.episode_length_s else ()
    out += (f"env.randomization.com_reveal_s={cfg.com_reveal_s}",) if cfg.com_reveal_s else ()
    return out + ((f"env.commands.protocol_share={cfg.protocol_share}",) if cfg.protocol_share else ())


RL_METRICS = ("rl_reward", "rl_surrogate", "rl_value_loss")  # logged as distill/<name> in the PPO fine-tuning


def _fine_tuning(student: Student, critic, tcfg, cfg: DaggerConfig):
    """The PPO fine-tuning's optimizer (encoder, trunk when trained, the teacher's critic: rl_learning_rate), the
    teacher's exploration std x rl_std_scale and its PPO constants (trainers/student/finetune.py)."""
    params = [*student.encoder.parameters(), *(student.trunk.parameters() if cfg.train_trunk else ()),
              *critic.parameters()]
    ppo = PPOSettings(tcfg.ppo.gamma, tcfg.ppo.lam, tcfg.ppo.clip_param, tcfg.ppo.value_loss_coef)
    return torch.optim.Adam(params, lr=cfg.rl_learning_rate), cfg.rl_std_scale * teacher_std(student), ppo


def freeze_normalizers(module: torch.nn.Module) -> None:
    """Stops every rsl-rl EmpiricalNormalization inside ``module`` from updating: it learns until ``count`` reaches
    ``until`` samples, and ``until`` is set to the count it has now."""
    for m in module.modules():
        if isinstance(m, EmpiricalNormalization):
            m.until = int(m.count)


def _teacher_learning_rate(teacher_run: str, iteration: int, default: float) -> float:
    """The learning rate the teacher's PPO had reached at ``iteration`` (its logged ``train/learning_rate``: the
    adaptive schedule's, ~1e-4 at the end of a `cpu` training against 1e-3 at the start), else ``default``."""
    history = tracking.client().get_metric_history(teacher_run, LEARNING_RATE)
    at = [m.value for m in history if m.step == iteration]
    return at[-1] if at else default


def _set_learning_rate(alg, lr: float) -> None:
    alg.learning_rate = lr
    for group in alg.optimizer.param_groups:
        group["lr"] = lr


def adaptation_runner(teacher_run: str, cfg: DaggerConfig, seed: int, threads: int):
    """(runner, the teacher's checkpoint iteration): the teacher's PPO on ``cfg.adapt_envs`` robots with the
    privileged COM ramped in (``cfg.com_reveal_s``), its curricula where its checkpoint left them, its actor from
    the checkpoint and, with ``cfg.adapt_critic`` "teacher", its critic and Adam state (learning rate included)
    too; "fresh": a new critic from ``seed``. One line when "teacher" finds a checkpoint without a critic."""
    overrides = (f"env.seed={seed + 1}", f"env.randomization.com_reveal_s={cfg.com_reveal_s}",
                 *((f"env.nthread={threads}",) if threads else ()))
    _, local = load_run_config(teacher_run)
    path = checkpoint_path(teacher_run, local)
    own_critic = cfg.adapt_critic == "teacher"
    if own_critic and "critic_state_dict" not in read_checkpoint(path):
        raise UserInputError(f"distill adapt_critic=teacher: run {teacher_run}'s checkpoint holds its actor alone (a "
                             "committed run keeps no critic); use adapt_critic=fresh, or a teacher trained here")
    torch.manual_seed(seed)  # a fresh critic's initial weights
    _, _, _, runner = load_policy(teacher_run, cfg.adapt_envs, overrides, actor_only=True)
    with contextlib.redirect_stdout(io.StringIO()):  # the curricula's state, the actor and (own_critic) the critic
        checkpoint_iteration = runner.resume_from(path, None if own_critic else ACTOR_ONLY) - 1
    return runner, checkpoint_iteration


def adapt_teacher(teacher_run: str, cfg: DaggerConfig, seed: int, threads: int, beat=None):
    """(actor, its weights to save as student/adapted_teacher.pt): the teacher's actor after PPO of its own training
    (its PPO settings and curricula' end state) on ``cfg.adapt_envs`` robots with the privileged COM ramped in
    (``cfg.com_reveal_s``; ``adaptation_runner``). A fresh critic (``cfg.adapt_critic`` "fresh": a committed run
    holds no critic) first learns the values for ``cfg.adapt_critic_iterations`` with the actor frozen and the
    learning rate fixed, then actor and critic train ``cfg.adapt_iterations`` more from the learning rate the
    teacher's schedule had reached at its checkpoint; the teacher's own critic ("teacher") warms up as many
    iterations (0: none) and goes on at its checkpoint's learning rate. The actor's normalizers are frozen, so the
    student and its export normalize as the teacher run does. The teacher run itself is not changed."""
    runner, checkpoint_iteration = adaptation_runner(teacher_run, cfg, seed, threads)
    actor, alg = runner.alg.get_policy(), runner.alg
    freeze_normalizers(actor)
    start, total = time.time(), cfg.adapt_critic_iterations + cfg.adapt_iterations

    def phase(name: str, iterations: int, done_before: int, **learn) -> None:
        first = runner.current_learning_iteration

        def progress(it: int, timing: dict) -> None:
            if beat is not None and beat.due(it - first, iterations):
                done, elapsed = done_before + it - first + 1, time.time() - start
                eta = elapsed / done * (total - done)  # of the whole adaptation, both phases
                beat.say(f"adapt {name} it {it - first + 1:>4}/{iterations}  ETA {int(eta) // 60}:{int(eta) % 60:02d}  "
                         f"{elapsed:.0f} s")

        runner.on_iteration.append(progress)
        try:
            runner.learn(iterations, **learn)
        finally:
            runner.on_iteration.remove(progress)
        runner.current_learning_iteration += 1  # rsl-rl leaves it at the last iteration run

    schedule = alg.schedule
    actor.requires_grad_(False)
    alg.schedule = "fixed"  # the adaptive rule would raise the rate while the frozen actor's KL stays 0
    alg.critic_only = True  # the same critic as PPO's full update, without the frozen actor's forward pass
    phase("critic", cfg.adapt_critic_iterations, 0, init_at_random_ep_len=True)
    alg.critic_only = False
    actor.requires_grad_(True)
    alg.schedule = schedule
    if cfg.adapt_critic == "fresh":  # the teacher's own critic came with its optimizer's rate
        _set_learning_rate(alg, _teacher_learning_rate(teacher_run, checkpoint_iteration, alg.learning_rate))
    phase("teacher", cfg.adapt_iterations, cfg.adapt_critic_iterations)
    return actor, {"format": POLICY_FORMAT, "actor_state_dict": alg.save()["actor_state_dict"],
                   "iter": runner.current_learning_iteration - 1, "teacher_run": teacher_run}


def _use_threads(threads: int) -> None:
    """``threads`` > 0: torch at that many threads (MuJoCo's come with the env overrides); 0: every core."""
    if threads < 0:
        raise UserInputError(f"--threads must be >= 0 (0: every core), got {threads}")
    if threads:
        torch.set_num_threads(threads)


def _adapt_and_store(teacher_run: str, cfg: DaggerConfig, seed: int, threads: int, beat=None):
    """(actor, policy dict, the adaptation run): ``adapt_teacher`` now, stored with torch's generator after it."""
    key, start = adaptation_key(cfg, seed), time.time()
    actor, adapted = adapt_teacher(teacher_run, cfg, seed, threads, beat)
    return actor, adapted, record_adaptation(teacher_run, key, adapted, torch.get_rng_state(), start)


def adapt(teacher_run: str, cfg: DaggerConfig, seed: int = 0, threads: int = 0, beat=None) -> tuple[str, bool]:
    """`lab adapt`: (the adaptation run of ``teacher_run`` for ``cfg`` and ``seed``, whether it was made now): the
    stored one of the same key (lab/training/stored_adaptation.py), else ``adapt_teacher`` run and stored. The
    adaptation `lab distill --teacher RUN --seed SEED` with the same settings and threads then loads."""
    cfg.check()
    if not cfg.adapt_iterations:
        raise UserInputError("lab adapt with adapt_iterations=0: there is no adaptation to make (lab distill uses the "
                             "teacher as trained)")
    _use_threads(threads)
    found = find_adaptation(teacher_run, adaptation_key(cfg, seed))
    if found:
        return found, False
    with sigterm_raises():  # `kill PID`: exit 143, nothing stored
        return _adapt_and_store(teacher_run, cfg, seed, threads, beat)[2], True


def adapted_teacher(teacher_run: str, cfg: DaggerConfig, seed: int, threads: int, runner, beat=None, reuse: bool = True):
    """(actor, its policy dict as student/adapted_teacher.pt holds it, the adaptation run, whether it was made now)
    for a distillation: the stored adaptation of the same key loaded into ``runner``'s actor (the DAgger runner,
    built from the teacher's checkpoint) with torch's generator set where the adaptation left it, else (or with
    ``reuse`` false) ``adapt_teacher`` run now and stored. Either way the DAgger after it draws the same numbers
    (lab/training/stored_adaptation.py)."""
    found = find_adaptation(teacher_run, adaptation_key(cfg, seed)) if reuse else None
    if found is None:
        return (*_adapt_and_store(teacher_run, cfg, seed, threads, beat), True)
    adapted, rng_state = load_adaptation(found)
    if beat is not None:
        beat.say(f"adaptation: run {found}, stored (lab adapt); not made again")
    runner.alg.load({"actor_state_dict": adapted["actor_state_dict"]}, {"actor": True}, True)
    actor = runner.alg.get_policy()
    freeze_normalizers(actor)
    torch.set_rng_state(rng_state)
    return actor, adapted, found, False


def _student_run(teacher_run: str, tcfg, cfg: DaggerConfig, seed: int, adaptation_run: str | None,
                 adaptation_s: float, tags: dict[str, str] | None) -> str:
    """The student's MLflow run, created with its tags, DaggerConfig params and the adaptation's seconds."""
    c = tracking.client()
    run_id = c.create_run(tracking.experiment_id(tcfg.run.experiment), run_name=f"student-{tcfg.run.config}-s{tcfg.run.seed}",
                          tags={KIND_TAG: "student", TEACHER_TAG: teacher_run, CONFIG_TAG: tcfg.run.config,
                                SEED_TAG: str(tcfg.run.seed), PROFILE_TAG: tcfg.run.profile, GIT_SHA_TAG: git_sha(),
                                "mlflow.parentRunId": teacher_run,
                                **({ADAPTATION_RUN_TAG: adaptation_run} if adaptation_run else {}), **(tags or {})}
                          ).info.run_id
    for k, v in {**dataclasses.asdict(cfg), "seed": seed}.items():
        c.log_param(run_id, f"distill.{k}", v)
    c.log_metric(run_id, ADAPTATION_SECONDS, adaptation_s)
    return run_id


def _iterate(student: Student, env, runner, tcfg, cfg: DaggerConfig, opt, run_id: str, beat,
             teacher_run: str) -> tuple[dict | None, int, str]:
    """DAgger's iterations (then PPO fine-tuning's, ``rl_iterations``), each logged, with the validations that may
    stop it early and the weight average added along; then the student's weights chosen (``_select``)."""
    c = tracking.client()
    obs = env.get_observations()
    hist = student.new_history(cfg.num_envs)
    hist.reset(torch.arange(cfg.num_envs), obs["policy"])
    data = Dataset(cfg.buffer_iterations)
    judge_cfg, _ = load_run_config(teacher_run)  # the teacher's own conditions, as the verdict's
    selection = StudentSelection(judge_cfg) if cfg.select_checkpoint == "validation" else None
    average = WeightAverage([student.encoder, student.trunk]) if cfg.average_iterations else None
    averaged_from = max(0, cfg.iterations - cfg.average_iterations)  # the last K iterations, or all if fewer
    start = time.time()
    last = cfg.iterations - 1
    rl_from, rl_opt = cfg.iterations - cfg.rl_iterations, None
    for it in range(cfg.iterations):
        if it < rl_from:
            obs, m = dagger_iteration(student, env, hist, obs, opt, cfg, data, it)
        else:
            if rl_opt is None:
                rl_opt, rl_std, rl_ppo = _fine_tuning(student, runner.alg.critic, tcfg, cfg)
            obs, m = ppo_iteration(student, runner.alg.critic, env, hist, obs, rl_opt, cfg.steps, cfg.epochs,
                                   cfg.minibatches, rl_ppo, cfg.rl_bc_weight, cfg.latent_weight, rl_std)
        if average is not None and it >= averaged_from:
            average.add()
        metrics = {ACTION_MSE: m["action_mse"], LATENT_MSE: m["latent_mse"], BETA: m["beta"],
                   **{f"distill/{k}": m[k] for k in RL_METRICS if k in m}}
        track = env.extras["log"].get(episode_sum_key("tracking_lin_vel"))
        if track is not None:
            metrics[STUDENT_TRACKING] = float(torch.as_tensor(track).mean())
        c.log_batch(run_id, metrics=[tracking.Metric(k, v, int(time.time() * 1000), it) for k, v in metrics.items()])
        if beat is not None and beat.due(it, cfg.iterations):
            eta = (time.time() - start) / (it + 1) * (cfg.iterations - it - 1)
            line = (f"distill it {it + 1:>4}/{cfg.iterations}  ETA {int(eta) // 60}:{int(eta) % 60:02d}  "
                    f"action_mse {m['action_mse']:.4f}  latent_mse {m['latent_mse']:.4f}  beta {m['beta']:.2f}"
                    + (f"  rl reward {m['rl_reward']:.4f}  value loss {m['rl_value_loss']:.4f}"
                       if it >= rl_from else ""))
            beat.say(line)
        if selection is not None and is_due(it + 1, cfg.iterations, cfg.validation_from, cfg.validation_every):
            row = validate_student(student, judge_cfg, cfg.validation_gait_envs)
            c.log_metric(run_id, VALIDATION_SCORE, row["score"], step=it)
            line = "validation: " + describe({"iteration": it + 1, **row}) + f"  score {row['score']}/{selection.full}"
            if beat is not None:
                beat.say(line)
            if selection.offer(it, row["score"], student, row["gait"]["falls_per_env_minute"]):
                last = it
                break
    return _select(student, cfg, selection, average, averaged_from, last, run_id)


def _select(student: Student, cfg: DaggerConfig, selection, average, averaged_from: int, last: int,
            run_id: str) -> tuple[dict | None, int, str]:
    """The student's weights: the validated iterate, the mean of the last iterations, or the last; tagged with why.
    Returns (the last iteration's weights where the mean replaced them, else None; the iteration chosen; why)."""
    c = tracking.client()
    chosen, reason = selection.restore(student) if selection is not None else (last, "last")
    last_iterate = None
    if average is not None:  # the last iteration's weights are kept beside the mean, to compare them
        last_iterate = {"state_dict": copy.deepcopy(student.encoder.state_dict()),
                        "trunk_state_dict": copy.deepcopy(student.trunk.state_dict())}
        average.apply()
        reason = f"the mean of iterations {averaged_from + 1}-{cfg.iterations}"
    for key, value in ((SELECTED_ITERATION, str(chosen + 1)), (SELECTED_BY, reason)):
        c.set_tag(run_id, key, value)
    c.log_metric(run_id, ITERATIONS_RUN, last + 1)
    return last_iterate, chosen, reason


def _tracking_ratio(student: Student, teacher_run: str, seed: int, eval_steps: int, env_threads: tuple,
                    run_id: str) -> tuple[float, float]:
    """Student vs teacher on the same commands (the protocol) and seed, 16 robots: (student, teacher) tracking
    reward per step, logged with their ratio."""
    c = tracking.client()
    protocol = (f"env.seed={seed}", "env.commands.mode=protocol") + env_threads
    ratio_env, teacher_policy, _, _ = load_policy(teacher_run, 16, protocol)
    teacher = _tracking_per_step(ratio_env, teacher_policy, eval_steps)
    ratio_env2, _, _, _ = load_policy(teacher_run, 16, protocol)
    h2 = student.new_history(16)

    def student_act(o):  # the window starts over with each episode, as in training and in the export
        h2.push(o["policy"])
        fresh = torch.nonzero(ratio_env2.episode_length_buf == 0).flatten()
        if len(fresh):
            h2.reset(fresh, o["policy"])
        return student(h2.buf.clone())

    studentv = _tracking_per_step(ratio_env2, student_act, eval_steps)
    c.log_metric(run_id, TRACKING_RATIO, studentv / max(teacher, 1e-9))
    c.log_metric(run_id, "student/tracking_per_step", studentv)
    c.log_metric(run_id, "teacher/tracking_per_step", teacher)
    return studentv, teacher


def _log_encoder(student: Student, cfg: DaggerConfig, teacher_run: str, adapted, last_iterate, run_id: str) -> None:
    """encoder.pt (the encoder, and the trunk where it is not the teacher run's), the last iterate beside an
    average, and the adapted teacher, as the run's artifacts."""
    c = tracking.client()
    with tempfile.TemporaryDirectory(prefix="idh-student-") as folder:  # removed once logged
        path = os.path.join(folder, "encoder.pt")
        encoder = {"format": ENCODER_FORMAT, "state_dict": student.encoder.state_dict(), "history": cfg.history,
                   "normalize_history": cfg.normalize_history, "history_fill": cfg.history_fill,
                   **({"trunk_state_dict": student.trunk.state_dict()} if cfg.train_trunk or adapted else {}),
                   "num_obs": student.encoder.num_obs, "latent_dim": student.encoder.latent_dim,
                   "teacher_run": teacher_run}
        torch.save(encoder, path)
        c.log_artifact(run_id, path, "student")
        if last_iterate is not None:  # encoder.pt's format with the last iteration's weights
            torch.save({**encoder, **last_iterate}, os.path.join(folder, "last_iterate.pt"))
            c.log_artifact(run_id, os.path.join(folder, "last_iterate.pt"), "student")
        if adapted is not None:  # a policy file as `lab results export` writes one: check_checkpoint reads it
            torch.save(adapted, os.path.join(folder, "adapted_teacher.pt"))
            c.log_artifact(run_id, os.path.join(folder, "adapted_teacher.pt"), "student")


def distill(teacher_run: str, cfg: DaggerConfig | None = None, seed: int = 0, eval_steps: int = 500,
            console: bool = True, threads: int = 0, tags: dict[str, str] | None = None,
            heartbeat: Heartbeat | None = None, reuse_adaptation: bool = True) -> str:
    """Train a student of ``teacher_run`` (module doc) and return its run id. ``threads`` > 0 limits torch and
    MuJoCo to that many threads (to distil beside a training), 0 uses every core. ``tags``: more tags for the
    student run from its creation (a study's, so that a sweep finding it RUNNING after a kill can end it).
    ``heartbeat``: with ``console=False``, its progress lines and every validation's (a sweep's student stage).
    ``reuse_adaptation``: load the teacher's stored adaptation of these settings where there is one (`lab adapt`;
    the student is the same, bit for bit); false: adapt again (and store that one too)."""
    cfg = cfg or DaggerConfig()
    cfg.check()
    _use_threads(threads)
    env_threads = (f"env.nthread={threads}",) if threads else ()
    num_envs = cfg.num_envs
    env, _, tcfg, runner = load_policy(teacher_run, num_envs, dagger_env_overrides(cfg, seed, threads))
    torch.manual_seed(seed)
    # staggered ages: time-outs (and so start-ups) spread over the iterations instead of coming all at once
    env.episode_length_buf = torch.randint(0, env.max_episode_length, (num_envs,))
    beat = console_heartbeat() if console else heartbeat
    adapting = time.time()
    teacher_actor, adapted, adaptation_run, made = runner.alg.get_policy(), None, None, False
    if cfg.adapt_iterations:
        with sigterm_raises():  # `kill PID` in the adaptation: exit 143 as in DAgger (no student run exists yet)
            teacher_actor, adapted, adaptation_run, made = adapted_teacher(teacher_run, cfg, seed, threads, runner,
                                                                           beat, reuse_adaptation)
    adaptation_s = time.time() - adapting if made else 0.0  # a stored adaptation was made before
    student = Student(teacher_actor, cfg.history, cfg.normalize_history, cfg.train_trunk, cfg.history_fill)
    groups = [{"params": student.encoder.parameters(), "lr": cfg.learning_rate}]
    if cfg.train_trunk:
        groups.append({"params": student.trunk.parameters(), "lr": cfg.trunk_learning_rate})
    opt = torch.optim.Adam(groups)
    c = tracking.client()
    run_id = _student_run(teacher_run, tcfg, cfg, seed, adaptation_run, adaptation_s, tags)
    with sigterm_raises():  # `kill PID` ends the run KILLED, as for `lab train`
        try:
            last_iterate, chosen, reason = _iterate(student, env, runner, tcfg, cfg, opt, run_id, beat, teacher_run)
            if console:
                print(f"selected student: DAgger iteration {chosen + 1} ({reason})", flush=True)
            studentv, teacher = _tracking_ratio(student, teacher_run, seed, eval_steps, env_threads, run_id)
            _log_encoder(student, cfg, teacher_run, adapted, last_iterate, run_id)
        except BaseException:
            c.set_terminated(run_id, "KILLED")
            raise
    c.set_terminated(run_id, "FINISHED")
    if console:
        print(f"student run {run_id}: tracking {studentv:.4f} per step vs teacher {teacher:.4f} "
              f"({100 * studentv / max(teacher, 1e-9):.0f}%)")
    return run_id
