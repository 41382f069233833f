"""Does a teacher still walk after `lab distill`'s adaptation (``adapt_teacher``)? The teacher's actor trained
under the ramped-in privileged COM (``--set com_reveal_s=S --set adapt_iterations=N
[--set adapt_critic_iterations=K]``, the DAgger settings' keys), then judged by the teachers' verdict
(``check_checkpoint``: the teacher run's own config, one protocol robot and the gait rollout) at each ``--seed``,
printed as `lab walk-check` prints a checkpoint. ``--from-student RUN``: judge the adapted teacher a `lab distill`
run saved (its student/adapted_teacher.pt) instead of adapting one here. ``--env KEY=VALUE``: the verdict's env
with that override of the teacher's config (e.g. ``env.randomization.com_reveal_s=2.0``: the student's condition).

Run: `python benchmarks/adapted_teacher.py TEACHER_RUN --set com_reveal_s=2.0 --set adapt_iterations=10 [--seed 0]`
or `python benchmarks/adapted_teacher.py --from-student STUDENT_RUN [--seed 0,1,2]`
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import torch

from lab.evaluation.walk_check import check_checkpoint, describe
from lab.store import tracking
from lab.store.run_record import TEACHER_TAG
from lab.training.distill import adapt_teacher, dagger_config
from lab.training.heartbeat import console_heartbeat
from trainers.errors import UserInputError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("teacher", nargs="?", help="teacher run id (with --set: adapt it here)")
    p.add_argument("--from-student", help="a student run whose student/adapted_teacher.pt to judge")
    p.add_argument("--set", action="append", default=[], help="DAgger settings, KEY=VALUE (lab distill's)")
    p.add_argument("--seed", default="0", help="evaluation seeds, comma-separated")
    p.add_argument("--env", action="append", default=[], help="an override of the verdict's env, KEY=VALUE")
    p.add_argument("--adapt-seed", type=int, default=0, help="the distillation's seed (lab distill --seed)")
    args = p.parse_args(argv)
    try:
        seeds = tuple(int(s) for s in args.seed.split(","))
    except ValueError:
        print(f"error: --seed takes comma-separated integers, got {args.seed!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="idh-adapted-") as tmp:
        try:
            if args.from_student:
                c = tracking.client()
                teacher = c.get_run(args.from_student).data.tags[TEACHER_TAG]
                path = c.download_artifacts(args.from_student, "student/adapted_teacher.pt", tmp)
            elif args.teacher:
                teacher, start, cfg = args.teacher, time.time(), dagger_config(args.set)
                cfg.check()
                _, adapted = adapt_teacher(teacher, cfg, args.adapt_seed, 0, console_heartbeat())
                path = os.path.join(tmp, "adapted_teacher.pt")
                torch.save(adapted, path)
                print(f"adapted in {time.time() - start:.0f} s", flush=True)
            else:
                print("error: name a teacher run to adapt, or --from-student RUN", file=sys.stderr)
                return 2
            for seed in seeds:
                row = check_checkpoint(teacher, path, seed=seed, overrides=tuple(args.env))
                print(f"seed {seed}  {describe(row)}", flush=True)
        except UserInputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
