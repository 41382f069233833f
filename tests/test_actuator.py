"""Actuator models: the reference plant, the fitted net (recovers the plant), log validation, the runtime."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trainers.actuator.fit import build_samples, evaluate, fit_actuator_net
from trainers.actuator.generate import generate_log
from trainers.actuator.logs import read_log, write_log
from trainers.actuator.net import JOINT_TYPE, ActuatorNetRuntime, load_net
from trainers.actuator.plant import PlantParams, ReferencePlant
from trainers.errors import UserInputError
from trainers.robot import constants as C


@pytest.fixture(scope="module")
def small_log():
    return generate_log(seconds=12.0, num_envs=8, seed=7)


def test_plant_pd_latency_lag_and_saturation_by_hand():
    p = PlantParams(coulomb=0.0, viscous=0.0, noise=0.0)
    plant = ReferencePlant(1, np.full(12, 23.7), np.full(12, 30.0), p)
    plant.reset(np.array([0]), np.zeros((1, 12)), np.zeros((1, 12)))
    e = np.full((1, 12), 0.1)
    dq = np.zeros((1, 12))
    assert np.allclose(plant.torque(e, dq), 0.0)  # latency: acts on last substep's zero error
    alpha = 1 - np.exp(-p.dt / p.lag)
    np.testing.assert_allclose(plant.torque(e, dq), alpha * 20 * 0.1)  # lag toward kp e = 2 N m
    big = np.full((1, 12), 10.0)  # kp e = 200 N m: clipped to 23.7 while braking (dq = 0)
    plant.torque(big, dq)
    for _ in range(40):
        tau = plant.torque(big, dq)
    np.testing.assert_allclose(tau, 23.7, rtol=1e-6)
    # driving at 90% of v_max with knee 0.6: available = 23.7 * (30 - 27) / (0.4 * 30) = 5.925 N m
    fast = np.full((1, 12), 27.0)
    for _ in range(60):
        tau = plant.torque(big, fast)
    np.testing.assert_allclose(tau, 23.7 * 3 / 12, rtol=1e-3)


def test_fit_recovers_the_reference_plant(small_log):
    net, report = fit_actuator_net(small_log, 200.0, epochs=4, progress=False)
    assert min(report.r2.values()) >= 0.95, report.table()
    assert report.test_samples > 0 and report.train_samples > 3 * report.test_samples


def test_shipped_net_recovers_the_plant_on_unseen_data(small_log):
    """The net in the package (fitted by `make actuator-net`, seed 0) on a fresh plant log (seed 7)."""
    net = load_net().net
    x, y, _ = build_samples(small_log, holdout=0.0)
    report = evaluate(net, x, y)
    assert min(report.r2.values()) >= 0.95, report.table()
    assert max(report.rmse.values()) < 1.5  # N m


@pytest.mark.parametrize("n", [3, 300])  # 300 envs = 1200 rows a type: a full and a partial chunk of 1024
def test_runtime_equals_the_net_and_keeps_history(n):
    net = load_net().net
    rt = ActuatorNetRuntime(n, net)
    rng = np.random.default_rng(0)
    es = [rng.normal(0, 0.2, (n, 12)) for _ in range(5)]
    dqs = [rng.normal(0, 3.0, (n, 12)) for _ in range(5)]
    rt.reset(np.arange(n), torch.from_numpy(es[0]), torch.from_numpy(dqs[0]))
    for k in range(1, 5):
        tau = rt.torque(torch.from_numpy(es[k]), torch.from_numpy(dqs[k])).numpy().copy()
        lags = [max(k - lag, 0) for lag in range(3)]
        x = np.concatenate([np.stack([es[i] for i in lags], -1), np.stack([dqs[i] for i in lags], -1)], -1)
        ref = np.zeros((n, 12))
        for t in range(3):
            cols = np.where(JOINT_TYPE == t)[0]
            full = torch.zeros(3, n * 4, 6)
            full[t] = torch.from_numpy(x[:, cols].reshape(-1, 6)).float()
            ref[:, cols] = net(full)[t].detach().numpy().reshape(n, 4)
        np.testing.assert_allclose(tau, ref, atol=1e-4)


def test_log_roundtrip_and_bad_logs(tmp_path, small_log):
    good = tmp_path / "log.csv"
    write_log(small_log.head(500), str(good))
    df, rate = read_log(str(good))
    assert rate == pytest.approx(200.0) and len(df) == 500
    col = f"{C.JOINT_NAMES[0]}_tau"
    cases = {
        "lacks columns": small_log.head(50).drop(columns=[col]),
        "NaN": small_log.head(50).assign(**{col: np.nan}),
        "not increasing": small_log.head(50).assign(time=small_log.head(50)["time"][::-1].to_numpy(),
                                                     segment=0),
        "rate is not fixed": small_log.head(50).assign(time=np.cumsum(np.r_[0, np.full(49, 0.005)] * np.r_[1, np.ones(48), 3]),
                                                        segment=0),
    }
    for message, bad in cases.items():
        path = tmp_path / f"bad_{len(message)}.parquet"
        write_log(bad, str(path))
        with pytest.raises(UserInputError, match=message):
            read_log(str(path))
    with pytest.raises(UserInputError, match="does not exist"):
        read_log(str(tmp_path / "nope.parquet"))
    slow = small_log.head(200).assign(time=lambda d: d["time"] * 2)
    with pytest.raises(UserInputError, match="200 Hz"):
        fit_actuator_net(slow, 100.0, epochs=1, progress=False)


def test_bad_net_file_is_one_clear_error(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(UserInputError, match="could not be read"):
        load_net(str(junk))
    with pytest.raises(UserInputError, match="does not exist"):
        load_net(str(tmp_path / "none.pt"))
    other = tmp_path / "other.pt"
    torch.save({"weights": 1}, other)
    with pytest.raises(UserInputError, match="not an actuator net"):
        load_net(str(other))
