"""``python -m smasv_mj.bench sac``: SAC updates/s, ours vs Stable-Baselines3, in one run.

Both agents get the paper's networks (actor 2×256, critics 4×256 each), the same batch size,
the same torch thread count and a replay memory filled with the same random-action
transitions of the same environment; each update includes sampling its minibatch. The
fraction of the machine's matrix-multiply peak is the analytic FLOP count of our update
(matmuls only: forward, input-gradient and weight-gradient products exactly as our update
executes them) times updates/s, over a large float32 matmul's GFLOP/s measured in this run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="gym:Pendulum-v1", help="environment (make_env name)")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--updates", type=int, default=100, help="timed updates per round")
    parser.add_argument("--warmup", type=int, default=20, help="untimed updates first")
    parser.add_argument("--repeats", type=int, default=5, help="alternating timed rounds")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch default)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--no-sb3", action="store_true", help="skip Stable-Baselines3")


def _linear_flops(batch: int, dims: tuple[int, ...], *, grad_w: bool, grad_in: str) -> float:
    """2·B·i·o per product; grad_in: 'none', 'all', or 'hidden' (all layers but the first)."""
    total = 0.0
    for k in range(len(dims) - 1):
        p = 2.0 * batch * dims[k] * dims[k + 1]
        total += p
        if grad_w:
            total += p
        if grad_in == "all" or (grad_in == "hidden" and k > 0):
            total += p
    return total


def sac_update_flops(obs_dim: int, act_dim: int, actor_hidden, critic_hidden, batch: int):
    """Matmul FLOPs of one of our SAC updates (smasv_mj.agents.sac.SAC.update)."""
    a_trunk = (obs_dim, *actor_hidden)
    heads = (actor_hidden[-1], 2 * act_dim)  # mean and log-std heads, one product each side
    crit = (obs_dim + act_dim, *critic_hidden, 1)
    fwd_actor = _linear_flops(batch, a_trunk, grad_w=False, grad_in="none") + _linear_flops(
        batch, heads, grad_w=False, grad_in="none"
    )
    fwd_critics = 2 * _linear_flops(batch, crit, grad_w=False, grad_in="none")
    total = fwd_actor + fwd_critics  # target: π(s'), both target critics
    total += 2 * _linear_flops(batch, crit, grad_w=True, grad_in="hidden")  # critic loss
    total += 2 * _linear_flops(batch, crit, grad_w=False, grad_in="all")  # actor loss via Q
    total += _linear_flops(batch, a_trunk, grad_w=True, grad_in="hidden") + _linear_flops(
        batch, heads, grad_w=True, grad_in="all"
    )
    return total


def matmul_peak_gflops(device: torch.device, n: int = 2048, seconds: float = 1.5) -> float:
    a = torch.randn(n, n, device=device)
    b = torch.randn(n, n, device=device)
    best = 0.0
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        a @ b
        if device.type == "cuda":
            torch.cuda.synchronize()
        best = max(best, 2.0 * n**3 / (time.perf_counter() - t0) / 1e9)
    return best


def _transitions(task: str, n: int, seed: int):
    from smasv_mj.agents.envs import make_env

    env = make_env(task, seed=seed)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(n):
        act = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        nxt, rew, term, trunc, _ = env.step(act)
        out.append((obs, act, float(rew), nxt, bool(term)))
        obs = nxt if not (term or trunc) else env.reset()[0]
    return env, out


def _ours(env, transitions, batch, device):
    from smasv_mj.agents.sac import SAC, SACConfig

    cfg = SACConfig(batch_size=batch, buffer_size=len(transitions), learning_starts=0)
    agent = SAC(env.observation_space.shape[0], env.action_space.shape[0], cfg, device, seed=0)
    for obs, act, rew, nxt, term in transitions:
        agent.buffer.add(obs, act, rew, nxt, cfg.gamma * (1.0 - term))

    def step(k):
        for _ in range(k):
            agent.update(*agent.buffer.sample(agent.rng, batch, device))
        if device.type == "cuda":
            torch.cuda.synchronize()

    return step, agent


def _sb3(env, transitions, batch, device):
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.logger import configure

    model = SB3SAC(
        "MlpPolicy",
        env,
        batch_size=batch,
        buffer_size=len(transitions),
        learning_starts=0,
        policy_kwargs={"net_arch": {"pi": [256, 256], "qf": [256, 256, 256, 256]}},
        device=device,
        seed=0,
    )
    model.set_logger(configure(None, []))
    for obs, act, rew, nxt, term in transitions:
        model.replay_buffer.add(
            obs[None], nxt[None], act[None], np.array([rew]), np.array([term]), [{}]
        )

    def step(k):
        model.train(gradient_steps=k, batch_size=batch)
        if device.type == "cuda":
            torch.cuda.synchronize()

    return step, model


def main(args: argparse.Namespace) -> int:
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    env, transitions = _transitions(args.task, max(5 * args.batch_size, 2000), seed=0)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    runners = {"ours": _ours(env, transitions, args.batch_size, device)[0]}
    if not args.no_sb3:
        runners["sb3"] = _sb3(env, transitions, args.batch_size, device)[0]
    for run in runners.values():
        run(args.warmup)
    # Alternate rounds so that load from other processes hits both sides alike; keep the best.
    best = dict.fromkeys(runners, 0.0)
    for _ in range(args.repeats):
        for name, run in runners.items():
            t0 = time.perf_counter()
            run(args.updates)
            best[name] = max(best[name], args.updates / (time.perf_counter() - t0))
    peak = matmul_peak_gflops(device)
    flops = sac_update_flops(obs_dim, act_dim, (256, 256), (256, 256, 256, 256), args.batch_size)
    print(
        f"task {args.task}  obs {obs_dim}  act {act_dim}  batch {args.batch_size}  "
        f"torch threads {torch.get_num_threads()}  device {device}"
    )
    print(f"networks: actor 2x256, critics 2 x 4x256; update = {flops / 1e9:.3f} GFLOP (matmul)")
    print(f"ours: {best['ours']:8.1f} updates/s  ({best['ours'] * flops / 1e9:6.1f} GFLOP/s)")
    if "sb3" in best:
        print(f"sb3:  {best['sb3']:8.1f} updates/s")
        print(f"ratio ours/sb3: {best['ours'] / best['sb3']:.2f}x (target >= 1.2x)")
    print(
        f"matmul peak ({2048}^3 fp32): {peak:.1f} GFLOP/s; our update reaches "
        f"{100 * best['ours'] * flops / 1e9 / peak:.1f} % of it"
    )
    return 0
