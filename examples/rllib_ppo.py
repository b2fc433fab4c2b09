"""RLlib PPO on ``smasv_mj/EnvTrain-v0``, named by its gymnasium id alone.

RLlib pins its own gymnasium (Ray 2.61: ``gymnasium==1.2.2``), so it belongs in its own
environment, not in the project's dev venv::

    python3.11 -m venv ~/rllib-venv
    ~/rllib-venv/bin/pip install "torch==2.13.0"  # torch first, as scripts/dev.sh does; or
    #   ~/rllib-venv/bin/pip install torch --index-url https://download.pytorch.org/whl/cpu
    ~/rllib-venv/bin/pip install "/path/to/checkout[rllib]" pytest
    ~/rllib-venv/bin/python /path/to/checkout/examples/rllib_ppo.py --iterations 2
    ~/rllib-venv/bin/python -m pytest /path/to/checkout/tests/test_rllib.py

No ``register_env`` is needed: RLlib's new API stack hands a string it does not know to
``gymnasium.make_vec``, and the ``smasv_mj.envs:`` prefix makes gymnasium import the module that
registers the ids, in the driver and in every Ray worker alike. ``env_config`` goes to
``gymnasium.make`` as keyword arguments (here ``max_episode_steps``, a ``TimeLimit`` cap, so a
small iteration finishes episodes and has a return to report). ``MUJOCO_GL`` defaults to ``egl``.

The settings are a smoke run (local, one small batch, one epoch), not a training recipe: the
project's own learner is SAC (``python -m smasv_mj.train``). Runs from any folder.
"""

from __future__ import annotations

import argparse
import math
import os

ENV_ID = "smasv_mj.envs:smasv_mj/EnvTrain-v0"


def build_config(
    env_id: str = ENV_ID,
    *,
    max_episode_steps: int | None = 200,
    train_batch_size: int = 400,
    minibatch_size: int = 100,
    num_epochs: int = 1,
    num_env_runners: int = 0,
    seed: int | None = 0,
):
    """A small PPOConfig on ``env_id`` (RLlib's new API stack, torch)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    env_config = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    return (
        PPOConfig()
        .environment(env_id, env_config=env_config)
        .framework("torch")
        # 0: sample in this process (no Ray actor for the env); N: N Ray actors.
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
        )
        .debugging(seed=seed)
    )


def run(iterations: int = 1, *, log=print, **config_kwargs) -> list[dict]:
    """Build PPO, run ``iterations`` training iterations; per iteration a dict with
    ``iteration``, ``timesteps`` (env steps sampled in it), ``timesteps_total``, ``episodes``
    (finished in it) and ``return_mean`` (RLlib's ``episode_return_mean``, over its window of
    recent episodes; NaN until one has ended).
    Starts a local Ray instance if none is running and shuts down only one it started."""
    import ray
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
        NUM_EPISODES,
    )

    # Headless MuJoCo in this process and in Ray workers (set before anything imports it).
    os.environ.setdefault("MUJOCO_GL", "egl")
    started = not ray.is_initialized()
    if started:
        ray.init(
            include_dashboard=False,
            runtime_env={"env_vars": {"MUJOCO_GL": os.environ["MUJOCO_GL"]}},
        )
    algo = build_config(**config_kwargs).build_algo()
    rows = []
    try:
        for i in range(1, iterations + 1):
            result = algo.train()
            runners = result.get(ENV_RUNNER_RESULTS, {})
            row = {
                "iteration": i,
                "timesteps": int(runners.get(NUM_ENV_STEPS_SAMPLED, 0)),
                "timesteps_total": int(result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0)),
                "episodes": int(runners.get(NUM_EPISODES, 0)),
                "return_mean": float(runners.get(EPISODE_RETURN_MEAN, math.nan)),
            }
            rows.append(row)
            log(
                f"iteration {i}: {row['timesteps']} timesteps ({row['timesteps_total']} total), "
                f"{row['episodes']} episodes, episode return mean {row['return_mean']:.1f}"
            )
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, default=1, help="training iterations (default 1)")
    p.add_argument("--env", default=ENV_ID, help=f"gymnasium id (default {ENV_ID})")
    p.add_argument(
        "--max-episode-steps",
        type=int,
        default=200,
        help="TimeLimit cap per episode; 0 keeps the task's own limit (default 200)",
    )
    p.add_argument("--train-batch-size", type=int, default=400, help="env steps per iteration")
    p.add_argument("--minibatch-size", type=int, default=100)
    p.add_argument("--num-epochs", type=int, default=1)
    p.add_argument(
        "--num-env-runners", type=int, default=0, help="Ray actors sampling (0: this process)"
    )
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    return run(
        a.iterations,
        env_id=a.env,
        max_episode_steps=a.max_episode_steps or None,
        train_batch_size=a.train_batch_size,
        minibatch_size=a.minibatch_size,
        num_epochs=a.num_epochs,
        num_env_runners=a.num_env_runners,
        seed=a.seed,
    )


if __name__ == "__main__":
    main()
