"""Figures: the paper's training curves (four panels) and its real-robot comparison window.

Curves: per configuration, the mean over seeds of a metric against iteration with a 95% t band
(seeds that logged that iteration). Real robot: commands, mean joint position-error rate
mean_j |d(q_des - q)/dt|, mean |tau| and mechanical power sum_j |tau dq| over a 250-step window.
Both written as PNG and PDF.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats as st  # noqa: E402

from reports.real_robot import CONFIG_LABELS  # noqa: E402
from reports.robot_log import RobotLog  # noqa: E402
from trainers.atomic import atomic_path  # noqa: E402
from trainers.names import episode_sum_key  # noqa: E402

CURVE_PANELS = (
    (episode_sum_key("tracking_lin_vel"), "Tracking linear velocity"),
    (episode_sum_key("lin_vel_z"), "Linear velocity z"),
    (episode_sum_key("power"), "Power consumption"),
    (episode_sum_key("action_rate"), "Action smoothness (action rate)"),
)
COLORS = {"baseline": "tab:gray", "no_aux": "tab:blue", "with_aux": "tab:orange"}


def save_figure(fig, out_base: str) -> list[str]:
    paths = []
    for ext in ("png", "pdf"):
        path = f"{out_base}.{ext}"
        with atomic_path(path, suffix=f".{ext}") as tmp:
            # no creation date in the PDF, so a figure regenerated from the same runs is the same file
            fig.savefig(tmp, dpi=120, bbox_inches="tight", metadata={"CreationDate": None} if ext == "pdf" else None)
        paths.append(path)
    plt.close(fig)
    return paths


def mean_band(frame: pd.DataFrame) -> pd.DataFrame:
    """Per step: mean, low, high over runs (t interval; NaN band where one run)."""
    g = frame.groupby("step")["value"]
    m, s, n = g.mean(), g.std(ddof=1), g.count()
    half = st.t.ppf(0.975, np.maximum(n - 1, 1)) * s / np.sqrt(n)
    half[n < 2] = np.nan
    return pd.DataFrame({"mean": m, "low": m - half, "high": m + half})


def curves_figure(hist: pd.DataFrame, out_base: str) -> list[str]:
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    configs = [c for c in CONFIG_LABELS if c in set(hist["config"])] + sorted(set(hist["config"]) - set(CONFIG_LABELS))
    for ax, (key, title) in zip(axes.flat, CURVE_PANELS):
        for c in configs:
            sub = hist[(hist["metric"] == key) & (hist["config"] == c)]
            if sub.empty:
                continue
            band = mean_band(sub)
            n_runs = sub["run_id"].nunique()
            ax.plot(band.index, band["mean"], color=COLORS.get(c), label=f"{CONFIG_LABELS.get(c, c)} (n={n_runs})")
            ax.fill_between(band.index, band["low"], band["high"], color=COLORS.get(c), alpha=0.25, linewidth=0)
        ax.set_title(title)
        ax.set_ylabel("mean episode sum")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("iteration")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle("Training curves: mean over seeds, 95% band")
    return save_figure(fig, out_base)


def real_robot_figure(logs: dict[str, RobotLog], out_base: str, window: int = 250, start: int = 0) -> list[str]:
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for c, log in logs.items():
        sl = slice(start, start + window)
        t = log.frame["time"].to_numpy()[sl]
        err = log.joints("q_des") - log.joints("q")
        err_rate = np.r_[0.0, np.abs(np.diff(err, axis=0) / log.dt).mean(1)][sl]
        tau, dq = log.joints("tau"), log.joints("dq")
        label, color = CONFIG_LABELS.get(c, c), COLORS.get(c)
        axes[0].plot(t, log.frame["cmd_vx"].to_numpy()[sl], color=color, label=f"{label} cmd vx")
        if "base_vx" in log.frame:
            axes[0].plot(t, log.frame["base_vx"].to_numpy()[sl], color=color, linestyle=":", label=f"{label} vx")
        axes[1].plot(t, err_rate, color=color, label=label)
        axes[2].plot(t, np.abs(tau).mean(1)[sl], color=color, label=label)
        axes[3].plot(t, np.abs(tau * dq).sum(1)[sl], color=color, label=label)
    for ax, title in zip(axes, ("Velocity commands [m/s]", "Mean joint position error rate [rad/s]",
                                "Mean absolute torque [N m]", "Mechanical power [W]")):
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Robot logs, {window} policy steps from step {start}")
    return save_figure(fig, out_base)
