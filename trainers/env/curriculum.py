"""Training curricula as pure functions of the iteration (or of a measured progress signal).

- stiffness warm start: an assistive PD kp_a (q_des - q) - kd_a dq added to the actuator model's torque,
  annealed to exactly zero (``assist_gains``), so the end of training and every evaluation use the
  actuator model alone;
- randomization ranges: every range scaled about its nominal value by s in [0, 1] (``dr_scale``,
  ``scaled_range``), reaching the configured (paper's) ranges at s = 1;
- penalties: every negative-weight term's weight (and the dynamics reward) x p in [0, 1] (``penalty_scale``);
- command ranges: scaled by c, grown by a fixed step after each iteration whose tracking fraction
  reached a threshold (``next_command_scale``), up to 1.

``CurriculumState`` is what a checkpoint stores: the iteration and the progress-driven command scale.
An env never told an iteration stays at the end state (no assistance, full ranges, full commands).
"""

from __future__ import annotations

from dataclasses import dataclass

from trainers.env.config import CurriculumConfig


def linear_ramp(iteration: int, window: tuple[int, int], start: float, end: float) -> float:
    """``start`` up to iteration window[0], linear to ``end`` at window[1], ``end`` afterwards."""
    begin, finish = window
    if iteration <= begin:
        return start if finish > begin or iteration < begin else end
    if iteration >= finish:
        return end
    return start + (end - start) * (iteration - begin) / (finish - begin)


def assist_gains(cfg: CurriculumConfig, iteration: int) -> tuple[float, float]:
    """(kp_a, kd_a) at ``iteration``: the configured gains, annealed linearly to 0 over assist_iterations."""
    share = linear_ramp(iteration, cfg.assist_iterations, 1.0, 0.0)
    return cfg.assist_kp * share, cfg.assist_kd * share


def dr_scale(cfg: CurriculumConfig, iteration: int) -> float:
    """Share s of the randomization ranges at ``iteration``: dr_scale_start, linearly to 1 over dr_iterations."""
    return linear_ramp(iteration, cfg.dr_iterations, cfg.dr_scale_start, 1.0)


def penalty_scale(cfg: CurriculumConfig, iteration: int) -> float:
    """Factor p on the penalties' weights at ``iteration``: penalty_scale_start, linearly to 1 over penalty_iterations."""
    return linear_ramp(iteration, cfg.penalty_iterations, cfg.penalty_scale_start, 1.0)


def scaled_range(bounds: tuple[float, float], nominal: float, scale: float) -> tuple[float, float]:
    """(lo, hi) shrunk about ``nominal``: (nominal + s (lo - nominal), nominal + s (hi - nominal))."""
    lo, hi = bounds
    return nominal + scale * (lo - nominal), nominal + scale * (hi - nominal)


def next_command_scale(cfg: CurriculumConfig, scale: float, tracking: float | None) -> float:
    """c after an iteration with tracking fraction ``tracking`` (None: no episode ended): c + step when
    tracking >= command_threshold, capped at 1; unchanged otherwise."""
    if tracking is None or tracking < cfg.command_threshold:
        return scale
    return min(1.0, scale + cfg.command_scale_step)


def last_ramp_iteration(cfg: CurriculumConfig) -> int:
    """The iteration from which the iteration-driven curricula stand at their end (0 when none is set)."""
    ends = [cfg.assist_iterations[1] if (cfg.assist_kp or cfg.assist_kd) else 0,
            cfg.dr_iterations[1] if cfg.dr_scale_start < 1 else 0,
            cfg.penalty_iterations[1] if cfg.penalty_scale_start < 1 else 0]
    return max(ends)


@dataclass
class CurriculumState:
    """Where the curricula stand; ``iteration`` None means "not training": the end state."""

    iteration: int | None = None
    command_scale: float = 1.0

    def to_dict(self) -> dict:
        return {"iteration": self.iteration, "command_scale": self.command_scale}

    @classmethod
    def from_dict(cls, data: dict) -> "CurriculumState":
        return cls(iteration=data["iteration"], command_scale=float(data["command_scale"]))
