"""Replay memory: a numpy ring buffer of transitions, saved with checkpoints, and the n-step
returns that fold one-step transitions into the ones it stores (Sutton & Barto 2018 §7.1)."""

from __future__ import annotations

from collections import deque
from itertools import islice

import numpy as np
import torch


class ReplayBuffer:
    """Fixed-capacity FIFO of (s, a, R, s', d): the target is R + d·V(s').

    ``d`` is the discount of the bootstrap, γ^k·(1 − terminated) for a transition that sums k
    rewards into R (k = 1 without n-step returns): 0 only at a true termination, since a
    time-limit truncation stores the real final observation as s' and bootstraps through it.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        self.capacity = int(capacity)
        self.obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.act = np.zeros((self.capacity, act_dim), np.float32)
        self.rew = np.zeros(self.capacity, np.float32)
        self.discount = np.zeros(self.capacity, np.float32)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, act, rew: float, next_obs, discount: float) -> None:
        i = self.pos
        self.obs[i] = obs
        self.act[i] = act
        self.rew[i] = rew
        self.next_obs[i] = next_obs
        self.discount[i] = discount
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, batch: int, device: torch.device):
        """(obs, act, rew, next_obs, discount) of ``batch`` uniform draws, as tensors."""
        idx = rng.integers(0, self.size, size=batch)
        out = (self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx], self.discount[idx])
        if device.type == "cpu":
            return tuple(torch.from_numpy(x) for x in out)
        return tuple(torch.from_numpy(x).to(device, non_blocking=True) for x in out)

    def state_dict(self) -> dict:
        # Only the filled part, in storage order, as tensors (loadable with weights_only=True).
        n = self.size
        return {
            "capacity": self.capacity,
            "pos": self.pos,
            "size": n,
            "obs": torch.from_numpy(self.obs[:n].copy()),
            "next_obs": torch.from_numpy(self.next_obs[:n].copy()),
            "act": torch.from_numpy(self.act[:n].copy()),
            "rew": torch.from_numpy(self.rew[:n].copy()),
            "discount": torch.from_numpy(self.discount[:n].copy()),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``'s memory (one written before n-step returns, with
        ``term`` for ``discount``, is converted by ``OffPolicyAgent`` first)."""
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"replay capacity in checkpoint ({state['capacity']}) != config ({self.capacity})"
            )
        n = int(state["size"])
        for name in ("obs", "next_obs", "act", "rew", "discount"):
            getattr(self, name)[:n] = state[name].numpy()
        self.size = n
        self.pos = int(state["pos"])


class NStepReturns:
    """Folds one-step transitions into n-step ones (s_t, a_t, R, s_{t+k}, γ^k·(1 − term)),
    R = Σ_{i<k} γ^i r_{t+i}, k = n, or fewer where the episode ends first.

    Each stream (an episode source: the training loop, or one collector worker) keeps its last
    n − 1 transitions pending. A step that ends the episode flushes them with the horizons that
    remain: after a termination without a bootstrap, after a truncation bootstrapping from
    the final observation. A transition whose observation is not its stream's last s' starts
    a new episode: the pending ones are flushed as truncated, so episodes never mix. With n = 1
    every transition comes out as it went in, d = γ·(1 − term). Rewards are summed in float64,
    γ^k taken in float64; the memory stores both as float32.
    """

    def __init__(self, n: int, gamma: float):
        self.n = int(n)
        self.gamma = float(gamma)
        self.pending: dict[int, deque] = {}  # stream -> (obs, act, rew, next_obs) oldest first

    def push(self, obs, act, rew: float, next_obs, terminated: bool, truncated: bool, stream=0):
        """Add one transition of ``stream``; the n-step transitions it completes, oldest first."""
        obs, next_obs = np.array(obs, np.float32), np.array(next_obs, np.float32)  # copies
        q = self.pending.setdefault(int(stream), deque())
        out = []
        if q and not np.array_equal(q[-1][3], obs):  # a new episode without an end: cut there
            out = self._drain(q, terminated=False)
        q.append((obs, np.array(act, np.float32), float(rew), next_obs))
        if terminated or truncated:
            out += self._drain(q, bool(terminated))
        elif len(q) >= self.n:
            out.append(self._fold(q, terminated=False))
            q.popleft()
        return out

    def flush(self):
        """Every stream's pending transitions as if their episodes were truncated now."""
        out = []
        for q in self.pending.values():
            out += self._drain(q, terminated=False)
        return out

    def _drain(self, q: deque, terminated: bool) -> list:
        out = []
        while q:
            out.append(self._fold(q, terminated))
            q.popleft()
        return out

    def _fold(self, q: deque, terminated: bool):
        """The transition from q[0] over the next min(n, len(q)) steps; q's last step ended
        the episode by termination when ``terminated`` (only a full drain passes True)."""
        steps = list(islice(q, self.n))
        ret = steps[0][2]
        for i, (_, _, r, _) in enumerate(steps[1:], start=1):
            ret += self.gamma**i * r
        k = len(steps)
        ends = terminated and k == len(q)  # the terminal step is inside this horizon
        discount = 0.0 if ends else self.gamma**k
        return steps[0][0], steps[0][1], ret, steps[-1][3], discount

    def state_dict(self) -> dict:
        """The pending transitions by stream, as tensors (rewards float64, bit for bit)."""
        streams = []
        for s, q in self.pending.items():
            if not q:
                continue
            obs, act, rew, nxt = zip(*q, strict=True)
            streams.append(
                {
                    "stream": s,
                    "obs": torch.from_numpy(np.stack(obs)),
                    "act": torch.from_numpy(np.stack(act)),
                    "rew": torch.tensor(rew, dtype=torch.float64),
                    "next_obs": torch.from_numpy(np.stack(nxt)),
                }
            )
        return {"streams": streams}

    def load_state_dict(self, state: dict) -> None:
        self.pending = {}
        for st in state["streams"]:
            obs, act, nxt = st["obs"].numpy(), st["act"].numpy(), st["next_obs"].numpy()
            rew = st["rew"].tolist()
            self.pending[int(st["stream"])] = deque(
                (obs[i], act[i], rew[i], nxt[i]) for i in range(len(rew))
            )
