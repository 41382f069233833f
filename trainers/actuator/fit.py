"""Fit the actuator network to an actuator log and report per-joint held-out RMSE and R^2.

Samples: every row t of a segment with two rows before it gives x = [e_t, e_{t-1}, e_{t-2}, dq_t,
dq_{t-1}, dq_{t-2}] (e = q_des - q) and y = tau_t. The last ``holdout`` share of every segment (in
time) is held out; the rest trains one net per joint type (Adam, mean squared error of the torque
divided by its per-type scale; cosine learning-rate decay). The minibatch is at most ``batch`` rows
per type and small enough that an epoch has at least 64 steps, so short logs still train.
R^2 = 1 - sum (y - y_hat)^2 / sum (y - mean y)^2 on the held-out rows of each joint.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from trainers.actuator.logs import column
from trainers.actuator.net import HISTORY, JOINT_TYPE, N_TYPES, ActuatorNet
from trainers.errors import UserInputError
from trainers.robot import constants as C

PHYSICS_RATE = 200.0  # Hz; the net runs once per 5 ms substep


@dataclass
class FitReport:
    rmse: dict[str, float]  # per joint, held-out, N m
    r2: dict[str, float]  # per joint, held-out
    train_samples: int
    test_samples: int

    def table(self) -> str:
        lines = [f"{'joint':<16}{'RMSE [N m]':>12}{'R^2':>9}"]
        for j in C.JOINT_NAMES:
            lines.append(f"{j:<16}{self.rmse[j]:>12.4f}{self.r2[j]:>9.4f}")
        return "\n".join(lines)


def build_samples(df: pd.DataFrame, holdout: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Features (rows, 12, 6), targets (rows, 12) and a held-out mask (rows,) from a validated log."""
    feats, targets, test = [], [], []
    for _, seg in df.groupby("segment", sort=False):
        n = len(seg)
        if n <= HISTORY:
            continue
        e = np.stack([seg[column(j, "q_des")].to_numpy() - seg[column(j, "q")].to_numpy() for j in C.JOINT_NAMES], 1)
        dq = np.stack([seg[column(j, "dq")].to_numpy() for j in C.JOINT_NAMES], 1)
        tau = np.stack([seg[column(j, "tau")].to_numpy() for j in C.JOINT_NAMES], 1)
        rows = np.arange(HISTORY - 1, n)
        lags = [rows - k for k in range(HISTORY)]
        x = np.concatenate([np.stack([e[l] for l in lags], -1), np.stack([dq[l] for l in lags], -1)], -1)
        feats.append(x)
        targets.append(tau[rows])
        test.append(rows >= int(n * (1 - holdout)))
    if not feats:
        raise UserInputError("actuator log has no segment with more than 3 rows")
    return np.concatenate(feats), np.concatenate(targets), np.concatenate(test)


def _by_type(x: np.ndarray) -> list[np.ndarray]:
    """Split (rows, 12, ...) into per-type arrays (rows*4, ...)."""
    return [x[:, JOINT_TYPE == k].reshape(-1, *x.shape[2:]) for k in range(N_TYPES)]


def fit_actuator_net(df: pd.DataFrame, rate: float, epochs: int = 6, batch: int = 4096, lr: float = 3e-3,
                     holdout: float = 0.2, seed: int = 0, progress: bool = True) -> tuple[ActuatorNet, FitReport]:
    """Train an ActuatorNet on a validated log (see ``logs.read_log``)."""
    if abs(rate - PHYSICS_RATE) > 0.01 * PHYSICS_RATE:
        raise UserInputError(f"actuator log is at {rate:.1f} Hz; the net runs at the {PHYSICS_RATE:.0f} Hz physics rate, "
                         "so record or resample the log at 200 Hz")
    torch.manual_seed(seed)
    x, y, test = build_samples(df, holdout)
    xs_tr, ys_tr = _by_type(x[~test]), _by_type(y[~test])
    net = ActuatorNet()
    with torch.no_grad():
        for k in range(N_TYPES):
            net.in_scale[k, 0] = torch.from_numpy(xs_tr[k].std(0).clip(1e-3)).float()
            net.in_clip[k, 0] = torch.from_numpy(np.abs(xs_tr[k]).max(0)).float()
            net.out_scale[k, 0, 0] = float(ys_tr[k].std() + 1e-3)
    n = min(len(a) for a in xs_tr)
    batch = max(64, min(batch, n // 64))
    xt = torch.from_numpy(np.stack([a[:n] for a in xs_tr])).float()  # (3, n, 6)
    yt = torch.from_numpy(np.stack([a[:n] for a in ys_tr])).float()  # (3, n)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    steps_per_epoch = max(1, n // batch)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch)
    gen = torch.Generator().manual_seed(seed)
    for epoch in range(epochs):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for b in range(steps_per_epoch):
            ids = perm[b * batch:(b + 1) * batch]
            pred = net(xt[:, ids])
            # loss = mean over types and rows of ((tau - tau_hat) / tau_scale)^2
            loss = (((pred - yt[:, ids]) / net.out_scale[:, :, 0]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.detach().item()
        if progress:
            print(f"  fit: epoch {epoch + 1}/{epochs} normalized train MSE {total / steps_per_epoch:.5f}", file=sys.stderr)
    net.eval()
    return net, evaluate(net, x[test], y[test], train_samples=int((~test).sum()))


@torch.no_grad()
def evaluate(net: ActuatorNet, x: np.ndarray, y: np.ndarray, train_samples: int = 0) -> FitReport:
    """Per-joint RMSE and R^2 of ``net`` on features x (rows, 12, 6) and torques y (rows, 12)."""
    pred = np.empty_like(y)
    for k in range(N_TYPES):
        cols = np.where(JOINT_TYPE == k)[0]
        xk = torch.from_numpy(x[:, cols].transpose(1, 0, 2).reshape(1, -1, 2 * HISTORY)).float()
        full = torch.zeros(N_TYPES, xk.shape[1], 2 * HISTORY)
        full[k] = xk[0]
        pred[:, cols] = net(full)[k].numpy().reshape(len(cols), -1).T
    rmse, r2 = {}, {}
    for j, name in enumerate(C.JOINT_NAMES):
        err = y[:, j] - pred[:, j]
        rmse[name] = float(np.sqrt(np.mean(err ** 2)))
        r2[name] = float(1 - np.sum(err ** 2) / max(np.sum((y[:, j] - y[:, j].mean()) ** 2), 1e-12))
    return FitReport(rmse, r2, train_samples, len(y))
