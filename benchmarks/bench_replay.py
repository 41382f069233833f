"""Replay benchmark: record a 1000-step rollout of one robot as .rrd; time and size of the recording.

Trains a smoke-profile run in a temporary store for a policy, rolls it out (timed separately), then
times `lab.replay.recording.save` (geometry, poses, every series, blueprint). Run: `python benchmarks/bench_replay.py`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time


def main(steps: int = 1000) -> None:
    os.environ["IDH_DATA_DIR"] = tempfile.mkdtemp(prefix="idh-bench-replay-")
    os.environ.pop("MLFLOW_TRACKING_URI", None)
    from lab.config.presets import resolve
    from lab.replay.recording import save
    from lab.evaluation.rollout import rollout
    from lab.training.train import train

    run_id = train(resolve("with_aux", "smoke", 0), console=False)
    t0 = time.time()
    traces, model, terrain = rollout([run_id], steps)
    rollout_s = time.time() - t0
    path = os.path.join(os.environ["IDH_DATA_DIR"], "replay.rrd")
    t0 = time.time()
    save(traces, model, terrain, path)
    record_s = time.time() - t0
    print(json.dumps({"steps": steps, "robots": 1, "rollout_s": round(rollout_s, 2), "record_s": round(record_s, 2),
                      "rrd_mb": round(os.path.getsize(path) / 2 ** 20, 2)}))


if __name__ == "__main__":
    main()
