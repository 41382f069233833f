"""The student as the mean of its last iterations' weights (stochastic weight averaging, Izmailov et al. 2018).

DAgger's last iterations train on nearly the same data (the student's own states, beta = 0), and each leaves the
student's weights theta_k a step of Adam's noise away from the last: the verdict's start-up falls moved by 2x from
one validated checkpoint to the next (BENCHMARKS.md, "Students of the walking teachers", v1). The mean of the K
iterates

    theta_bar = (1 / K) sum_{k = n - K + 1}^{n} theta_k,

kept as a running mean theta_bar_k = theta_bar_{k-1} + (theta_k - theta_bar_{k-1}) / k, is the student DAgger
returns (``DaggerConfig.average_iterations``). The student's modules have no buffers (convolutions, ELU, linear
layers, LayerNorm), so their parameters are the whole state. Measured against each run's own last iterate on four
teachers (BENCHMARKS.md, a8 and a9): 26 falls against 24, no difference those counts can show.
"""

from __future__ import annotations

import torch


class WeightAverage:
    """Running mean of ``modules``' parameters over the calls of ``add`` (each after one DAgger iteration)."""

    def __init__(self, modules: list[torch.nn.Module]):
        self.params = [p for m in modules for p in m.parameters()]
        self.mean = [torch.zeros_like(p) for p in self.params]
        self.count = 0

    def add(self) -> None:
        """theta_bar <- theta_bar + (theta - theta_bar) / k for the k-th iterate theta (module doc)."""
        self.count += 1
        with torch.no_grad():
            for mean, p in zip(self.mean, self.params):
                mean.add_(p.detach() - mean, alpha=1.0 / self.count)

    def apply(self) -> None:
        """The modules' parameters become the mean (nothing when no iterate was added)."""
        if not self.count:
            return
        with torch.no_grad():
            for mean, p in zip(self.mean, self.params):
                p.copy_(mean)
