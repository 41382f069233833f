"""`lab actuator generate|fit`: make reference-plant logs and fit the actuator network to a log."""

from __future__ import annotations

import os
import sys

from trainers.actuator.fit import FitReport, fit_actuator_net
from trainers.actuator.generate import generate_log
from trainers.actuator.logs import read_log, write_log
from trainers.actuator.net import save_net
from trainers.actuator.plant import PlantParams
from trainers.atomic import file_sha256


def generate(out: str, seconds: float = 60.0, num_envs: int = 16, seed: int = 0, robot_xml: str | None = None) -> int:
    """Write a reference-plant actuator log to ``out`` (.parquet or .csv); return its row count."""
    if not out.endswith((".parquet", ".csv")):
        from trainers.errors import UserInputError

        raise UserInputError(f"--out {out!r}: use a .parquet or .csv file name")
    print(f"generating {seconds:.0f} s x {num_envs} robots of reference-plant data ...", file=sys.stderr)
    df = generate_log(seconds, num_envs, seed, robot_xml, PlantParams(), progress=True)
    write_log(df, out)
    return len(df)


def fit(log: str, out: str, epochs: int = 6, seed: int = 0, holdout: float = 0.2) -> FitReport:
    """Fit the actuator net to ``log``, save it to ``out`` with the fit's metadata, return the report."""
    df, rate = read_log(log)
    net, report = fit_actuator_net(df, rate, epochs=epochs, seed=seed, holdout=holdout)
    meta = {"source_log": os.path.basename(log), "source_sha256": file_sha256(log), "rate_hz": rate,
            "epochs": epochs, "seed": seed, "holdout": holdout, "rmse": report.rmse, "r2": report.r2,
            "train_samples": report.train_samples, "test_samples": report.test_samples}
    save_net(net, meta, out)
    return report
