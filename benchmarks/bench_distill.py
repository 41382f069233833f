"""Wall time of one `lab distill` (the students issue's target: <= 10 minutes on a 2-core box, goal 5).

Distils a student of a teacher run (``--teacher RUN``) or of a shipped one (``--pretrained NAME``: no training
needed on a fresh clone) with `lab distill`'s settings (today's defaults, or ``--set KEY=VALUE`` /
``--iterations N``), then prints one JSON line: the whole distillation's minutes, split into the teacher's
adaptation (from the start to the student run's creation) and the student run (DAgger, its export-free checks,
MLflow's run time), whether the adaptation was made now or loaded from the teacher's stored one (`lab adapt`,
lab/training/stored_adaptation.py; ``--adapt-again`` makes it anew), the CPU, the threads, and whether it is
within ``--target-min``. Exit 1 when it is not.
Measure on a quiet box: another job on the 2 cores makes every phase several times slower.

Run: `python benchmarks/bench_distill.py --pretrained baseline [--threads 0] [--target-min 10]`
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

from lab.store import tracking
from lab.store.run_record import ADAPTATION_RUN_TAG, ADAPTATION_SECONDS
from lab.cli.common import add_teacher_choice, chosen_teacher
from lab.training.distill import dagger_config, distill
from trainers.errors import UserInputError

DISTILL_TARGET_MIN = 10.0  # the students issue's bound on this box (its goal: 5)


def cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo), else platform's processor string."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def measure(teacher: str, settings: list[str], iterations: int | None, threads: int, target_min: float,
            reuse_adaptation: bool = True) -> dict:
    """Distil one student of ``teacher`` and time it (module doc)."""
    cfg = dagger_config(settings, iterations)
    start = time.time()
    student = distill(teacher, cfg, console=False, threads=threads, reuse_adaptation=reuse_adaptation)
    total = time.time() - start
    run = tracking.client().get_run(student)
    info = run.info
    adaptation = max(0.0, info.start_time / 1000.0 - start)
    made = run.data.metrics.get(ADAPTATION_SECONDS, 0.0) > 0
    stored = run.data.tags.get(ADAPTATION_RUN_TAG)
    return {"student": student, "minutes": round(total / 60, 2), "adaptation_min": round(adaptation / 60, 2),
            # "made": adapted in this distillation (and stored); "stored": loaded from `lab adapt`'s run; "none"
            "adaptation": "made" if made else ("stored" if stored else "none"), "adaptation_run": stored,
            "run_min": round((info.end_time - info.start_time) / 60000.0, 2), "iterations": cfg.iterations,
            "adapt_iterations": cfg.adapt_critic_iterations + cfg.adapt_iterations if cfg.adapt_iterations else 0,
            "threads": threads, "cpu": cpu_name(), "target_min": target_min, "within": total / 60 <= target_min}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_teacher_choice(p)
    p.add_argument("--set", action="append", default=[], help="a DaggerConfig field, KEY=VALUE (lab distill's)")
    p.add_argument("--iterations", type=int, default=None, help="DAgger iterations (default: lab distill's)")
    p.add_argument("--threads", type=int, default=0, help="torch and MuJoCo threads (0: every core)")
    p.add_argument("--target-min", type=float, default=DISTILL_TARGET_MIN, help="the bound, minutes")
    p.add_argument("--adapt-again", action="store_true", help="adapt the teacher even where its adaptation is stored")
    args = p.parse_args(argv)
    try:
        row = measure(chosen_teacher(args), args.set, args.iterations, args.threads, args.target_min,
                      not args.adapt_again)
    except UserInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(row), flush=True)
    return 0 if row["within"] else 1


if __name__ == "__main__":
    sys.exit(main())
