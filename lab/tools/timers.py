"""Wall-clock timers around named calls, for the benchmarks that say where a run's time goes."""

from __future__ import annotations

import threading
import time
from collections import defaultdict


class Timers:
    """Seconds and calls summed per name; safe to add from the shard threads."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._lock = threading.Lock()

    def wrap(self, fn, name: str):
        """``fn`` with its wall time added to ``name`` on every call."""
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                with self._lock:
                    self.seconds[name] += time.perf_counter() - start
                    self.calls[name] += 1
        return timed

    def per_call(self, name: str) -> float:
        """Mean seconds a call of ``name`` (0 when it was never called)."""
        calls = self.calls.get(name, 0)
        return self.seconds.get(name, 0.0) / calls if calls else 0.0
