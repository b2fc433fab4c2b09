"""RLlib PPO on ``smasv_mj/EnvTrain-v0`` by gymnasium id (``examples/rllib_ppo.py``).

RLlib pins its own gymnasium, so it lives in its own environment (``pip install ".[rllib]"`` in
a separate venv, see the example's docstring); the project's dev venv lacks it and skips this
module. One iteration starts a local Ray instance and takes well under a minute."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

# Not importorskip: the plain ``ray`` wheel (the ``ray`` extra) ships ``ray.rllib`` too, and
# importing it without RLlib's dependencies (pandas, via ray.tune) raises a bare ImportError,
# which importorskip does not skip on (pytest >= 9).
try:
    from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401
except ImportError as exc:
    pytest.skip(
        f"RLlib is an optional extra in its own venv: pip install '.[rllib]' ({exc})",
        allow_module_level=True,
    )

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rllib_ppo.py"


def _example():
    spec = importlib.util.spec_from_file_location("rllib_ppo_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_one_ppo_iteration_on_env_train_by_gymnasium_id():
    example = _example()
    assert example.ENV_ID == "smasv_mj.envs:smasv_mj/EnvTrain-v0"
    # A 100-step cap: the 400-step batch ends episodes, so there is a return to check.
    (row,) = example.run(1, max_episode_steps=100, log=lambda _line: None)
    assert row["timesteps"] > 0
    assert row["timesteps_total"] >= row["timesteps"]
    assert row["episodes"] > 0
    assert math.isfinite(row["return_mean"])
