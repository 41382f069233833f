"""`lab demo` (`make demo`): the three configurations trained briefly, sim logs, and the report bundle."""

from __future__ import annotations

import os
import time

from lab.config.presets import CONFIGURATIONS, resolve
from lab.evaluation.evaluate import evaluate_run
from lab.store.paths import data_dir
from lab.reporting.report import report_all
from lab.training.train import train
from reports.robot_log import write


def demo(profile: str = "demo", seed: int = 0, eval_steps: int = 1000) -> str:
    """Train baseline, no_aux, with_aux (one seed), evaluate each, write the bundle; return index.md's path."""
    start = time.time()
    logs_dir = data_dir() / "logs" / "demo"
    out = data_dir() / "reports" / "demo"
    run_ids = []
    for config in CONFIGURATIONS:
        print(f"== demo: training {config} (profile {profile}, seed {seed})", flush=True)
        run_id = train(resolve(config, profile, seed))
        run_ids.append(run_id)
        print(f"== demo: {eval_steps} evaluation steps of {config} under the paper's command protocol", flush=True)
        write(evaluate_run(run_id, eval_steps, seed, progress=False), str(logs_dir / f"{config}.parquet"))
    result = report_all(str(out), run_ids=run_ids, logs=[str(logs_dir)], last_k=10)
    index = os.path.join(out, "index.md")
    print(f"== demo: done in {(time.time() - start) / 60:.1f} min; {len(result['written'])} files, report: {index}")
    return index
