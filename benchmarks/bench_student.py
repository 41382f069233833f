"""ONNX inference time of one student step (history 100 x 42 -> 12 actions) on one core.

Usage: `python benchmarks/bench_student.py DIR/policy.onnx` (from `lab export`).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import onnxruntime


def main(path: str, n: int = 2000) -> None:
    opts = onnxruntime.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = onnxruntime.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    h = np.random.default_rng(0).normal(size=(1, 100, 42)).astype(np.float32)
    for _ in range(50):
        sess.run(None, {"obs_history": h})
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        sess.run(None, {"obs_history": h})
        times.append(time.perf_counter() - t0)
    t = np.array(times) * 1e3
    print(json.dumps({"steps": n, "mean_ms": round(float(t.mean()), 4), "p50_ms": round(float(np.median(t)), 4),
                      "p99_ms": round(float(np.percentile(t, 99)), 4), "threads": 1}))


if __name__ == "__main__":
    main(sys.argv[1])
