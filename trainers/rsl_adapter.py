"""The one module that imports rsl-rl-lib (pinned to 5.5.1): everything else imports from here.

rsl-rl's API moves between releases; keeping every import in one place makes an upgrade one diff.
"""

from __future__ import annotations

from importlib.metadata import version

from rsl_rl.algorithms import PPO  # noqa: F401  (re-exported)
from rsl_rl.env import VecEnv  # noqa: F401
from rsl_rl.models import MLPModel  # noqa: F401
from rsl_rl.modules import MLP, EmpiricalNormalization  # noqa: F401
from rsl_rl.runners import OnPolicyRunner  # noqa: F401
from rsl_rl.utils import LogWriter  # noqa: F401
from tensordict import TensorDict  # noqa: F401  (rsl-rl's observation container)

RSL_RL_VERSION = "5.5.1"
if version("rsl-rl-lib") != RSL_RL_VERSION:
    raise ImportError(f"rsl-rl-lib {version('rsl-rl-lib')} is installed but this project is written for "
                      f"{RSL_RL_VERSION}; run `make setup` to install the pinned version")
