"""Where one `lab distill`'s time goes: the adaptation's rollouts and PPO updates, DAgger's collection and fitting.

Distils a short student of a teacher run (``--teacher RUN``) or of a shipped one (``--pretrained NAME``) with
`lab distill`'s settings and ``--set KEY=VALUE`` overrides, at ``--iterations`` DAgger iterations and
``--adapt`` critic and ``--adapt`` teacher iterations of the adaptation (10 each by default: the per-iteration
costs of a full distillation, in ~2 minutes), with wall-clock timers around
- the adaptation's PPO updates (``IDHPPO.update``), split into the critic warm-up's (actor frozen) and the
  teacher phase's (both trained); the rest of the adaptation is its rollouts (and its start-up);
- DAgger's collection (``trainers.student.dagger.collect``: env steps, teacher labels, the student's TCN on
  every step's windows) and its fitting (``fit``: the epochs of Adam steps on the TCN and the trunk);
then times the TCN's forward and backward on one minibatch of windows alone, with oneDNN (torch's default on
CPU), without it, and through nn.Conv1d's own path instead of the encoder's one-row 2D convolutions. Prints one
JSON line of seconds per iteration. The student run it makes is a real run in the store. Measure on a quiet box.

Run: `python benchmarks/distill_breakdown.py --pretrained baseline [--iterations 10] [--adapt 10] [--set KEY=VALUE]`
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import torch

import lab.training.distill as distill_module
from lab.cli.common import add_teacher_choice, chosen_teacher
from lab.tools.timers import Timers
import trainers.student.dagger as dagger
from trainers.errors import UserInputError
from trainers.ppo.idh_ppo import IDHPPO
from trainers.student.tcn import TCNEncoder


def _phase_timed_update(timers: Timers):
    """``IDHPPO.update`` timed as "update_critic_phase" while the actor is frozen (the critic warm-up), else as
    "update_teacher_phase" (both trained)."""
    critic, teacher = (timers.wrap(IDHPPO.update, name) for name in ("update_critic_phase", "update_teacher_phase"))

    def update(alg):
        frozen = not any(p.requires_grad for p in alg._raw_actor.parameters())
        return (critic if frozen else teacher)(alg)
    return update


def tcn_minibatch_seconds(num_obs: int, latent_dim: int, history: int, batch: int, repeats: int = 4) -> dict:
    """Forward + backward of the TCN on one minibatch of random windows (batch, history, num_obs), seconds: as the
    encoder computes it (each block a one-row 2D convolution) with oneDNN and without, and through its nn.Conv1d
    modules' own path (the same weights; what it computed before)."""
    torch.manual_seed(0)
    encoder = TCNEncoder(num_obs, latent_dim, history)
    windows = torch.randn(batch, history, num_obs)

    def conv1d(h: torch.Tensor) -> torch.Tensor:
        return encoder.head(encoder.convs(h.transpose(1, 2)).flatten(1))

    out = {}
    for name, forward, enabled in (("onednn", encoder, True), ("no_onednn", encoder, False),
                                   ("conv1d_onednn", conv1d, True)):
        def once() -> None:
            encoder.zero_grad()
            forward(windows).pow(2).mean().backward()

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch's note, on entering the flags, that TF32 on oneDNN needs an Intel GPU
            with torch.backends.mkldnn.flags(enabled=enabled):
                once()
                start = time.perf_counter()
                for _ in range(repeats):
                    once()
                out[name] = round((time.perf_counter() - start) / repeats, 3)
    return out


def measure(teacher: str, settings: list[str], iterations: int, adapt: int) -> dict:
    """Distil a short student of ``teacher`` with timers around its parts (module doc)."""
    cfg = distill_module.dagger_config([*settings, f"adapt_iterations={adapt}", f"adapt_critic_iterations={adapt}"],
                                       iterations)
    timers, students = Timers(), []
    fit_timed = timers.wrap(dagger.fit, "fit")

    def fit(student, *args, **kwargs):
        students[:1] = [student]  # the TCN's sizes, for timing it alone
        return fit_timed(student, *args, **kwargs)

    patches = [(IDHPPO, "update", _phase_timed_update(timers)),
               (dagger, "collect", timers.wrap(dagger.collect, "collect")),
               (dagger, "fit", fit),
               (distill_module, "adapt_teacher", timers.wrap(distill_module.adapt_teacher, "adaptation"))]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, fn in patches:
        setattr(owner, name, fn)
    start = time.perf_counter()
    try:
        distill_module.distill(teacher, cfg, console=False, reuse_adaptation=False)  # its adaptation timed too
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    total = time.perf_counter() - start
    s, encoder = timers.seconds, students[0].encoder
    adapt_iterations = 2 * adapt
    updates = s["update_critic_phase"] + s["update_teacher_phase"]
    batch = cfg.num_envs * cfg.steps // cfg.minibatches  # a fit minibatch: an epoch draws one iteration's samples
    return {"teacher": teacher, "total_s": round(total, 1), "iterations": iterations, "adapt_iterations": adapt_iterations,
            "adaptation_s": round(s["adaptation"], 1),
            "adapt_update_critic_phase_s_per_it": round(timers.per_call("update_critic_phase"), 3),
            "adapt_update_teacher_phase_s_per_it": round(timers.per_call("update_teacher_phase"), 3),
            "adapt_rest_s_per_it": round((s["adaptation"] - updates) / max(1, adapt_iterations), 3),
            "dagger_collect_s_per_it": round(timers.per_call("collect"), 3),
            "dagger_fit_s_per_it": round(timers.per_call("fit"), 3),
            "fit_minibatches_per_it": cfg.epochs * cfg.minibatches, "fit_minibatch": batch,
            "tcn_fwd_bwd_s_per_minibatch": tcn_minibatch_seconds(encoder.num_obs, encoder.latent_dim, encoder.history, batch),
            "calls": dict(timers.calls), "threads": torch.get_num_threads()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_teacher_choice(p)
    p.add_argument("--set", action="append", default=[], help="a DaggerConfig field, KEY=VALUE (lab distill's)")
    p.add_argument("--iterations", type=int, default=10, help="DAgger iterations")
    p.add_argument("--adapt", type=int, default=10, help="critic warm-up iterations, and as many teacher iterations")
    args = p.parse_args(argv)
    try:
        row = measure(chosen_teacher(args), args.set, args.iterations, args.adapt)
    except UserInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
