"""A configuration's effect adjusted for the gait its seed drew (an ANCOVA), beside the plain change vs baseline.

A teacher's footfall pattern is drawn by its seed (a clean trot to half in phase), and the gait moves the very
metrics the study compares (a robot whose left and right legs move together works its motors harder). Per row
(a reward term or a robot-log metric), one value per run y_r, with that run's gait covariates g_r (its lateral
FL+FR / RL+RR and ipsilateral FL+RL / FR+RR contact correlations from its walk-check, ``COVARIATES``):

    y_r = b0 + sum_c b_c [config_r = c] + g_r . gamma + e_r,   c over the configurations but the baseline,

fitted by least squares. The adjusted change of c is b_c / |mean of the baseline's y| x 100 %, its 95% interval
b_c +- t_{n-p} se(b_c) on the same scale (the baseline mean taken as known). How much of the within-configuration
spread the gait explains: 1 - SSE(config + gait) / SSE(config alone), the covariates' partial R^2.
A run without gait metrics is left out of the fit (the plain columns keep it).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as st

from reports.robust_table import BASELINE, Cells

COVARIATES = ("gait/lateral_contact_corr", "gait/ipsilateral_contact_corr")


def _design(cell: Cells, gait: dict[str, tuple[float, ...]], configs: list[str]):
    ys, xs = [], []
    for config in cell.values:
        for run, y in zip(cell.runs.get(config, []), cell.values[config]):
            if run in gait and math.isfinite(y) and all(math.isfinite(g) for g in gait[run]):
                ys.append(y)
                xs.append([1.0, *[float(config == c) for c in configs], *gait[run]])
    return np.asarray(ys, float), np.asarray(xs, float)


def _sse(y: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ beta
    return beta, float(resid @ resid), np.linalg.pinv(x.T @ x)


def adjusted_changes(cell: Cells, gait: dict[str, tuple[float, ...]], level: float = 0.95) -> dict:
    """{config: (change %, low %, high %)} of every configuration but the baseline, and "explained": the gait's
    partial R^2 (module doc); {} when the row has too few runs with gait for the fit."""
    configs = [c for c in cell.values if c != BASELINE]
    y, x = _design(cell, gait, configs)
    p = 1 + len(configs) + len(COVARIATES)
    base = [v for r, v in zip(cell.runs.get(BASELINE, []), cell.values.get(BASELINE, [])) if r in gait]
    if BASELINE not in cell.values or len(y) <= p or not base or np.mean(base) == 0:
        return {}
    beta, sse, cov = _sse(y, x)
    _, sse_config, _ = _sse(y, x[:, :1 + len(configs)])
    dof = len(y) - p
    sigma2 = sse / dof
    t = float(st.t.ppf((1 + level) / 2, dof))
    scale = 100.0 / abs(float(np.mean(base)))
    out = {}
    for i, c in enumerate(configs, start=1):
        half = t * math.sqrt(sigma2 * cov[i, i])
        out[c] = (beta[i] * scale, (beta[i] - half) * scale, (beta[i] + half) * scale)
    out["explained"] = 1.0 - sse / sse_config if sse_config > 0 else math.nan
    return out


def adjusted_rows(cells: list[Cells], gait: dict[str, tuple[float, ...]]) -> dict:
    """{(row label, config): (change %, low %, high %)} and {row label: explained} for every row of ``cells``."""
    changes, explained = {}, {}
    for cell in cells:
        fit = adjusted_changes(cell, gait)
        for config, value in fit.items():
            if config == "explained":
                explained[cell.label] = value
            else:
                changes[(cell.label, config)] = value
    return {"changes": changes, "explained": explained}
